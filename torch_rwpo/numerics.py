"""Numerical helpers shared by the kernels: denormal flushing, short vector norms and sums
whose order of additions does not depend on the batch."""

from __future__ import annotations

import math

import torch

__all__ = ["ORDERED_BLOCK", "flush_tiny", "ordered_bmm", "ordered_matmul", "ordered_mean_std",
           "ordered_sum", "safe_norm", "squared_norm"]


def flush_tiny(values: torch.Tensor) -> torch.Tensor:
    """Zero the entries at or below ``sqrt(finfo.tiny)`` (negative ones included; NaN stays).

    Gaussian basis tails and log-domain reward weights reach denormal numbers (below
    ``finfo.tiny``), on which many CPUs compute far more slowly (docs/performance.md).
    Entries below ``sqrt(tiny)`` (1e-19 in float32, 1e-154 in float64) are far below the
    resolution of weights that sum to 1, and products of two numbers above that bound
    stay normal.
    """
    bound = math.sqrt(torch.finfo(values.dtype).tiny)
    return torch.threshold(values, bound, 0.0)  # keeps NaN


#: dtypes whose short sums :func:`squared_norm` adds slice by slice (the same bits as torch's
#: reduction, which accumulates them in their own dtype)
_ADDED_IN_SLICES = (torch.float32, torch.float64)


#: Up to this many coordinates :func:`squared_norm` adds the squares in order, one slice
#: after the other (robot joint vectors included).
SLICED_COORDINATES = 16


def squared_norm(x: torch.Tensor, keepdim: bool = False, *, dim: int = -1) -> torch.Tensor:
    """``sum(x * x)`` over ``dim``, the last by default: ``(..., P) -> (...)``.

    For the few coordinates (2 <= P <= :data:`SLICED_COORDINATES`) of float32/float64
    positions, quaternions and joint vectors the squares are added slice by slice
    (``x_0^2 + x_1^2 + ...``, in order; for P <= 4 on the CPU the result equals
    ``(x * x).sum(dim)`` bit for bit): torch's reduction over a short dim costs several times
    the additions, on the strided (DoF-major) views that trajectories are and on the
    coordinate-major ``(P, ...)`` layout of their memory (``dim=0``, where the slices are
    contiguous rows) alike (docs/performance.md); and its order of additions for P > 4
    depends on the sizes of the other dims, so an element's bits would depend on the batch
    it is in (a 7-DoF joint-space via point's distance in a batch of tasks against the task
    alone). Other dtypes and sizes take ``(x * x).sum(dim)`` (whose accumulation and result
    dtype differ for half precision and integers).
    """
    squares = x * x
    if (squares.dtype not in _ADDED_IN_SLICES or squares.ndim == 0
            or not 2 <= squares.size(dim) <= SLICED_COORDINATES):
        return squares.sum(dim, keepdim=keepdim)
    parts = squares.unbind(dim)
    out = parts[0] + parts[1]
    for part in parts[2:]:
        out += part
    return out.unsqueeze(dim) if keepdim else out


def safe_norm(x: torch.Tensor, keepdim: bool = False, *, dim: int = -1) -> torch.Tensor:
    """The Euclidean norm over ``dim`` (the last by default) with a zero gradient at 0:
    ``(..., P) -> (...)``.

    :func:`squared_norm` clamped to ``finfo.tiny`` before the square root, so a zero
    vector has norm ``sqrt(tiny)`` (not 0) and gradient 0 (not NaN).
    """
    return squared_norm(x, keepdim, dim=dim).clamp_min(torch.finfo(x.dtype).tiny).sqrt()


#: entries per block of :func:`ordered_sum`: added pairwise within, the blocks in order
ORDERED_BLOCK = 16


def ordered_sum(x: torch.Tensor, dim: int = 0, *, weights: torch.Tensor | None = None,
                start: torch.Tensor | None = None) -> torch.Tensor:
    """The sum of ``x`` (or of ``weights * x``) along ``dim`` (kept, of size 1) in an order
    fixed by the size of ``dim`` alone, whatever the other dims and the memory layout.

    The entries are taken in blocks of :data:`ORDERED_BLOCK` consecutive ones (the last
    may be shorter); each block is added pairwise (its halves, elementwise, until one is
    left; an odd entry out goes onto the first), and the blocks' sums one after the other
    (a cumulative sum; on the CPU accumulated in float64 for float32), after ``start``
    where given (a running total of earlier entries, of the shape of the result).
    ``weights`` (broadcasting with ``x``; ``dim`` counts in their broadcast shape) are
    multiplied in at the first pairwise step, ``w_i x_i + w_j x_j`` with the second
    product added by ``addcmul`` (fused where the CPU has FMA), so that the products
    are never stored whole.

    torch's reductions choose their order of additions by the memory layout (a contiguous
    dim is summed with several vector accumulators, a strided one column by column), so
    the sum of one task's samples changes in its last bits with the number of tasks in a
    batch; this order does not: the same bits for a task alone and in any batch. It costs
    a few elementwise additions over halves and a cumulative sum over one entry in
    :data:`ORDERED_BLOCK` (docs/performance.md).
    """
    if weights is not None:
        x, weights = torch.broadcast_tensors(x, weights)
    if x.ndim == 0:
        x = x if weights is None else x * weights
        return x if start is None else start + x
    dim = dim % x.ndim
    n = x.shape[dim]
    full = n - n % ORDERED_BLOCK
    sums = [] if start is None else [start]
    if full:
        shape = (full // ORDERED_BLOCK, ORDERED_BLOCK)
        blocks = x.narrow(dim, 0, full).unflatten(dim, shape)
        w = None if weights is None else weights.narrow(dim, 0, full).unflatten(dim, shape)
        sums.append(_pairwise_sum(blocks, dim + 1, w).squeeze(dim + 1))
    if n > full:
        w = None if weights is None else weights.narrow(dim, full, n - full)
        sums.append(_pairwise_sum(x.narrow(dim, full, n - full), dim, w))
    if not sums:  # an empty dim
        return (x if weights is None else x * weights).sum(dim, keepdim=True)
    total = sums[0] if len(sums) == 1 else torch.cat(sums, dim)
    if total.shape[dim] == 1:  # not a view of x
        return total.clone() if n == 1 and start is None and weights is None else total
    # a copy: a view would keep (and torch.save would store) the whole cumulative sum
    return total.cumsum(dim).narrow(dim, total.shape[dim] - 1, 1).clone()


def _pairwise_sum(x: torch.Tensor, dim: int, weights: torch.Tensor | None = None
                  ) -> torch.Tensor:
    """``x`` (or ``weights * x``, of the same shape) summed along ``dim`` (kept, of size 1)
    by halves: the first half plus the second, elementwise, until one entry is left; an
    odd entry out goes onto the first."""
    if weights is not None:  # the first step on products: w_i x_i + w_j x_j
        n = x.shape[dim]
        if n == 1:
            return x * weights
        half = n // 2
        out = x.narrow(dim, 0, half) * weights.narrow(dim, 0, half)
        out.addcmul_(x.narrow(dim, half, half), weights.narrow(dim, half, half))
        if n % 2:
            out.narrow(dim, 0, 1).addcmul_(x.narrow(dim, n - 1, 1), weights.narrow(dim, n - 1, 1))
        x = out
    while x.shape[dim] > 1:
        n = x.shape[dim]
        half = n // 2
        out = x.narrow(dim, 0, half) + x.narrow(dim, half, half)
        if n % 2:
            out.narrow(dim, 0, 1).add_(x.narrow(dim, n - 1, 1))
        x = out
    return x


def ordered_mean_std(x: torch.Tensor, dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The mean and the unbiased standard deviation of ``x`` along ``dim`` (removed), as
    ``torch.std_mean`` gives them, with the sums of :func:`ordered_sum`."""
    n = x.shape[dim]
    mean = ordered_sum(x, dim) / n
    std = (ordered_sum((x - mean).square(), dim) / (n - 1)).sqrt()
    return mean.squeeze(dim), std.squeeze(dim)


def ordered_matmul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``a @ b`` for ``a`` ``(..., J)`` and ``b`` ``(J, K)``: ``(..., K)``, each entry summed
    over J by :func:`ordered_sum`. A matrix product of few rows rounds by their number, so
    one task's row would change in its last bits with the tasks beside it; for small
    products (a task's mean trajectory, relevance functions), not the samples'."""
    return ordered_sum(a.unsqueeze(-1) * b, -2).squeeze(-2)


def ordered_bmm(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``a @ b`` for batches of small matrices, ``a`` ``(..., I, J)`` and ``b``
    ``(..., J, K)`` (batch dims broadcasting): ``(..., I, K)``, each entry summed over J
    from the first term to the last (a product, then one ``addcmul`` per term), whatever
    the batch.

    A batched matrix product picks its kernel by the number and size of the matrices, so
    one task's products rounded otherwise in a batch of 64 than alone (``(6, 21) @ (21,
    7)``); these elementwise steps take the same order for every entry. J passes over the
    ``(..., I, K)`` result: for the few matrices of short sums where that matters.
    """
    x, y = a.unsqueeze(-1), b.unsqueeze(-3)  # (..., I, J, 1) and (..., 1, J, K)
    out = x[..., 0, :] * y[..., 0, :]  # (..., I, K)
    for j in range(1, a.shape[-1]):
        out.addcmul_(x[..., j, :], y[..., j, :])
    return out
