"""The evaluation of an optimised mean trajectory: errors at the via points, collisions."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from torch_rwpo.promp import ProMP
from torch_rwpo.rotations import geodesic_angle, quaternion_from_xyz
from torch_rwpo.rwpo import RWPOResult
from torch_rwpo.tasks.bar_window.collision import BarCheck, check_bar_trajectories, crossings
from torch_rwpo.tasks.bar_window.geometry import Feasibility
from torch_rwpo.tasks.bar_window.task import BarWindowTask

__all__ = ["BarWindowOutcome", "closest_phases", "evaluate_trajectory"]


@dataclass(frozen=True)
class BarWindowOutcome:
    """The outcome of :func:`~torch_rwpo.tasks.bar_window.solve.two_stage` or
    :func:`~torch_rwpo.tasks.bar_window.solve.one_stage` for one task.

    Attributes
    ----------
    status : str
        "success", "collision", "missed window" (the centre does not cross inside the
        window) or "infeasible" (nothing was optimised).
    feasibility : Feasibility
    trajectory : torch.Tensor or None
        ``(T, 6)`` mean trajectory of the optimised 6D ProMP.
    promp : ProMP or None
        The optimised 6D ProMP.
    check : BarCheck or None
        Of the mean trajectory.
    window_error_deg : float
        Rotation angle (degrees) between the mean's orientation where its centre crosses
        the wall's mid-plane and the turned orientation (nan if it never crosses).
    position_errors : torch.Tensor or None
        ``(4,)`` distances (m) of the mean to the via points (at their phases or the
        minimum over the trajectory).
    orientation_errors_deg : torch.Tensor or None
        ``(4,)`` rotation angles (degrees) to the via points' orientations, at the phase
        where the position is closest.
    results : dict of str to RWPOResult
        ``{"position": ..., "orientation": ...}`` or ``{"6d": ...}``.
    phases : tuple of float
        Phases at which the orientation via points were measured (two-stage) or the mean
        passed the via points (one-stage).
    seconds : float
        Wall time of the optimisation.
    """

    status: str
    feasibility: Feasibility
    trajectory: torch.Tensor | None = None
    promp: ProMP | None = None
    check: BarCheck | None = None
    window_error_deg: float = float("nan")
    position_errors: torch.Tensor | None = None
    orientation_errors_deg: torch.Tensor | None = None
    results: dict[str, RWPOResult] = field(default_factory=dict)
    phases: tuple[float, ...] = ()
    seconds: float = 0.0

    @property
    def success(self) -> bool:
        return self.status == "success"


def closest_phases(traj: torch.Tensor, positions: torch.Tensor) -> list[float]:
    """Phase of the step of ``traj`` ``(T, >=3)`` closest to each position ``(M, 3)``."""
    d = torch.cdist(positions.to(traj.dtype), traj[:, :3])  # (M, T)
    return (d.argmin(-1).to(torch.float64) / (traj.shape[0] - 1)).tolist()


def evaluate_trajectory(traj: torch.Tensor, task: BarWindowTask, *,
                        substeps: int = 4) -> dict:
    """Errors and collision check of one mean trajectory ``(T, 6)``.

    Returns a dict with ``check`` (:class:`BarCheck`), ``window_error_deg``,
    ``position_errors`` ``(4,)`` and ``orientation_errors_deg`` ``(4,)`` (at the step
    closest to each via point's position; start and end at phases 0 and 1), ``phases``
    and ``status``.
    """
    pos, quat = task.via_points(dtype=traj.dtype)
    phases = closest_phases(traj, pos)
    phases[0], phases[-1] = 0.0, 1.0
    idx = [round(z * (traj.shape[0] - 1)) for z in phases]
    q_traj = quaternion_from_xyz(traj[..., 3:])
    position_errors = torch.linalg.vector_norm(traj[idx, :3] - pos, dim=-1)
    orientation_errors = torch.rad2deg(geodesic_angle(q_traj[idx], quat))
    check = check_bar_trajectories(traj, task, substeps=substeps)
    cross, at = crossings(traj, task.wall.x)
    if bool(cross.any()):
        first = int(cross.to(torch.int8).argmax())
        q_at = quaternion_from_xyz(at[first, 3:])
        window_error = math.degrees(float(geodesic_angle(q_at, quat[1])))
    else:
        window_error = float("nan")
    status = ("missed window" if not bool(check.through_window)
              else "collision" if bool(check.hit) else "success")
    return {"check": check, "window_error_deg": window_error,
            "position_errors": position_errors, "orientation_errors_deg": orientation_errors,
            "phases": tuple(phases), "status": status}
