"""A broad phase for the clearance cost: a tree of axis-aligned boxes over the obstacles.

The clearance cost is a hinge below a margin, so most robot-obstacle pairs of a call
contribute exactly nothing; :class:`BoxTree` finds the few that may not, without
evaluating every pair. Its leaves are the obstacles' axis-aligned bounding boxes; each
inner node is the box around its two children, split where the children's surface areas
weighted by their numbers of leaves are least (the surface area heuristic of ray tracing's
bounding volume hierarchies). A query sphere is tested against the root, and against a
node's children only where it comes near the node, so the work grows with the number of
query spheres near the obstacles, not with the number of obstacles. Boxes suit scenes of
tables and shelves: the legs under a table top share a flat box that every link above the
top is far from.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

__all__ = ["BoxTree"]


class BoxTree(nn.Module):
    """Axis-aligned bounding boxes of leaves (obstacles), in a binary tree.

    Parameters
    ----------
    lower, upper : sequence of (float, float, float)
        ``(L,)`` each: the leaves' boxes' corners.
    dtype, device
        Of the buffers.

    Attributes
    ----------
    n_leaves : int
        ``L``.

    Notes
    -----
    Building tries every split of every node along each axis, ``O(L^2)`` area evaluations
    per level: meant for scenes of tens to hundreds of obstacles.
    """

    def __init__(self, lower: Sequence[Sequence[float]], upper: Sequence[Sequence[float]], *,
                 dtype: torch.dtype = torch.float32, device=None):
        super().__init__()
        lo = np.asarray(lower, dtype=np.float64).reshape(-1, 3)
        hi = np.asarray(upper, dtype=np.float64).reshape(-1, 3)
        self.n_leaves = len(lo)
        nodes: list[tuple[np.ndarray, np.ndarray, list[int], list[bool]]] = []

        def area(ids: list[int]) -> float:
            e = hi[ids].max(0) - lo[ids].min(0)
            return float(e[0] * e[1] + e[1] * e[2] + e[2] * e[0])

        def build(ids: list[int]) -> tuple[int, bool]:  # (index, is a leaf)
            if len(ids) == 1:
                return ids[0], True
            centre = (lo + hi) / 2
            best = None
            for axis in range(3):
                order = sorted(ids, key=lambda i: centre[i, axis])
                for k in range(1, len(order)):
                    cost = area(order[:k]) * k + area(order[k:]) * (len(order) - k)
                    if best is None or cost < best[0]:
                        best = (cost, order[:k], order[k:])
            k = len(nodes)
            nodes.append(((lo[ids].min(0) + hi[ids].max(0)) / 2,
                          (hi[ids].max(0) - lo[ids].min(0)) / 2, [], []))
            for part in best[1:]:
                child, leaf = build(part)
                nodes[k][2].append(child)
                nodes[k][3].append(leaf)
            return k, False

        if self.n_leaves > 1:
            build(list(range(self.n_leaves)))
        kw = {"dtype": dtype, "device": device}
        # coordinate-major (3, leaves), (3, nodes)
        self.register_buffer("leaf_center", torch.tensor((lo + hi) / 2, **kw).T.contiguous())
        self.register_buffer("leaf_half", torch.tensor((hi - lo) / 2, **kw).T.contiguous())
        self.register_buffer("node_center", torch.tensor(
            np.array([n[0] for n in nodes]), **kw).reshape(-1, 3).T.contiguous())
        self.register_buffer("node_half", torch.tensor(
            np.array([n[1] for n in nodes]), **kw).reshape(-1, 3).T.contiguous())
        self.register_buffer("child", torch.tensor([n[2] for n in nodes], dtype=torch.long,
                                                   device=device).reshape(-1, 2))
        self.register_buffer("child_is_leaf", torch.tensor([n[3] for n in nodes],
                                                           device=device).reshape(-1, 2))

    def candidates(self, center: torch.Tensor, radius: torch.Tensor,
                   within: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The (leaf, query) pairs of leaf boxes and query spheres closer than ``within``.

        Parameters
        ----------
        center : torch.Tensor
            ``(3, N)`` the query spheres' centres, coordinate-major.
        radius, within : torch.Tensor
            ``(N,)`` their radii, and the gap below which a pair is wanted.

        Returns
        -------
        leaf, query : torch.Tensor
            ``(n,)`` each: the pairs of a leaf and a query sphere whose gap (the distance
            of the centre from the box less the radius) is below ``within``. A node's gap
            is at most the gaps of its leaves (its box contains theirs), so testing a
            node's children only where the node's gap is below ``within`` finds them all.
        """
        slack = within + radius
        everyone = torch.arange(center.shape[1], device=center.device)
        if self.n_leaves <= 1:
            leaf = torch.zeros_like(everyone[:len(everyone) * self.n_leaves])
            return _near(center, slack, self.leaf_center, self.leaf_half, leaf,
                         everyone[:len(leaf)])
        # the root against every query, without gathering them
        gap = _box_distance(center - self.node_center[:, :1], self.node_half[:, :1])
        query = (gap < slack).nonzero()[:, 0]
        node = torch.zeros_like(query)
        leaves, queries = [query[:0]], [query[:0]]  # (0,) each where no sphere is near
        while node.numel():
            child = self.child.index_select(0, node).flatten()  # (2 n,)
            is_leaf = self.child_is_leaf.index_select(0, node).flatten()
            query = query.repeat_interleave(2)
            at, inner = is_leaf.nonzero()[:, 0], (~is_leaf).nonzero()[:, 0]
            leaf, at = _near(center, slack, self.leaf_center, self.leaf_half,
                             child.index_select(0, at), query.index_select(0, at))
            leaves.append(leaf)
            queries.append(at)
            node, query = _near(center, slack, self.node_center, self.node_half,
                                child.index_select(0, inner), query.index_select(0, inner))
        return torch.cat(leaves), torch.cat(queries)


def _near(center: torch.Tensor, slack: torch.Tensor, box_center: torch.Tensor,
          box_half: torch.Tensor, box: torch.Tensor,
          query: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The pairs of boxes ``box`` and queries ``query`` ``(n,)`` whose gap is below
    ``within`` (the centre's distance from the box below ``slack = within + radius``);
    ``center`` ``(3, N)``, ``box_center``, ``box_half`` ``(3, boxes)``."""
    gap = _box_distance(center.index_select(1, query) - box_center.index_select(1, box),
                        box_half.index_select(1, box))
    near = (gap < slack.index_select(0, query)).nonzero()[:, 0]
    return box.index_select(0, near), query.index_select(0, near)


def _box_distance(x: torch.Tensor, half: torch.Tensor) -> torch.Tensor:
    """The distance ``(n,)`` of points ``x`` ``(3, n)`` from the boxes ``|x_i| <= half_i``
    (``(3, n)``; 0 inside)."""
    q = (x.abs() - half).clamp_min(0.0)
    q = q * q
    return (q[0] + q[1] + q[2]).sqrt()
