"""Gaussian conditioning on via points that never fails on its own output, and how well
it met each via point.

:meth:`torch_rwpo.ProMP.condition` calls :func:`condition_weights`, which computes in
float64 whatever the ProMP's dtype and casts once:

- the prior covariance is factored, ``cov = L L^T`` (Cholesky; the symmetric square root
  where it is only semi-definite);
- the gain ``K = cov H^T S^+`` with ``S = H cov H^T + R``, through a Cholesky solve, or,
  where ``S`` is singular to float64 (exact via points where the prior has no variance,
  or at the same phase), through its pseudo-inverse: directions of ``S`` with an
  eigenvalue at most ``(N + M D) eps64`` of its largest get no gain, which is the limit
  of the conditioning as the observation noise vanishes;
- the posterior covariance in Joseph form from factors,
  ``cov' = [(I - K H) L, K R^1/2] [(I - K H) L, K R^1/2]^T``, which is PSD whatever the
  gain, has a diagonal of sums of squares, and is rounded to the ProMP's dtype by
  :func:`~torch_rwpo._psd.psd_in_dtype`: symmetric and positive semi-definite as stored,
  so that it can be conditioned again, sampled and checked without error.

The result says how well the conditioned mean trajectory meets each via point
(:class:`ConditioningReport`). A via point counts as met within
``max(NOISE_STDS * sigma, reach_tolerance * scale)``: ``sigma`` the largest standard
deviation of its observation ``cov`` (3 sigma: 3 um for ``cov = 1e-6 * I`` in mm^2),
``scale`` the extent of the task (the bounding box diagonal of the prior's mean trajectory
and the targets, as for RWPO's report; ``reach_tolerance = 1e-5`` by default, a numerical
tolerance for exact via points). Where the prior varies enough, the conditioned mean lies
``R S^-1 (y - H mean)`` from the via points, a small fraction of sigma. A via point the
conditioned mean misses by more than its tolerance is one the prior cannot reach: the
demonstrations never vary there (alone, or jointly with the other via points: 6 demos
give a prior of rank 5, which cannot pass through 3 arbitrary 2D points), so Gaussian
conditioning, which only re-weights what the prior can do, cannot move the mean there.
:class:`UnreachableViaPointWarning` names it; an exact via point (no observation cov) that
cannot be met is a ValueError instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torch_rwpo._psd import psd_in_dtype

__all__ = ["ConditioningReport", "UnreachableViaPointWarning", "DEFAULT_REACH_TOLERANCE",
           "NOISE_STDS", "condition_weights", "factor_psd"]

#: Default ``reach_tolerance`` of :meth:`~torch_rwpo.ProMP.condition`: the fraction of the
#: task's scale within which an exact via point counts as met (0.5 um on a 50 mm task): a
#: numerical tolerance, ~100x what float32 rounding of the conditioned mean costs. It is
#: raised to ``100 * eps`` of the ProMP's dtype where that is larger (half precision).
DEFAULT_REACH_TOLERANCE = 1e-5
#: A via point with an observation cov counts as met within this many of its standard
#: deviations (the largest of its cov), or the tolerance above if that is more: a
#: conditioned mean farther from it than that means that the prior, not the observation,
#: decided where the mean goes: the prior is surer than the observation there.
NOISE_STDS = 3.0


class UnreachableViaPointWarning(UserWarning):
    """Conditioning left via points that the prior cannot reach farther than their
    tolerance: the demonstrations never vary there."""


@dataclass(frozen=True)
class ConditioningReport:
    """How well a conditioned ProMP's mean trajectory meets each via point.

    Attributes
    ----------
    phase : torch.Tensor
        ``(M,)`` via point phases.
    target : torch.Tensor
        ``(*batch, M, D)`` via points.
    exact : torch.Tensor
        ``(M,)`` bool: the via point has no observation cov (or a zero one).
    residual : torch.Tensor
        ``(*batch, M)`` distance (Euclidean over the D DoFs) from each via point to the
        conditioned mean trajectory at its phase, in the ProMP's dtype as returned.
    tolerance : torch.Tensor
        ``(*batch, M)``: ``max(NOISE_STDS * sigma, reach_tolerance * scale)``.
    prior_std : torch.Tensor
        ``(*batch, M, D)`` the prior's standard deviation of each DoF at the phase.
    reached : torch.Tensor
        ``(*batch, M)`` bool: ``residual <= tolerance``.

    All tensors are float64 (``reached`` and ``exact`` bool) on the ProMP's device.
    """

    phase: torch.Tensor
    target: torch.Tensor
    exact: torch.Tensor
    residual: torch.Tensor
    tolerance: torch.Tensor
    prior_std: torch.Tensor
    reached: torch.Tensor

    @property
    def unreached(self) -> list[int]:
        """Indices of the via points missed in some batch entry."""
        missed = ~self.reached.reshape(-1, self.reached.shape[-1]).all(0)
        return missed.nonzero()[:, 0].tolist()

    def describe(self, indices: list[int]) -> list[str]:
        """One phrase per via point: index, phase, target, residual, tolerance, prior std
        (the worst batch entry where the ProMP is batched)."""
        residual = self.residual.reshape(-1, self.residual.shape[-1])
        tolerance = self.tolerance.reshape(-1, self.tolerance.shape[-1])
        n_batch = residual.shape[0]
        target = self.target.expand(*self.residual.shape, self.target.shape[-1]).reshape(
            n_batch, *self.target.shape[-2:])
        std = self.prior_std.expand_as(
            self.target.expand(*self.residual.shape, self.target.shape[-1])).reshape(
            n_batch, *self.target.shape[-2:])
        out = []
        for i in indices:
            b = int((residual[:, i] - tolerance[:, i]).argmax())
            where = "" if n_batch == 1 else (
                f" in {int((residual[:, i] > tolerance[:, i]).sum())} of {n_batch} batch "
                f"entries, at worst entry {b}:")
            out.append(f"via point {i} (phase {float(self.phase[i]):.12g}, target "
                       f"{_fmt(target[b, i])}){where} missed by {float(residual[b, i]):.3g} "
                       f"(tolerance {float(tolerance[b, i]):.3g}), prior std there "
                       f"{_fmt(std[b, i])}")
        return out

    def message(self) -> str | None:
        """The text of the :class:`UnreachableViaPointWarning`, or None when every via
        point was met."""
        missed = self.unreached
        if not missed:
            return None
        return ("condition: the prior cannot reach " + "; ".join(self.describe(missed)) +
                ". The demonstrations never vary there (alone or jointly with the other via "
                "points), so conditioning, which only re-weights what the prior can do, "
                "cannot move the mean there. RWPO can (torch_rwpo.RWPO with a ViaPoint "
                "objective); a larger cov_floor (ProMP(..., cov_floor=...)) lets the prior "
                "vary everywhere; ConditioningReport (condition(..., report=True)) holds "
                "the residuals.")


def _fmt(x: torch.Tensor) -> str:
    return "[" + ", ".join(f"{float(v):.4g}" for v in x.reshape(-1)) + "]"


def factor_psd(cov: torch.Tensor, name: str) -> torch.Tensor:
    """``L`` ``(..., N, N)`` float64 with ``L L^T = cov``: Cholesky, or the symmetric square
    root with round-off negative eigenvalues clipped (:func:`~torch_rwpo.promp.cov_sqrt`),
    whose errors name ``name``."""
    from torch_rwpo.promp import cov_sqrt

    try:
        return cov_sqrt(cov.double())
    except ValueError as err:
        raise ValueError(f"{name}: {err}") from None


def condition_weights(mean: torch.Tensor, cov: torch.Tensor, h: torch.Tensor,
                      obs: torch.Tensor, y: torch.Tensor, dtype: torch.dtype
                      ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The conditioned weight distribution, computed in float64 and cast once to ``dtype``.

    Parameters
    ----------
    mean : torch.Tensor
        ``(*batch, N)`` prior mean.
    cov : torch.Tensor
        ``(*batch, N, N)`` prior covariance, symmetric PSD (to round-off).
    h : torch.Tensor
        ``(M*D, N)`` observation matrix (the block basis at the via point phases).
    obs : torch.Tensor
        ``(M, D, D)`` observation covariances, PSD (zeros for exact via points).
    y : torch.Tensor
        ``(*ybatch, M*D)`` flattened via points; ``ybatch`` broadcasts with ``batch``.
    dtype : torch.dtype
        Of the result.

    Returns
    -------
    mean, cov, g : torch.Tensor
        ``(*out, N)`` and ``(*out, N, N)`` in ``dtype`` (``out`` the broadcast batch
        shape), and ``G = H L`` ``(*batch, M*D, N)`` in float64, whose squared row norms
        are the prior's variances at the via points.
    """
    n, md = h.shape[-1], h.shape[-2]
    f64 = torch.float64
    h64, y64, mean64 = h.to(f64), y.to(f64), mean.to(f64)
    chol = factor_psd(cov, "the ProMP's covariance (self.cov)")  # (*batch, N, N)
    g = h64 @ chol  # (*batch, MD, N)
    r_sqrt = torch.block_diag(*factor_psd(obs, "cov").unbind(0))  # (MD, MD)
    r64 = r_sqrt @ r_sqrt.mT
    s = g @ g.mT + r64  # (*batch, MD, MD)
    s = 0.5 * (s + s.mT)
    cov_ht = chol @ g.mT  # cov H^T: (*batch, N, MD)
    eig = torch.linalg.eigvalsh(s.detach())  # values only: the rank decision
    tol = (n + md) * torch.finfo(f64).eps * eig[..., -1:].clamp_min(0)
    singular = bool((eig[..., :1] <= tol).any())
    if not singular:
        s_chol = torch.linalg.cholesky_ex(s)
        singular = bool((s_chol.info != 0).any())
    if singular:  # pseudo-inverse: no gain along directions of S without variance
        vals, vecs = torch.linalg.eigh(s)
        keep = vals > (n + md) * torch.finfo(f64).eps * vals[..., -1:].clamp_min(0)
        inv = torch.where(keep, 1.0 / torch.where(keep, vals, 1.0), 0.0)
        gain = (cov_ht @ vecs) * inv[..., None, :] @ vecs.mT  # (*batch, N, MD)
    else:  # K^T = S^-1 H cov
        gain = torch.cholesky_solve(cov_ht.mT, s_chol.L).mT
    innovation = y64 - mean64 @ h64.T  # (*out, MD)
    mean_new = mean64 + (gain @ innovation[..., None])[..., 0]
    eye = torch.eye(n, dtype=f64, device=h.device)
    factor = torch.cat([(eye - gain @ h64) @ chol, gain @ r_sqrt], dim=-1)  # Joseph form
    cov_new = factor @ factor.mT
    cov_new = psd_in_dtype(0.5 * (cov_new + cov_new.mT), dtype)
    mean_out = mean_new.to(dtype)
    return mean_out, cov_new.expand(*mean_out.shape, n), g
