"""Damped least-squares inverse kinematics: the step and the result of
:meth:`~torch_rwpo.kinematics.robot.Kinematics.inverse`."""

from __future__ import annotations

from typing import NamedTuple

import torch

__all__ = ["InverseResult"]


def _dls_step(jac: torch.Tensor, err: torch.Tensor, lam: torch.Tensor,
              eye: torch.Tensor) -> torch.Tensor:
    """Damped least-squares step ``J^T (J J^T + lam^2 I)^-1 e``, joint-major.

    ``jac`` ``(3, n, M)``, ``err`` ``(3, M)``, ``lam`` ``(M,)`` -> ``(n, M)``.
    """
    jb = jac.permute(2, 0, 1)  # (M, 3, n)
    a = jb @ jb.mT + (lam * lam)[:, None, None] * eye
    return (jb.mT @ torch.linalg.solve(a, err.T[:, :, None]))[..., 0].T


class InverseResult(NamedTuple):
    """Result of :meth:`Kinematics.inverse`.

    Attributes
    ----------
    q : torch.Tensor
        ``(*batch, n_joints)`` joint configurations, within the joint limits.
    error : torch.Tensor
        ``(*batch,)`` remaining distance ``|position(q) - target|`` (m).
    """

    q: torch.Tensor
    error: torch.Tensor
