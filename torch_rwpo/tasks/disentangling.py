"""The object-disentangling task of thesis 1 and 4.2: the iiwa at the table with the U- and
S-shapes, start, grasp the right S-shape, place it, without touching anything.

:func:`disentangling_variant` draws a seeded variant of the table scene
(``torch_rwpo/robots/scenes/table.xml``): both U-shapes, each with its S-shape, set within
the arm's reach (:data:`LAYOUT`) and moved from there by up to a few centimetres.
:class:`DisentanglingVariant` gives its scene from Python (:meth:`~DisentanglingVariant.scene`:
the table's obstacles with those bodies moved), the same scene as a MuJoCo file for the
check (:meth:`~DisentanglingVariant.write_mjcf`), its via points and, through
:func:`disentangling_scenario`, its demonstrations: joint paths through the inverse
kinematics of the start, a point in front of the right U-shape below its bar, the grasp
(held for a moment) and the place. They reach the S-shape from below, as a hand would
unhook it, and ignore the obstacles, so the arm's wrist sweeps through the U-shape's bar
and the S-shape.

The grasp is the end-effector position :data:`TOOL_LENGTH` above the S-shape's upper
hook: the model has no gripper, so the flange stops where a gripper's fingers would close,
and the S-shape stays an obstacle that the arm keeps clear of.

:func:`solve_disentangling` plans: a joint-space ProMP fitted to the demonstrations,
conditioned on the via points' inverse kinematics, RWPO on the three task-space via points
(``Kinematics.position``) with length and jerk penalties and the clearance cost of
:func:`task_clearance` in ``Penalties(costs=...)``, then
:func:`~torch_rwpo.refine.refine_mean` with the same costs, which puts the mean onto the via
points that RWPO's samples leave a centimetre or two short (:class:`DisentanglingSettings`).
:func:`check_in_mujoco` executes the mean in MuJoCo on the variant's scene file.
"""

from __future__ import annotations

import functools
import time
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import torch

from torch_rwpo._checks import check_int, check_positive
from torch_rwpo.collision import Clearance, Obstacle, RobotCollision, Scene
from torch_rwpo.collision.scene import SCENES
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.diagnostics import UnreachedWarning
from torch_rwpo.kinematics.conditioning import JOINT_COV_FLOOR
from torch_rwpo.kinematics.protocol import KinematicsLike, check_kinematics
from torch_rwpo.objectives import Penalties
from torch_rwpo.promp import ProMP
from torch_rwpo.refine import Refinement, refine_mean
from torch_rwpo.rwpo import RWPO, RWPOResult
from torch_rwpo.tasks.iiwa import IIWA_PENALTIES, ik_conditioned
from torch_rwpo.tasks.scenarios import Scenario

__all__ = [
    "MOVED_BODIES",
    "LAYOUT",
    "TABLE_GEOMS",
    "GRASPED",
    "TOOL_LENGTH",
    "DISENTANGLING_START",
    "DISENTANGLING_PLACE",
    "DISENTANGLING_NAMES",
    "DISENTANGLING_PHASES",
    "DisentanglingVariant",
    "disentangling_variant",
    "disentangling_scenario",
    "TaskClearance",
    "task_clearance",
    "DisentanglingSettings",
    "DisentanglingSolution",
    "solve_disentangling",
    "check_in_mujoco",
]

#: The bodies of the table scene that a variant moves: the U-shapes, each with the S-shape
#: hanging on it.
MOVED_BODIES = ("u_right", "u_left")
#: Where the task sets the moved bodies, from their place in the table file (m): 0.2 m
#: nearer the robot, where it can reach over the S-shape from above (in the file the
#: S-shape's hook is 0.95 m from the shoulder, the arm's full reach).
LAYOUT = ((-0.2, 0.0, 0.0), (-0.2, 0.0, 0.0))
#: The table's geoms (and the floor) below the table top's plane z = 0: the planning scene
#: bounds them by that half space (:meth:`DisentanglingVariant.planning_scene`).
TABLE_GEOMS = ("floor", "table_top", "table_leg_1", "table_leg_2", "table_leg_3",
               "table_leg_4")
#: The body of the S-shape that is grasped.
GRASPED = "s_right"
#: How far above the S-shape's highest point the end effector (the flange) grasps it (m).
TOOL_LENGTH = 0.10
#: Where the end effector starts (m, robot base frame; the table top is z = 0).
DISENTANGLING_START = (0.45, -0.2, 0.45)
#: Where the S-shape is put down: to the left of the robot, in front of the left U-shape.
DISENTANGLING_PLACE = (0.45, 0.3, 0.3)
#: The via points' names.
DISENTANGLING_NAMES = ("start", "grasp", "place")
#: Their phases: the start at 0, the grasp wherever the path passes closest, the place at 1.
DISENTANGLING_PHASES = (0.0, None, 1.0)
# Where the demonstrations reach in under the right U-shape's bar, from its body's origin.
_UNDER_BAR = (-0.05, 0.0, 0.2)


@functools.cache
def _body_geoms() -> dict[str, tuple[str, ...]]:
    """The geom names of each body of the table file, its child bodies' included."""
    root = ET.parse(SCENES / "table.xml").getroot()
    return {body.get("name"): tuple(g.get("name") for g in body.iter("geom"))
            for body in root.iter("body")}


@functools.cache
def _table_obstacles() -> tuple[Obstacle, ...]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the table file has no geom the scene leaves out
        return Scene.from_mjcf("table", dtype=torch.float64).obstacles


@dataclass(frozen=True)
class DisentanglingVariant:
    """One variant of the table scene: the U-shapes (with their S-shapes) moved.

    Attributes
    ----------
    seed : int
        The seed it was drawn with (also the seed of its demonstrations).
    offsets : tuple of (float, float, float)
        Per body of :data:`MOVED_BODIES`, how far it is moved (m, robot base frame).
    """

    seed: int
    offsets: tuple[tuple[float, float, float], ...]

    def __post_init__(self):
        if len(self.offsets) != len(MOVED_BODIES) or any(len(o) != 3 for o in self.offsets):
            raise ValueError(f"offsets must be one (x, y, z) per body of {MOVED_BODIES}, got "
                             f"{self.offsets!r}")
        object.__setattr__(self, "offsets", tuple(tuple(float(x) for x in o)
                                                  for o in self.offsets))

    def offset_of(self, geom: str) -> tuple[float, float, float]:
        """How far the geom named ``geom`` is moved (0 for geoms of no moved body)."""
        for body, offset in zip(MOVED_BODIES, self.offsets, strict=True):
            if geom in _body_geoms()[body]:
                return offset
        return (0.0, 0.0, 0.0)

    def obstacles(self) -> tuple[Obstacle, ...]:
        """The table scene's obstacles, the moved bodies' shifted by their offsets."""
        return tuple(replace(o, position=tuple(p + d for p, d in zip(
            o.position, self.offset_of(o.name), strict=True))) for o in _table_obstacles())

    def scene(self, *, dtype: torch.dtype = torch.float32, device=None) -> Scene:
        """The variant's scene: every obstacle of the table file, moved (needs the extra
        ``sim`` to read the file)."""
        return Scene(self.obstacles(), dtype=dtype, device=device)

    def planning_scene(self, *, dtype: torch.dtype = torch.float32, device=None) -> Scene:
        """The scene the clearance costs use: the U- and S-shapes as they are, and the
        half space below the table top's plane z = 0 (named ``table``) instead of
        :data:`TABLE_GEOMS`, which lie inside it. No point is farther from the plane's
        half space than from any of those geoms, so a configuration clear of the planning
        scene is clear of :meth:`scene`."""
        kept = [o for o in self.obstacles() if o.name not in TABLE_GEOMS]
        return Scene([Obstacle.plane("table", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)), *kept],
                     dtype=dtype, device=device)

    def grasp_target(self) -> torch.Tensor:
        """``(3,)`` float64: :data:`TOOL_LENGTH` above the highest point of the grasped
        S-shape (the top of its upper hook)."""
        names = _body_geoms()[GRASPED]
        best = None
        for o in self.obstacles():
            if o.name in names:  # a capsule: its axis is the rotation's third column
                axis = torch.tensor(o.rotation, dtype=torch.float64)[:, 2] * o.size[1]
                centre = torch.tensor(o.position, dtype=torch.float64)
                for end in (centre - axis, centre + axis):
                    top = end + torch.tensor([0.0, 0.0, o.size[0]], dtype=torch.float64)
                    if best is None or top[2] > best[2]:
                        best = top
        return best + torch.tensor([0.0, 0.0, TOOL_LENGTH], dtype=torch.float64)

    def via_points(self) -> torch.Tensor:
        """``(3, 3)`` float64: the start, the grasp and the place (m)."""
        return torch.stack([torch.tensor(DISENTANGLING_START, dtype=torch.float64),
                            self.grasp_target(),
                            torch.tensor(DISENTANGLING_PLACE, dtype=torch.float64)])

    def demo_waypoints(self) -> torch.Tensor:
        """``(5, 3)`` float64: where the demonstrations pass: the start, in under the right
        U-shape's bar, the grasp twice (they stop there), the place."""
        via = self.via_points()
        base = torch.tensor(self.offsets[MOVED_BODIES.index("u_right")], dtype=torch.float64)
        body = torch.tensor(_u_right_origin(), dtype=torch.float64)
        under = body + base + torch.tensor(_UNDER_BAR, dtype=torch.float64)
        return torch.stack([via[0], under, via[1], via[1], via[2]])

    def write_mjcf(self, path: str | Path) -> Path:
        """Write the table scene file with the bodies moved to ``path`` (for the MuJoCo
        check, e.g. ``execute(scene=path)``); returns the path."""
        tree = ET.parse(SCENES / "table.xml")
        for body in tree.getroot().iter("body"):
            name = body.get("name")
            if name in MOVED_BODIES:
                pos = [float(x) for x in (body.get("pos") or "0 0 0").split()]
                moved = [p + d for p, d in zip(pos, self.offsets[MOVED_BODIES.index(name)],
                                               strict=True)]
                body.set("pos", " ".join(repr(x) for x in moved))
        path = Path(path)
        tree.write(path, encoding="unicode")
        return path


@functools.cache
def _u_right_origin() -> tuple[float, float, float]:
    root = ET.parse(SCENES / "table.xml").getroot()
    body = next(b for b in root.iter("body") if b.get("name") == "u_right")
    x, y, z = (float(v) for v in body.get("pos").split())
    return (x, y, z)


def disentangling_variant(seed: int, *, shift: float = 0.03) -> DisentanglingVariant:
    """The variant of ``seed`` (>= 0): each U-shape moved from its :data:`LAYOUT` place on
    the table (x and y) by offsets drawn uniformly in ``[-shift, shift]`` m (``shift``
    >= 0; 0: the layout itself)."""
    check_int(seed, "seed", minimum=0)
    shift = check_positive(shift, "shift", allow_zero=True)
    g = torch.Generator().manual_seed(seed)
    u = (2 * torch.rand(len(MOVED_BODIES), 2, generator=g, dtype=torch.float64) - 1) * shift
    return DisentanglingVariant(seed, tuple((base[0] + x, base[1] + y, base[2]) for base, (x, y)
                                            in zip(LAYOUT, u.tolist(), strict=True)))


def disentangling_scenario(kinematics: KinematicsLike, variant: DisentanglingVariant, *,
                           n_demos: int = 10, noise: float = 0.05,
                           lengths: tuple[int, int] = (90, 110)) -> Scenario:
    """Demonstrations of the variant that collide, and its three via points.

    The demonstrations are smooth joint paths (:func:`~torch_rwpo.demos.synthetic_demos`,
    joint noise ``noise`` rad, seeded by the variant's seed) through the inverse
    kinematics of :meth:`DisentanglingVariant.demo_waypoints` (each solved from the last
    one's solution, the first from the robot's home); the via points (start at
    phase 0, grasp at the closest point, place at phase 1) are mapped through
    ``kinematics.position``.
    """
    check_kinematics(kinematics)
    check_int(n_demos, "n_demos", minimum=1)
    q, errors = [], []
    for point in variant.demo_waypoints().to(kinematics.dtype):  # each from the last
        ik = kinematics.inverse(point, None if not q else q[-1], iterations=300)
        q.append(ik.q)
        errors.append(float(ik.error))
    if max(errors) > 1e-3:
        raise ValueError(f"the demonstrations' waypoints are out of reach: IK errors "
                         f"{errors} m")
    g = torch.Generator().manual_seed(variant.seed)
    demos = [kinematics.clamp(d) for d in synthetic_demos(
        torch.stack(q).to(torch.get_default_dtype()), n=n_demos, noise=noise,
        lengths=lengths, generator=g)]
    return Scenario(name=f"iiwa 14, disentangling, variant {variant.seed}", demos=demos,
                    via_points=variant.via_points().to(torch.get_default_dtype()),
                    phases=DISENTANGLING_PHASES, map=kinematics.position,
                    names=DISENTANGLING_NAMES)


@dataclass(frozen=True)
class TaskClearance:
    """The clearance cost of a task.

    Attributes
    ----------
    costs : tuple of Clearance
        For ``Penalties(costs=costs)``: one :class:`~torch_rwpo.collision.Clearance` of the
        scene and the robot's self pairs not excluded. (Splitting it by what each capsule
        can reach no longer pays: its broad phase drops the far pairs at least as
        cheaply, docs/performance.md.)
    excluded : tuple of (str, str)
        The robot's self pairs left out: closer than the margin somewhere in the
        demonstrations, which the robot performed, so where the capsules (which bound the
        links from outside) bring them that close the capsules overlap, not the links.
    """

    costs: tuple[Clearance, ...]
    excluded: tuple[tuple[str, str], ...]

    def min_distance(self, traj: torch.Tensor) -> torch.Tensor:
        """``(...)``: the smallest signed distance of any measured pair at any step of
        joint trajectories ``traj`` ``(..., T, n_joints)``."""
        return torch.stack([c.distances(traj).amin((-2, -1)) for c in self.costs]).amin(0)


def task_clearance(robot: RobotCollision, scene: Scene, demos, *, margin: float,
                   weight: float) -> TaskClearance:
    """The clearance cost of ``robot`` against ``scene`` and itself for a task with
    demonstrations ``demos`` (a list of ``(T_i, n_joints)`` joint trajectories):
    ``Clearance(robot, scene, margin=margin, weight=weight, ignore=excluded)``.

    The self pairs that come within ``margin`` in a demonstration are left out (reported
    in :attr:`TaskClearance.excluded`), as MoveIt's setup drops pairs that collide in
    configurations known to be free.
    """
    if not isinstance(robot, RobotCollision):
        raise TypeError(f"robot must be a RobotCollision, got {type(robot).__name__}")
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a Scene, got {type(scene).__name__}")
    margin = check_positive(margin, "margin", allow_zero=True)
    n = robot.frames.n_joints
    for i, d in enumerate(demos):
        if not isinstance(d, torch.Tensor) or d.ndim != 2 or d.shape[-1] != n:
            got = tuple(d.shape) if isinstance(d, torch.Tensor) else type(d).__name__
            raise ValueError(f"demos[{i}] must be a joint trajectory (T_i, n_joints) = "
                             f"(T_i, {n}), got {got}")
    self_only = Clearance(robot, None, margin=margin)
    excluded = []
    if self_only.pairs:
        near = torch.stack([self_only.distances(d).amin(0) for d in demos]).amin(0)
        excluded = sorted({self_only.pairs[k] for k in range(len(near))
                           if float(near[k]) < margin})
    cost = Clearance(robot, scene, margin=margin, weight=weight, ignore=excluded)
    return TaskClearance((cost,), tuple(excluded))


@dataclass(frozen=True)
class DisentanglingSettings:
    """Hyperparameters of :func:`solve_disentangling` (float32 throughout).

    Attributes
    ----------
    n_steps : int
        T of the planned trajectories.
    samples, iterations : int
        RWPO's samples per update and its iterations.
    n_basis : int
        K of the joint-space ProMP.
    cov_floor : float
        The ProMP's covariance floor (the iiwa recipe's).
    margin : float
        Clearance (m) below which a pair is penalised.
    weight : float
        The clearance costs' weight: ``weight * sum relu(margin - d)^2`` over the pairs
        and steps. RWPO's relative temperature divides each update's costs by their
        spread, so what matters is the cost's spread beside the via points' distances
        (m): with 10, a sample whose wrist sits 1 cm inside the margin at one step pays
        1 mm of distance, one that sweeps through the bar pays metres. 0: no clearance
        costs at all (the same run without them, for comparison).
    refine_steps : int
        L-BFGS steps of :func:`~torch_rwpo.refine.refine_mean` after RWPO (0: none).
    """

    n_steps: int = 30
    samples: int = 60
    iterations: int = 30
    n_basis: int = 21
    cov_floor: float = JOINT_COV_FLOOR
    margin: float = 0.02
    weight: float = 10.0
    refine_steps: int = 4


@dataclass(frozen=True)
class DisentanglingSolution:
    """What :func:`solve_disentangling` planned for one variant.

    Attributes
    ----------
    variant : DisentanglingVariant
    scenario : Scenario
    promp : ProMP
        The planned distribution (RWPO's, its mean refined).
    rwpo : RWPOResult
    refinement : Refinement or None
    clearance : TaskClearance
        The costs on the variant's planning scene.
    demo_mean : torch.Tensor
        ``(T, n_joints)``: the mean of the ProMP fitted to the demonstrations.
    mean : torch.Tensor
        ``(T, n_joints)``: the planned mean trajectory.
    via_distances : torch.Tensor
        ``(3,)``: the mean's end-effector distance to each via point (m).
    seconds : float
        Wall time of fitting, conditioning, RWPO and the refinement.
    """

    variant: DisentanglingVariant
    scenario: Scenario
    promp: ProMP
    rwpo: RWPOResult
    refinement: Refinement | None
    clearance: TaskClearance
    demo_mean: torch.Tensor
    mean: torch.Tensor
    via_distances: torch.Tensor
    seconds: float

    def sample(self, n: int, *, generator: torch.Generator | None = None) -> torch.Tensor:
        """``(n, T, n_joints)`` joint trajectories drawn from :attr:`promp`."""
        w = self.promp.sample_weights(n, generator=generator)
        return self.promp.trajectory(w, self.mean.shape[-2])


def solve_disentangling(kinematics: KinematicsLike, variant: DisentanglingVariant, *,
                        settings: DisentanglingSettings | None = None,
                        robot: RobotCollision | None = None, seed: int = 0
                        ) -> DisentanglingSolution:
    """Plan the variant's task: start, grasp, place, clear of the scene.

    Parameters
    ----------
    kinematics : KinematicsLike
        The iiwa (``Kinematics.iiwa14()``).
    variant : DisentanglingVariant
    settings : DisentanglingSettings, optional
    robot : RobotCollision, optional
        The robot's capsules; ``RobotCollision.from_kinematics(kinematics)`` by default.
    seed : int
        Of RWPO's samples.
    """
    check_kinematics(kinematics)
    if not isinstance(variant, DisentanglingVariant):
        raise TypeError(f"variant must be a DisentanglingVariant, got "
                        f"{type(variant).__name__}")
    settings = DisentanglingSettings() if settings is None else settings
    if not isinstance(settings, DisentanglingSettings):
        raise TypeError(f"settings must be a DisentanglingSettings or None, got "
                        f"{type(settings).__name__}")
    check_int(seed, "seed", minimum=0)
    start = time.perf_counter()
    robot = robot or RobotCollision.from_kinematics(kinematics)
    scenario = disentangling_scenario(kinematics, variant)
    dtype = kinematics.dtype
    demos = [d.to(dtype) for d in scenario.demos]
    clearance = task_clearance(robot, variant.planning_scene(dtype=dtype), demos,
                               margin=settings.margin, weight=settings.weight)
    T = settings.n_steps
    promp = ProMP(kinematics.n_joints, settings.n_basis, cov_floor=settings.cov_floor,
                  dtype=dtype).fit(demos)
    conditioned = ik_conditioned(promp, kinematics, scenario.via_points.to(dtype),
                                 scenario.phases, n_steps=T)
    objectives = scenario.objectives(dtype=dtype)
    penalties = Penalties(**IIWA_PENALTIES, map=kinematics.position,
                          costs=list(clearance.costs) if settings.weight > 0 else [])
    opt = RWPO(conditioned, objectives, samples=settings.samples, n_steps=T,
               penalties=penalties, generator=torch.Generator().manual_seed(seed))
    with warnings.catch_warnings():  # the refinement below puts the mean onto them
        warnings.simplefilter("ignore", UnreachedWarning)
        result = opt.run(settings.iterations)
    refinement, planned = None, result.promp
    if settings.refine_steps:
        refinement = refine_mean(result, objectives, n_steps=T, penalties=penalties,
                                 limits=kinematics, steps=settings.refine_steps)
        planned = refinement.promp
    mean = planned.mean_trajectory(T)
    distances = torch.stack([o(mean) for o in objectives]).detach()
    return DisentanglingSolution(variant, scenario, planned, result, refinement, clearance,
                                 promp.mean_trajectory(T), mean.detach(), distances,
                                 time.perf_counter() - start)


def check_in_mujoco(solution: DisentanglingSolution, directory: str | Path, *,
                    duration: float = 8.0, trajectories: torch.Tensor | None = None):
    """Execute the planned mean (or ``trajectories`` ``(S, T, n_joints)``) over ``duration``
    seconds in MuJoCo (the extra ``sim``) on the variant's scene, written to
    ``directory``; returns the :class:`~torch_rwpo.sim.report.ExecutionReport` (a list of
    them for ``trajectories``). Every geom of the scene is a planned obstacle (the table's
    inside the planning scene's half space), so any contact is one with the scene."""
    from torch_rwpo.sim import execute

    variant = solution.variant
    path = variant.write_mjcf(Path(directory) / f"table_variant_{variant.seed}.xml")
    traj = solution.mean if trajectories is None else trajectories
    return execute(traj.to(torch.float64), duration=duration, scene=path,
                   via_points=solution.scenario.objectives(dtype=torch.float64),
                   planned_obstacles=[o.name for o in variant.obstacles()])
