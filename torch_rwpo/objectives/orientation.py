"""Orientation and 6D pose via points (thesis 5.2).

A 6D trajectory ``(..., T, 6)`` holds the position in DoFs 0-2 and the orientation in DoFs
3-5 in the xyz encoding of :mod:`torch_rwpo.rotations` (the vector part of a unit
quaternion, ``w >= 0`` recovered): every trajectory step, sampled ones included, is a valid
rotation. Rotation distances are those of :func:`~torch_rwpo.rotations.rotation_distance`
(``metric=``); target quaternions must be unit to within
:data:`~torch_rwpo.rotations.QUATERNION_TOL`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from torch_rwpo._checks import as_tensor, check_finite, check_phase, check_positive
from torch_rwpo.numerics import safe_norm
from torch_rwpo.objectives.via_point import at_phase
from torch_rwpo.rotations import (
    METRICS,
    QUATERNION_TOL,
    canonical_quaternion,
    normalize_quaternion,
    quaternion_from_xyz,
    rotation_distance,
)

__all__ = ["OrientationViaPoint", "PoseViaPoint"]


def _check_dofs(dofs, name: str) -> tuple[int, ...]:
    dofs = tuple(dofs)
    if (len(dofs) != 3 or len(set(dofs)) != 3
            or not all(isinstance(d, int) and not isinstance(d, bool) and d >= 0 for d in dofs)):
        raise ValueError(f"{name} must be 3 distinct DoF indices >= 0, got {dofs!r}")
    return dofs


def _select(traj: torch.Tensor, dofs: tuple[int, ...], owner: str, what: str) -> torch.Tensor:
    if traj.ndim < 1 or traj.shape[-1] <= max(dofs):
        raise ValueError(f"{owner}: the trajectory has D = {traj.shape[-1]} DoFs but its "
                         f"{what} are DoFs {list(dofs)}; give (..., T, D) with D > {max(dofs)}")
    if dofs == tuple(range(dofs[0], dofs[0] + 3)):
        return traj[..., dofs[0]:dofs[0] + 3]
    return traj[..., list(dofs)]


def _check_metric(metric: str) -> str:
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    return metric


def _check_phase_arg(phase, *, allow_interval: bool):
    """``None``, a float in [0, 1], or (with ``allow_interval``) ``(lo, hi)``, lo < hi."""
    if phase is None:
        return None
    if allow_interval and isinstance(phase, Sequence):
        if len(phase) != 2:
            raise ValueError(f"phase must be a float or an interval (lo, hi), got {phase!r}")
        lo, hi = float(phase[0]), float(phase[1])
        check_phase(torch.tensor([lo, hi]))
        if not lo < hi:
            raise ValueError(f"phase interval (lo, hi) needs lo < hi, got {phase!r}")
        return (lo, hi)
    phase = float(phase)
    check_phase(torch.tensor(phase))
    return phase


def _over_interval(traj: torch.Tensor, lo: float, hi: float) -> torch.Tensor:
    """The steps of ``traj`` ``(..., T, D)`` whose phase lies in ``[lo, hi]``, with both ends
    interpolated: ``(..., M, D)``."""
    n = traj.shape[-2] - 1
    i0, i1 = math.ceil(lo * n), math.floor(hi * n)
    parts = [at_phase(traj, lo)[..., None, :], traj[..., i0:i1 + 1, :],
             at_phase(traj, hi)[..., None, :]]
    return torch.cat(parts, -2)


class OrientationViaPoint:
    """Rotation distance of a trajectory's orientation to a target quaternion.

    The orientation is read from the xyz-encoded DoFs ``dofs`` of the trajectory
    (:func:`quaternion_from_xyz`, ``w >= 0``). With a ``phase`` the distance is measured at
    that phase (the xyz part interpolated linearly, as :class:`~torch_rwpo.ViaPoint`
    does); with a phase interval ``(lo, hi)`` it is the largest distance over the steps in
    the interval and its interpolated ends (the orientation is *held* there); without a
    phase it is the minimum over the trajectory.

    Parameters
    ----------
    target : torch.Tensor
        ``(*batch, 4)`` unit quaternion ``(w, x, y, z)`` (either sign), checked against
        :data:`QUATERNION_TOL` and normalised.
    phase : float or (float, float), optional
        Phase in [0, 1], or an interval of phases.
    dofs : sequence of 3 ints
        The trajectory DoFs that hold the quaternion's x, y, z (default 3, 4, 5).
    metric : {"geodesic", "chordal", "xyz"}
        :func:`rotation_distance`; "geodesic" gives radians.
    tol : float
        Tolerance of the target's norm.
    name : str, optional

    Examples
    --------
    >>> import math, torch
    >>> from torch_rwpo.rotations import quaternion_from_axis_angle
    >>> turn = quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0]), math.pi / 2)
    >>> vp = OrientationViaPoint(turn, phase=1.0, dofs=(0, 1, 2))
    >>> traj = torch.zeros(10, 3)  # (T, 3): the identity orientation throughout
    >>> round(math.degrees(float(vp(traj))), 3)
    90.0
    """

    def __init__(self, target, *, phase: float | tuple[float, float] | None = None,
                 dofs: Sequence[int] = (3, 4, 5), metric: str = "geodesic",
                 tol: float = QUATERNION_TOL, name: str | None = None):
        self.target = canonical_quaternion(normalize_quaternion(target, tol=tol, name="target"))
        self.phase = _check_phase_arg(phase, allow_interval=True)
        self.dofs = _check_dofs(dofs, "dofs")
        self.metric = _check_metric(metric)
        if name is None:
            name = (f"orientation {[round(v, 3) for v in self.target.tolist()]}"
                    if self.target.ndim == 1 else
                    f"orientation (batch {tuple(self.target.shape[:-1])})")
        self.name = name

    def __repr__(self) -> str:
        return f"OrientationViaPoint(name={self.name!r}, phase={self.phase})"

    def quaternions(self, traj: torch.Tensor) -> torch.Tensor:
        """Quaternions of trajectories ``(..., T, D)``: ``(..., T, 4)``, ``(..., 4)`` at a
        phase, ``(..., M, 4)`` over a phase interval."""
        if self.phase is None:
            x = traj
        elif isinstance(self.phase, tuple):
            x = _over_interval(traj, *self.phase)
        else:
            x = at_phase(traj, self.phase)
        return quaternion_from_xyz(_select(x, self.dofs, self.name, "orientation DoFs"))

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Distances ``(...)`` of trajectories ``(..., T, D)``."""
        q = self.quaternions(traj)
        target = self.target.to(dtype=q.dtype, device=q.device)
        if self.phase is not None and not isinstance(self.phase, tuple):
            return rotation_distance(q, target, self.metric)
        d = rotation_distance(q, target[..., None, :], self.metric)
        return d.amin(-1) if self.phase is None else d.amax(-1)


class PoseViaPoint:
    """A 6D via point: ``||p - p*|| + orientation_weight * d(q, q*)``.

    Position from the DoFs ``position_dofs``, orientation from the xyz-encoded DoFs
    ``orientation_dofs`` (see :class:`OrientationViaPoint`); with a ``phase`` the cost is
    measured there, without it is the minimum of the combined cost over the trajectory.

    The weighting: ``orientation_weight`` is in metres per unit of the rotation distance
    (per radian for the geodesic default): one radian of orientation error costs as much as
    ``orientation_weight`` metres of position error. The default 0.1 m/rad is the tip
    displacement of a 10 cm lever (1 degree ~ 1.7 mm); for a carried object of half-length
    ``l``, ``orientation_weight = l`` weighs its ends' displacement by both errors alike.

    Parameters
    ----------
    position : torch.Tensor
        ``(*batch, 3)`` target position.
    quaternion : torch.Tensor
        ``(*batch, 4)`` target orientation ``(w, x, y, z)``, unit to within ``tol``.
    phase : float, optional
    orientation_weight : float
        >= 0, metres per radian (see above).
    metric : {"geodesic", "chordal", "xyz"}
    position_dofs, orientation_dofs : sequence of 3 ints
        Default 0, 1, 2 and 3, 4, 5.
    tol : float
    name : str, optional

    Attributes
    ----------
    target : torch.Tensor
        ``(*batch, 7)``: the position and the canonical (``w >= 0``) quaternion.
    """

    def __init__(self, position, quaternion, *, phase: float | None = None,
                 orientation_weight: float = 0.1, metric: str = "geodesic",
                 position_dofs: Sequence[int] = (0, 1, 2),
                 orientation_dofs: Sequence[int] = (3, 4, 5), tol: float = QUATERNION_TOL,
                 name: str | None = None):
        if not isinstance(position, torch.Tensor):
            position = as_tensor(position, "position", dtype=torch.get_default_dtype(),
                                 device=None)
        if position.ndim < 1 or position.shape[-1] != 3 or not position.is_floating_point():
            raise ValueError(f"position must be a floating tensor of shape (*batch, 3), got "
                             f"{tuple(position.shape)}")
        check_finite(position, "position")
        q = canonical_quaternion(normalize_quaternion(quaternion, tol=tol, name="quaternion"))
        if position.shape[:-1] != q.shape[:-1]:
            raise ValueError(f"position (*batch, 3) and quaternion (*batch, 4) must share the "
                             f"batch shape, got {tuple(position.shape)} and {tuple(q.shape)}")
        self.position = position
        self.quaternion = q.to(position.dtype)
        self.target = torch.cat([self.position, self.quaternion], -1)
        self.phase = _check_phase_arg(phase, allow_interval=False)
        self.orientation_weight = check_positive(orientation_weight, "orientation_weight",
                                                 allow_zero=True)
        self.metric = _check_metric(metric)
        self.position_dofs = _check_dofs(position_dofs, "position_dofs")
        self.orientation_dofs = _check_dofs(orientation_dofs, "orientation_dofs")
        if set(self.position_dofs) & set(self.orientation_dofs):
            raise ValueError(f"position_dofs {self.position_dofs} and orientation_dofs "
                             f"{self.orientation_dofs} must not overlap")
        if name is None:
            name = (f"pose {[round(v, 3) for v in self.target.tolist()]}"
                    if self.target.ndim == 1 else f"pose (batch {tuple(position.shape[:-1])})")
        self.name = name

    def __repr__(self) -> str:
        return f"PoseViaPoint(name={self.name!r}, phase={self.phase})"

    def errors(self, traj: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Position (m) and rotation errors of ``(..., T, D)``: each ``(..., T)``, or ``(...)``
        at the phase."""
        x = traj if self.phase is None else at_phase(traj, self.phase)
        p = _select(x, self.position_dofs, self.name, "position DoFs")
        q = quaternion_from_xyz(_select(x, self.orientation_dofs, self.name,
                                        "orientation DoFs"))
        pos, quat = (t.to(dtype=x.dtype, device=x.device) for t in
                     (self.position, self.quaternion))
        if self.phase is None:
            pos, quat = pos[..., None, :], quat[..., None, :]
        dp = safe_norm(p - pos)
        return dp, rotation_distance(q, quat, self.metric)

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Costs ``(...)`` of trajectories ``(..., T, D)``."""
        dp, dq = self.errors(traj)
        cost = dp + self.orientation_weight * dq
        return cost if self.phase is not None else cost.amin(-1)

