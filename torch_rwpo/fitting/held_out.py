"""How well a ProMP fits: held-out log-likelihood and reconstruction error, leave-one-out.

A ProMP with K basis functions per DoF is judged on the demonstration it did not see: fit it
to the others, then ask how likely the left-out demonstration is under the fitted
distribution (:func:`log_likelihood`, per step and DoF, so that demonstrations of different
lengths compare) and how far the fitted mean runs from it (the RMS error of the mean at the
demonstration's phases). Too few basis functions cannot follow the demonstrations; too many
follow each one's noise and generalise worse: :func:`leave_one_out` measures both sides, and
:mod:`torch_rwpo.fitting.selection` picks K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torch_rwpo.basis import gaussian_basis
from torch_rwpo.promp import ProMP

__all__ = ["HeldOut", "log_likelihood", "leave_one_out"]


def _design(promp: ProMP, z: torch.Tensor) -> torch.Tensor:
    """``(T * D, N)``: the block-diagonal basis at phases ``z``, rows DoF-major like the
    weights (row ``d * T + t`` is DoF d at step t)."""
    psi = gaussian_basis(z.double(), promp.n_basis, width=promp.width)  # (T, K)
    return torch.block_diag(*[psi] * promp.n_dofs)


def log_likelihood(promp: ProMP, demo: torch.Tensor, phases: torch.Tensor | None = None, *,
                   noise: float) -> float:
    """``log N(y | A mean, A cov A^T + noise I) / (T D)`` of one demonstration ``y``.

    ``A`` is the basis at the demonstration's ``phases`` (``t / (T - 1)`` by default), ``y``
    its ``T D`` values DoF-major; ``noise`` the observation variance. Evaluated in float64
    through the Woodbury identity on the N weights, so that long demonstrations need no
    ``(T D)^2`` matrix.
    """
    y = torch.as_tensor(demo, dtype=torch.float64)
    z = torch.linspace(0, 1, y.shape[0], dtype=torch.float64) if phases is None else \
        torch.as_tensor(phases, dtype=torch.float64)
    if not noise > 0:
        raise ValueError(f"noise must be > 0, got {noise!r}")
    return _log_likelihood(promp, y, _design(promp, z), noise)


def _log_likelihood(promp: ProMP, y: torch.Tensor, a: torch.Tensor, noise: float) -> float:
    """:func:`log_likelihood` of the float64 ``y`` ``(T, D)`` with its design ``a``
    ``(T D, N)`` (:func:`_design`), for callers that have it already."""
    t, d = y.shape
    mean, cov = promp.mean.double(), promp.cov.double()
    r = y.T.reshape(-1) - a @ mean  # DoF-major residual (TD,)
    n = mean.shape[0]
    x = noise * torch.eye(n, dtype=torch.float64) + cov @ (a.T @ a)  # (N, N)
    atr = a.T @ r
    quad = (r @ r - atr @ torch.linalg.solve(x, cov @ atr)) / noise
    sign, logdet_x = torch.linalg.slogdet(x)
    logdet = (t * d - n) * math.log(noise) + float(logdet_x)
    total = -0.5 * (float(quad) + logdet + t * d * math.log(2 * math.pi))
    return total / (t * d)


@dataclass(frozen=True)
class HeldOut:
    """Leave-one-out scores of one ProMP setting, per demonstration ``(n,)``.

    Attributes
    ----------
    log_likelihood : torch.Tensor
        Of each demonstration under the ProMP fitted to the others, per step and DoF.
    error : torch.Tensor
        The RMS distance between each demonstration and the others' mean trajectory at its
        phases (in the demonstrations' units).
    noise : torch.Tensor
        The observation variance used for each: the mean squared residual of the other
        demonstrations' own ridge fits (what K basis functions leave of them), at least
        ``1e-12`` of their variance.
    """

    log_likelihood: torch.Tensor
    error: torch.Tensor
    noise: torch.Tensor


def leave_one_out(demos, n_basis: int, *, phases=None, ridge: float = 1e-11,
                  cov_floor: float = 1e-8, width: float | None = None) -> HeldOut:
    """Fit ``ProMP(D, n_basis)`` to all demonstrations but one, score the one, for each.

    Parameters
    ----------
    demos : list of torch.Tensor
        At least 3 ``(T_i, D)`` demonstrations.
    n_basis : int
        K.
    phases : list of torch.Tensor, optional
        Per-step phases of each demonstration (:mod:`torch_rwpo.fitting.phases`).
    ridge, cov_floor, width
        As for :class:`~torch_rwpo.promp.ProMP`. The floor adds variance the
        demonstrations do not show: leave it small to judge the fit itself.

    Returns
    -------
    HeldOut
    """
    demos = [torch.as_tensor(y, dtype=torch.float64) for y in demos]
    if len(demos) < 3:
        raise ValueError(f"leave-one-out needs at least 3 demonstrations (2 to fit, 1 to "
                         f"score), got {len(demos)}")
    if phases is not None and len(phases) != len(demos):
        raise ValueError(f"phases must hold one (T_i,) tensor per demonstration "
                         f"({len(demos)}), got {len(phases)}")
    zs = [torch.linspace(0, 1, y.shape[0], dtype=torch.float64) if phases is None
          else torch.as_tensor(phases[i], dtype=torch.float64) for i, y in enumerate(demos)]
    promp = ProMP(demos[0].shape[1], n_basis, ridge=ridge, cov_floor=cov_floor, width=width,
                  dtype=torch.float64)
    weights = promp.demo_weights(demos, phases=zs)  # each demonstration's, once
    designs = [_design(promp, z) for z in zs]
    # each demonstration's own squared residual and value count, for the others' noise
    own = torch.tensor([float((y.T.reshape(-1) - a @ w).square().sum())
                        for y, a, w in zip(demos, designs, weights, strict=True)])
    counts = torch.tensor([y.numel() for y in demos], dtype=torch.float64)
    lls, errors, noises = [], [], []
    for i, (y, a) in enumerate(zip(demos, designs, strict=True)):
        rest = torch.cat([weights[:i], weights[i + 1:]])
        fold = promp.fit_weights(rest)
        others = torch.ones(len(demos), dtype=torch.bool)
        others[i] = False
        spread = float(torch.cat([d for j, d in enumerate(demos) if j != i]).var())
        noise = max(float(own[others].sum() / counts[others].sum()),
                    1e-12 * max(spread, 1e-300))
        mean = (a @ fold.mean.double()).reshape(promp.n_dofs, -1).T
        lls.append(_log_likelihood(fold, y, a, noise))
        errors.append(float((y - mean).square().sum(-1).mean().sqrt()))
        noises.append(noise)
    return HeldOut(torch.tensor(lls, dtype=torch.float64),
                   torch.tensor(errors, dtype=torch.float64),
                   torch.tensor(noises, dtype=torch.float64))
