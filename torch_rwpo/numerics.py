"""Numerical guards shared by the kernels."""

from __future__ import annotations

import math

import torch

__all__ = ["flush_tiny"]


def flush_tiny(values: torch.Tensor) -> torch.Tensor:
    """Zero the entries at or below ``sqrt(finfo.tiny)`` (negative ones included; NaN stays).

    Gaussian basis tails and log-domain reward weights reach denormal numbers (below
    ``finfo.tiny``), which make every later matmul up to 40x slower on common CPUs.
    Entries below ``sqrt(tiny)`` (1e-19 in float32, 1e-154 in float64) are far below the
    resolution of weights that sum to 1, and products of two numbers above that bound
    stay normal.
    """
    bound = math.sqrt(torch.finfo(values.dtype).tiny)
    return torch.threshold(values, bound, 0.0)  # keeps NaN
