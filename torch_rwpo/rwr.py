"""Reward-weighted regression (RWR) updates of a diagonal Gaussian, in the log domain.

These kernels run on every RWPO step. They check shapes, dtypes and the scalar
hyperparameters, all without reading a tensor's values; NaN/Inf inputs are not checked (a
check would cost a device synchronisation per step) and give NaN weights and moments,
which :class:`~torch_rwpo.rwpo.RWPO` detects once per iteration and reports.
"""

from __future__ import annotations

import warnings

import torch

from torch_rwpo._checks import check_positive
from torch_rwpo.numerics import flush_tiny, ordered_sum

__all__ = ["reward_weights", "weighted_moments", "rwr_update", "unchecked_rwr_update",
           "TEMPERATURES", "VARIANCE_UPDATES"]


#: How the inverse temperature beta applies to the costs (:func:`reward_weights`).
TEMPERATURES = ("relative", "absolute")


def reward_weights(costs: torch.Tensor, beta: float, dim: int = 0, *,
                   temperature: str = "absolute", ordered: bool = False) -> torch.Tensor:
    """Normalised rewards ``exp(-beta c_s) / sum_j exp(-beta c_j)`` along ``dim``.

    The softmax of ``-beta * costs``: the thesis' normalised weights (eq. 2.6), computed
    in the log domain so that they never underflow to 0/0, even for beta = 1e4 in float32.
    With ``temperature="relative"`` the costs are first divided by their standard deviation
    along ``dim``: beta is then dimensionless (a selection pressure), and the weights are
    the same whatever the units of the costs (all equal costs give equal weights).
    With ``ordered`` the sums along ``dim`` take :func:`~torch_rwpo.numerics.ordered_sum`'s
    order: a task's weights are then the same bits whatever the tasks beside it in a batch
    (torch's softmax and variance, the default, round by the layout).

    Parameters
    ----------
    costs : torch.Tensor
        ``(S, *batch)`` costs, finite (a ``RuntimeWarning`` says how many are NaN/Inf: a
        NaN cost makes its weights NaN), at least one along ``dim``. Any finite costs work,
        up to ``finfo.max``: the relative temperature measures their spread on the costs
        shifted by their minimum and divided by their maximum, so that it cannot overflow.
        Integer costs become the default dtype.
    beta : float
        Inverse temperature > 0, finite: in 1 / cost units when ``temperature`` is
        ``"absolute"``, dimensionless when it is ``"relative"``.
    temperature : {"absolute", "relative"}
    ordered : bool
        Sums in an order independent of the batch (slower).

    Returns
    -------
    torch.Tensor
        Weights of the same shape, non-negative, summing to 1 along ``dim``; weights below
        ``sqrt(finfo.tiny)`` are flushed to 0 (:func:`~torch_rwpo.numerics.flush_tiny`),
        so that the weighted sums never run into slow denormal arithmetic.
    """
    if not isinstance(costs, torch.Tensor):
        raise TypeError(f"costs must be a tensor (S, *batch), got {type(costs).__name__}")
    if costs.dtype.is_complex or costs.dtype == torch.bool:
        raise TypeError(f"costs must be a real tensor, got dtype {costs.dtype}")
    ndim = max(costs.ndim, 1)
    if isinstance(dim, bool) or not isinstance(dim, int) or not -ndim <= dim < ndim:
        raise ValueError(f"dim must be an int in [-{ndim}, {ndim}) for costs of shape "
                         f"{tuple(costs.shape)}, got {dim!r}")
    if costs.ndim and costs.shape[dim] == 0:
        raise ValueError(f"costs must hold at least one sample along dim {dim}, got shape "
                         f"{tuple(costs.shape)}")
    if temperature not in TEMPERATURES:
        raise ValueError(f"temperature must be one of {TEMPERATURES}, got {temperature!r}")
    beta = check_positive(beta, "beta")
    if costs.is_floating_point() and not bool(torch.isfinite(costs).all()):
        bad = int((~torch.isfinite(costs)).sum())
        warnings.warn(f"costs hold {bad} NaN/Inf entries (of {costs.numel()}, "
                      f"{costs.dtype}): their weights are NaN or 0; give finite costs (a "
                      f"cost that overflows {costs.dtype} needs rescaling or float64)",
                      RuntimeWarning, stacklevel=2)
    return _reward_weights(costs, beta, dim, temperature == "relative", ordered=bool(ordered))


def _reward_weights(costs: torch.Tensor, beta: float, dim: int = 0,
                    relative: bool = False, *, ordered: bool = False) -> torch.Tensor:
    """The kernel of :func:`reward_weights`, without checks. With ``ordered`` its sums
    along ``dim`` are :func:`~torch_rwpo.numerics.ordered_sum`'s: a task's weights do not
    depend on the tasks beside it in a batch."""
    if not costs.is_floating_point():
        costs = costs.to(torch.get_default_dtype())
    # shifted by the best cost: -beta * c alone overflows to -inf for every sample when
    # the costs are huge, and the softmax of all -inf is NaN
    n = costs.shape[dim] if costs.ndim else 1
    if relative and n > 1:
        # -beta c / std(c) = -beta u / std(u) for u = (c - min c) / (max c - min c) in
        # [0, 1]: the variance of the costs themselves overflows for a spread beyond
        # sqrt(finfo.max) (1.8e19 in float32) and made every weight equal; that of u never
        # does (nor does it underflow for a tiny spread). A spread of 0 (equal costs) gives
        # u = 0 and equal weights.
        tiny = torch.finfo(costs.dtype).tiny
        lo, hi = torch.aminmax(costs, dim=dim, keepdim=True)
        u = (costs - lo).div_((hi - lo).clamp_min_(tiny))
        if ordered:
            centred = u - ordered_sum(u, dim) / n
            var = ordered_sum(centred.square(), dim) / (n - 1)  # unbiased, as torch.var
        else:
            var = torch.var_mean(u, dim, keepdim=True)[0]
        factor = var.clamp_min_(tiny).rsqrt_().mul_(-beta)
        return flush_tiny(_softmax(u.mul_(factor), dim, ordered))
    shifted = costs - costs.amin(dim, keepdim=True)
    return flush_tiny(_softmax(shifted.mul_(-beta), dim, ordered))


def _softmax(x: torch.Tensor, dim: int, ordered: bool) -> torch.Tensor:
    """``softmax(x, dim)``; with ``ordered`` its sum is
    :func:`~torch_rwpo.numerics.ordered_sum`'s (torch's softmax rounds by the layout)."""
    if not ordered:
        return torch.softmax(x, dim=dim)
    e = (x - x.amax(dim, keepdim=True)).exp_() if x.ndim else torch.ones_like(x)
    return e / ordered_sum(e, dim)


def weighted_moments(samples: torch.Tensor, weights: torch.Tensor,
                     centre: torch.Tensor | None = None, *, ordered: bool = False):
    """Weighted mean and per-coordinate second moment over the sample dim 0.

    With ``ordered`` the sums over the samples take
    :func:`~torch_rwpo.numerics.ordered_sum`'s order: the same bits for a task alone and in
    any batch, which torch's matrix-vector products (unbatched) and ``sum(0)`` (batched),
    the default, do not give.

    Parameters
    ----------
    samples : torch.Tensor
        ``(S, *batch, N)``, floating, S >= 1.
    weights : torch.Tensor
        ``(S, *batch)``, summing to 1 over dim 0; cast to ``samples``' dtype.
    centre : torch.Tensor, optional
        ``(*batch, N)``: the second moment is taken around it, ``sum_s w_s (x_s - centre)^2``
        (RWR around the mean the samples were drawn from, as the RWPO authors' code does).
        By default around the weighted mean itself (the weighted variance).
    ordered : bool
        Sums in an order independent of the batch (slower).

    Returns
    -------
    mean, var : torch.Tensor
        ``(*batch, N)`` each.
    """
    _check_samples(samples, weights, "weights")
    if centre is not None and (not isinstance(centre, torch.Tensor)
                               or centre.shape != samples.shape[1:]):
        got = tuple(centre.shape) if isinstance(centre, torch.Tensor) else type(centre).__name__
        raise ValueError(f"centre must have shape (*batch, N) = {tuple(samples.shape[1:])} "
                         f"like samples (S, *batch, N) = {tuple(samples.shape)}, got {got}")
    return _weighted_moments(samples, weights, centre, ordered=bool(ordered))


def _weighted_moments(samples: torch.Tensor, weights: torch.Tensor,
                      centre: torch.Tensor | None = None, *, ordered: bool = False):
    """The kernel of :func:`weighted_moments`, without checks."""
    if weights.dtype != samples.dtype:
        weights = weights.to(samples.dtype)
    if ordered:  # the same bits for a task alone and in a batch
        w = weights.unsqueeze(-1)
        mean = ordered_sum(samples, 0, weights=w)[0]
        spread = (samples - (mean if centre is None else centre)).square_()
        return mean, ordered_sum(spread, 0, weights=w)[0]
    if samples.ndim == 2:  # unbatched: two matrix-vector products
        mean = weights @ samples
        return mean, weights @ (samples - (mean if centre is None else centre)).square_()
    w = weights.unsqueeze(-1)
    mean = (w * samples).sum(0)
    return mean, (w * (samples - (mean if centre is None else centre)).square_()).sum(0)


#: Where the RWR variance update centres the samples (:func:`rwr_update`).
VARIANCE_UPDATES = ("sampling_mean", "weighted_mean")


def rwr_update(mean: torch.Tensor, var: torch.Tensor, samples: torch.Tensor,
               costs: torch.Tensor, relevance: torch.Tensor, *, beta: float,
               var_floor: float, variance_update: str = "sampling_mean",
               temperature: str = "absolute", ordered: bool = False):
    """One relevance-weighted RWR update of ``N(mean, diag(var))``.

    The samples were drawn from ``N(mean, diag(var * relevance))``. The mean becomes the
    reward-weighted mean of the samples (coordinates with relevance 0 were not perturbed,
    so they keep their mean), and ``var <- (1 - f) var + f v``: irrelevant parameters keep
    their variance. ``var`` never drops below ``var_floor``. ``v`` is the reward-weighted
    second moment of the samples around

    - ``"sampling_mean"`` (default): the mean they were drawn from, ``sum_s w_s (x_s -
      mean)^2``, as both of the RWPO authors' implementations compute it (the MATLAB
      ``main.m`` and ``rwpo.py`` of avoid_moving_walls). While the mean travels, ``v``
      includes the squared step, so exploration lasts until the mean has arrived;
    - ``"weighted_mean"``: the new, reward-weighted mean (the weighted variance). It is
      smaller by the squared step and collapses the variance before the mean has
      travelled far: the optimiser stops short of distant via points.

    Parameters
    ----------
    mean : torch.Tensor
        ``(*batch, N)`` mean the samples were drawn from.
    var : torch.Tensor
        ``(*batch, N)`` variances before the update (>= 0; not checked).
    samples : torch.Tensor
        ``(S, *batch, N)``.
    costs : torch.Tensor
        ``(S, *batch)``, any real dtype (the weights are cast to ``samples``').
    relevance : torch.Tensor
        ``(*batch, N)`` or ``(N,)`` in [0, 1] (the range is not checked).
    beta : float
        Inverse temperature > 0 of the rewards :func:`reward_weights`.
    var_floor : float or torch.Tensor
        Lower bound of the variances, >= 0 (a tensor broadcasting with ``var``, e.g. one
        per batched task, is not checked).
    variance_update : {"sampling_mean", "weighted_mean"}
        Where ``v`` is centred.
    temperature : {"absolute", "relative"}
        Of the rewards, :func:`reward_weights`.
    ordered : bool
        Sums over the samples in an order independent of the batch
        (:func:`~torch_rwpo.numerics.ordered_sum`; slower): a task's update is the same
        bits alone and in any batch.

    Returns
    -------
    mean, var : torch.Tensor
        Updated ``(*batch, N)``.
    """
    try:  # the common case in one expression; the messages only when it fails
        ok = (samples.is_floating_point() and samples.ndim >= 2 and samples.shape[0] >= 1
              and costs.shape == samples.shape[:-1] and var.shape == samples.shape[1:]
              and mean.shape == var.shape
              and (relevance.shape == var.shape or relevance.shape == var.shape[-1:])
              and mean.dtype == var.dtype == relevance.dtype == samples.dtype
              and costs.dtype != torch.bool and not costs.dtype.is_complex)
    except AttributeError:
        ok = False
    if not ok:
        _explain_update(mean, var, samples, costs, relevance)
    if variance_update not in VARIANCE_UPDATES:
        raise ValueError(f"variance_update must be one of {VARIANCE_UPDATES}, got "
                         f"{variance_update!r}")
    if temperature not in TEMPERATURES:
        raise ValueError(f"temperature must be one of {TEMPERATURES}, got {temperature!r}")
    if not isinstance(var_floor, torch.Tensor):
        var_floor = check_positive(var_floor, "var_floor", allow_zero=True)
    return unchecked_rwr_update(mean, var, samples, costs, relevance,
                                beta=check_positive(beta, "beta"), var_floor=var_floor,
                                variance_update=variance_update, temperature=temperature,
                                ordered=bool(ordered))


def unchecked_rwr_update(mean: torch.Tensor, var: torch.Tensor, samples: torch.Tensor,
                         costs: torch.Tensor, relevance: torch.Tensor, *, beta: float,
                         var_floor, variance_update: str = "sampling_mean",
                         temperature: str = "absolute", ordered: bool = False):
    """:func:`rwr_update` without its checks, for hot loops whose shapes were checked once
    (RWPO checks them when it is built); ``var_floor`` may be a tensor broadcasting with
    ``var``."""
    centre = mean if variance_update == "sampling_mean" else None
    weights = _reward_weights(costs, beta, 0, temperature == "relative", ordered=ordered)
    new_mean, second_moment = _weighted_moments(samples, weights, centre, ordered=ordered)
    new_var = torch.lerp(var, second_moment, relevance)  # (1 - f) var + f v
    return new_mean, new_var.clamp_min_(var_floor)


def _check_samples(samples, other, name: str) -> None:
    """Samples ``(S, *batch, N)`` floating with S >= 1, and ``other`` ``(S, *batch)``."""
    if not isinstance(samples, torch.Tensor) or not samples.is_floating_point():
        what = samples.dtype if isinstance(samples, torch.Tensor) else type(samples).__name__
        raise TypeError(f"samples must be a floating tensor (S, *batch, N), got {what}")
    if samples.ndim < 2 or samples.shape[0] < 1:
        raise ValueError(f"samples must have shape (S, *batch, N) with S >= 1, got "
                         f"{tuple(samples.shape)}")
    if not isinstance(other, torch.Tensor):
        raise TypeError(f"{name} must be a tensor (S, *batch), got {type(other).__name__}")
    if other.dtype == torch.bool or other.dtype.is_complex:
        raise TypeError(f"{name} must be a real tensor, got dtype {other.dtype}")
    if other.shape != samples.shape[:-1]:
        raise ValueError(f"{name} must have shape (S, *batch) = {tuple(samples.shape[:-1])} "
                         f"like samples (S, *batch, N) = {tuple(samples.shape)}, got "
                         f"{tuple(other.shape)}")


def _explain_update(mean, var, samples, costs, relevance) -> None:
    """Raise the error that says which argument of :func:`rwr_update` is wrong."""
    _check_samples(samples, costs, "costs")
    for tensor, name in ((mean, "mean"), (var, "var"), (relevance, "relevance")):
        if not isinstance(tensor, torch.Tensor):
            raise TypeError(f"{name} must be a tensor, got {type(tensor).__name__}")
        if tensor.dtype != samples.dtype:
            raise TypeError(f"{name} must have the floating dtype of samples "
                            f"({samples.dtype}), got {tensor.dtype}")
    for tensor, name in ((mean, "mean"), (var, "var")):
        if tensor.shape != samples.shape[1:]:
            raise ValueError(f"{name} must have shape (*batch, N) = {tuple(samples.shape[1:])}"
                             f" like samples (S, *batch, N) = {tuple(samples.shape)}, got "
                             f"{tuple(tensor.shape)}")
    raise ValueError(f"relevance must have shape (*batch, N) = {tuple(var.shape)} or "
                     f"(N,) = {tuple(var.shape[-1:])}, got {tuple(relevance.shape)}")
