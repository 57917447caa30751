"""Via points without a phase, in the order the user gives them along the path.

A via point without a phase is measured where the trajectory passes closest to it (thesis
eq. 2.6). Alone, that minimum can settle anywhere: next to a via point at phase 0 whose
target lies elsewhere, both then pull the same few weights and neither is reached. RWPO
therefore reads a list of via points as a route: the via points without a phase keep the
order the user gives them, each at least ``gap`` (a phase) after the one before it and
before the next, and a via point with a phase bounds the phase-free ones listed between
it and its phased neighbour.

- :func:`phase_windows`: the phase window of each phase-free via point, from the phased
  via points around it in the list.
- :func:`ordered_steps`: the exact ordered assignment of phase-free via points to steps of
  a trajectory (dynamic programming over the steps, batched): the steps ``t_1 < t_2 < ...``
  at least ``gap`` apart, each inside its window, that minimise the sum of the via points'
  distances (each divided by a scale, so that via points of different units count alike).
- :func:`outside`: an additive mask that restricts a minimum over the steps to a window.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

__all__ = ["default_phase_gap", "phase_windows", "ordered_steps", "outside", "window_steps"]

def default_phase_gap(n_basis: int, n_via_points: int) -> float:
    """The default phase gap between consecutive via points along the path: two spacings of
    the ``n_basis`` basis functions (via points closer than that pull the same weights, and
    RWPO cannot meet both), at most ``1 / (2 (M - 1))`` for ``M = n_via_points``, so
    that the gaps of every via point fit into the path twice over."""
    spacing = 1.0 / (n_basis - 1) if n_basis > 1 else 0.5
    return min(2.0 * spacing, 0.5 / max(n_via_points - 1, 1), 0.45)


def phase_windows(phases: Sequence[float | None], gap: float) -> list[tuple[float, float] | None]:
    """The phase window ``(lo, hi)`` of each via point without a phase, None for the others.

    A phase-free via point lies after the nearest via point with a phase listed before it
    and before the nearest one listed after it (``gap`` from each; the path's ends bound
    it where there is none), and the phase-free via points between two phased ones need
    ``gap`` between each other too, so the window leaves room for them. Phased via points
    that the list does not give in increasing phase do not bound their neighbours (the
    list is then not a route): those windows fall back to the whole path, less the gaps
    to the other phase-free via points.

    Parameters
    ----------
    phases : sequence of float or None
        The via points' phases in the order of the route, None for a via point without.
    gap : float
        The phase gap in [0, 1).

    Returns
    -------
    list
        One entry per via point. A window may be empty (``lo > hi``) when the gaps leave
        no room: :func:`window_steps` then narrows it to one step.
    """
    phases = list(phases)
    phased = [z for z in phases if z is not None]
    route = all(a <= b for a, b in zip(phased, phased[1:], strict=False))
    out: list[tuple[float, float] | None] = [None] * len(phases)
    for k, z in enumerate(phases):
        if z is not None:
            continue
        before, after = phases[:k], phases[k + 1:]
        # the bounding phased via points, and the phase-free ones between them and this one
        if route and any(p is not None for p in before):
            j = max(n for n, p in enumerate(before) if p is not None)
            lo, free_before = before[j], len(before) - j - 1
        else:
            lo, free_before = None, sum(p is None for p in before)
        if route and any(p is not None for p in after):
            j = min(n for n, p in enumerate(after) if p is not None)
            hi, free_after = after[j], j
        else:
            hi, free_after = None, sum(p is None for p in after)
        lo = free_before * gap if lo is None else lo + (free_before + 1) * gap
        hi = 1.0 - free_after * gap if hi is None else hi - (free_after + 1) * gap
        out[k] = (lo, hi)
    return out


def window_steps(window: tuple[float, float], n_steps: int) -> tuple[int, int]:
    """The steps ``(first, last)`` of a ``n_steps`` grid inside the phase window (both
    included); an empty window becomes the one step nearest to its middle."""
    lo, hi = window
    scale = n_steps - 1
    first = max(0, math.ceil(lo * scale - 1e-9))
    last = min(scale, math.floor(hi * scale + 1e-9))
    if first > last:
        first = last = min(scale, max(0, round(0.5 * (lo + hi) * scale)))
    return first, last


def outside(n_steps: int, first, last, like: torch.Tensor) -> torch.Tensor:
    """``(..., T)``: 0 at the steps ``first..last`` (both included), ``inf`` elsewhere, in
    ``like``'s dtype and device; ``first`` and ``last`` are ints or integer tensors
    ``(...)``. Added to values, it restricts their minimum to the window."""
    steps = torch.arange(n_steps, device=like.device)
    if isinstance(first, torch.Tensor):
        first, last = first[..., None], last[..., None]
    zero = torch.zeros((), dtype=like.dtype, device=like.device)
    return torch.where((steps >= first) & (steps <= last), zero, math.inf)


def ordered_steps(costs: torch.Tensor, first: Sequence[int], last: Sequence[int],
                  gap: int) -> torch.Tensor:
    """The ordered assignment of M via points to steps of trajectories.

    Minimises ``sum_j costs[j, ..., t_j]`` over ``first[j] <= t_j <= last[j]`` and
    ``t_j >= t_{j-1} + gap``, exactly (dynamic programming: for each via point in turn, the
    best total of the ones before it, as a running minimum over the steps).

    Parameters
    ----------
    costs : torch.Tensor
        ``(M, ..., T)`` the cost of each via point at each step (e.g. its distance divided
        by its scale), finite.
    first, last : sequence of int
        ``(M,)`` each via point's window of steps (from :func:`window_steps`).
    gap : int
        The least number of steps between consecutive via points, >= 0.

    Returns
    -------
    torch.Tensor
        ``(M, ...)`` the steps (long). Where the windows and the gap leave no ordered
        assignment, the order is relaxed: each via point then takes its best step inside
        its own window.
    """
    n_via, n_steps = costs.shape[0], costs.shape[-1]
    shape = (n_via, *(1,) * (costs.ndim - 2))  # (M, 1, ...): a window per via point
    masked = costs + outside(n_steps, torch.tensor(first, device=costs.device).reshape(shape),
                             torch.tensor(last, device=costs.device).reshape(shape), costs)
    arg_prefix = []  # per via point after the first: (..., T) where the best before ends
    best = masked[0]  # (..., T) the best total of the via points so far, ending at each step
    for j in range(1, n_via):
        # the best total of the via points before, ending at least `gap` steps earlier
        prefix, where = torch.cummin(best, -1)
        if gap:
            prefix = torch.nn.functional.pad(prefix[..., :n_steps - gap], (gap, 0),
                                             value=math.inf)
            where = torch.nn.functional.pad(where[..., :n_steps - gap], (gap, 0))
        best = masked[j] + prefix
        arg_prefix.append(where)
    # back from the last via point: its best step, then where the best total of the ones
    # before it ended (at least `gap` steps earlier)
    out = [best.argmin(-1)]
    for j in range(n_via - 1, 0, -1):
        out.append(torch.gather(arg_prefix[j - 1], -1, out[-1][..., None])[..., 0])
    assigned = torch.stack(out[::-1])
    feasible = torch.isfinite(best.amin(-1))  # (...): False where no order fits
    return torch.where(feasible, assigned, masked.argmin(-1))
