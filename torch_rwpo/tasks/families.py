"""Seeded families of RWPO tasks, for measuring how well an optimiser's settings work.

A family is a function ``family(seed) -> Task``: a fitted ProMP, its objectives, the
iterations and samples it is given, and the task's length ``scale`` (a via point counts as
reached within 1% of it). ``benchmarks/bench_quality.py`` runs hundreds of them to choose
RWPO's defaults; they also make good test problems for your own settings.

- :func:`thesis_3d`: the thesis' 3D tasks (2.2, 3.1.1): 3-5 via points near the
  demonstrations, or moved 0.1-0.25 m off them (``far=True``).
- :func:`window_2d`: a 2D window in a wall; five human-like demonstrations of different
  lengths and speeds, start and end via points 0.3-0.6 m from where they start and end.
- :func:`wall_gap`: the RWPO authors' wall problem (avoid_moving_walls): start, the
  clearance to a wall with a gap as a callable objective, end, in a 10 x 10 world.
- :func:`joint_space_2dof`: via points in the joint space of a 2-DoF arm, the last at
  phase 1.
- :func:`iiwa_task_space`: 3D end-effector via points of the KUKA iiwa 14 (7 DoF).
- :func:`route_3d`: random curved 3D paths (not the thesis'), 4-5 via points off them in
  the order of the path: all without a phase, or the first at phase 0 and the last at
  phase 1 with the others free (mixed), near or far.
- :func:`in_millimetres`: any of them in millimetres instead of metres.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import torch

from torch_rwpo._checks import check_bool, check_int
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.promp import ProMP
from torch_rwpo.tasks.scenarios import THESIS_PATH, along_path

__all__ = ["Task", "WallClearance", "human_demos", "thesis_3d", "in_millimetres", "window_2d",
           "wall_gap", "joint_space_2dof", "iiwa_task_space", "route_3d", "FAMILIES"]


@dataclass(frozen=True)
class Task:
    """One seeded RWPO problem.

    Attributes
    ----------
    family : str
        The family's name.
    seed : int
    promp : ProMP
        The initial distribution, fitted to the task's demonstrations.
    objectives : list of callables
        The objectives, via points (:class:`~torch_rwpo.objectives.ViaPoint`) first.
    scale : float
        The task's length scale, in the via points' units: success is every via point
        within ``0.01 * scale``.
    iterations, samples, n_steps : int
        The RWPO budget of the family.
    penalties : Penalties, optional
    demos : list of torch.Tensor
        The demonstrations ``(T_i, D)`` the ProMP was fitted to.
    clearance : WallClearance, optional
        The clearance objective, whose mean trajectory must stay clear of the wall.
    """

    family: str
    seed: int
    promp: ProMP
    objectives: list
    scale: float
    iterations: int
    samples: int
    n_steps: int
    penalties: Penalties | None = None
    demos: list = field(default_factory=list, repr=False)
    clearance: WallClearance | None = None

    @property
    def via_points(self) -> list[ViaPoint]:
        return [o for o in self.objectives if isinstance(o, ViaPoint)]


class WallClearance:
    """Cost ``-min_t sd(y_t)``: minus the smallest signed distance of a trajectory to a
    union of axis-aligned boxes (negative inside a box). Lower is better: more clearance.

    Parameters
    ----------
    boxes : torch.Tensor
        ``(n_boxes, 2, P)``: each box's lower and upper corner.
    name : str
    """

    def __init__(self, boxes: torch.Tensor, *, name: str = "wall clearance"):
        boxes = torch.as_tensor(boxes, dtype=torch.get_default_dtype())
        if boxes.ndim != 3 or boxes.shape[1] != 2 or not bool((boxes[:, 1] > boxes[:, 0]).all()):
            raise ValueError(f"boxes must be (n_boxes, 2, P) with upper > lower corners, got "
                             f"{tuple(boxes.shape)}")
        self.boxes = boxes
        self.name = name

    def signed_distance(self, points: torch.Tensor) -> torch.Tensor:
        """Signed distances ``(...)`` of points ``(..., P)`` to the union of the boxes."""
        boxes = self.boxes.to(points.dtype)
        centre, half = boxes.mean(1), 0.5 * (boxes[:, 1] - boxes[:, 0])  # (n_boxes, P)
        q = (points[..., None, :] - centre).abs() - half  # (..., n_boxes, P)
        outside = q.clamp_min(0.0).square().sum(-1).sqrt()
        inside = q.amax(-1).clamp_max(0.0)
        return (outside + inside).amin(-1)

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Costs ``(...)`` of trajectories ``(..., T, P)``."""
        return -self.signed_distance(traj).amin(-1)


def human_demos(waypoints: torch.Tensor, *, n: int, lengths: tuple[int, int], noise: float,
                generator: torch.Generator) -> list[torch.Tensor]:
    """Demonstrations with a person's variability: :func:`~torch_rwpo.demos.synthetic_demos`
    (noisy waypoints, lengths drawn from ``lengths``), each replayed at its own uneven
    speed (a random monotone time warp: hesitant starts, rushed middles) and with a little
    smooth tremor (1% of ``noise``)."""
    demos = []
    for demo in synthetic_demos(waypoints, n=n, lengths=lengths, noise=noise,
                                generator=generator):
        n_steps = demo.shape[0]
        u = torch.linspace(0.0, 1.0, n_steps, dtype=demo.dtype)
        a, b = (0.25 * (2 * torch.rand(2, generator=generator, dtype=demo.dtype) - 1)).tolist()
        warped = (u + a * torch.sin(math.pi * u) + b * torch.sin(2 * math.pi * u) / 2)
        warped = torch.cummax(warped.clamp(0.0, 1.0), 0).values * (n_steps - 1)
        i = warped.floor().long().clamp_max(n_steps - 2)
        frac = (warped - i)[:, None]
        replayed = (1 - frac) * demo[i] + frac * demo[i + 1]
        tremor = torch.randn(4, demo.shape[1], generator=generator, dtype=demo.dtype)
        shape = torch.stack([torch.sin((k + 1) * math.pi * u) for k in range(4)], -1)
        demos.append(replayed + 0.01 * noise * shape @ tremor)
    return demos


def _offsets(n: int, low: float, high: float, dims: int, generator) -> torch.Tensor:
    """``(n, dims)`` vectors in uniformly random directions with norms in [low, high]."""
    direction = torch.randn(n, dims, generator=generator)
    direction = direction / torch.linalg.vector_norm(direction, dim=-1, keepdim=True)
    return direction * (low + (high - low) * torch.rand(n, 1, generator=generator))


def _via_points(targets: torch.Tensor, phases: Sequence[float | None], map=None) -> list:
    return [ViaPoint(t, phase=z, map=map, name=f"via point {i + 1}")
            for i, (t, z) in enumerate(zip(targets, phases, strict=True))]


def thesis_3d(seed: int, *, n_via_points: int = 3, far: bool = False) -> Task:
    """The thesis' 3D task (2.2, 3.1.1): 10 demonstrations along a path above a table (1 m
    scale), ``n_via_points`` (2-5) via points spread along it, each met at the closest point
    of the trajectory; ``far`` moves them 0.1-0.25 m off the demonstrations in random
    directions. K = 3 * M basis functions, 60 iterations of 120 samples, T = 80."""
    check_int(seed, "seed", minimum=0)
    check_int(n_via_points, "n_via_points", minimum=2)
    check_bool(far, "far")
    g = torch.Generator().manual_seed(seed)
    demos = synthetic_demos(THESIS_PATH, n=10, noise=0.05, generator=g)
    via = along_path(THESIS_PATH, torch.linspace(0, 1, n_via_points))
    if far:
        via = via + _offsets(n_via_points, 0.1, 0.25, 3, g)
    promp = ProMP(3, 3 * n_via_points).fit(demos)
    kind = "far" if far else "near"
    return Task(family=f"3D {kind}, {n_via_points} via points", seed=seed, promp=promp,
                objectives=_via_points(via, [None] * n_via_points), scale=1.0,
                iterations=60, samples=120, n_steps=80, demos=demos)


def in_millimetres(task: Task) -> Task:
    """``task`` with its demonstrations and targets in millimetres instead of metres: the
    ProMP refitted (with the same settings) to the demonstrations times 1000."""
    demos = [1000 * d for d in task.demos]
    p = task.promp
    promp = ProMP(p.n_dofs, p.n_basis, width=p.width, ridge=p.ridge,
                  cov_floor=p.cov_floor).fit(demos)
    objectives = [ViaPoint(1000 * o.target, phase=o.phase, map=o.map, name=o.name)
                  if isinstance(o, ViaPoint) else o for o in task.objectives]
    return Task(family=f"{task.family}, in mm", seed=task.seed, promp=promp,
                objectives=objectives, scale=1000 * task.scale, iterations=task.iterations,
                samples=task.samples, n_steps=task.n_steps, penalties=task.penalties,
                demos=demos, clearance=task.clearance)


def window_2d(seed: int) -> Task:
    """A window in a wall at x = 0.5 m of a 1 m x 1 m world: five human-like
    demonstrations through it (:func:`human_demos`, 60-160 steps), the start (phase 0) and
    end (phase 1) via points 0.3-0.6 m from where the demonstrations start and end, and the
    window's centre met anywhere. K = 10 (as the authors' 2D task), 100 iterations of
    100 samples, T = 100."""
    check_int(seed, "seed", minimum=0)
    g = torch.Generator().manual_seed(seed)
    window = torch.tensor([0.5, 0.3 + 0.4 * float(torch.rand(1, generator=g))])
    start = torch.tensor([0.1, 0.2]) + 0.1 * torch.rand(2, generator=g)
    end = torch.tensor([0.9, 0.8]) - 0.1 * torch.rand(2, generator=g)
    path = torch.stack([start, window - torch.tensor([0.12, 0.0]), window,
                        window + torch.tensor([0.12, 0.0]), end])
    demos = human_demos(path, n=5, lengths=(60, 160), noise=0.03, generator=g)
    first = torch.stack([d[0] for d in demos]).mean(0)
    last = torch.stack([d[-1] for d in demos]).mean(0)
    while True:  # the start stays left of the wall and the end right of it
        moved = torch.stack([first, last]) + _offsets(2, 0.3, 0.6, 2, g)
        if moved[0, 0] < 0.4 and moved[1, 0] > 0.6 and bool((moved.abs() < 1.2).all()):
            break
    targets = torch.stack([moved[0], window, moved[1]])
    promp = ProMP(2, 10).fit(demos)
    objectives = [ViaPoint(t, phase=z, name=name) for t, z, name in
                  zip(targets, (0.0, None, 1.0), ("start", "window", "end"), strict=True)]
    return Task(family="2D window, far start and end", seed=seed, promp=promp,
                objectives=objectives, scale=1.0,
                iterations=100, samples=100, n_steps=100, demos=demos)


def wall_gap(seed: int) -> Task:
    """The authors' wall problem (avoid_moving_walls) in their 10 x 10 world: a wall
    x in [4.8, 5.2] with a gap 1.0-1.6 wide, human-like demonstrations through the gap, a
    start (phase 0) and an end (phase 1) via point 0.5-1.5 from where the demonstrations
    start and end, and the wall clearance as a callable objective between them. K = 10,
    100 iterations of 100 samples, T = 100."""
    check_int(seed, "seed", minimum=0)
    g = torch.Generator().manual_seed(seed)
    gap_centre = 3.5 + 3.0 * float(torch.rand(1, generator=g))
    gap = 1.0 + 0.6 * float(torch.rand(1, generator=g))
    lo, hi = gap_centre - gap / 2, gap_centre + gap / 2
    boxes = torch.tensor([[[4.8, -1.0], [5.2, lo]], [[4.8, hi], [5.2, 11.0]]])
    start = torch.tensor([1.0, 1.0]) + torch.rand(2, generator=g)
    end = torch.tensor([9.0, 9.0]) - torch.rand(2, generator=g)
    path = torch.stack([start, torch.tensor([3.8, gap_centre]), torch.tensor([5.0, gap_centre]),
                        torch.tensor([6.2, gap_centre]), end])
    demos = human_demos(path, n=8, lengths=(60, 160), noise=0.15, generator=g)
    first = torch.stack([d[0] for d in demos]).mean(0)
    last = torch.stack([d[-1] for d in demos]).mean(0)
    moved = torch.stack([first, last]) + _offsets(2, 0.5, 1.5, 2, g)
    clearance = WallClearance(boxes)
    objectives = [ViaPoint(moved[0], phase=0.0, name="start"), clearance,
                  ViaPoint(moved[1], phase=1.0, name="end")]
    promp = ProMP(2, 10).fit(demos)
    return Task(family="wall with a gap (clearance objective)", seed=seed, promp=promp,
                objectives=objectives, scale=10.0, iterations=100,
                samples=100, n_steps=100, demos=demos, clearance=clearance)


def joint_space_2dof(seed: int) -> Task:
    """Joint-space via points of a 2-DoF arm (radians): ten demonstrations of a reach, via
    points at phases 0, 0.5 and 1 moved 0.1-0.3 rad off the demonstrations. The scale is
    the demonstrations' extent (about 2 rad). K = 6, 60 iterations of 120 samples, T = 100."""
    check_int(seed, "seed", minimum=0)
    g = torch.Generator().manual_seed(seed)
    path = torch.tensor([[-0.8, 0.3], [0.0, 1.2], [0.9, 0.4]]) + 0.2 * torch.randn(3, 2,
                                                                                  generator=g)
    demos = synthetic_demos(path, n=10, noise=0.05, lengths=(80, 120), generator=g)
    mean_path = torch.stack([d[torch.tensor([0, d.shape[0] // 2, d.shape[0] - 1])]
                             for d in demos]).mean(0)
    targets = mean_path + _offsets(3, 0.1, 0.3, 2, g)
    stacked = torch.cat(demos)
    scale = float(torch.linalg.vector_norm(stacked.amax(0) - stacked.amin(0)))
    return Task(family="joint space, 2 DoF", seed=seed, promp=ProMP(2, 6).fit(demos),
                objectives=_via_points(targets, [0.0, 0.5, 1.0]), scale=scale,
                iterations=60, samples=120, n_steps=100, demos=demos)


def iiwa_task_space(seed: int, *, kinematics=None) -> Task:
    """The iiwa 14 table task (thesis 4.4) with its start, grasp and place moved up to 5 cm
    at random: the recipe's joint-space ProMP (:mod:`torch_rwpo.tasks.iiwa`) IK-conditioned
    on the via points, 100 iterations of 256 samples with the thesis' 7-DoF penalties on
    the end-effector path. Scale 1 m."""
    from torch_rwpo.kinematics import Kinematics
    from torch_rwpo.tasks.iiwa import (
        IIWA_ITERATIONS,
        IIWA_N_STEPS,
        IIWA_PENALTIES,
        IIWA_SAMPLES,
        IIWA_TASK,
        IIWA_TASK_PHASES,
        iiwa_promp,
        iiwa_table_scenario,
        ik_conditioned,
    )

    check_int(seed, "seed", minimum=0)
    kin = Kinematics.iiwa14() if kinematics is None else kinematics
    g = torch.Generator().manual_seed(seed)
    scenario = iiwa_table_scenario(kin, seed=seed)
    targets = IIWA_TASK + 0.05 * (2 * torch.rand(3, 3, generator=g) - 1)
    objectives = _via_points(targets, IIWA_TASK_PHASES, map=kin.position)
    promp = ik_conditioned(iiwa_promp(scenario), kin, targets, IIWA_TASK_PHASES,
                           n_steps=IIWA_N_STEPS)
    return Task(family="iiwa 14, task space", seed=seed, promp=promp, objectives=objectives,
                scale=1.0, iterations=IIWA_ITERATIONS, samples=IIWA_SAMPLES,
                n_steps=IIWA_N_STEPS, penalties=Penalties(**IIWA_PENALTIES, map=kin.position),
                demos=scenario.demos)


def route_3d(seed: int, *, far: bool = False, mixed: bool = False) -> Task:
    """A route through 3D space that is not the thesis' path: five waypoints drawn at
    random in a 1 m cube, joined smoothly, eight human-like demonstrations along it
    (:func:`human_demos`, 60-140 steps), and ``4 + seed % 2`` via points spread along it in
    order (the first and last at its ends, the others at random, at least 0.1 apart), moved
    0.02-0.05 m (near) or 0.1-0.25 m (``far``) off it in random directions.
    Without a phase each (met where the path passes closest, in their order), or
    ``mixed``: the first at phase 0, the last at phase 1, the others without. K = 3 * M,
    100 iterations of 120 samples, T = 100. Scale 1 m."""
    check_int(seed, "seed", minimum=0)
    check_bool(far, "far")
    check_bool(mixed, "mixed")
    g = torch.Generator().manual_seed(10_000 + seed)
    corners = torch.rand(5, 3, generator=g)
    corners[:, 0] = torch.linspace(0.0, 1.0, 5)  # the route advances along x
    demos = human_demos(corners, n=8, lengths=(60, 140), noise=0.04, generator=g)
    m = 4 + seed % 2
    mean = ProMP(3, 12).fit(demos).mean_trajectory(200)
    # along the route at uneven places: the first and last at its ends, the others drawn
    # at random, at least 0.1 apart
    while True:
        inner = torch.sort(torch.rand(m - 2, generator=g)).values
        at = torch.cat([torch.zeros(1), inner, torch.ones(1)])
        if bool((torch.diff(at) >= 0.1).all()):
            break
    on_path = mean[(at * 199).round().long()]
    low, high = (0.1, 0.25) if far else (0.02, 0.05)
    targets = on_path + _offsets(m, low, high, 3, g)
    phases = [0.0, *([None] * (m - 2)), 1.0] if mixed else [None] * m
    kind = ("far" if far else "near") + (", mixed phases" if mixed else ", no phases")
    return Task(family=f"3D route {kind}", seed=seed, promp=ProMP(3, 3 * m).fit(demos),
                objectives=_via_points(targets, phases), scale=1.0,
                iterations=100, samples=120, n_steps=100, demos=demos)


#: The families of ``bench_quality.py``: name -> (task builder, seeds).
FAMILIES: dict[str, tuple[Callable[[int], Task], range]] = {
    "3D near, 3 via": (lambda s: thesis_3d(s, n_via_points=3), range(12)),
    "3D near, 4 via": (lambda s: thesis_3d(s, n_via_points=4), range(12)),
    "3D near, 5 via": (lambda s: thesis_3d(s, n_via_points=5), range(12)),
    "3D near, 3 via, in mm": (lambda s: in_millimetres(thesis_3d(s, n_via_points=3)),
                              range(12)),
    "3D far, 3 via": (lambda s: thesis_3d(s, n_via_points=3, far=True), range(12)),
    "3D far, 4 via": (lambda s: thesis_3d(s, n_via_points=4, far=True), range(12)),
    "3D far, 5 via": (lambda s: thesis_3d(s, n_via_points=5, far=True), range(12)),
    "2D window": (window_2d, range(36)),
    "wall gap": (wall_gap, range(24)),
    "joint space 2-DoF": (joint_space_2dof, range(24)),
    "iiwa task space": (iiwa_task_space, range(16)),
    "3D route near, no phases": (route_3d, range(50)),
    "3D route far, no phases": (lambda s: route_3d(s, far=True), range(50)),
    "3D route near, mixed": (lambda s: route_3d(s, mixed=True), range(50)),
    "3D route far, mixed": (lambda s: route_3d(s, far=True, mixed=True), range(50)),
}
