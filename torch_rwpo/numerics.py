"""Numerical helpers shared by the kernels: denormal flushing and short vector norms."""

from __future__ import annotations

import math

import torch

__all__ = ["flush_tiny", "safe_norm", "squared_norm"]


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


def squared_norm(x: torch.Tensor, keepdim: bool = False, *, dim: int = -1) -> torch.Tensor:
    """``sum(x * x)`` over ``dim``, the last by default: ``(..., P) -> (...)``.

    An elementwise product and a sum, for the few coordinates (P = 3 or 4) of positions
    and quaternions, also on the strided (DoF-major) views that trajectories are
    (``torch.linalg.vector_norm`` is slower there; docs/performance.md). ``dim=0`` sums
    the coordinate-major ``(P, ...)`` layout of the trajectories' memory, where the sum
    adds contiguous rows.
    """
    return (x * x).sum(dim, keepdim=keepdim)


def safe_norm(x: torch.Tensor, keepdim: bool = False, *, dim: int = -1) -> torch.Tensor:
    """The Euclidean norm over ``dim`` (the last by default) with a zero gradient at 0:
    ``(..., P) -> (...)``.

    :func:`squared_norm` clamped to ``finfo.tiny`` before the square root, so a zero
    vector has norm ``sqrt(tiny)`` (not 0) and gradient 0 (not NaN).
    """
    return squared_norm(x, keepdim, dim=dim).clamp_min(torch.finfo(x.dtype).tiny).sqrt()
