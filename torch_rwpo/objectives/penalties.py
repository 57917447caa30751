"""Length and jerk penalties of trajectories (thesis eq. 4.1)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_callable, check_positive
from torch_rwpo.objectives.via_point import TrajectoryMap, _check_trajectory, _squared_norm

__all__ = ["Penalties", "trajectory_length", "trajectory_jerk"]


def trajectory_length(traj: torch.Tensor) -> torch.Tensor:
    """Path length ``sum_t |y_{t+1} - y_t|`` of trajectories ``(..., T, D) -> (...)``.

    0 for a single step (T = 1), and for T = 0. The step lengths are square roots of
    squared norms clamped to ``finfo.tiny`` (so a step of length 0 has gradient 0, not
    NaN): ``vector_norm`` over D of the strided trajectory views that
    :func:`~torch_rwpo.basis.weights_to_trajectory` returns is about 30x slower.
    """
    traj = _check_trajectory(traj, "traj", min_steps=0)
    squared = _squared_norm(torch.diff(traj, dim=-2))
    return squared.clamp_min(torch.finfo(squared.dtype).tiny).sqrt().sum(-1)


def trajectory_jerk(traj: torch.Tensor) -> torch.Tensor:
    """Jerkiness ``sum_t |third finite difference of y at t|^2``: ``(..., T, D) -> (...)``.

    The sum of squared jerk, in squared trajectory units per step^6 (no division by a time
    step). On the thesis' 3D tasks (~1 m, T = 80) a demonstration has about 1e-4, so its
    beta_2 = 1000 puts the penalty in the domain of the distances, as the thesis asks.
    0 for trajectories with fewer than 4 steps.
    """
    traj = _check_trajectory(traj, "traj", min_steps=0)
    if traj.shape[-2] < 4:
        return traj.new_zeros(traj.shape[:-2])
    return _squared_norm(torch.diff(traj, n=3, dim=-2)).sum(-1)


@dataclass(frozen=True)
class Penalties:
    """Length and jerk penalties ``beta_1 length + beta_2 jerkiness`` (thesis eq. 4.1).

    Added to the cost of every objective. The thesis used beta_1 = 0.1, beta_2 = 1000 for its
    3D tasks and beta_1 = 0.15, beta_2 = 100 for the 7-DoF robot.

    Parameters
    ----------
    length : float
        beta_1 >= 0, weight of :func:`trajectory_length`.
    jerk : float
        beta_2 >= 0, weight of :func:`trajectory_jerk`.
    map : callable, optional
        Measure length and jerk in another space, e.g. the end effector's
        (``Kinematics.position``); the trajectory's own space by default.
    """

    length: float = 0.0
    jerk: float = 0.0
    map: TrajectoryMap | None = None

    def __post_init__(self):
        check_positive(self.length, "length", allow_zero=True)
        check_positive(self.jerk, "jerk", allow_zero=True)
        if self.map is not None:
            check_callable(self.map, "map", "(..., T, D) -> (..., T, P)")

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Penalty ``(...)`` of trajectories ``(..., T, D)``."""
        traj = _check_trajectory(traj, "traj", min_steps=0)
        x = traj if self.map is None else self.map(traj)
        cost = traj.new_zeros(traj.shape[:-2])
        if self.length:
            cost = cost + self.length * trajectory_length(x)
        if self.jerk:
            cost = cost + self.jerk * trajectory_jerk(x)
        return cost
