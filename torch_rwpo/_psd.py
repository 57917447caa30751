"""Covariances that are positive semi-definite as stored, in their own dtype.

A covariance fitted to fewer demonstrations than weights, or conditioned on exact via
points, is rank-deficient: its smallest eigenvalues are 0. Computed in float64 and rounded
to float32, such a matrix gets negative eigenvalues (rounding moves each entry by up to
``eps32 / 2`` of itself, and the eigenvalues by up to that times the trace; measured on
the LASA handwriting data: ``-2.4e-7`` to ``-6.1e-5`` against a largest of ``~180``), and
conditioning it produces negative variances. Clipping the eigenvalues in float64 does not
help (the clipped matrix is rounded again), a floor proportional to the trace that
provably survives the cast (``eps32 * trace``) is 10-30x larger than needed (LASA), which lets a
float32 prior vary where the demonstrations never do. :func:`psd_in_dtype` instead
rounds first and then measures: it lifts the diagonal of the rounded matrix by exactly
what its smallest eigenvalue lacks, with the new diagonal rounded upwards.
"""

from __future__ import annotations

import torch

__all__ = ["psd_in_dtype", "EIGH_MARGIN"]

#: The margin of :func:`psd_in_dtype`, times ``N * eps64 * |cov|_2``: above the error of a
#: float64 symmetric eigensolver (backward stable, ``O(N eps64 |cov|_2)``).
EIGH_MARGIN = 4.0


def psd_in_dtype(cov: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """``cov`` in ``dtype``, symmetric and positive semi-definite as stored.

    Parameters
    ----------
    cov : torch.Tensor
        ``(..., N, N)`` float64, symmetric, positive semi-definite up to rounding (e.g.
        ``F F^T`` computed in float64, symmetrised).
    dtype : torch.dtype
        Of the result.

    Returns
    -------
    torch.Tensor
        ``(..., N, N)`` in ``dtype``: ``cov`` rounded to ``dtype`` (once), and, where the
        smallest eigenvalue ``lam`` of that rounded matrix (computed in float64) is below
        the margin ``m = EIGH_MARGIN * N * eps64 * |lam|_max``, its diagonal raised by
        ``m - lam`` and rounded upwards. Values are unchanged where the matrix already is
        PSD as stored; gradients pass through unchanged (the lift is a constant).

    Notes
    -----
    Why the result is PSD as stored: its diagonal is at least the rounded matrix's plus
    ``m - lam`` (rounded upwards), so by Weyl's inequality its smallest eigenvalue is at
    least the true smallest eigenvalue of the rounded matrix plus ``m - lam``, which is
    ``m`` minus the eigensolver's error, non-negative. The lift is what rounding took:
    ``~|lam|``, in float32 about ``1e-8`` of the largest eigenvalue of a rank-deficient
    covariance; in float64 about ``1e-15``. Off-diagonal entries are untouched, so the
    result stays exactly symmetric, and the diagonal is never negative.
    """
    out = cov.to(dtype)
    n = cov.shape[-1]
    if out.numel() == 0 or not bool(torch.isfinite(out).all()):
        return out  # empty, or overflowed dtype: the caller names the overflow
    lam = torch.linalg.eigvalsh(out.detach().double())  # (..., N) of the stored matrix
    margin = EIGH_MARGIN * n * torch.finfo(torch.float64).eps * lam.abs().amax(-1)
    short = margin - lam[..., 0]  # (...)
    if not bool((short > 0).any()):
        return out
    old = out.detach().diagonal(dim1=-2, dim2=-1)
    want = old.double() + short.clamp_min(0)[..., None]  # (..., N) float64
    new = want.to(dtype)
    new = torch.where(new.double() < want, torch.nextafter(new, torch.full_like(new, torch.inf)),
                      new)
    return out + torch.diag_embed(new - old)
