"""Rotations as unit quaternions: conversions, products, the xyz encoding and distances.

Quaternions are ``(w, x, y, z)`` (as in pytorch-kinematics and MuJoCo) and ``q`` and ``-q``
are the same rotation. Where pytorch-kinematics' ``transforms`` compute the same thing
(same convention, broadcasting, dtype and gradients), the functions here call them and
add what this library documents and checks; where they do not, a comment says why.

The xyz encoding of the thesis (5.2) keeps only the vector part ``(x, y, z)`` of a unit
quaternion and recovers the scalar part as ``w = sqrt(1 - x^2 - y^2 - z^2)``: it fixes the
sign to ``w >= 0`` and covers every rotation up to 180 degrees. Encoded values may leave
the unit ball; there :func:`quaternion_from_xyz` clamps ``w`` to 0 and renormalises, so
every encoded value is a valid rotation.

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

import torch

from torch_rwpo._checks import as_tensor, check_finite, check_positive
from torch_rwpo.numerics import safe_norm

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
]

#: Largest accepted ``| |q| - 1 |`` of a user quaternion (or ``|xyz| - 1`` of an xyz part)
#: before it is normalised; farther from unit raises a ValueError.
QUATERNION_TOL = 1e-3

#: Rotation distances of :func:`rotation_distance`.
METRICS = ("geodesic", "chordal", "xyz")


def _transforms():
    """pytorch-kinematics' ``transforms``, imported on first use: importing
    pytorch_kinematics imports its whole package (matplotlib and MuJoCo included), which
    ``import torch_rwpo`` and the algorithm layer do not need."""
    import pytorch_kinematics.transforms as transforms

    return transforms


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
    return _transforms().standardize_quaternion(q)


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
    return q / safe_norm(q, keepdim=True)


def quaternion_to_xyz(q: torch.Tensor) -> torch.Tensor:
    """The xyz encoding ``(..., 3)`` of quaternions ``(..., 4)``: vector part with ``w >= 0``."""
    return canonical_quaternion(q)[..., 1:]


def quaternion_conjugate(q: torch.Tensor) -> torch.Tensor:
    """``(w, -x, -y, -z)``: the inverse rotation of a unit quaternion ``(..., 4)``."""
    return _transforms().quaternion_invert(q)


def quaternion_multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a b`` of quaternions ``(..., 4)`` (broadcast): rotate by b, then a."""
    # pk's quaternion_multiply also flips the product to w >= 0; the raw product keeps
    # the sign, which is what the product of two quaternions is
    return _transforms().quaternion_raw_multiply(a, b)


def quaternion_from_axis_angle(axis, angle) -> torch.Tensor:
    """Unit quaternions ``(..., 4)`` of rotations by ``angle`` (rad, ``(...)``) about ``axis``
    ``(..., 3)`` (normalised here; broadcast against ``angle``)."""
    axis = axis if isinstance(axis, torch.Tensor) else torch.as_tensor(
        axis, dtype=torch.get_default_dtype())
    angle = torch.as_tensor(angle, dtype=axis.dtype, device=axis.device)
    norm = torch.linalg.vector_norm(axis, dim=-1, keepdim=True)
    if bool((norm == 0).any()):
        raise ValueError("axis must be non-zero (..., 3) vectors")
    # not pk's axis_angle_to_quaternion: it takes the rotation vector axis * angle and
    # recovers the angle as its norm (a norm, a division, and a series near 0 for what
    # is given here); with the axis and the angle apart, cos and sin of angle / 2 are it
    half = 0.5 * angle[..., None]
    return torch.cat([torch.cos(half), torch.sin(half) * axis / norm], -1)


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)``."""
    return _transforms().quaternion_to_matrix(q)


def rotate_vector(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``R(q) v`` for unit quaternions ``(..., 4)`` and vectors ``(..., 3)`` (broadcast)."""
    return _transforms().quaternion_apply(q, v)


def geodesic_angle(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Rotation angle (rad) between unit quaternions ``(..., 4)`` (broadcast): ``(...)``.

    ``2 atan2(|v|, |s|)`` of the relative rotation ``conj(q1) q2 = (s, v)``, in [0, pi]; the
    same for ``q`` and ``-q``, and accurate near 0 and pi (where ``2 acos|<q1, q2>|`` loses
    digits and has an infinite gradient).
    """
    # not pk's quaternion_angular_distance: its sin is sqrt(1 - <q1, q2>^2), which has the
    # same loss of digits and infinite gradient at 0, and it zeroes close pairs by
    # indexing (a data-dependent branch)
    s = (q1 * q2).sum(-1)
    w1, v1 = q1[..., :1], q1[..., 1:]
    w2, v2 = q2[..., :1], q2[..., 1:]
    v1, v2 = torch.broadcast_tensors(v1, v2)
    v = w1 * v2 - w2 * v1 - torch.linalg.cross(v1, v2, dim=-1)
    return 2.0 * torch.atan2(safe_norm(v), s.abs())


def chordal_distance(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """``min(|q1 - q2|, |q1 + q2|)`` of unit quaternions ``(..., 4)``: ``(...)``, in
    [0, sqrt(2)], equal to ``2 sin(angle / 4)``."""
    return torch.minimum(safe_norm(q1 - q2), safe_norm(q1 + q2))


def rotation_distance(q1: torch.Tensor, q2: torch.Tensor, metric: str = "geodesic"
                      ) -> torch.Tensor:
    """Distance ``(...)`` of unit quaternions ``(..., 4)`` by one of :data:`METRICS`."""
    if metric == "geodesic":
        return geodesic_angle(q1, q2)
    if metric == "chordal":
        return chordal_distance(q1, q2)
    if metric == "xyz":
        return safe_norm(quaternion_to_xyz(q1) - quaternion_to_xyz(q2))
    raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
