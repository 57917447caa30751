"""Task-space via points for joint-space ProMPs: IK conditioning (the thesis' future work).

Thesis 4.3.1 proposes to find, for a 3D via point, a joint configuration that reaches it,
and to optimise the 7D trajectories towards that configuration. :func:`condition_on_positions`
does it with inverse kinematics and Gaussian conditioning: each 3D target becomes a joint-
space via point at its phase, or, without one, where the mean trajectory passes closest to
it in the order of the targets (:mod:`~torch_rwpo.objectives.path_order`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from torch_rwpo._checks import (
    as_tensor,
    check_finite,
    check_fraction,
    check_int,
    check_last_dims,
    check_phase_value,
    check_positive,
)
from torch_rwpo.kinematics.protocol import KinematicsLike, check_kinematics
from torch_rwpo.objectives import at_phase
from torch_rwpo.objectives.path_order import (
    default_phase_gap,
    ordered_steps,
    phase_windows,
    window_steps,
)
from torch_rwpo.promp import ProMP

__all__ = ["JOINT_COV_FLOOR", "condition_on_positions"]

#: Covariance floor (rad^2) of joint-space ProMPs for task-space via points: a ProMP from
#: n demonstrations has a covariance of rank n - 1; a floor of std 0.1 rad lets RWPO
#: explore every weight after the IK conditioning.
JOINT_COV_FLOOR = 1e-2


def condition_on_positions(promp: ProMP, kinematics: KinematicsLike, targets,
                           phases: Sequence[float | None] | None = None, *,
                           n_steps: int = 100, prior_var: float = 1e-3,
                           obs_var: float = 1e-6, phase_gap: float | None = None):
    """Condition a joint-space ProMP on end-effector positions through IK.

    For each target, the phase is the given one, or the phase where the mean trajectory's
    end effector passes closest to the target (on a grid of ``n_steps``), taking the
    targets without a phase in their order along the path, each at least ``phase_gap``
    from its neighbours (as RWPO measures them: :mod:`~torch_rwpo.objectives.path_order`),
    so that a target is never conditioned onto its neighbour's phase. IK starts from
    the mean configuration at that phase, so the solution keeps the demonstrated posture,
    and the ProMP is conditioned on all the IK configurations at once.

    A ProMP fitted to n demonstrations has a covariance of rank n - 1 (plus its floor), so
    it cannot move outside the demonstrations' span; ``prior_var`` is added to its
    diagonal before conditioning to let it.

    A target the robot cannot reach (outside its workspace) is not an error: IK ends at
    the closest configuration it finds, the ProMP is conditioned on that one (a finite
    result), and ``error`` says how far from the target it is. Check ``error`` (e.g.
    ``error.max() < 1e-3``) before relying on the result.

    Parameters
    ----------
    promp : ProMP
        Unbatched joint-space ProMP with ``kinematics.n_joints`` DoFs.
    kinematics : KinematicsLike
        The robot (a :class:`~torch_rwpo.kinematics.robot.Kinematics`); its ``position``
        and ``inverse`` are used.
    targets : torch.Tensor
        ``(M, 3)`` end-effector positions, M >= 1, finite (``(3,)`` for one).
    phases : sequence of float or None, optional
        One per target, in [0, 1]; None (or a None entry): the closest approach of the mean.
    n_steps : int
        Grid on which the closest approach is searched.
    prior_var, obs_var : float
        Variance added to the ProMP's diagonal, and of the joint-space observations.
    phase_gap : float, optional
        The least phase between consecutive targets along the path, in [0, 0.5); RWPO's
        default (:func:`~torch_rwpo.objectives.path_order.default_phase_gap`) when None.

    Returns
    -------
    conditioned : ProMP
    q : torch.Tensor
        ``(M, n_joints)`` the IK configurations.
    phases : list of float
        The phases used.
    error : torch.Tensor
        ``(M,)`` IK position errors (m): large where a target is out of reach.
    """
    if not isinstance(promp, ProMP):
        raise TypeError(f"promp must be a ProMP, got {type(promp).__name__}")
    check_kinematics(kinematics)
    if promp.batch_shape:
        raise ValueError(f"condition_on_positions needs an unbatched ProMP, got batch_shape "
                         f"{tuple(promp.batch_shape)}")
    if promp.n_dofs != kinematics.n_joints:
        raise ValueError(f"promp has {promp.n_dofs} DoFs but the robot has "
                         f"{kinematics.n_joints} joints")
    target = as_tensor(targets, "targets", dtype=promp.dtype, device=promp.device)
    check_last_dims(target, "targets", (3,), "(M, 3)")
    target = target.reshape(-1, 3)
    if len(target) == 0:
        raise ValueError("targets must hold at least one position (M, 3), got none")
    check_finite(target, "targets")
    if phases is not None and (isinstance(phases, (str, bytes))
                               or not hasattr(phases, "__len__")):
        raise TypeError(f"phases must be a sequence of floats or None, got "
                        f"{type(phases).__name__}")
    phases = list(phases) if phases is not None else [None] * len(target)
    if len(phases) != len(target):
        raise ValueError(f"phases must have one entry per target ({len(target)}), got "
                         f"{len(phases)}")
    phases = [None if z is None else check_phase_value(z, f"phases[{i}]")
              for i, z in enumerate(phases)]
    check_int(n_steps, "n_steps", minimum=2)
    check_positive(prior_var, "prior_var", allow_zero=True)
    check_positive(obs_var, "obs_var")
    if phase_gap is None:
        phase_gap = default_phase_gap(promp.n_basis, len(target))
    phase_gap = check_fraction(phase_gap, "phase_gap")
    if not phase_gap < 0.5:
        raise ValueError(f"phase_gap must lie in [0, 0.5), got {phase_gap!r}")
    mean = promp.mean_trajectory(n_steps)  # (T, n_joints)
    ee = kinematics.position(mean)  # (T, 3)
    chosen = list(phases)
    free = [i for i, z in enumerate(phases) if z is None]
    if free:
        windows = [window_steps(w, n_steps) for w in phase_windows(phases, phase_gap)
                   if w is not None]
        distance = torch.linalg.vector_norm(ee - target[free, None, :], dim=-1)  # (M, T)
        steps = ordered_steps(distance, *zip(*windows, strict=True),
                              round(phase_gap * (n_steps - 1)))
        for i, t in zip(free, steps.tolist(), strict=True):
            chosen[i] = t / (n_steps - 1)
    q0 = torch.stack([at_phase(mean, z) for z in chosen])
    ik = kinematics.inverse(target, q0)
    n = promp.n_weights
    eye = torch.eye(n, dtype=promp.dtype, device=promp.device)
    widened = promp.with_distribution(promp.mean, promp.cov + prior_var * eye)
    d = promp.n_dofs
    cov = obs_var * torch.eye(d, dtype=promp.dtype, device=promp.device)
    return widened.condition(chosen, ik.q, cov), ik.q, chosen, ik.error
