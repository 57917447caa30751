"""The number of basis functions (and the ridge) chosen by leave-one-out cross-validation."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_int, check_positive
from torch_rwpo.fitting.held_out import HeldOut, leave_one_out

__all__ = ["Selection", "choose_n_basis"]


@dataclass(frozen=True)
class Selection:
    """The outcome of :func:`choose_n_basis`.

    Attributes
    ----------
    n_basis : int
        The K of the best mean held-out log-likelihood.
    ridge : float
        Its ridge.
    scores : dict
        ``(K, ridge) -> HeldOut`` for every setting tried.
    """

    n_basis: int
    ridge: float
    scores: dict

    def rows(self) -> list[list]:
        """One row per setting: K, ridge, the mean and the worst held-out log-likelihood
        per step and DoF, the median and the worst held-out RMS error, and "best" where
        it is the chosen one."""
        return [[k, ridge, float(s.log_likelihood.mean()), float(s.log_likelihood.min()),
                 float(s.error.median()), float(s.error.max()),
                 "best" if (k, ridge) == (self.n_basis, self.ridge) else ""]
                for (k, ridge), s in self.scores.items()]


def choose_n_basis(demos, candidates: Sequence[int] = (5, 8, 10, 12, 15, 20, 25, 30), *,
                   ridges: Sequence[float] = (1e-11,), phases=None,
                   cov_floor: float = 1e-8, width: float | None = None) -> Selection:
    """The K (and ridge) whose ProMP best predicts each demonstration from the others.

    Every ``(K, ridge)`` of ``candidates x ridges`` is scored by :func:`leave_one_out`; the
    best has the largest mean held-out log-likelihood (per step and DoF), ties to the
    smaller K. K larger than the shortest demonstration's steps is skipped (its ridge fit
    has more weights than values).

    Parameters
    ----------
    demos : list of torch.Tensor
        At least 3 ``(T_i, D)`` demonstrations.
    candidates : sequence of int
        The K to try, each >= 2.
    ridges : sequence of float
        The ridges to try, each >= 0.
    phases : list of torch.Tensor, optional
        Per-step phases (:mod:`torch_rwpo.fitting.phases`).
    cov_floor, width
        As for :class:`~torch_rwpo.promp.ProMP`.

    Returns
    -------
    Selection
    """
    ks = sorted({check_int(k, "candidates", minimum=2) for k in candidates})
    rs = [check_positive(r, "ridges", allow_zero=True) for r in ridges]
    if not ks or not rs:
        raise ValueError("candidates and ridges must each hold at least one value")
    shortest = min(torch.as_tensor(y).shape[0] for y in demos)
    usable = [k for k in ks if k <= shortest]
    if not usable:
        raise ValueError(f"every candidate K ({ks}) exceeds the shortest demonstration's "
                         f"{shortest} steps")
    scores: dict[tuple[int, float], HeldOut] = {}
    for k in usable:
        for r in rs:
            scores[(k, r)] = leave_one_out(demos, k, phases=phases, ridge=r,
                                           cov_floor=cov_floor, width=width)
    best = max(scores, key=lambda key: (float(scores[key].log_likelihood.mean()), -key[0]))
    return Selection(best[0], best[1], scores)
