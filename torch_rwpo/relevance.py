"""Relevance coefficients ``f_o in [0, 1]^N`` of each weight for each objective.

RWPO asks a relevance strategy (:class:`Relevance`) for them, with one interface: given the
weight distribution ``N(mean, diag(var))`` and ``evaluate``, a function from weight vectors
``(R, *batch, N)`` to the objectives' distances ``(O, R, *batch)``, it returns relevances
``(O, *batch, N)``. The strategies:

- :class:`PCCRelevance`: the absolute Pearson correlation between weights sampled with a
  tiny isotropic variance and each objective (thesis 3.1, :func:`pcc_relevance`), rescaled
  (:func:`rescale_relevance`, thesis 3.1.2);
- :class:`SigmoidRelevance`: explicit relevance functions, clipped weighted sums of
  sigmoids over the weight index, learned by RWR (Ewerton et al. 2018, thesis 2.2.1);
- :class:`UniformRelevance`: all ones (:func:`uniform_relevance`), i.e. plain RWR;
- :class:`FixedRelevance`: a given tensor.

Write your own by subclassing :class:`Relevance`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import torch

from torch_rwpo._checks import (
    as_float,
    check_bool,
    check_callable,
    check_dtype,
    check_finite,
    check_int,
    check_ndim,
    check_positive,
)
from torch_rwpo.numerics import ORDERED_BLOCK, ordered_matmul, ordered_mean_std, ordered_sum
from torch_rwpo.rwr import reward_weights, weighted_moments
from torch_rwpo.streams import TaskGenerators, normal, task_generators

__all__ = [
    "Relevance",
    "PCCRelevance",
    "SigmoidRelevance",
    "UniformRelevance",
    "FixedRelevance",
    "pcc_relevance",
    "rescale_relevance",
    "RESCALE_MODES",
    "default_chunk",
    "sigmoid_features",
    "uniform_relevance",
    "check_relevances",
]

Evaluate = Callable[[torch.Tensor], torch.Tensor]

#: Rescaling modes of PCC relevances (thesis 3.1.2).
RESCALE_MODES = ("none", "max", "threshold")


def default_chunk(n_tasks: int, device: torch.device | str = "cpu") -> int:
    """Samples per call of ``evaluate`` in :func:`pcc_relevance` when ``chunk`` is None.

    On the CPU: 512 for one task, ``512 // n_tasks`` for a batch of ``n_tasks`` tasks, at
    least 128. A chunk's trajectories and their intermediate results then stay in the
    CPU's caches, while a call is still long enough that the fixed cost of each operation
    does not dominate (docs/performance.md measures both sides). On other devices (a GPU,
    where fewer, larger launches are what counts): 2,048, the chunk of earlier versions.
    ``n_tasks`` (an int >= 0) of 0, an empty batch, counts as 1.
    """
    check_int(n_tasks, "n_tasks", minimum=0)
    if torch.device(device).type != "cpu":
        return 2048
    return max(128, 512 // max(1, n_tasks))


class Relevance(ABC):
    """A way to find relevances: RWPO calls it once, or every ``relevance_every``
    iterations, with the current weight distribution."""

    @abstractmethod
    def __call__(self, mean: torch.Tensor, var: torch.Tensor, evaluate: Evaluate, *,
                 n_objectives: int, n_basis: int, weight_variance: torch.Tensor,
                 generator: torch.Generator | None = None) -> torch.Tensor:
        """Relevances ``(O, *batch, N)`` in [0, 1].

        Parameters
        ----------
        mean, var : torch.Tensor
            ``(*batch, N)``: the weight distribution ``N(mean, diag(var))``.
        evaluate : callable
            ``(R, *batch, N) -> (O, R, *batch)`` distances of weight vectors.
        n_objectives, n_basis : int
            O, and K of the ``N = D*K`` DoF-major weights.
        weight_variance : torch.Tensor
            ``(*batch, 1)``: the mean initial variance of the weights, the task's own
            scale (what unit-free settings are relative to).
        generator : torch.Generator or TaskGenerators, optional
            The source of the noise; a :class:`~torch_rwpo.streams.TaskGenerators` draws
            each task's from its own generator (:func:`~torch_rwpo.streams.normal`).
        """

    def check(self, n_objectives: int, mean: torch.Tensor) -> None:  # noqa: B027 - optional
        """Raise a ValueError if this strategy cannot serve ``n_objectives`` objectives of
        weights like ``mean`` ``(*batch, N)``; RWPO calls it when it is built. Accepts
        anything by default."""


def check_relevances(values, strategy, *, n_objectives: int,
                     mean: torch.Tensor) -> torch.Tensor:
    """The relevances ``values`` that ``strategy`` returned, checked: a real tensor
    ``(O, *batch, N)`` on ``mean``'s device, finite, in [0, 1]; returned in ``mean``'s dtype.

    RWPO calls it on every strategy's output, where it obtains the relevances
    (:meth:`~torch_rwpo.rwpo.RWPO.compute_relevances`), so that a strategy's mistake is
    named at its source rather than making the optimisation, a checkpoint or its resume
    fail later.

    Parameters
    ----------
    values : object
        What ``strategy(...)`` returned.
    strategy : Relevance
        The strategy (its class names it in the messages).
    n_objectives : int
        O.
    mean : torch.Tensor
        ``(*batch, N)`` the weights the relevances are for.

    Raises
    ------
    TypeError
        If ``values`` is not a real floating-point tensor.
    ValueError
        If its shape is not ``(O, *batch, N)``, it is on another device, holds NaN/Inf, or a
        value outside [0, 1]; the message names the strategy's class, the expected and the
        received shape or the first bad value and where it is (objective, weight).
    """
    name = type(strategy).__name__
    if not isinstance(values, torch.Tensor) or not values.dtype.is_floating_point:
        what = values.dtype if isinstance(values, torch.Tensor) else type(values).__name__
        raise TypeError(f"{name} must return a real floating-point tensor of relevances "
                        f"(O, *batch, N), got {what}")
    expected = (n_objectives, *mean.shape)
    if tuple(values.shape) != expected:
        raise ValueError(f"{name} returned relevances of shape {tuple(values.shape)}, expected "
                         f"(O, *batch, N) = {expected}")
    if values.device != mean.device:
        raise ValueError(f"{name} returned relevances on {values.device}, expected "
                         f"{mean.device} (the device of the weights)")
    bad = ~torch.isfinite(values)
    problem = "NaN/Inf"
    if not bool(bad.any()):
        bad = (values < 0) | (values > 1)
        problem = "outside [0, 1]"
        if not bool(bad.any()):
            return values.to(mean.dtype)
    first = [int(i) for i in bad.nonzero()[0]]
    where = f"objective {first[0]}, weight {first[-1]}"
    if len(first) > 2:
        where += f", task {tuple(first[1:-1])}"
    raise ValueError(f"{name} returned a relevance {float(values[tuple(first)]):g} at {where} "
                     f"({int(bad.sum())} of {values.numel()} values {problem}): relevances "
                     f"must be finite and lie in [0, 1]")


def pcc_relevance(mean: torch.Tensor, evaluate: Evaluate, *, samples: int = 1000,
                  variance: float = 1e-7, chunk: int | None = None,
                  generator: torch.Generator | None = None) -> torch.Tensor:
    """Relevances as the absolute Pearson correlation of weights and distances (thesis 3.1).

    Weights ``w = mean + sqrt(variance) eps`` with ``eps ~ N(0, I)``; for each objective o
    and weight n, ``f_o(n) = |corr(w_n, d_o(w))|`` over the samples, all weights and
    objectives in one vectorised pass. The correlation uses ``eps`` itself (exact, where
    ``w - mean`` would lose digits in float32) and float64 moments; an objective whose
    distance does not vary gets relevance 0, never NaN. The samples are evaluated in chunks
    of ``chunk`` (the last one padded, so that ``evaluate`` always sees the same shape),
    which keeps large evaluations in cache; the chunks change the result by rounding only.

    Parameters
    ----------
    mean : torch.Tensor
        ``(*batch, N)`` mean weights, finite.
    evaluate : callable
        ``(R, *batch, N) -> (O, R, *batch)`` distances, finite.
    samples : int
        R >= 3.
    variance : float or torch.Tensor
        Isotropic variance of the perturbation (thesis: 1e-7): a float, or a tensor
        broadcasting to ``(*batch, 1)`` (one per batched task), > 0.
    chunk : int, optional
        Samples per call of ``evaluate``, >= 1; :func:`default_chunk` of the number of
        batched tasks by default. With per-task streams (a
        :class:`~torch_rwpo.streams.TaskGenerators` ``generator``) a chunk of at least
        :data:`~torch_rwpo.numerics.ORDERED_BLOCK` samples is rounded down to whole
        blocks, and the moments sum in :func:`~torch_rwpo.numerics.ordered_sum`'s order:
        a task's relevances are then the same bits in any batch.
    generator : torch.Generator or TaskGenerators, optional
        The source of the noise.

    Returns
    -------
    torch.Tensor
        ``(O, *batch, N)`` relevances in [0, 1].

    Raises
    ------
    ValueError
        If ``evaluate`` returns another shape than ``(O, R, *batch)`` or NaN/Inf distances
        (naming the objective), or ``mean`` is not finite.
    """
    check_int(samples, "relevance_samples", minimum=3)
    if isinstance(variance, torch.Tensor):
        if variance.dtype == torch.bool or variance.dtype.is_complex:
            raise TypeError(f"relevance_variance must be a real tensor, got dtype "
                            f"{variance.dtype}")
        variance = variance.to(mean.dtype) if isinstance(mean, torch.Tensor) else variance
        if not (variance.is_floating_point() and bool(torch.isfinite(variance).all())
                and bool((variance > 0).all())):
            raise ValueError("relevance_variance must be finite and > 0")
    else:
        check_positive(variance, "relevance_variance")
    mean = as_float(mean, "mean")
    check_ndim(mean, "mean", 1, "(*batch, N)")
    chunk = (default_chunk(math.prod(mean.shape[:-1]), mean.device) if chunk is None
             else check_int(chunk, "chunk", minimum=1))
    check_finite(mean, "mean")
    check_callable(evaluate, "evaluate", "(R, *batch, N) -> (O, R, *batch)")
    generator = task_generators(generator)
    eps = normal((samples,), mean.shape[:-1], mean.shape[-1:], dtype=mean.dtype,
                 device=mean.device, generator=generator)
    scale = variance.sqrt() if isinstance(variance, torch.Tensor) else math.sqrt(variance)
    chunk = min(chunk, samples)
    ordered = isinstance(generator, TaskGenerators)  # per-task streams: batch-invariant sums
    if ordered and ORDERED_BLOCK <= chunk < samples:  # chunks of whole blocks: the same
        chunk -= chunk % ORDERED_BLOCK  # sums whatever the chunk (default_chunk: by batch)
    moments = _CorrelationMoments(ordered)
    for e in eps.split(chunk):
        n = e.shape[0]
        if n < chunk:  # pad the last chunk: every call sees one shape (for compiled evaluators)
            e = torch.cat([e, e.new_zeros(chunk - n, *e.shape[1:])])
        out = evaluate(mean + scale * e)
        _check_evaluated(out, (chunk, *mean.shape[:-1]), moments.n_objectives)
        moments.add(out[:, :n], e[:n])
    finite = torch.isfinite(moments.d).reshape(moments.d.shape[0], -1).all(1)  # NaN/Inf reach it
    if not bool(finite.all()):
        bad = (~finite).nonzero()[:, 0].tolist()
        raise ValueError(f"evaluate returned NaN/Inf distances for objective(s) {bad} (of "
                         f"{finite.shape[0]}): the objectives must give finite costs")
    return moments.correlation().abs().clamp(0.0, 1.0).to(mean.dtype)


class _CorrelationMoments:
    """Float64 sums, chunk by chunk, for the correlations of distances and noise.

    The distances are shifted by the first chunk's mean, so that their sums of squares do
    not lose the tiny variations (~1e-4 around distances of ~1) to cancellation; the noise
    is centred already. Summing per chunk never holds all ``R x N`` samples in float64.

    ``ordered`` (per-task streams): the distances are shifted by the first sample's, and
    each sum takes :func:`~torch_rwpo.numerics.ordered_sum`'s order, the running total of
    the chunks before first: for chunks of whole blocks
    (:data:`~torch_rwpo.numerics.ORDERED_BLOCK` samples) the same bits whatever the chunk
    and whatever the tasks beside a task in a batch.
    """

    def __init__(self, ordered: bool = False):
        self.ordered = ordered
        self.count = 0
        self.shift = self.d = self.dd = self.e = self.ee = self.de = None

    @property
    def n_objectives(self) -> int | None:
        return None if self.shift is None else self.shift.shape[0]

    def add(self, distances: torch.Tensor, eps: torch.Tensor) -> None:
        """Distances ``(O, n, *batch)`` of the samples with noise ``eps`` ``(n, *batch, N)``."""
        d, e = distances.double(), eps.double()
        if self.shift is None:
            self.shift = d[:, :1] if self.ordered else d.mean(1, keepdim=True)
        d = d - self.shift
        totals = (self.d, self.dd, self.e, self.ee, self.de)
        if self.ordered:
            # the terms per sample and the dim of the samples in each:
            # (O, n, *batch), (n, *batch, N) and (O, n, *batch, N)
            # (the products d e summed without storing them: ordered_sum's weights)
            terms = ((d, None, 1), (d, d, 1), (e, None, 0), (e, e, 0),
                     (e.unsqueeze(0), d.unsqueeze(-1), 1))
            sums = tuple(ordered_sum(term, dim, weights=w, start=None if total is None
                                     else total.unsqueeze(dim)).squeeze(dim)
                         for (term, w, dim), total in zip(terms, totals, strict=True))
        else:
            # sums over the samples: (O, *batch), (*batch, N) and (O, *batch, N)
            sums = (d.sum(1), d.square().sum(1), e.sum(0), e.square().sum(0),
                    torch.einsum("or...,r...n->o...n", d, e))
            if self.count:
                for total, part in zip(totals, sums, strict=True):
                    total += part
                sums = totals
        self.d, self.dd, self.e, self.ee, self.de = sums
        self.count += eps.shape[0]

    def correlation(self) -> torch.Tensor:
        """Pearson correlations ``(O, *batch, N)``; 0 where either side does not vary."""
        r = self.count
        mean_d, mean_e = self.d / r, self.e / r
        cov = self.de / r - mean_d[..., None] * mean_e
        var_d = (self.dd / r - mean_d.square()).clamp_min(0.0)
        var_e = (self.ee / r - mean_e.square()).clamp_min(0.0)
        denom = var_d.sqrt()[..., None] * var_e.sqrt()
        return torch.where(denom > 0, cov / denom.clamp_min(torch.finfo(torch.float64).tiny),
                           torch.zeros((), dtype=torch.float64, device=cov.device))


def rescale_relevance(relevance: torch.Tensor, mode: str = "threshold", *,
                      scale: float | None = None) -> torch.Tensor:
    """Rescale PCC relevances ``(O, *batch, N)`` (thesis 3.1.2).

    ``"none"`` keeps them; ``"max"`` divides each objective's relevances by their maximum
    over the weights; ``"threshold"`` multiplies by ``s`` and clips at 1, with
    ``s = 2 * n_objectives`` by default (the thesis' ``s = 2 n_viapoints``: relevances of
    ``1/s`` and above become 1).
    """
    if mode not in RESCALE_MODES:
        raise ValueError(f"rescale must be one of {RESCALE_MODES}, got {mode!r}")
    relevance = as_float(relevance, "relevance")
    check_ndim(relevance, "relevance", 2, "(O, *batch, N)")
    check_finite(relevance, "relevance")
    if mode == "none":
        return relevance
    if mode == "max":
        peak = relevance.amax(-1, keepdim=True)
        return relevance / peak.clamp_min(torch.finfo(relevance.dtype).tiny)
    s = 2.0 * relevance.shape[0] if scale is None else check_positive(scale, "scale")
    return (relevance * s).clamp(max=1.0)


def uniform_relevance(n_objectives: int, mean: torch.Tensor) -> torch.Tensor:
    """All-ones relevances ``(O, *batch, N)``: plain RWR, the baseline.

    ``n_objectives`` is O >= 1; ``mean`` a ``(*batch, N)`` floating tensor (its shape,
    dtype and device are used).
    """
    check_int(n_objectives, "n_objectives", minimum=1)
    if not isinstance(mean, torch.Tensor) or not mean.is_floating_point() or mean.ndim < 1:
        what = (f"{mean.dtype} {tuple(mean.shape)}" if isinstance(mean, torch.Tensor)
                else type(mean).__name__)
        raise TypeError(f"mean must be a floating tensor (*batch, N), got {what}")
    return torch.ones(n_objectives, *mean.shape, dtype=mean.dtype, device=mean.device)


def sigmoid_features(n_basis: int, n_features: int, steepness: float, *,
                     dtype: torch.dtype, device=None) -> torch.Tensor:
    """``(J, K)`` sigmoid features ``1 / (1 + exp(-k (n - c_j)))`` over the weight index n.

    The J centres ``c_j`` are evenly spaced on ``[-0.5, K - 0.5]``, so that ``+1`` on one
    feature and ``-1`` on a later one make a bump over the indices between them.
    ``n_basis`` (K) and ``n_features`` (J) are ints >= 1, ``steepness`` > 0, ``dtype``
    floating.
    """
    check_int(n_basis, "n_basis", minimum=1)
    check_int(n_features, "n_features", minimum=1)
    check_positive(steepness, "steepness")
    check_dtype(dtype)
    n = torch.arange(n_basis, dtype=dtype, device=device)
    centres = torch.linspace(-0.5, n_basis - 0.5, n_features, dtype=dtype, device=device)
    return torch.sigmoid(steepness * (n - centres[:, None]))


@dataclass(frozen=True)
class PCCRelevance(Relevance):
    """Relevances from Pearson correlations (thesis 3.1, :func:`pcc_relevance`), rescaled
    by :func:`rescale_relevance` (thesis 3.1.2).

    Parameters
    ----------
    samples : int
        Samples of the estimate, R >= 3. Its noise, about ``1/sqrt(R)``, is multiplied by
        the threshold rescaling; the thesis needed 100,000 for via points far from the
        demonstrations.
    variance : float
        Isotropic variance of the perturbation, relative to the mean initial variance of
        the weights, so that the estimate does not depend on the task's units (the
        thesis' absolute 1e-7 is about 5e-5 of its 1 m tasks' weight variance).
    rescale : {"none", "max", "threshold"}
        The rescaling.
    chunk : int, optional
        Samples evaluated at once; :func:`default_chunk` of the number of batched tasks by
        default. At most ``samples`` are (a larger chunk evaluates all of them at once).
    """

    samples: int = 10_000
    variance: float = 1e-4
    rescale: str = "threshold"
    chunk: int | None = None

    def __post_init__(self):
        check_int(self.samples, "samples", minimum=3)
        check_positive(self.variance, "variance")
        if self.rescale not in RESCALE_MODES:
            raise ValueError(f"rescale must be one of {RESCALE_MODES}, got {self.rescale!r}")
        if self.chunk is not None:
            check_int(self.chunk, "chunk", minimum=1)

    def __call__(self, mean, var, evaluate, *, n_objectives, n_basis, weight_variance,
                 generator=None):
        pcc = pcc_relevance(mean, evaluate, samples=self.samples,
                            variance=self.variance * weight_variance, chunk=self.chunk,
                            generator=generator)
        return rescale_relevance(pcc, self.rescale)

    def chunk_for(self, n_tasks: int, device: torch.device | str = "cpu") -> int:
        """The samples evaluated at once for a batch of ``n_tasks`` tasks on ``device``: the
        chunk (:func:`default_chunk` when None), at most ``samples`` (a larger chunk
        evaluates all of them at once, as :func:`pcc_relevance` does)."""
        chunk = default_chunk(n_tasks, device) if self.chunk is None else self.chunk
        return min(chunk, self.samples)


@dataclass(frozen=True)
class UniformRelevance(Relevance):
    """All ones: every weight is relevant to every objective, i.e. plain RWR."""

    def __call__(self, mean, var, evaluate, *, n_objectives, n_basis, weight_variance,
                 generator=None):
        return uniform_relevance(n_objectives, mean)


class FixedRelevance(Relevance):
    """Relevances given by the user: ``(O, N)`` (the same for every batched task) or
    ``(O, *batch, N)``, real, in [0, 1].

    Parameters
    ----------
    relevance : torch.Tensor
    """

    def __init__(self, relevance: torch.Tensor):
        if not isinstance(relevance, torch.Tensor) or relevance.dtype == torch.bool \
                or relevance.dtype.is_complex:
            what = relevance.dtype if isinstance(relevance, torch.Tensor) else \
                type(relevance).__name__
            raise TypeError(f"relevance must be a real tensor (O, N) or (O, *batch, N), got "
                            f"{what}")
        check_finite(relevance, "relevance")
        if not bool(((relevance >= 0) & (relevance <= 1)).all()):
            raise ValueError("relevance values must lie in [0, 1]")
        self.relevance = relevance

    def __repr__(self) -> str:
        return f"FixedRelevance(shape={tuple(self.relevance.shape)})"

    def _expanded(self, n_objectives: int, mean: torch.Tensor) -> torch.Tensor:
        rel = self.relevance.to(dtype=mean.dtype, device=mean.device)
        o, batch, n = n_objectives, mean.shape[:-1], mean.shape[-1]
        if rel.ndim == 2 and rel.shape[0] == o:
            rel = rel.view(o, *([1] * len(batch)), -1).expand(o, *batch, -1)
        if rel.shape != (o, *batch, n):
            raise ValueError(f"relevance must have shape (O, N) = ({o}, {n}) or (O, *batch, N) "
                             f"= {(o, *batch, n)}, got {tuple(self.relevance.shape)}")
        return rel

    def check(self, n_objectives, mean):
        self._expanded(n_objectives, mean)

    def __call__(self, mean, var, evaluate, *, n_objectives, n_basis, weight_variance,
                 generator=None):
        return self._expanded(n_objectives, mean)


@dataclass(frozen=True)
class SigmoidRelevance(Relevance):
    """Explicit relevance functions learned by RWR (Ewerton et al. 2018, thesis 2.2.1).

    Each objective o has a relevance function ``f_rho(n) = clip(sum_j rho_j sigmoid_j(n), 0,
    1)`` over the weight index n in [0, K), shared by every DoF. A Gaussian over ``rho``
    (mean 0, variance 1 at first) is improved for ``iterations`` RWR steps: each of
    ``samples`` draws of rho scales the ProMP's variances (eq. 2.4), ``inner_samples`` weight
    vectors are drawn with them, and rho's reward is
    ``exp(beta (sigma_o - 1/(O-1) sum_{i != o} sigma_i))`` with ``sigma_i`` the standard
    deviation of the distances to objective i (eq. 2.5 with the thesis' normalisation;
    ``normalise=False`` gives the original sum).

    Parameters
    ----------
    iterations, samples, inner_samples : int
        RWR iterations, rho samples per iteration, weight samples per rho (thesis: 20 x 40).
    beta : float
        beta_relevance (thesis: 200).
    steepness : float
        k of the sigmoids, in weight-index units (thesis: 1).
    n_features : int, optional
        J; ``K + 1`` by default.
    normalise : bool
        Divide the sum over the other objectives by ``O - 1`` (default, thesis 3.1).
    """

    iterations: int = 20
    samples: int = 40
    inner_samples: int = 40
    beta: float = 200.0
    steepness: float = 1.0
    n_features: int | None = None
    normalise: bool = True

    def __post_init__(self):
        check_int(self.iterations, "iterations", minimum=1)
        check_int(self.samples, "samples", minimum=2)
        check_int(self.inner_samples, "inner_samples", minimum=2)
        check_positive(self.beta, "beta")
        check_positive(self.steepness, "steepness")
        if self.n_features is not None:
            check_int(self.n_features, "n_features", minimum=1)
        check_bool(self.normalise, "normalise")

    def __call__(self, mean: torch.Tensor, var: torch.Tensor, evaluate: Evaluate, *,
                 n_objectives: int, n_basis: int, weight_variance: torch.Tensor | None = None,
                 generator: torch.Generator | None = None) -> torch.Tensor:
        """Learn the relevance functions around ``N(mean, diag(var))`` (``weight_variance``
        is not used: the rewards are in the units of the distances).

        Parameters
        ----------
        mean, var : torch.Tensor
            ``(*batch, N)`` weight distribution, ``N = D*K``; finite, ``var >= 0``.
        evaluate : callable
            ``(R, *batch, N) -> (O, R, *batch)`` distances, finite.
        n_objectives : int
            O >= 1, the first dim of ``evaluate``'s output.
        n_basis : int
            K >= 1, dividing N.

        Returns
        -------
        torch.Tensor
            ``(O, *batch, N)`` relevances in [0, 1].
        """
        check_int(n_objectives, "n_objectives", minimum=1)
        check_int(n_basis, "n_basis", minimum=1)
        check_callable(evaluate, "evaluate", "(R, *batch, N) -> (O, R, *batch)")
        generator = task_generators(generator)
        # per-task streams: sums and products in an order independent of the batch
        ordered = isinstance(generator, TaskGenerators)
        matmul = ordered_matmul if ordered else torch.matmul
        mean = as_float(mean, "mean")
        check_ndim(mean, "mean", 1, "(*batch, N)")
        var = as_float(var, "var", dtype=mean.dtype)
        if var.shape != mean.shape:
            raise ValueError(f"var must have the shape of mean (*batch, N) = "
                             f"{tuple(mean.shape)}, got {tuple(var.shape)}")
        if mean.shape[-1] % n_basis:
            raise ValueError(f"mean (*batch, N) = {tuple(mean.shape)}: N must be a multiple "
                             f"of n_basis = {n_basis} (N = D*K)")
        check_finite(mean, "mean")
        check_finite(var, "var")
        if bool((var < 0).any()):
            raise ValueError(f"var must be >= 0, got a smallest entry of {float(var.amin()):g}")
        o, batch, n = n_objectives, mean.shape[:-1], mean.shape[-1]
        n_dofs = n // n_basis
        features = sigmoid_features(n_basis, self.n_features or n_basis + 1, self.steepness,
                                    dtype=mean.dtype, device=mean.device)  # (J, K)
        rho_mean = mean.new_zeros(o, *batch, features.shape[0])
        rho_var = torch.ones_like(rho_mean)
        m, inner = self.samples, self.inner_samples
        for _ in range(self.iterations):
            rho = rho_mean + rho_var.sqrt() * normal(
                (m, o), batch, features.shape[:1], dtype=mean.dtype, device=mean.device,
                generator=generator)
            f = self.tile(matmul(rho, features), n_dofs)  # (M, O, *batch, N)
            eps = normal((inner, m, o), batch, (n,), dtype=mean.dtype, device=mean.device,
                         generator=generator)
            w = mean + (var * f).sqrt() * eps  # (L, M, O, *batch, N)
            dist = evaluate(w.reshape(inner * m * o, *batch, n))  # (O', L*M*O, *batch)
            _check_evaluated(dist, (inner * m * o, *batch), o)
            if not bool(torch.isfinite(dist).all()):
                raise ValueError("evaluate returned NaN/Inf distances: the objectives must "
                                 "give finite costs")
            dist = dist.reshape(o, inner, m, o, *batch)
            sigma = (ordered_mean_std(dist, 1)[1] if ordered
                     else dist.std(1))  # (O', M, O, *batch)
            sigma = sigma.movedim(0, 2)  # (M, O, O', *batch)
            own = torch.diagonal(sigma, dim1=1, dim2=2).movedim(-1, 1)  # (M, O, *batch)
            others = (ordered_sum(sigma, 2).squeeze(2) if ordered else sigma.sum(2)) - own
            if self.normalise and o > 1:
                others = others / (o - 1)
            # softmax over M
            weights = reward_weights(-(own - others), self.beta, ordered=ordered)
            rho_mean, rho_var = weighted_moments(rho, weights, ordered=ordered)
            rho_var = rho_var.clamp_min(1e-6)
        return self.tile(matmul(rho_mean, features), n_dofs)

    @staticmethod
    def tile(f: torch.Tensor, n_dofs: int) -> torch.Tensor:
        """Per-index relevances ``(..., K)`` clipped to [0, 1] and repeated for every DoF:
        ``(..., D*K)``, DoF-major (``n_dofs`` = D >= 1)."""
        check_int(n_dofs, "n_dofs", minimum=1)
        f = as_float(f, "f")
        check_ndim(f, "f", 1, "(..., K)")
        f = f.clamp(0.0, 1.0)
        return f.unsqueeze(-2).expand(*f.shape[:-1], n_dofs, f.shape[-1]).flatten(-2)


def _check_evaluated(out, shape: tuple[int, ...], n_objectives: int | None) -> None:
    """ValueError unless ``evaluate``'s output is ``(O, *shape)`` (with O = ``n_objectives``)."""
    ok = (isinstance(out, torch.Tensor) and out.ndim == len(shape) + 1
          and tuple(out.shape[1:]) == shape and out.shape[0] >= 1
          and (n_objectives is None or out.shape[0] == n_objectives))
    if not ok:
        got = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
        o = "O" if n_objectives is None else str(n_objectives)
        raise ValueError(f"evaluate must return distances (O, R, *batch) = ({o}, "
                         f"{', '.join(map(str, shape))}), got {got}")
