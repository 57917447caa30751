"""Signed distances between a robot's rounded primitives and scene primitives, batched.

A robot primitive is a *capsule*: the points within ``radius`` of the segment ``a``-``b``
(a sphere is the capsule with ``a == b``). Every function here takes the segments' end
points ``(..., 3)`` and radii ``(...)`` and a scene primitive on any leading dims that
broadcast with them, and returns the signed distance ``(...)``: the Euclidean distance
between the two solids where they are apart, negative where they overlap. All are
branch-free (``torch.where`` and clamps, no ``.item()``), run on any device and dtype,
and are differentiable.

The distance is ``min over the segment of the scene primitive's signed distance
function, minus radius``:

- apart, it is the exact distance between the two solids;
- overlapping, it is the exact penetration depth (minus the least translation that
  separates them) for a sphere against every primitive, and for a capsule against a
  plane, a sphere or a capsule (where MuJoCo computes the same); for a capsule against a
  box or a cylinder it is minus the depth of the segment's deepest point plus the
  radius, which can be shallower than the least separating translation (a short capsule
  deep inside a long box: the segment's deepest point is its middle).

Capsule-capsule and capsule-sphere are closed form (the closest points of two segments,
Ericson, *Real-Time Collision Detection*, 5.1.9); capsule-plane is the lower end point;
capsule-box finds, in the box's frame and coordinate by coordinate, the segment's
parameters of least outside distance and of least depth in closed form (exactly: see
:func:`capsule_box`). For cylinders the segment's
closest point is found by a fixed number of golden-section steps on the cylinder's signed
distance function, which is convex along the segment (the signed distance of a convex
solid is convex), so the search converges to the minimum: :data:`GOLDEN_STEPS` steps
narrow the segment parameter to ``0.618 ** GOLDEN_STEPS`` (< 1e-8) of the segment, and
apart, where the distance is smooth in it, the distance error is of the order of its
square. The gradient is that of the distance at the closest points found (the searches
are not differentiated): exact where the closest points are unique and the signed
distance function is smooth there (every pair that is apart), a subgradient where a
segment's deepest point in a box or cylinder lies on a crease of its signed distance
function.
"""

from __future__ import annotations

import math

import torch

from torch_rwpo.numerics import safe_norm

__all__ = [
    "GOLDEN_STEPS",
    "box_sdf",
    "capsule_box",
    "capsule_capsule",
    "capsule_cylinder",
    "capsule_pairs",
    "capsule_plane",
    "capsule_sphere",
    "cylinder_sdf",
    "segment_segment",
    "to_local",
]

#: Golden-section steps of the segment's closest point to a cylinder.
GOLDEN_STEPS = 40

_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0


def _dot(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``x . y`` over the last dim (3), coordinate by coordinate: as fast on the
    coordinate-major views :meth:`RobotCollision.capsules` returns as on contiguous
    points (a reduction over a strided last dim is not)."""
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


def _norm(x: torch.Tensor) -> torch.Tensor:
    """:func:`~torch_rwpo.numerics.safe_norm` of points ``(..., 3)`` by :func:`_dot`."""
    return _dot(x, x).clamp_min(torch.finfo(x.dtype).tiny).sqrt()


def _safe_div(num: torch.Tensor, den: torch.Tensor, ok: torch.Tensor) -> torch.Tensor:
    """``num / den`` where ``ok``, 0 elsewhere, with no NaN gradient from the other side."""
    return torch.where(ok, num / torch.where(ok, den, torch.ones_like(den)),
                       torch.zeros_like(num))


def _closest_parameters(a: torch.Tensor, b: torch.Tensor, c: torch.Tensor, e: torch.Tensor,
                        f: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The parameters ``s``, ``t`` ``(...)`` of the closest points ``a0 + s d1`` and
    ``b0 + t d2`` of two segments from the dot products ``a = d1.d1``, ``b = d1.d2``,
    ``c = d1.r``, ``e = d2.d2``, ``f = d2.r`` (``r = a0 - b0``): Ericson (5.1.9),
    branch-free; parallel segments take ``s = 0`` on the first and the closest point to it
    on the second, then the closest point on the first to that one."""
    tiny = torch.finfo(a.dtype).tiny
    has_a, has_e = a > tiny, e > tiny
    denom = a * e - b * b
    general = has_a & has_e & (denom > torch.finfo(a.dtype).eps * a * e)
    s = _safe_div(b * f - c * e, denom, general).clamp(0.0, 1.0)
    # t of the closest point on the second segment to the first's point at s
    t = _safe_div(b * s + f, e, has_e)
    t_low, t_high = t < 0.0, t > 1.0
    t = t.clamp(0.0, 1.0)
    s_redo = _safe_div(torch.where(t_high, b, torch.zeros_like(b)) - c, a, has_a)
    s = torch.where(has_a & (t_low | t_high | ~has_e), s_redo.clamp(0.0, 1.0), s)
    return torch.where(has_a, s, torch.zeros_like(s)), t


def segment_segment(a0: torch.Tensor, a1: torch.Tensor, b0: torch.Tensor,
                    b1: torch.Tensor) -> torch.Tensor:
    """Distance ``(...)`` between the segments ``a0``-``a1`` and ``b0``-``b1`` ``(..., 3)``.

    Either segment may be a point (equal end points). The closest points of Ericson
    (5.1.9), branch-free: parallel segments take ``s = 0`` on the first and the closest
    point to it on the second, then the closest point on the first to that one.
    """
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    s, t = _closest_parameters(_dot(d1, d1), _dot(d1, d2), _dot(d1, r), _dot(d2, d2),
                               _dot(d2, r))
    return _norm(a0 + s[..., None] * d1 - b0 - t[..., None] * d2)


def capsule_capsule(a0: torch.Tensor, a1: torch.Tensor, radius_a: torch.Tensor,
                    b0: torch.Tensor, b1: torch.Tensor, radius_b: torch.Tensor) -> torch.Tensor:
    """Signed distance ``(...)`` of capsules ``a0``-``a1`` and ``b0``-``b1`` ``(..., 3)``
    with radii ``(...)``: the distance of their segments minus both radii."""
    return segment_segment(a0, a1, b0, b1) - radius_a - radius_b


def capsule_pairs(a0: torch.Tensor, a1: torch.Tensor, radius_a: torch.Tensor,
                  b0: torch.Tensor, b1: torch.Tensor, radius_b: torch.Tensor) -> torch.Tensor:
    """:func:`capsule_capsule` of ``n`` pairs given coordinate-major: end points ``(3, n)``,
    radii ``(n,)``; the signed distances ``(n,)``.

    The same closest points (:func:`segment_segment`) in fewer, larger operations: the
    five dot products in one product and sum of the stacked coordinates, for the many
    small calls of a broad phase's pairs.
    """
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a, b, c, e, f = (torch.stack([d1, d1, d1, d2, d2]) * torch.stack([d1, d2, r, d2, r])
                     ).sum(1)
    s, t = _closest_parameters(a, b, c, e, f)
    x = a0 + s * d1 - b0 - t * d2
    return (x * x).sum(0).clamp_min(torch.finfo(x.dtype).tiny).sqrt() - radius_a - radius_b


def capsule_sphere(a0: torch.Tensor, a1: torch.Tensor, radius_a: torch.Tensor,
                   center: torch.Tensor, radius: torch.Tensor) -> torch.Tensor:
    """Signed distance ``(...)`` of the capsule ``a0``-``a1`` ``(..., 3)``, radius
    ``(...)``, and the sphere at ``center`` ``(..., 3)`` with ``radius`` ``(...)``."""
    return segment_segment(a0, a1, center, center) - radius_a - radius


def capsule_plane(a0: torch.Tensor, a1: torch.Tensor, radius_a: torch.Tensor,
                  normal: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
    """Signed distance ``(...)`` of the capsule ``a0``-``a1`` ``(..., 3)``, radius ``(...)``,
    and the half space ``normal . x <= offset`` (``normal`` ``(..., 3)`` of unit length,
    ``offset`` ``(...)``; MuJoCo's plane: below its frame's x-y plane)."""
    return torch.minimum(_dot(normal, a0), _dot(normal, a1)) - offset - radius_a


def to_local(x: torch.Tensor, center: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """Points ``x`` ``(..., 3)`` in the frame at ``center`` ``(..., 3)`` whose axes are the
    columns of ``rotation`` ``(..., 3, 3)``: ``rotation^T (x - center)``."""
    return ((x - center)[..., :, None] * rotation).sum(-2)


def box_sdf(x: torch.Tensor, half_extents: torch.Tensor) -> torch.Tensor:
    """Signed distance ``(...)`` of points ``x`` ``(..., 3)`` to the box ``|x_i| <= h_i``
    (``half_extents`` ``(..., 3)``), in the box's frame."""
    q = x.abs() - half_extents
    return safe_norm(q.clamp_min(0.0)) + q.amax(-1).clamp_max(0.0)


def cylinder_sdf(x: torch.Tensor, radius: torch.Tensor,
                 half_height: torch.Tensor) -> torch.Tensor:
    """Signed distance ``(...)`` of points ``x`` ``(..., 3)`` to the cylinder about the z
    axis with ``radius`` and ``half_height`` ``(...)``, in the cylinder's frame."""
    q = torch.stack([safe_norm(x[..., :2]) - radius, x[..., 2].abs() - half_height], -1)
    return safe_norm(q.clamp_min(0.0)) + q.amax(-1).clamp_max(0.0)


def _segment_minimum(sdf, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``min over t in [0, 1] of sdf(a + t (b - a))`` ``(...)`` for a convex ``sdf``
    ``(..., k, 3) -> (..., k)``: golden-section search (not differentiated), then ``sdf``
    at the closest point found and at the end points."""
    d = b - a

    def at(t):
        return sdf((a + t[..., None] * d)[..., None, :])[..., 0]

    with torch.no_grad():
        lo = torch.zeros_like(a[..., 0])
        hi = torch.ones_like(lo)
        x1, x2 = hi - _INV_PHI, lo + _INV_PHI
        f1, f2 = at(x1), at(x2)
        for _ in range(GOLDEN_STEPS):
            left = f1 <= f2  # the minimum lies in [lo, x2]
            lo, hi = torch.where(left, lo, x1), torch.where(left, x2, hi)
            x_new = torch.where(left, hi - _INV_PHI * (hi - lo), lo + _INV_PHI * (hi - lo))
            f_new = at(x_new)
            x1, x2, f1, f2 = (torch.where(left, x_new, x2), torch.where(left, x1, x_new),
                              torch.where(left, f_new, f2), torch.where(left, f1, f_new))
        t = (lo + hi) / 2
    points = torch.stack([a, b, a + t[..., None] * d], -2)  # (..., 3, 3)
    return sdf(points).amin(-1)


def _box_parameters(a: torch.Tensor, d: torch.Tensor,
                    h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Segment parameters ``(...)``, ``(...)`` of the segment ``a + t d`` (``(3, ...)``,
    coordinate-major, box frame, half-extents ``h``) where, for ``t in [0, 1]``, its
    distance outside the box and its depth inside are least.

    Outside, the squared distance ``f(t) = sum_i max(|x_i| - h_i, 0)^2`` is convex with a
    derivative that is linear between the parameters where a coordinate crosses a face
    plane: the minimum lies where ``f'`` changes sign, found exactly between the two
    neighbouring crossings (or at an end). Inside, the signed distance
    ``g(t) = max_i (|x_i| - h_i)`` is the maximum of six linear functions of ``t``: its
    minimum lies at an end or where two of them are equal (15 candidates).
    """
    tiny = torch.finfo(a.dtype).tiny
    moving = d.abs() > tiny

    def slope(t):  # f'(t) / 2 at parameters t (k, ...)
        x = a[:, None] + t * d[:, None]  # (3, k, ...)
        return ((x.abs() - h[:, None]).clamp_min(0.0) * x.sign() * d[:, None]).sum(0)

    ends = torch.stack([torch.zeros_like(a[0]), torch.ones_like(a[0])])
    t = torch.cat([ends, _safe_div(h - a, d, moving).clamp(0.0, 1.0),
                   _safe_div(-h - a, d, moving).clamp(0.0, 1.0)])  # (8, ...)
    g = slope(t)
    t_lo = torch.where(g <= 0, t, 0.0).amax(0)
    t_hi = torch.where(g >= 0, t, 1.0).amin(0)
    g_lo, g_hi = slope(torch.stack([t_lo, t_hi])).unbind(0)
    rising = g_hi > g_lo
    t_out = torch.minimum(torch.maximum(t_lo - _safe_div(g_lo * (t_hi - t_lo), g_hi - g_lo,
                                                         rising), t_lo), t_hi)
    # the six linear pieces s * x_i(t) - h_i: offset c + slope m t
    c, m = torch.cat([a - h, -a - h]), torch.cat([d, -d])  # (6, ...)
    i, j = torch.triu_indices(6, 6, 1, device=a.device)
    dm = m[i] - m[j]
    cross = _safe_div(c[j] - c[i], dm, dm.abs() > tiny).clamp(0.0, 1.0)  # (15, ...)
    t = torch.cat([ends, cross])  # (17, ...)
    depth = ((a[:, None] + t * d[:, None]).abs() - h[:, None]).amax(0)
    return t_out, t.gather(0, depth.argmin(0, keepdim=True))[0]


def capsule_box(a0: torch.Tensor, a1: torch.Tensor, radius_a: torch.Tensor,
                center: torch.Tensor, rotation: torch.Tensor,
                half_extents: torch.Tensor) -> torch.Tensor:
    """Signed distance ``(...)`` of the capsule ``a0``-``a1`` ``(..., 3)``, radius ``(...)``,
    and the box at ``center`` ``(..., 3)`` with axes the columns of ``rotation``
    ``(..., 3, 3)`` and ``half_extents`` ``(..., 3)``.

    Closed form, in the box's frame, coordinate by coordinate: the segment's parameters
    where its distance outside the box and its depth inside are least
    (:func:`_box_parameters`, not differentiated); the distance is the least outside
    distance (at that parameter or an end) plus the least depth (0 where the segment
    stays outside: the depth function is positive there).
    """
    shape = torch.broadcast_shapes(a0.shape[:-1], a1.shape[:-1], center.shape[:-1],
                                   rotation.shape[:-2], half_extents.shape[:-1])
    cols = [col.unbind(-1) for col in rotation.unbind(-1)]  # cols[j][i] = rotation[i, j]

    def local(x):  # rotation^T (x - center), one (...) tensor per axis
        x = (x - center).unbind(-1)
        return torch.stack([(x[0] * col[0] + x[1] * col[1] + x[2] * col[2]).expand(shape)
                            for col in cols])

    a, b = local(a0), local(a1)  # (3, ...)
    d = b - a
    h = half_extents.expand(shape + (3,)).movedim(-1, 0)
    with torch.no_grad():
        t_out, t_in = _box_parameters(a, d, h)

    def outside(x):
        q = (x.abs() - h).clamp_min(0.0)
        return (q * q).sum(0).clamp_min(torch.finfo(q.dtype).tiny).sqrt()

    nearest = torch.minimum(outside(a + t_out * d), torch.minimum(outside(a), outside(b)))
    depth = ((a + t_in * d).abs() - h).amax(0).clamp_max(0.0)
    return nearest + depth - radius_a


def capsule_cylinder(a0: torch.Tensor, a1: torch.Tensor, radius_a: torch.Tensor,
                     center: torch.Tensor, rotation: torch.Tensor, radius: torch.Tensor,
                     half_height: torch.Tensor) -> torch.Tensor:
    """Signed distance ``(...)`` of the capsule ``a0``-``a1`` ``(..., 3)``, radius ``(...)``,
    and the cylinder at ``center`` ``(..., 3)`` about the third column of ``rotation``
    ``(..., 3, 3)``, with ``radius`` and ``half_height`` ``(...)``."""
    r, h = radius[..., None], half_height[..., None]
    return _segment_minimum(lambda x: cylinder_sdf(x, r, h), to_local(a0, center, rotation),
                            to_local(a1, center, rotation)) - radius_a
