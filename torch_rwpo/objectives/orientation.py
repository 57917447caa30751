"""Orientations: unit quaternions, the thesis' xyz encoding, and 6D via points (thesis 5.2).

Quaternions are ``(w, x, y, z)`` (as in pytorch-kinematics and MuJoCo) and ``q`` and ``-q``
are the same rotation. A 6D trajectory ``(..., T, 6)`` holds the position in DoFs 0-2 and
the orientation in DoFs 3-5 as the vector part ``(x, y, z)`` of a unit quaternion whose
scalar part is recovered as ``w = sqrt(1 - x^2 - y^2 - z^2)`` (thesis 5.2): the encoding
fixes the sign to ``w >= 0`` and covers every rotation up to 180 degrees. Sampled
trajectories may leave the unit ball; there :func:`quaternion_from_xyz` clamps ``w`` to 0
and renormalises, so every trajectory step is a valid rotation.

Rotation distances (``metric=``):

- ``"geodesic"`` (default): the rotation angle between two orientations,
  ``2 atan2(|v|, |s|)`` of ``conj(q1) q2 = (s, v)``, in radians, in [0, pi]; invariant to
  the sign of either quaternion;
- ``"chordal"``: ``min(|q1 - q2|, |q1 + q2|)``, about half the angle for small angles;
- ``"xyz"``: the Euclidean distance of the xyz parts (both with ``w >= 0``), the thesis'
  plain 6D distance; only sensible with the xyz encoding.

User-given quaternions must be unit to within :data:`QUATERNION_TOL` (on their norm); they
are then normalised, and anything farther from unit raises a ValueError.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from torch_rwpo._checks import as_tensor, check_finite, check_phase, check_positive
from torch_rwpo.objectives.via_point import at_phase

__all__ = [
    "QUATERNION_TOL",
    "METRICS",
    "normalize_quaternion",
    "canonical_quaternion",
    "quaternion_from_xyz",
    "quaternion_to_xyz",
    "quaternion_conjugate",
    "quaternion_multiply",
    "quaternion_from_axis_angle",
    "quaternion_to_matrix",
    "rotate_vector",
    "geodesic_angle",
    "chordal_distance",
    "rotation_distance",
    "OrientationViaPoint",
    "PoseViaPoint",
]

#: Largest accepted ``| |q| - 1 |`` of a user quaternion (or ``|xyz| - 1`` of an xyz part)
#: before it is normalised; farther from unit raises a ValueError.
QUATERNION_TOL = 1e-3

#: Rotation distances of :func:`rotation_distance`.
METRICS = ("geodesic", "chordal", "xyz")


# ---------------------------------------------------------------------- quaternion kernels
def _norm(x: torch.Tensor, keepdim: bool = False) -> torch.Tensor:
    """Euclidean norm over the last dim, for the few coordinates here: ~10x faster than
    ``vector_norm`` on the strided (DoF-major) views trajectories are, and with a zero
    gradient at 0 (``clamp_min`` before the square root)."""
    return (x * x).sum(-1, keepdim=keepdim).clamp_min(torch.finfo(x.dtype).tiny).sqrt()


def normalize_quaternion(q, *, tol: float = QUATERNION_TOL,
                         name: str = "quaternion") -> torch.Tensor:
    """Check that quaternions ``(..., 4)`` are unit to within ``tol`` and normalise them.

    Parameters
    ----------
    q : torch.Tensor or array-like
        ``(..., 4)`` quaternions ``(w, x, y, z)``.
    tol : float
        Largest accepted ``| |q| - 1 |``.
    name : str
        The argument's name in error messages.

    Returns
    -------
    torch.Tensor
        ``(..., 4)`` unit quaternions (the sign is kept).

    Raises
    ------
    ValueError
        If the last dim is not 4, an entry is not finite, or a norm is off by more than tol.
    """
    if not isinstance(q, torch.Tensor):
        q = as_tensor(q, name, dtype=torch.get_default_dtype(), device=None)
    if q.ndim < 1 or q.shape[-1] != 4 or not q.is_floating_point():
        raise ValueError(f"{name} must be a floating tensor of shape (..., 4) = (w, x, y, z), "
                         f"got {tuple(q.shape)} {q.dtype}")
    check_finite(q, name)
    tol = check_positive(tol, "tol", allow_zero=True)
    norm = torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    off = (norm - 1.0).abs()
    if bool((off > tol).any()):
        worst = float(off.amax())
        raise ValueError(f"{name} must be unit quaternions (w, x, y, z): a norm is off by "
                         f"{worst:.3g} > tol = {tol:g}; normalise it yourself if it is meant "
                         f"as a rotation")
    return q / norm


def canonical_quaternion(q: torch.Tensor) -> torch.Tensor:
    """The sign of each quaternion ``(..., 4)`` that has ``w >= 0`` (the same rotation)."""
    return torch.where(q[..., :1] < 0, -q, q)


def quaternion_from_xyz(xyz, *, check: bool = False, tol: float = QUATERNION_TOL,
                        name: str = "xyz") -> torch.Tensor:
    """Unit quaternions ``(..., 4)`` from their vector parts ``(..., 3)``, ``w >= 0``.

    ``w = sqrt(max(1 - |xyz|^2, 0))`` (thesis 5.2), then ``(w, xyz)`` is normalised, so a
    vector part of norm > 1 (a sampled trajectory step) becomes the 180-degree rotation
    ``(0, xyz / |xyz|)``. With ``check=True`` (user input) a norm above ``1 + tol`` raises.
    The gradient is finite wherever ``|xyz| < 1``.
    """
    if not isinstance(xyz, torch.Tensor):
        xyz = as_tensor(xyz, name, dtype=torch.get_default_dtype(), device=None)
    if check:
        if xyz.ndim < 1 or xyz.shape[-1] != 3 or not xyz.is_floating_point():
            raise ValueError(f"{name} must be a floating tensor of shape (..., 3) = (x, y, z), "
                             f"got {tuple(xyz.shape)}")
        check_finite(xyz, name)
        norm = torch.linalg.vector_norm(xyz, dim=-1)
        if bool((norm > 1.0 + tol).any()):
            raise ValueError(f"{name} is the vector part of a unit quaternion and needs "
                             f"|xyz| <= 1 (+ tol = {tol:g}), got |xyz| = "
                             f"{float(norm.amax()):.6g}")
    w2 = (1.0 - (xyz * xyz).sum(-1, keepdim=True)).clamp_min(0.0)
    q = torch.cat([w2.sqrt(), xyz], -1)
    return q / _norm(q, keepdim=True)


def quaternion_to_xyz(q: torch.Tensor) -> torch.Tensor:
    """The xyz encoding ``(..., 3)`` of quaternions ``(..., 4)``: vector part with ``w >= 0``."""
    return canonical_quaternion(q)[..., 1:]


def quaternion_conjugate(q: torch.Tensor) -> torch.Tensor:
    """``(w, -x, -y, -z)``: the inverse rotation of a unit quaternion ``(..., 4)``."""
    return torch.cat([q[..., :1], -q[..., 1:]], -1)


def quaternion_multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a b`` of quaternions ``(..., 4)`` (broadcast): rotate by b, then a."""
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - (av * bv).sum(-1, keepdim=True)
    v = aw * bv + bw * av + torch.linalg.cross(av, bv, dim=-1)
    return torch.cat([w, v], -1)


def quaternion_from_axis_angle(axis, angle) -> torch.Tensor:
    """Unit quaternions ``(..., 4)`` of rotations by ``angle`` (rad, ``(...)``) about ``axis``
    ``(..., 3)`` (normalised here; broadcast against ``angle``)."""
    axis = axis if isinstance(axis, torch.Tensor) else torch.as_tensor(
        axis, dtype=torch.get_default_dtype())
    angle = torch.as_tensor(angle, dtype=axis.dtype, device=axis.device)
    norm = torch.linalg.vector_norm(axis, dim=-1, keepdim=True)
    if bool((norm == 0).any()):
        raise ValueError("axis must be non-zero (..., 3) vectors")
    half = 0.5 * angle[..., None]
    return torch.cat([torch.cos(half), torch.sin(half) * axis / norm], -1)


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)``."""
    w, x, y, z = q.unbind(-1)
    rows = [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]
    return torch.stack(rows, -1).unflatten(-1, (3, 3))


def rotate_vector(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``R(q) v`` for unit quaternions ``(..., 4)`` and vectors ``(..., 3)`` (broadcast)."""
    qw, qv = q[..., :1], q[..., 1:]
    qv, v = torch.broadcast_tensors(qv, v)
    t = 2.0 * torch.linalg.cross(qv, v, dim=-1)
    return v + qw * t + torch.linalg.cross(qv, t, dim=-1)


def geodesic_angle(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Rotation angle (rad) between unit quaternions ``(..., 4)`` (broadcast): ``(...)``.

    ``2 atan2(|v|, |s|)`` of the relative rotation ``conj(q1) q2 = (s, v)``, in [0, pi]; the
    same for ``q`` and ``-q``, and accurate near 0 and pi (where ``2 acos|<q1, q2>|`` loses
    digits and has an infinite gradient).
    """
    s = (q1 * q2).sum(-1)
    w1, v1 = q1[..., :1], q1[..., 1:]
    w2, v2 = q2[..., :1], q2[..., 1:]
    v1, v2 = torch.broadcast_tensors(v1, v2)
    v = w1 * v2 - w2 * v1 - torch.linalg.cross(v1, v2, dim=-1)
    return 2.0 * torch.atan2(_norm(v), s.abs())


def chordal_distance(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """``min(|q1 - q2|, |q1 + q2|)`` of unit quaternions ``(..., 4)``: ``(...)``, in
    [0, sqrt(2)], equal to ``2 sin(angle / 4)``."""
    return torch.minimum(_norm(q1 - q2), _norm(q1 + q2))


def rotation_distance(q1: torch.Tensor, q2: torch.Tensor, metric: str = "geodesic"
                      ) -> torch.Tensor:
    """Distance ``(...)`` of unit quaternions ``(..., 4)`` by one of :data:`METRICS`."""
    if metric == "geodesic":
        return geodesic_angle(q1, q2)
    if metric == "chordal":
        return chordal_distance(q1, q2)
    if metric == "xyz":
        return _norm(quaternion_to_xyz(q1) - quaternion_to_xyz(q2))
    raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")


# ---------------------------------------------------------------------- objectives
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
        dp = _norm(p - pos)
        return dp, rotation_distance(q, quat, self.metric)

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Costs ``(...)`` of trajectories ``(..., T, D)``."""
        dp, dq = self.errors(traj)
        cost = dp + self.orientation_weight * dq
        return cost if self.phase is not None else cost.amin(-1)

