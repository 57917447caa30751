"""The amortised network trained from RWPO solutions instead of through the kinematics.

A dataset of optimised tasks (many-task runs, :mod:`torch_rwpo.app.many`, whose shards
:func:`~torch_rwpo.app.many.solutions.read_solutions` turns into :class:`Solutions`) holds,
per task, its via point targets and the weight distribution ``N(mean, diag(var))`` that
RWPO found. :func:`train_on_solutions` fits a
:class:`~torch_rwpo.tasks.amortised.ViaPointNetwork` to them by regression of the
solutions' mean weights on the targets: no kinematics in the loop, the network imitates
RWPO, whose variances may weight the errors (a weight RWPO left uncertain - it did not
matter for the task - counts less). Beside
:func:`~torch_rwpo.tasks.amortised.train_network` (through the forward kinematics) it is
the other way to train the same network; ``benchmarks/bench_amortised_dataset.py``
compares the two on the same unseen tasks.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_bool, check_generator, check_int, check_positive
from torch_rwpo.tasks.amortised import TrainingLog, ViaPointNetwork, optimise_network

__all__ = ["Solutions", "train_on_solutions"]


@dataclass(frozen=True)
class Solutions:
    """RWPO solutions of ``n`` tasks: their targets and optimised weight distributions.

    Attributes
    ----------
    targets : torch.Tensor
        ``(n, M, P)`` each task's via points.
    mean, var : torch.Tensor
        ``(n, N)`` the mean and the variances of each solution's weights.
    ids : tuple of str
        ``(n,)`` the tasks' ids.
    """

    targets: torch.Tensor
    mean: torch.Tensor
    var: torch.Tensor
    ids: tuple

    def __post_init__(self):
        for name in ("targets", "mean", "var"):
            value = getattr(self, name)
            if not isinstance(value, torch.Tensor) or not value.is_floating_point():
                raise TypeError(f"{name} must be a floating tensor, got "
                                f"{type(value).__name__}")
        n = self.targets.shape[0] if self.targets.ndim == 3 else None
        if n is None or n < 1:
            raise ValueError(f"targets must have shape (n, M, P) with n >= 1, got "
                             f"{tuple(self.targets.shape)}")
        if self.mean.ndim != 2 or self.mean.shape[0] != n:
            raise ValueError(f"mean must have shape (n, N) = ({n}, N), got "
                             f"{tuple(self.mean.shape)}")
        if self.var.shape != self.mean.shape:
            raise ValueError(f"var must have the shape of mean {tuple(self.mean.shape)}, "
                             f"got {tuple(self.var.shape)}")
        if not bool((self.var > 0).all()):
            raise ValueError("var must be > 0")
        if len(self.ids) != n:
            raise ValueError(f"ids must have one entry per task ({n}), got {len(self.ids)}")
        object.__setattr__(self, "ids", tuple(self.ids))

    def __len__(self) -> int:
        return self.targets.shape[0]


def train_on_solutions(network: ViaPointNetwork, solutions: Solutions, *, steps: int = 2000,
                       batch_size: int = 256, lr: float = 3e-3, precision: bool = False,
                       generator: torch.Generator | None = None) -> TrainingLog:
    """Train a :class:`~torch_rwpo.tasks.amortised.ViaPointNetwork` to predict the mean
    weights of RWPO solutions from their targets.

    Each step draws ``batch_size`` solutions (with replacement) and minimises the mean over
    them of ``sum_n w_n (network(targets)_n - mean_n)^2 / N``: ``w_n = 1`` or, with
    ``precision``, each solution's precisions ``1 / var_n`` divided by their mean over its
    ``N`` weights (a Gaussian log-likelihood of the predicted mean under the solution's
    distribution, up to constants and scale). Adam with a one-cycle learning-rate schedule
    peaking at ``lr``, as :func:`~torch_rwpo.tasks.amortised.train_network`.

    Parameters
    ----------
    network : ViaPointNetwork
        Trained in place; its base ProMP must have the solutions' ``N`` weights and its
        centre their ``(M, P)`` targets.
    solutions : Solutions
        The dataset.
    steps, batch_size : int
        Optimiser steps and solutions per step.
    lr : float
        Peak learning rate.
    precision : bool
        Weight the errors by the solutions' precisions.
    generator : torch.Generator, optional
        Source of the batches (the network's initialisation uses torch's global generator).

    Returns
    -------
    TrainingLog
    """
    if not isinstance(network, ViaPointNetwork):
        raise TypeError(f"network must be a ViaPointNetwork, got {type(network).__name__}")
    if not isinstance(solutions, Solutions):
        raise TypeError(f"solutions must be a Solutions, got {type(solutions).__name__}")
    check_int(steps, "steps", minimum=1)
    check_int(batch_size, "batch_size", minimum=1)
    lr = check_positive(lr, "lr")
    check_bool(precision, "precision")
    check_generator(generator)
    like = network.base_mean
    if solutions.mean.shape[-1] != like.shape[-1]:
        raise ValueError(f"solutions.mean must have the network's N = {like.shape[-1]} "
                         f"weights, got {solutions.mean.shape[-1]}")
    if solutions.targets.shape[1:] != network.centre.shape:
        raise ValueError(f"solutions.targets must have shape (n, M, P) = (n, "
                         f"{', '.join(map(str, network.centre.shape))}), got "
                         f"{tuple(solutions.targets.shape)}")
    targets = solutions.targets.to(like)
    mean = solutions.mean.to(like)
    weight = torch.ones_like(mean) if not precision else 1 / solutions.var.to(like)
    weight = weight / weight.mean(-1, keepdim=True)

    def step_loss() -> torch.Tensor:
        pick = torch.randint(len(solutions), (batch_size,), generator=generator)
        pick = pick.to(like.device)
        error = network(targets[pick]) - mean[pick]
        return (weight[pick] * error.square()).mean()

    return optimise_network(network, step_loss, steps=steps, lr=lr)
