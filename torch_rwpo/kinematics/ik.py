"""Damped least-squares inverse kinematics: the solver behind
:meth:`~torch_rwpo.kinematics.robot.Kinematics.inverse`, and its result."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import torch

__all__ = ["InverseResult", "damped_least_squares"]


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


def damped_least_squares(position_jacobian: Callable[[torch.Tensor], tuple[torch.Tensor,
                                                                           torch.Tensor]],
                         target: torch.Tensor, qT: torch.Tensor, lower: torch.Tensor,
                         upper: torch.Tensor, *, iterations: int, damping: float,
                         tol: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Joint configurations that put the end link at ``target``, joint-major, unchecked.

    The algorithm of :meth:`~torch_rwpo.kinematics.robot.Kinematics.inverse`, which checks
    the arguments and converts the layouts: Levenberg-Marquardt steps
    ``J^T (J J^T + lambda^2 I)^-1 e``,
    clamped to the limits, kept only where they reduce the error (then ``lambda`` is
    halved, else quadrupled); joints at a limit that a step pushes outward are held.

    Parameters
    ----------
    position_jacobian : callable
        ``(n, M) -> ((3, M), (3, n, M))``: end-link positions and position Jacobians.
    target : torch.Tensor
        ``(3, M)`` target positions.
    qT : torch.Tensor
        ``(n, M)`` start configurations, within the limits.
    lower, upper : torch.Tensor
        ``(n, 1)`` joint limits.
    iterations, damping, tol
        Maximum number of iterations, the initial ``lambda`` (m), and the distance (m)
        at which every target counts as reached.

    Returns
    -------
    qT : torch.Tensor
        ``(n, M)`` configurations.
    dist : torch.Tensor
        ``(M,)`` remaining distances to the targets.
    """
    lam_min = math.sqrt(torch.finfo(qT.dtype).eps)
    p, jac = position_jacobian(qT)
    err = target - p
    dist = torch.linalg.vector_norm(err, dim=0)
    lam = torch.full_like(dist, damping)
    eye = torch.eye(3, dtype=qT.dtype, device=qT.device)
    for _ in range(iterations):
        if bool((dist <= tol).all()):
            break
        dq = _dls_step(jac, err, lam, eye)
        # joints at a limit that the step pushes outward are held: drop their
        # columns and solve again, so the others make up for them
        held = ((qT <= lower) & (dq < 0)) | ((qT >= upper) & (dq > 0))  # (n, M)
        dq = _dls_step(jac * ~held, err, lam, eye)
        q_new = torch.clamp(qT + dq, lower, upper)
        p_new, jac_new = position_jacobian(q_new)
        err_new = target - p_new
        dist_new = torch.linalg.vector_norm(err_new, dim=0)
        better = dist_new < dist
        qT = torch.where(better, q_new, qT)
        jac = torch.where(better, jac_new, jac)
        err = torch.where(better, err_new, err)
        dist = torch.where(better, dist_new, dist)
        lam = torch.where(better, (lam * 0.5).clamp_min(lam_min), (lam * 4.0).clamp_max(1e3))
    return qT, dist
