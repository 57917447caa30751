"""Box limits of a trajectory's DoFs (e.g. joint position limits) as a smooth penalty."""

from __future__ import annotations

import torch

from torch_rwpo._checks import as_tensor, check_positive, check_trajectory

__all__ = ["JointLimits"]


class JointLimits:
    """Squared violation of box limits, summed over steps and DoFs: ``(..., T, D) -> (...)``.

    ``weight * sum_t sum_d (relu(lower_d + margin - y_td)^2 + relu(y_td - upper_d +
    margin)^2)``: 0 inside the limits shrunk by ``margin``, growing quadratically outside,
    so it is differentiable everywhere (an exterior penalty, not a barrier: it needs no
    feasible start). A minimiser that balances it against a gradient ``g`` (e.g. a via
    point's pull, ~1 m/rad for a robot arm) ends at most about ``g / (2 weight)`` beyond the
    shrunk limits: choose ``margin`` above that to keep the real limits.
    Unlimited DoFs (``-inf``/``inf``) cost nothing.

    Parameters
    ----------
    lower, upper : torch.Tensor
        ``(D,)`` limits, ``lower <= upper`` (``-inf``/``inf`` where unlimited).
    margin : float
        >= 0, in the DoFs' units; at most half of every finite range.
    weight : float
        > 0, per squared unit of violation.
    name : str

    Examples
    --------
    >>> import torch
    >>> limits = JointLimits(torch.tensor([-1.0]), torch.tensor([1.0]), weight=10.0)
    >>> traj = torch.tensor([[0.0], [1.5], [-2.0]])  # (T, D) = (3, 1)
    >>> float(limits(traj)), bool(limits.within(traj))
    (12.5, False)
    """

    def __init__(self, lower, upper, *, margin: float = 0.0, weight: float = 1.0,
                 name: str = "joint limits"):
        dtype = lower.dtype if isinstance(lower, torch.Tensor) and lower.is_floating_point() \
            else torch.get_default_dtype()
        lower = as_tensor(lower, "lower", dtype=dtype, device=None)
        upper = as_tensor(upper, "upper", dtype=dtype, device=lower.device)
        if lower.ndim != 1 or upper.shape != lower.shape or lower.numel() == 0:
            raise ValueError(f"lower and upper must have the same shape (D,), got "
                             f"{tuple(lower.shape)} and {tuple(upper.shape)}")
        if bool((lower.isnan() | upper.isnan()).any()) or not bool((lower <= upper).all()):
            raise ValueError(f"lower must be <= upper in every DoF, got {lower.tolist()} and "
                             f"{upper.tolist()}")
        self.margin = check_positive(margin, "margin", allow_zero=True)
        span = (upper - lower)[torch.isfinite(upper - lower)]
        if span.numel() and self.margin > 0.5 * float(span.min()):
            raise ValueError(f"margin must be at most half of the smallest range "
                             f"({0.5 * float(span.min()):.3g}), got {margin!r}")
        self.weight = check_positive(weight, "weight")
        self.lower, self.upper = lower, upper
        self.name = name

    @classmethod
    def of(cls, kinematics, **kwargs) -> JointLimits:
        """The joint position limits of a :class:`~torch_rwpo.kinematics.Kinematics`."""
        if not hasattr(kinematics, "joint_limits"):
            raise TypeError(f"kinematics must have joint_limits (a Kinematics), got "
                            f"{type(kinematics).__name__}")
        lower, upper = kinematics.joint_limits
        return cls(lower, upper, **kwargs)

    def __repr__(self) -> str:
        return (f"JointLimits(D={self.lower.numel()}, margin={self.margin}, "
                f"weight={self.weight})")

    def _bounds(self, traj: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        d = self.lower.numel()
        if traj.shape[-1] != d:
            raise ValueError(f"{self.name}: the limits are for D = {d} DoFs, the trajectory "
                             f"has shape {tuple(traj.shape)}")
        return (self.lower.to(dtype=traj.dtype, device=traj.device),
                self.upper.to(dtype=traj.dtype, device=traj.device))

    def violation(self, traj: torch.Tensor) -> torch.Tensor:
        """``(..., T, D)``: how far each value lies outside the shrunk limits (>= 0)."""
        traj = check_trajectory(traj, "traj", min_steps=1)
        lower, upper = self._bounds(traj)
        return (lower + self.margin - traj).clamp_min(0) + (traj - upper + self.margin
                                                            ).clamp_min(0)

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Penalty ``(...)`` of trajectories ``(..., T, D)``."""
        return self.weight * self.violation(traj).square().sum((-1, -2))

    def within(self, traj: torch.Tensor) -> torch.Tensor:
        """bool ``(...)``: every step of the trajectory inside the limits (the margin not
        applied)."""
        traj = check_trajectory(traj, "traj", min_steps=1)
        lower, upper = self._bounds(traj)
        return ((traj >= lower) & (traj <= upper)).all(-1).all(-1)

    def clearance(self, traj: torch.Tensor) -> torch.Tensor:
        """``(...)``: the smallest distance of any value to its limits (negative outside)."""
        traj = check_trajectory(traj, "traj", min_steps=1)
        lower, upper = self._bounds(traj)
        return torch.minimum(traj - lower, upper - traj).amin((-1, -2))
