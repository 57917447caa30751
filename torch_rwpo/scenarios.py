"""The thesis' experiments as reusable scenarios (thesis 2.2, 3.1, 4.4).

A scenario is a set of synthetic demonstrations and via points; the examples, tests,
benchmarks and the command line share them. Cartesian scenarios are on a ~1 m scale; the
iiwa scenario has 7-DoF joint-space demonstrations and 3D via points for its end effector.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from torch_rwpo._checks import as_float, check_bool, check_callable, check_int
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.promp import ProMP

__all__ = ["Scenario", "cartesian_scenario", "iiwa_table_scenario", "IIWA_TASK",
           "IIWA_TASK_PHASES"]

# A path above a table: start, rise, cross, lower to the end (metres).
_PATH = torch.tensor([[0.0, 0.0, 1.0], [0.3, 0.3, 1.4], [0.65, 0.15, 1.5], [1.0, -0.2, 1.1]])
# Offsets that move via points away from the demonstrations ("far", thesis 3.1.1): the
# second via point is the hardest.
_FAR = torch.tensor([[0.0, 0.1, 0.05], [0.0, 0.2, -0.15], [0.05, -0.1, -0.1],
                     [0.0, -0.08, 0.1], [0.0, 0.1, 0.05]])


def _along(path: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Points at arc-length fractions ``s`` (M,) of a polyline ``(P, 3)``."""
    seg = torch.linalg.vector_norm(torch.diff(path, dim=0), dim=-1)
    cum = torch.cat([seg.new_zeros(1), seg.cumsum(0)]) / seg.sum()
    i = torch.searchsorted(cum, s.clamp(0, 1), right=True).clamp(1, len(path) - 1) - 1
    frac = ((s - cum[i]) / (cum[i + 1] - cum[i]))[:, None]
    return path[i] + frac * (path[i + 1] - path[i])


@dataclass(frozen=True)
class Scenario:
    """Demonstrations ``(T_i, D)`` and via points ``(M, P)`` of one experiment.

    ``phases`` gives each via point's phase (None: the minimum distance over the
    trajectory) and ``map`` takes trajectories into the via points' space (None: they are
    in the trajectory's own space).

    Checked on construction: at least one demonstration, each a ``(T_i, D)`` tensor with
    the same D; ``via_points`` ``(M, P)`` with M >= 1; ``phases`` None or one entry per
    via point; ``map`` callable.
    """

    name: str
    demos: list[torch.Tensor]
    via_points: torch.Tensor
    phases: tuple[float | None, ...] | None = None
    map: Callable[[torch.Tensor], torch.Tensor] | None = None

    def __post_init__(self):
        demos = self.demos
        if isinstance(demos, (str, bytes, torch.Tensor)) or not isinstance(demos, list):
            raise TypeError(f"demos must be a list of (T_i, D) tensors, got "
                            f"{type(demos).__name__}")
        if not demos:
            raise ValueError("demos must hold at least one demonstration, got an empty list")
        for i, d in enumerate(demos):
            if not isinstance(d, torch.Tensor) or d.ndim != 2:
                what = tuple(d.shape) if isinstance(d, torch.Tensor) else type(d).__name__
                raise ValueError(f"demos[{i}] must be a (T_i, D) tensor, got {what}")
            if d.shape[1] != demos[0].shape[1]:
                raise ValueError(f"demos[{i}] has D = {d.shape[1]}, demos[0] has "
                                 f"{demos[0].shape[1]}: every demonstration needs the same DoFs")
        via = as_float(self.via_points, "via_points")
        if via.ndim != 2 or via.shape[0] < 1:
            raise ValueError(f"via_points must have shape (M, P) with M >= 1, got "
                             f"{tuple(via.shape)}")
        object.__setattr__(self, "via_points", via)
        if self.phases is not None and len(self.phases) != via.shape[0]:
            raise ValueError(f"phases must have one entry per via point ({via.shape[0]}), got "
                             f"{len(self.phases)}")
        if self.map is not None:
            check_callable(self.map, "map", "(..., T, D) -> (..., T, P)")

    @property
    def n_dofs(self) -> int:
        return self.demos[0].shape[-1]

    def promp(self, n_basis: int | None = None, *, dtype: torch.dtype | None = None) -> ProMP:
        """A ProMP fitted to the demonstrations; ``K = D * M`` by default (thesis 3.2.1)."""
        k = self.n_dofs * self.via_points.shape[0] if n_basis is None else n_basis
        return ProMP(self.n_dofs, k, dtype=dtype).fit(self.demos)

    def objectives(self, *, dtype: torch.dtype | None = None) -> list[ViaPoint]:
        """One :class:`~torch_rwpo.objectives.via_point.ViaPoint` (minimum distance) per via
        point."""
        dtype = dtype or torch.get_default_dtype()
        phases = self.phases or (None,) * len(self.via_points)
        return [ViaPoint(v.to(dtype), phase=z, map=self.map, name=f"via point {i + 1}")
                for i, (v, z) in enumerate(zip(self.via_points, phases, strict=True))]


def cartesian_scenario(n_via_points: int = 3, *, far: bool = False, n_demos: int = 10,
                       noise: float = 0.05, seed: int = 0) -> Scenario:
    """3D demonstrations along a path above a table and ``M`` via points on it.

    The via points are spread evenly along the nominal path, start and end included;
    with ``far=True`` they are moved off the demonstrations by 0.1-0.25 m (thesis 3.1.1).

    Parameters
    ----------
    n_via_points : int
        M, 2 to 5.
    far : bool
        Move the via points away from the demonstrations.
    n_demos, noise, seed
        Number of demonstrations, std of their waypoint noise (m), and the seed.
    """
    check_int(n_via_points, "n_via_points", minimum=2)
    if n_via_points > len(_FAR):
        raise ValueError(f"n_via_points must be <= {len(_FAR)}, got {n_via_points}")
    check_bool(far, "far")
    check_int(n_demos, "n_demos", minimum=1)
    check_int(seed, "seed", minimum=0)
    g = torch.Generator().manual_seed(seed)
    demos = synthetic_demos(_PATH, n=n_demos, noise=noise, generator=g)
    via = _along(_PATH, torch.linspace(0, 1, n_via_points))
    if far:
        via = via + _FAR[:n_via_points]
    kind = "far" if far else "near"
    return Scenario(name=f"3D, {n_via_points} via points ({kind})", demos=demos, via_points=via)


#: The iiwa task above a table (metres, robot base frame; the table top is z = 0): start
#: over the right of the table, grasp low in front of the robot, place over the left.
IIWA_TASK = torch.tensor([[0.45, -0.35, 0.45], [0.65, 0.0, 0.15], [0.45, 0.35, 0.45]])
#: Their phases: the start at 0, the grasp anywhere (the closest point), the place at 1.
IIWA_TASK_PHASES = (0.0, None, 1.0)
# Where the demonstrations pass: the grasp and place a little off the task's.
_IIWA_DEMO_OFFSET = torch.tensor([[0.0, 0.0, 0.0], [-0.05, 0.06, 0.08], [0.04, -0.05, 0.05]])


def iiwa_table_scenario(kinematics, *, n_demos: int = 10, noise: float = 0.05,
                        lengths: tuple[int, int] = (90, 110), seed: int = 0) -> Scenario:
    """7-DoF demonstrations that move the iiwa's end effector above a table (thesis 4.4).

    The demonstrations are smooth joint-space paths (:func:`synthetic_demos`, joint noise
    ``noise`` rad) through the inverse kinematics of a start, a lift, a grasp near the
    table and a place position, each passing a few centimetres from the task's grasp and
    place. The 3 via points are 3D end-effector positions: the start (phase 0), the grasp
    (minimum distance over the trajectory) and the place (phase 1), mapped through
    ``kinematics.position``.

    Parameters
    ----------
    kinematics : Kinematics
        The robot, e.g. ``Kinematics.iiwa14()``.
    n_demos, noise, lengths, seed
        Number of demonstrations (>= 1), their joint noise (rad, >= 0), the range of
        their lengths, and the seed (>= 0).
    """
    if not all(hasattr(kinematics, a) for a in ("inverse", "clamp", "position", "dtype")):
        raise TypeError(f"kinematics must be a Kinematics (e.g. Kinematics.iiwa14()), got "
                        f"{type(kinematics).__name__}")
    check_int(n_demos, "n_demos", minimum=1)
    check_int(seed, "seed", minimum=0)
    demo_points = IIWA_TASK + _IIWA_DEMO_OFFSET
    lift = 0.5 * (demo_points[0] + demo_points[1]) + torch.tensor([0.0, 0.0, 0.15])
    task_path = torch.stack([demo_points[0], lift, demo_points[1], demo_points[2]])
    ik = kinematics.inverse(task_path.to(kinematics.dtype))
    if float(ik.error.max()) > 1e-3:
        raise ValueError(f"the iiwa task is out of reach: IK errors {ik.error.tolist()} m")
    g = torch.Generator().manual_seed(seed)
    demos = [kinematics.clamp(d) for d in
             synthetic_demos(ik.q.to(torch.get_default_dtype()), n=n_demos, noise=noise,
                             lengths=lengths, generator=g)]
    return Scenario(name="iiwa 14, 3 task-space via points", demos=demos,
                    via_points=IIWA_TASK.clone(), phases=IIWA_TASK_PHASES,
                    map=kinematics.position)
