"""Reward-weighted regression (RWR) updates of a diagonal Gaussian, in the log domain."""

from __future__ import annotations

import torch

from torch_rwpo.numerics import flush_tiny

__all__ = ["reward_weights", "weighted_moments", "rwr_update"]


def reward_weights(costs: torch.Tensor, beta: float, dim: int = 0) -> torch.Tensor:
    """Normalised rewards ``exp(-beta c_s) / sum_j exp(-beta c_j)`` along ``dim``.

    The softmax of ``-beta * costs``: the thesis' normalised weights (eq. 2.6), computed
    in the log domain so that they never underflow to 0/0, even for beta = 1e4 in float32.

    Parameters
    ----------
    costs : torch.Tensor
        ``(S, *batch)`` costs, finite.
    beta : float
        Inverse temperature > 0.

    Returns
    -------
    torch.Tensor
        Weights of the same shape, non-negative, summing to 1 along ``dim``; weights below
        ``sqrt(finfo.tiny)`` are flushed to 0 (:func:`~torch_rwpo.numerics.flush_tiny`),
        so that the weighted sums never run into slow denormal arithmetic.
    """
    # shifted by the best cost: -beta * c alone overflows to -inf for every sample when
    # the costs are huge, and the softmax of all -inf is NaN
    shifted = costs - costs.amin(dim, keepdim=True)
    return flush_tiny(torch.softmax(-beta * shifted, dim=dim))


def weighted_moments(samples: torch.Tensor, weights: torch.Tensor):
    """Weighted mean and per-coordinate variance over the sample dim 0.

    Parameters
    ----------
    samples : torch.Tensor
        ``(S, *batch, N)``.
    weights : torch.Tensor
        ``(S, *batch)``, summing to 1 over dim 0.

    Returns
    -------
    mean, var : torch.Tensor
        ``(*batch, N)`` each.
    """
    if samples.ndim == 2:  # unbatched: two matrix-vector products
        mean = weights @ samples
        return mean, weights @ (samples - mean).square()
    w = weights.unsqueeze(-1)
    mean = (w * samples).sum(0)
    return mean, (w * (samples - mean).square()).sum(0)


def rwr_update(var: torch.Tensor, samples: torch.Tensor,
               costs: torch.Tensor, relevance: torch.Tensor, *, beta: float,
               var_floor: float):
    """One relevance-weighted RWR update of ``N(mean, diag(var))``.

    The samples were drawn from ``N(mean, diag(var * relevance))``. The mean becomes the
    reward-weighted mean of the samples (coordinates with relevance 0 were not perturbed,
    so they keep their mean), and ``var <- (1 - f) var + f var_w`` with the weighted variance
    ``var_w``: irrelevant parameters keep their variance. ``var`` never drops below
    ``var_floor``.

    Parameters
    ----------
    var : torch.Tensor
        ``(*batch, N)`` variances before the update.
    samples : torch.Tensor
        ``(S, *batch, N)``.
    costs : torch.Tensor
        ``(S, *batch)``.
    relevance : torch.Tensor
        ``(*batch, N)`` or ``(N,)`` in [0, 1].

    Returns
    -------
    mean, var : torch.Tensor
        Updated ``(*batch, N)``.
    """
    new_mean, weighted_var = weighted_moments(samples, reward_weights(costs, beta))
    new_var = torch.lerp(var, weighted_var, relevance)  # (1 - f) var + f var_w
    return new_mean, new_var.clamp_min(var_floor)
