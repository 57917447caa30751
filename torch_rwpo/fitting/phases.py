"""The phase of every step of a demonstration: from its timestamps, its arc length, or an
alignment of demonstrations of different speeds.

:meth:`ProMP.fit <torch_rwpo.promp.ProMP.fit>` puts step t of a demonstration of T steps at
phase ``t / (T - 1)``: right for demonstrations sampled evenly over the same motion. Where
the sampling is uneven (timestamps), or the same path is demonstrated at different speeds,
the steps that belong together sit at different phases and the fitted distribution blurs
them. Each function here returns ``(T_i,)`` phases per demonstration, non-decreasing from 0
to 1, for ``ProMP.fit(demos, phases=...)``.

- :func:`phases_from_times`: ``(t - t_0) / (t_end - t_0)``;
- :func:`phases_from_arc_length`: the fraction of the path's length travelled (a path
  demonstrated at any speed profile gets the same phases; a pause keeps its phase);
- :func:`aligned_phases`: dynamic time warping of each demonstration to a reference, each
  step given the mean phase of the reference steps it is matched to.
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["phases_from_times", "phases_from_arc_length", "aligned_phases", "dtw_path"]


def _demos(demos, name: str = "demos") -> list[torch.Tensor]:
    if isinstance(demos, torch.Tensor):
        demos = list(demos.unbind(0)) if demos.ndim == 3 else [demos]
    out = []
    for i, y in enumerate(demos):
        y = torch.as_tensor(y)
        if y.ndim != 2 or y.shape[0] < 2 or not y.is_floating_point():
            raise ValueError(f"{name}[{i}] must be a float (T, D) tensor with T >= 2, got "
                             f"{tuple(y.shape)} {y.dtype}")
        if not bool(torch.isfinite(y).all()):
            raise ValueError(f"{name}[{i}] holds NaN or Inf")
        out.append(y)
    if not out:
        raise ValueError(f"{name} must hold at least one demonstration")
    return out


def phases_from_times(times) -> list[torch.Tensor]:
    """``(t - t_0) / (t_end - t_0)`` per demonstration.

    Parameters
    ----------
    times : list of torch.Tensor
        ``(T_i,)`` strictly increasing times per demonstration (e.g.
        :attr:`Demonstrations.times <torch_rwpo.data.demonstrations.Demonstrations.times>`).

    Returns
    -------
    list of torch.Tensor
        ``(T_i,)`` float64 phases in [0, 1].
    """
    if times is None or isinstance(times, torch.Tensor):
        raise TypeError("times must be a list of (T_i,) tensors (a dataset without times "
                        "has times=None: use phases_from_arc_length or aligned_phases)")
    out = []
    for i, t in enumerate(times):
        t = torch.as_tensor(t, dtype=torch.float64).reshape(-1)
        if t.shape[0] < 2 or not bool(torch.isfinite(t).all()) or bool((t.diff() <= 0).any()):
            raise ValueError(f"times[{i}] must be finite and strictly increasing with at least "
                             f"2 steps")
        out.append((t - t[0]) / (t[-1] - t[0]))
    return out


def phases_from_arc_length(demos, *, map=None) -> list[torch.Tensor]:
    """The fraction of each demonstration's path length travelled at every step.

    Parameters
    ----------
    demos : list of torch.Tensor
        ``(T_i, D)`` demonstrations.
    map : callable, optional
        Measured on ``map(demo)`` ``(T_i, P)`` instead (e.g. ``Kinematics.position`` for the
        end effector's path of joint-space demonstrations).

    Returns
    -------
    list of torch.Tensor
        ``(T_i,)`` float64 phases, non-decreasing from 0 to 1. A demonstration that does
        not move gets even phases.
    """
    out = []
    for y in _demos(demos):
        path = (y if map is None else map(y)).double()
        step = torch.linalg.vector_norm(path.diff(dim=0), dim=-1)
        length = torch.cat([step.new_zeros(1), step.cumsum(0)])
        total = float(length[-1])
        n = y.shape[0]
        out.append(length / total if total > 0 else torch.linspace(0, 1, n,
                                                                   dtype=torch.float64))
    return out


def dtw_path(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The dynamic-time-warping alignment of ``a`` ``(n, D)`` to ``b`` ``(m, D)``: ``(L, 2)``
    index pairs from (0, 0) to (n - 1, m - 1), each step advancing one or both, that
    minimise the summed Euclidean distances of the pairs. Computed anti-diagonal by
    anti-diagonal (vectorised), ties broken towards the diagonal."""
    n, m = a.shape[0], b.shape[0]
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for k in range(2, n + m + 1):  # cells (i, j) with i + j = k, 1-based
        i = np.arange(max(1, k - m), min(n, k - 1) + 1)
        j = k - i
        best = np.minimum(acc[i - 1, j - 1], np.minimum(acc[i - 1, j], acc[i, j - 1]))
        acc[i, j] = cost[i - 1, j - 1] + best
    i, j, path = n, m, []
    while (i, j) != (1, 1):
        path.append((i - 1, j - 1))
        moves = ((i - 1, j - 1), (i - 1, j), (i, j - 1))
        i, j = min(moves, key=lambda c: (acc[c], c != moves[0]))
    path.append((0, 0))
    return np.array(path[::-1])


def aligned_phases(demos, *, reference: int | None = None, map=None) -> list[torch.Tensor]:
    """Phases that put the steps of demonstrations of different speeds where they belong.

    Each demonstration is aligned to a reference by dynamic time warping
    (:func:`dtw_path`; on ``map(demo)`` where given, each dimension standardised over all
    demonstrations so that no unit dominates), and each of its steps gets the mean of the
    even phases ``r / (T_ref - 1)`` of the reference steps matched to it.

    Parameters
    ----------
    demos : list of torch.Tensor
        ``(T_i, D)`` demonstrations.
    reference : int, optional
        The index of the reference demonstration; by default the medoid (the one with the
        smallest summed alignment cost to the others).
    map : callable, optional
        Aligned on ``map(demo)`` instead (e.g. end-effector positions).

    Returns
    -------
    list of torch.Tensor
        ``(T_i,)`` float64 phases, non-decreasing from 0 to 1 (the reference's own are
        even).
    """
    ys = _demos(demos)
    feats = [(y if map is None else map(y)).detach().double().cpu().numpy() for y in ys]
    stacked = np.concatenate(feats)
    scale = stacked.std(0)
    feats = [(f - stacked.mean(0)) / np.where(scale > 0, scale, 1.0) for f in feats]
    if reference is None:
        if len(ys) <= 2:
            reference = int(np.argmax([f.shape[0] for f in feats]))
        else:
            totals = [sum(_cost(f, g) for g in feats) for f in feats]
            reference = int(np.argmin(totals))
    if isinstance(reference, bool) or not isinstance(reference, int) or \
            not 0 <= reference < len(ys):
        raise ValueError(f"reference must be a demonstration's index in [0, {len(ys)}), got "
                         f"{reference!r}")
    ref = feats[reference]
    grid = np.linspace(0.0, 1.0, ref.shape[0])
    out = []
    for f in feats:
        path = dtw_path(f, ref)
        total = np.zeros(f.shape[0])
        count = np.zeros(f.shape[0])
        np.add.at(total, path[:, 0], grid[path[:, 1]])
        np.add.at(count, path[:, 0], 1.0)
        z = np.maximum.accumulate(total / count)  # non-decreasing (it is, to round-off)
        out.append(torch.from_numpy(np.clip(z, 0.0, 1.0)))
    return out


def _cost(a: np.ndarray, b: np.ndarray) -> float:
    """The summed distance along the alignment of ``a`` to ``b``, per step of the path."""
    path = dtw_path(a, b)
    return float(np.linalg.norm(a[path[:, 0]] - b[path[:, 1]], axis=-1).mean())
