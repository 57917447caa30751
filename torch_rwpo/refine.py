"""Gradient refinement of a ProMP's mean after RWPO.

RWPO is a sampling method: it brings a distribution close to its via points, but the last
fraction of a millimetre costs many iterations. The objectives are differentiable
(through the basis, the kinematics and the distances), so a few quasi-Newton steps on the
mean trajectory finish the job: :func:`refine_mean` minimises

``sum_o objective_o(Psi mu) + penalties(Psi mu) + limits(Psi mu)``

over the mean weights ``mu`` alone (L-BFGS with a strong-Wolfe line search, or Adam),
keeps the covariance, and reports what changed. Via point distances enter as they are,
not squared: their sum is an exact penalty, whose minimum lies *at* the via points as
long as the penalties' pull is weaker than theirs, so smoothing penalties do not bias the
result (squared distances would trade them off).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_int, check_positive
from torch_rwpo.basis import weights_to_trajectory
from torch_rwpo.objectives import JointLimits, Penalties
from torch_rwpo.objectives.via_point import check_objectives
from torch_rwpo.promp import ProMP

__all__ = ["Refinement", "refine_mean", "OPTIMIZERS"]

#: The optimisers :func:`refine_mean` offers.
OPTIMIZERS = ("auto", "lbfgs", "adam")

Objective = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class Refinement:
    """What :func:`refine_mean` changed.

    Attributes
    ----------
    promp : ProMP
        The refined mean and the unchanged covariance.
    names : list of str
        The objectives' names.
    before, after : torch.Tensor
        ``(O, *batch)``: each objective (a via point's distance) of the mean trajectory
        before and after.
    loss_before, loss_after : torch.Tensor
        ``(*batch)``: the minimised sum (objectives, penalties and the limits' penalty).
    steps : int
        Optimiser steps taken.
    evaluations : int
        Evaluations of the loss and its gradient (L-BFGS evaluates several per step).
    within_limits_before, within_limits : torch.Tensor or None
        bool ``(*batch)``: the mean trajectory inside the limits on the ``n_steps`` grid
        before and after; None without ``limits``.
    clearance : torch.Tensor or None
        ``(*batch)``: the smallest distance of the refined mean trajectory to the limits
        (negative outside); None without ``limits``.
    weight_change : torch.Tensor
        ``(*batch)``: ``|mu_after - mu_before|`` (Euclidean, in weight units).
    trajectory_change : torch.Tensor
        ``(*batch)``: the largest change of any DoF of the mean trajectory.
    seconds : float
    """

    promp: ProMP
    names: list[str]
    before: torch.Tensor
    after: torch.Tensor
    loss_before: torch.Tensor
    loss_after: torch.Tensor
    steps: int
    evaluations: int
    within_limits_before: torch.Tensor | None
    within_limits: torch.Tensor | None
    clearance: torch.Tensor | None
    weight_change: torch.Tensor
    trajectory_change: torch.Tensor
    seconds: float


def _as_promp(source) -> ProMP:
    promp = getattr(source, "promp", source)
    if not isinstance(promp, ProMP):
        raise TypeError(f"source must be a ProMP or an RWPOResult, got "
                        f"{type(source).__name__}")
    return promp


def _as_limits(limits, margin: float, weight: float) -> JointLimits | None:
    if limits is None or isinstance(limits, JointLimits):
        return limits
    if hasattr(limits, "joint_limits"):
        return JointLimits.of(limits, margin=margin, weight=weight)
    if isinstance(limits, Sequence) and len(limits) == 2:
        return JointLimits(*limits, margin=margin, weight=weight)
    raise TypeError(f"limits must be a Kinematics, a JointLimits or a (lower, upper) pair, "
                    f"got {type(limits).__name__}")


def refine_mean(source, objectives: Sequence[Objective], *, n_steps: int = 100,
                penalties: Penalties | None = None, limits=None, optimizer: str = "auto",
                steps: int | None = None, lr: float | None = None, margin: float = 1e-3,
                limit_weight: float = 1e3) -> Refinement:
    """Polish the mean of a ProMP by gradient steps through differentiable objectives.

    Minimises the sum over the objectives (and the batch) of the mean trajectory's costs,
    plus ``penalties`` and a :class:`~torch_rwpo.objectives.JointLimits` penalty, over the
    mean weights; the covariance is kept. The result is never worse than the start: the
    best mean seen (by its loss, per task of a batch) is returned.

    Parameters
    ----------
    source : ProMP or RWPOResult
        The distribution to refine (its ``promp`` for a result), any ``batch_shape``.
    objectives : sequence of callables
        ``(*batch, T, D) -> (*batch)`` costs, differentiable, e.g. the
        :class:`~torch_rwpo.ViaPoint` objects of the RWPO run.
    n_steps : int
        T of the mean trajectory the objectives see (RWPO's ``n_steps``).
    penalties : Penalties, optional
        Added to the loss, as in RWPO.
    limits : Kinematics or JointLimits or (lower, upper), optional
        Box limits of the trajectory's DoFs (a Kinematics' joint limits): a quadratic
        exterior penalty beyond the limits shrunk by ``margin``, with ``limit_weight``
        (ignored for a given JointLimits, which has its own).
    optimizer : {"auto", "lbfgs", "adam"}
        ``"lbfgs"``: ``torch.optim.LBFGS`` with a strong-Wolfe line search, ``steps`` outer
        steps of up to 20 evaluations each (default 10 steps). ``"adam"``: ``steps``
        (default 300) Adam steps of learning rate ``lr`` (default 1e-3, in weight units),
        decayed geometrically to a hundredth. ``"auto"``: L-BFGS for an unbatched ProMP,
        Adam for a batched one. L-BFGS couples the tasks of a batch (one line search
        along the gradient of their sum: a task far from its via points holds back the
        others' steps, and they its); Adam's updates are per weight, so every task of a
        batch is refined as if alone.
    steps : int, optional
        Optimiser steps; see ``optimizer``.
    lr : float, optional
        Learning rate (step length of L-BFGS' first step, default 1).
    margin : float
        How far inside the limits the penalty starts (DoF units; 1e-3 rad by default).
    limit_weight : float
        Weight of the limits' penalty per squared unit of violation.

    Returns
    -------
    Refinement

    Raises
    ------
    ValueError
        If an objective does not map ``(*batch, T, D)`` to ``(*batch)`` or is not
        differentiable (its costs carry no gradient, naming it), or the loss or its
        gradient become NaN/Inf (the message names the evaluation).

    Examples
    --------
    >>> import torch
    >>> from torch_rwpo import ProMP, ViaPoint
    >>> promp = ProMP(2, 5, dtype=torch.float64)
    >>> vp = ViaPoint(torch.tensor([0.3, -0.2], dtype=torch.float64), phase=0.5)
    >>> out = refine_mean(promp, [vp], n_steps=20)
    >>> float(out.before[0]) > 0.3 and float(out.after[0]) < 1e-6
    True
    """
    promp = _as_promp(source)
    objectives, names = check_objectives(objectives)
    check_int(n_steps, "n_steps", minimum=2)
    if penalties is not None and not isinstance(penalties, Penalties):
        raise TypeError(f"penalties must be a Penalties, got {type(penalties).__name__}")
    if optimizer not in OPTIMIZERS:
        raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {optimizer!r}")
    if optimizer == "auto":
        optimizer = "adam" if promp.batch_shape else "lbfgs"
    steps = (10 if optimizer == "lbfgs" else 300) if steps is None else \
        check_int(steps, "steps", minimum=0)
    lr = (1.0 if optimizer == "lbfgs" else 1e-3) if lr is None else check_positive(lr, "lr")
    limits = _as_limits(limits, check_positive(margin, "margin", allow_zero=True),
                        check_positive(limit_weight, "limit_weight"))

    tic = time.perf_counter()
    psi = promp.basis(n_steps)
    batch = tuple(promp.batch_shape)

    def evaluate(mean: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Costs ``(O, *batch)``, loss ``(*batch)`` and the trajectory of ``mean``."""
        traj = weights_to_trajectory(mean, psi)
        costs = []
        for name, obj in zip(names, objectives, strict=True):
            cost = obj(traj)
            if not isinstance(cost, torch.Tensor) or tuple(cost.shape) != batch:
                shape = tuple(cost.shape) if isinstance(cost, torch.Tensor) else type(cost)
                raise ValueError(f"objective {name!r} must map the mean trajectory (*batch, T, "
                                 f"D) = {tuple(traj.shape)} to (*batch) = {batch}, got {shape}")
            if mean.requires_grad and not cost.requires_grad:  # autograd would say "element 0"
                raise ValueError(f"objective {name!r} is not differentiable: its costs do not "
                                 f"depend on the trajectory through autograd (they are "
                                 f"detached, or computed through numpy, .item() or a new "
                                 f"tensor); refine_mean follows the objectives' gradients, so "
                                 f"give it differentiable objectives (RWPO needs none)")
            costs.append(cost)
        costs = torch.stack(costs)
        loss = costs.sum(0)
        if penalties is not None:
            loss = loss + penalties(traj)
        if limits is not None:
            loss = loss + limits(traj)
        return costs, loss, traj

    start = promp.mean.detach().clone()
    with torch.no_grad():
        before, loss_before, traj_before = evaluate(start)
    mean = start.clone().requires_grad_(True)
    best = {"loss": loss_before.clone(), "mean": start.clone()}  # per task
    evaluations = 0

    def closure() -> torch.Tensor:
        nonlocal evaluations
        opt.zero_grad()
        _, loss, _ = evaluate(mean)
        total = loss.sum()
        evaluations += 1
        if not bool(torch.isfinite(total)):
            raise ValueError(f"refine_mean: the loss became NaN/Inf at evaluation "
                             f"{evaluations} (objectives {names})")
        total.backward()
        if not bool(torch.isfinite(mean.grad).all()):
            raise ValueError(f"refine_mean: the gradient became NaN/Inf at evaluation "
                             f"{evaluations} (objectives {names})")
        better = loss.detach() < best["loss"]  # (*batch)
        best["loss"] = torch.where(better, loss.detach(), best["loss"])
        best["mean"] = torch.where(better[..., None], mean.detach(), best["mean"])
        return total

    if optimizer == "lbfgs":
        opt = torch.optim.LBFGS([mean], lr=lr, max_iter=20, history_size=20,
                                tolerance_grad=1e-12, tolerance_change=1e-12,
                                line_search_fn="strong_wolfe")
    else:
        opt = torch.optim.Adam([mean], lr=lr)
        decay = 0.01 ** (1.0 / max(steps, 1))
        sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=decay)
    done = 0
    with torch.enable_grad():
        for done in range(1, steps + 1):  # noqa: B007 - the count is reported
            if optimizer == "lbfgs":
                before_step = evaluations
                opt.step(closure)
                if evaluations - before_step <= 1:  # no progress along the line: converged
                    break
            else:
                opt.step(closure)
                sched.step()
    refined = best["mean"]
    with torch.no_grad():
        after, loss_after, traj_after = evaluate(refined)
    return Refinement(
        promp=promp.with_distribution(refined, promp.cov.detach()), names=names,
        before=before, after=after, loss_before=loss_before, loss_after=loss_after,
        steps=done if steps else 0, evaluations=evaluations,
        within_limits_before=None if limits is None else limits.within(traj_before),
        within_limits=None if limits is None else limits.within(traj_after),
        clearance=None if limits is None else limits.clearance(traj_after),
        weight_change=torch.linalg.vector_norm(refined - start, dim=-1),
        trajectory_change=(traj_after - traj_before).abs().amax((-1, -2)),
        seconds=time.perf_counter() - tic)
