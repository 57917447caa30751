"""A broad phase for the clearance cost of whole trajectories: bounds swept over the steps.

The clearance cost (:class:`~torch_rwpo.collision.objective.Clearance`) of a pair of a
robot capsule and an obstacle along a trajectory is a hinge below ``margin`` of its signed
distances ``d_t`` at the steps and of the bounds ``(d_t + d_{t+1} - L_t) / 2`` between
them (``L_t`` how far the capsule can move over the stretch). Given lower bounds
``s_t <= d_t``, the pair's distance at step ``t`` is needed only where (:func:`needed`)

- ``s_t < margin`` (the step's own term), or
- ``s_{t-1} + s_t < 2 margin + L_{t-1}`` or ``s_t + s_{t+1} < 2 margin + L_t`` (a
  neighbouring stretch's term);

everywhere else both terms are exactly zero, whatever ``d_t`` is, and so is their
gradient; and every stretch that can add to the cost has both its ends needed.

:func:`swept_pairs` finds the needed (obstacle, capsule, configuration) triples of a batch
of trajectories with few, large tensor operations: first one test per
(obstacle, capsule, trajectory) of the box around the capsule's bounding spheres at all
its steps against the obstacle's box, then, for the triples that pass, the bounding
spheres' distances from the obstacle's box at every step (planes: at every step of every
trajectory, exactly).

The bounds: a capsule lies inside its bounding sphere and an obstacle inside its box, so
where the sphere is apart from the box, its distance from it is at most the capsule's
distance from the obstacle; where the sphere reaches into the box it bounds nothing (the
obstacle may reach deeper into the capsule than the sphere's radius) and counts as
``-inf``. The swept test drops a triple only where the two boxes are apart by at least
``margin`` plus half the trajectory's largest motion of the capsule: then every step's
bound is at least that, and neither condition above holds anywhere.
"""

from __future__ import annotations

import torch

__all__ = ["needed", "swept_pairs"]


def needed(s: torch.Tensor, motion: torch.Tensor, margin: float) -> torch.Tensor:
    """Where a pair's exact distance can add to the clearance cost: ``(..., T)`` bool.

    Parameters
    ----------
    s : torch.Tensor
        ``(..., T)`` lower bounds of the pair's signed distances at the steps (``-inf``:
        none).
    motion : torch.Tensor
        ``(..., T - 1)`` bounds ``L_t`` of the motion over each stretch (both capsules'
        summed for a self pair).
    margin : float
        The hinge's margin.
    """
    need = s < margin
    stretch = s[..., :-1] + s[..., 1:] < 2 * margin + motion  # (..., T - 1)
    need[..., :-1] |= stretch
    need[..., 1:] |= stretch
    return need


def _box_gap(x: torch.Tensor, half: torch.Tensor) -> torch.Tensor:
    """The distance ``(...)`` of points ``x`` ``(3, ...)`` from the boxes ``|x_i| <= half_i``
    (``(3, ...)``), 0 inside; ``x`` is overwritten (in place: no allocations of its
    size)."""
    q = x.abs_().sub_(half).clamp_min_(0.0).square_()
    return q[0].add_(q[1]).add_(q[2]).sqrt_()


def swept_pairs(center: torch.Tensor, radius: torch.Tensor, motion: torch.Tensor,
                margin: float, *, box_center: torch.Tensor, box_half: torch.Tensor,
                plane_normal: torch.Tensor, plane_offset: torch.Tensor,
                allowed: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The (obstacle, capsule, configuration) triples of trajectories whose exact distance
    can add to the clearance cost (:func:`needed`, with the bounding spheres' distances as
    the lower bounds).

    Parameters
    ----------
    center : torch.Tensor
        ``(3, P, B, T)`` the centres of the capsules' bounding spheres, coordinate-major,
        for ``B`` trajectories of ``T`` steps.
    radius : torch.Tensor
        ``(P,)`` the spheres' radii.
    motion : torch.Tensor
        ``(P, B, T - 1)`` how far each capsule can move over each stretch.
    margin : float
        The cost's margin.
    box_center, box_half : torch.Tensor
        ``(3, L)`` the axis-aligned boxes around the obstacles that are not planes.
    plane_normal, plane_offset : torch.Tensor
        ``(planes, 3)``, ``(planes,)``: the half spaces ``normal . x <= offset``; the
        obstacles are numbered planes first, then the boxes' obstacles.
    allowed : torch.Tensor
        ``(planes + L, P)`` bool: the (obstacle, capsule) pairs checked at all.

    Returns
    -------
    obstacle, capsule, configuration : torch.Tensor
        ``(n,)`` each (``configuration = b T + t``), in ascending order of
        ``(obstacle, capsule, configuration)``. Not differentiable.
    """
    _, P, B, T = center.shape
    planes = plane_normal.shape[0]
    with torch.no_grad():
        found = []
        if planes:  # the spheres' exact distances at every step
            s = ((plane_normal @ center.reshape(3, -1)).reshape(planes, P, B, T)
                 - plane_offset[:, None, None, None] - radius[:, None, None])
            need = needed(s, motion, margin) & allowed[:planes, :, None, None]
            o, p, b, t = need.nonzero().unbind(1)
            found.append((o, p, b * T + t))
        if box_center.shape[1]:
            # one test per (obstacle, capsule, trajectory): the box around its spheres
            # at every step; no step of it is needed where the gap is at least the
            # margin plus half the largest motion (both conditions of needed fail)
            # (the two boxes' distance: of the centre from the sum of the boxes)
            lo, hi = center.amin(-1), center.amax(-1)  # (3, P, B)
            gap = _box_gap((lo + hi)[:, None] / 2 - box_center[:, :, None, None],
                           ((hi - lo) / 2 + radius[:, None])[:, None]
                           + box_half[:, :, None, None])  # (L, P, B)
            largest = motion.amax(-1) if T > 1 else motion.new_zeros(P, B)
            near = ((gap < margin + largest / 2) | (gap == 0)) & allowed[planes:, :, None]
            box, p, b = near.nonzero().unbind(1)
            pb = p * B + b
            c = center.reshape(3, P * B, T).index_select(1, pb)  # (3, k, T)
            s = _box_gap(c.sub_(box_center.index_select(1, box)[..., None]),
                         box_half.index_select(1, box)[..., None]).sub_(radius[p, None])
            # a sphere that reaches into the box bounds nothing: the obstacle inside the
            # box can be deeper in the capsule than the sphere's radius
            s.masked_fill_(s < 0, -torch.inf)
            k, t = needed(s, motion.reshape(P * B, T - 1).index_select(0, pb),
                          margin).nonzero().unbind(1)
            found.append((box.index_select(0, k) + planes, p.index_select(0, k),
                          b.index_select(0, k) * T + t))
        if not found:
            empty = center.new_zeros(0, dtype=torch.long)
            return empty, empty, empty
        # the planes come first in the obstacles' numbering: the order holds
        return tuple(torch.cat(parts) for parts in zip(*found, strict=True))
