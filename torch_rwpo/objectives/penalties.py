"""Length and jerk penalties of trajectories (thesis eq. 4.1), and further costs of whole
trajectories (collision clearance, velocity limits) added beside them."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_callable, check_positive, check_trajectory
from torch_rwpo.numerics import safe_norm, squared_norm
from torch_rwpo.objectives.via_point import TrajectoryMap

__all__ = ["Penalties", "trajectory_length", "trajectory_jerk"]


def trajectory_length(traj: torch.Tensor) -> torch.Tensor:
    """Path length ``sum_t |y_{t+1} - y_t|`` of trajectories ``(..., T, D) -> (...)``.

    0 for a single step (T = 1), and for T = 0. Each step length is the
    :func:`~torch_rwpo.numerics.safe_norm` of the step (a step of length 0 has gradient 0,
    not NaN). It is computed in the coordinate-major layout
    ``(D, ..., T)``, a view of the joint-major trajectories of
    :func:`~torch_rwpo.basis.weights_to_trajectory` and of the positions
    :meth:`~torch_rwpo.kinematics.Kinematics.position` maps them to: the differences run
    along contiguous steps and the sum over D adds contiguous rows (``vector_norm`` over
    the strided D was slow: docs/performance.md).
    """
    traj = check_trajectory(traj, "traj", min_steps=0)
    return _length_of_steps(_steps(traj))


def trajectory_jerk(traj: torch.Tensor) -> torch.Tensor:
    """Jerkiness ``sum_t |third finite difference of y at t|^2``: ``(..., T, D) -> (...)``.

    The sum of squared jerk, in squared trajectory units per step^6 (no division by a time
    step). On the thesis' 3D tasks (~1 m, T = 80) a demonstration has about 1e-4, so its
    beta_2 = 1000 puts the penalty in the domain of the distances, as the thesis asks.
    0 for trajectories with fewer than 4 steps. Computed in the layout of
    :func:`trajectory_length`.
    """
    traj = check_trajectory(traj, "traj", min_steps=0)
    if traj.shape[-2] < 4:
        return traj.new_zeros(traj.shape[:-2])
    return _jerk_of_steps(_steps(traj))


def _steps(traj: torch.Tensor) -> torch.Tensor:
    """The steps ``(D, ..., T - 1)`` of trajectories ``(..., T, D)``, coordinate-major."""
    return torch.diff(traj.movedim(-1, 0), dim=-1)


def _length_of_steps(steps: torch.Tensor) -> torch.Tensor:
    """:func:`trajectory_length` ``(...)`` of the :func:`_steps` ``(D, ..., T - 1)``."""
    return safe_norm(steps, dim=0).sum(-1)


def _jerk_of_steps(steps: torch.Tensor) -> torch.Tensor:
    """:func:`trajectory_jerk` ``(...)`` of the :func:`_steps` ``(D, ..., T - 1)``, T >= 4:
    their second difference is the trajectory's third (``torch.diff`` with ``n=3`` takes
    the same three differences one after the other, so the bits are the same)."""
    return squared_norm(torch.diff(steps, n=2, dim=-1), dim=0).sum(-1)


@dataclass(frozen=True)
class Penalties:
    """Length and jerk penalties ``beta_1 length + beta_2 jerkiness`` (thesis eq. 4.1).

    Added to the cost of every objective. The thesis used beta_1 = 0.1, beta_2 = 1000 for its
    3D tasks and beta_1 = 0.15, beta_2 = 100 for the 7-DoF robot; penalties trade via point
    distance for shorter, smoother paths, and at RWPO's relative temperature those weights
    leave via points short of their targets (the iiwa recipe uses a fifth of them:
    docs/experiments.md).

    Parameters
    ----------
    length : float
        beta_1 >= 0, weight of :func:`trajectory_length`.
    jerk : float
        beta_2 >= 0, weight of :func:`trajectory_jerk`.
    map : callable, optional
        Measure length and jerk in another space, e.g. the end effector's
        (``Kinematics.position``); the trajectory's own space by default. It must keep the
        batch and time dims, ``(..., T, D) -> (..., T, P)`` (:meth:`mapped` checks it).
    costs : sequence of callables
        Further costs of the trajectories themselves (not through ``map``), each
        ``(..., T, D) -> (...)`` and weighted by itself, added to length and jerk: e.g. a
        collision clearance or a velocity limit. RWPO adds them to every objective's cost
        and :func:`~torch_rwpo.refine.refine_mean` to its loss, like length and jerk.
    """

    length: float = 0.0
    jerk: float = 0.0
    map: TrajectoryMap | None = None
    costs: Sequence[Callable[[torch.Tensor], torch.Tensor]] = ()

    def __post_init__(self):
        check_positive(self.length, "length", allow_zero=True)
        check_positive(self.jerk, "jerk", allow_zero=True)
        if self.map is not None:
            check_callable(self.map, "map", "(..., T, D) -> (..., T, P)")
        if isinstance(self.costs, (str, bytes)) or not isinstance(self.costs, Sequence):
            raise TypeError(f"costs must be a sequence of callables (..., T, D) -> (...), got "
                            f"{type(self.costs).__name__}")
        object.__setattr__(self, "costs", tuple(self.costs))
        for k, cost in enumerate(self.costs):
            check_callable(cost, f"costs[{k}]", "(..., T, D) -> (...)")

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Penalty ``(...)`` of trajectories ``(..., T, D)``."""
        traj = check_trajectory(traj, "traj", min_steps=0)
        x = self.of_mapped(traj if self.map is None else self.mapped(traj))
        return x if not self.costs else x + self.of_trajectory(traj)

    def of_trajectory(self, traj: torch.Tensor) -> torch.Tensor:
        """The sum ``(...)`` of :attr:`costs` on trajectories ``(..., T, D)`` (0 without),
        each checked to give one cost per trajectory: a ValueError naming it otherwise."""
        total = traj.new_zeros(traj.shape[:-2])
        for k, cost in enumerate(self.costs):
            c = cost(traj)
            if not isinstance(c, torch.Tensor) or c.shape != traj.shape[:-2]:
                got = tuple(c.shape) if isinstance(c, torch.Tensor) else type(c).__name__
                raise ValueError(f"Penalties.costs[{k}] must map trajectories (..., T, D) = "
                                 f"{tuple(traj.shape)} to costs (...) = "
                                 f"{tuple(traj.shape[:-2])}, got {got}")
            total = total + c
        return total

    def mapped(self, traj: torch.Tensor) -> torch.Tensor:
        """``map(traj)``: trajectories ``(..., T, D)`` to ``(..., T, P)``, checked.

        Length and jerk run along the steps, so ``map`` must keep them: a map that drops
        the time axis (``lambda t: t[..., -1, :]``, ``(..., T, D) -> (..., D)``) would make
        them measure across the samples, one number added to every cost. It is a
        ValueError naming ``map``, with the expected and the received shape.
        """
        out = self.map(traj)
        if (not isinstance(out, torch.Tensor) or out.ndim != traj.ndim
                or out.shape[:-1] != traj.shape[:-1]):
            got = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
            keep = ", ".join(map(str, traj.shape[:-1]))
            raise ValueError(f"Penalties.map must map trajectories (..., T, D) = "
                             f"{tuple(traj.shape)} to (..., T, P) = ({keep}, P), keeping "
                             f"their batch and time dims, got {got}")
        return out

    def of_mapped(self, x: torch.Tensor) -> torch.Tensor:
        """Penalty ``(...)`` of trajectories ``(..., T, P)`` already through ``map`` (e.g.
        mapped once for a via point with the same map)."""
        x = check_trajectory(x, "x", min_steps=0)
        if not (self.length or self.jerk):
            return x.new_zeros(x.shape[:-2])
        # one first difference for both: the jerk is the second difference of the steps
        steps = _steps(x)
        terms = []
        if self.length:
            terms.append(self.length * _length_of_steps(steps))
        if self.jerk:
            terms.append(self.jerk * (_jerk_of_steps(steps) if x.shape[-2] >= 4
                                      else x.new_zeros(x.shape[:-2])))
        return terms[0] if len(terms) == 1 else terms[0] + terms[1]
