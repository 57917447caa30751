"""Amortised adaptation of the iiwa table task: a network from via points to ProMP weights.

RWPO adapts a ProMP to one set of via points at a time, by sampling. When the task changes
often (a new grasp and place position for every object), a network can learn the
adaptation once: :class:`ViaPointNetwork` maps the 3D via point targets of a task
``(*batch, M, 3)`` to the mean weights of a joint-space ProMP, as residuals on the ProMP
fitted to the demonstrations, and :func:`train_network` trains it by back-propagating the
task-space distances of its mean trajectories through the forward kinematics, on batches
of random targets (:func:`sample_iiwa_targets`) inside the robot's reachable workspace
around the demo task. A prediction is one forward pass.
:func:`~torch_rwpo.tasks.amortised_solutions.train_on_solutions` trains the same network
from a dataset of RWPO solutions instead (a many-task run's shards).

``examples/amortised_adaptation.py`` trains it and compares it with RWPO on the same
unseen targets; the docs' tutorial "torch_rwpo in learning code" walks through it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from torch import nn

from torch_rwpo._checks import as_tensor, check_generator, check_int, check_positive
from torch_rwpo.basis import weights_to_trajectory
from torch_rwpo.objectives import JointLimits, Penalties, ViaPoint
from torch_rwpo.promp import ProMP
from torch_rwpo.tasks.iiwa import IIWA_TASK, IIWA_TASK_PHASES

__all__ = ["IIWA_TARGET_RADIUS", "sample_iiwa_targets", "ViaPointNetwork",
           "via_point_distances", "TrainingLog", "train_network", "optimise_network"]

#: Half-width (m) of the cubes around the demo task's start, grasp and place
#: (:data:`~torch_rwpo.tasks.iiwa.IIWA_TASK`) in which new targets are drawn.
IIWA_TARGET_RADIUS = 0.1


def sample_iiwa_targets(kinematics, n: int, *, radius: float = IIWA_TARGET_RADIUS,
                        generator: torch.Generator | None = None,
                        tol: float = 1e-3) -> torch.Tensor:
    """Random via point sets around the iiwa demo task that the robot can reach.

    Each of the task's three via points (start, grasp, place) is drawn uniformly in a cube
    of half-width ``radius`` around its position in
    :data:`~torch_rwpo.tasks.iiwa.IIWA_TASK`; a set with a point that inverse kinematics
    cannot reach within ``tol`` is drawn again.

    Parameters
    ----------
    kinematics : Kinematics
        The robot (``Kinematics.iiwa14()``): its ``inverse`` checks reachability.
    n : int
        Number of via point sets, >= 1.
    radius : float
        Half-width of the cubes (m), > 0.
    generator : torch.Generator, optional
    tol : float
        IK error that counts as reached (m).

    Returns
    -------
    torch.Tensor
        ``(n, 3, 3)`` targets (m, robot base frame) in the kinematics' dtype.

    Raises
    ------
    ValueError
        If fewer than half of the drawn sets are reachable (``radius`` too large).
    """
    if not all(hasattr(kinematics, a) for a in ("inverse", "dtype")):
        raise TypeError(f"kinematics must be a Kinematics (e.g. Kinematics.iiwa14()), got "
                        f"{type(kinematics).__name__}")
    check_int(n, "n", minimum=1)
    radius = check_positive(radius, "radius")
    tol = check_positive(tol, "tol")
    check_generator(generator)
    centre = IIWA_TASK.to(kinematics.dtype)
    kept: list[torch.Tensor] = []
    count = 0
    while count < n:
        draw = centre + radius * (2 * torch.rand(n, *centre.shape, generator=generator,
                                                 dtype=centre.dtype) - 1)
        error = kinematics.inverse(draw.reshape(-1, 3)).error.reshape(n, -1)
        ok = (error <= tol).all(-1)
        if 2 * int(ok.sum()) < n:
            raise ValueError(f"only {int(ok.sum())} of {n} via point sets drawn within "
                             f"radius = {radius} m are reachable: choose a smaller radius")
        kept.append(draw[ok])
        count += int(ok.sum())
    return torch.cat(kept)[:n]


class ViaPointNetwork(nn.Module):
    """An MLP from via point targets ``(*batch, M, P)`` to ProMP mean weights ``(*batch, N)``.

    ``mean = base.mean + MLP((targets - centre) / radius)``: the inputs are normalised to
    about [-1, 1], the last layer starts at zero, so an untrained network predicts the
    fitted ProMP. The covariance is the base ProMP's (:meth:`promp`).

    Parameters
    ----------
    base : ProMP
        The ProMP fitted to the demonstrations (unbatched); its mean, covariance and basis
        are kept as buffers and settings.
    centre : torch.Tensor
        ``(M, P)`` the targets' centre (e.g. :data:`~torch_rwpo.tasks.iiwa.IIWA_TASK`).
    radius : float
        The targets' spread around ``centre``, for the normalisation.
    hidden : int
        Width of the hidden layers.
    layers : int
        Number of hidden layers, >= 1.

    Examples
    --------
    >>> import torch
    >>> from torch_rwpo import ProMP
    >>> base = ProMP(2, 4)
    >>> net = ViaPointNetwork(base, centre=torch.zeros(3, 2), radius=0.1, hidden=16)
    >>> net(torch.zeros(5, 3, 2)).shape
    torch.Size([5, 8])
    """

    base_mean: torch.Tensor
    base_cov: torch.Tensor
    centre: torch.Tensor

    def __init__(self, base: ProMP, *, centre, radius: float = IIWA_TARGET_RADIUS,
                 hidden: int = 256, layers: int = 2):
        super().__init__()
        if not isinstance(base, ProMP) or base.batch_shape:
            raise TypeError(f"base must be an unbatched ProMP, got {base!r}")
        centre = as_tensor(centre, "centre", dtype=base.dtype, device=base.device)
        if centre.ndim != 2:
            raise ValueError(f"centre must have shape (M, P), got {tuple(centre.shape)}")
        self.radius = check_positive(radius, "radius")
        check_int(hidden, "hidden", minimum=1)
        check_int(layers, "layers", minimum=1)
        self.n_dofs, self.n_basis, self.width = base.n_dofs, base.n_basis, base.width
        self.register_buffer("base_mean", base.mean.detach().clone())
        self.register_buffer("base_cov", base.cov.detach().clone())
        self.register_buffer("centre", centre.clone())
        sizes = [centre.numel()] + [hidden] * layers
        blocks: list[nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:], strict=True):
            blocks += [nn.Linear(a, b), nn.SiLU()]
        last = nn.Linear(hidden, base.n_weights)
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
        self.mlp = nn.Sequential(*blocks, last).to(dtype=base.dtype, device=base.device)

    def forward(self, targets: torch.Tensor) -> torch.Tensor:
        """Mean weights ``(*batch, N)`` for targets ``(*batch, M, P)``."""
        if not isinstance(targets, torch.Tensor) or targets.shape[-2:] != self.centre.shape:
            what = tuple(targets.shape) if isinstance(targets, torch.Tensor) else type(targets)
            raise ValueError(f"targets must have shape (*batch, M, P) = (*batch, "
                             f"{', '.join(map(str, self.centre.shape))}), got {what}")
        x = ((targets - self.centre) / self.radius).flatten(-2)
        return self.base_mean + self.mlp(x)

    def promp(self, targets: torch.Tensor) -> ProMP:
        """The predicted ProMPs, ``batch_shape = targets.shape[:-2]``, with the base
        covariance; differentiable in the network's parameters."""
        mean = self(targets)
        cov = self.base_cov.expand(*mean.shape, mean.shape[-1])
        return ProMP.from_distribution(mean, cov, n_dofs=self.n_dofs, width=self.width)


def via_point_distances(weights: torch.Tensor, targets: torch.Tensor, kinematics,
                        basis: torch.Tensor,
                        phases: Sequence[float | None] = IIWA_TASK_PHASES) -> torch.Tensor:
    """End-effector distances of the trajectories of ``weights`` to their via points.

    Parameters
    ----------
    weights : torch.Tensor
        ``(*batch, N)`` joint-space weights.
    targets : torch.Tensor
        ``(*batch, M, 3)`` via points (m).
    kinematics : Kinematics
        Its ``position`` maps the trajectories to the end effector.
    basis : torch.Tensor
        ``(T, K)`` basis of the trajectories' grid (``ProMP.basis(T)``).
    phases : sequence of float or None
        One per via point (None: the minimum distance over the trajectory).

    Returns
    -------
    torch.Tensor
        ``(M, *batch)`` distances (m), differentiable in ``weights`` and ``targets``.
    """
    if len(phases) != targets.shape[-2]:
        raise ValueError(f"phases must have one entry per via point ({targets.shape[-2]}), "
                         f"got {len(phases)}")
    traj = weights_to_trajectory(weights, basis)
    return torch.stack([ViaPoint(targets[..., m, :], phase=z, map=kinematics.position,
                                 name=f"via point {m + 1}")(traj)
                        for m, z in enumerate(phases)])


@dataclass(frozen=True)
class TrainingLog:
    """How :func:`train_network` went.

    Attributes
    ----------
    loss : torch.Tensor
        ``(steps,)`` the training loss per step, float64: through the kinematics
        (:func:`train_network`) the summed distances in m plus the penalties; from RWPO
        solutions (:func:`~torch_rwpo.tasks.amortised_solutions.train_on_solutions`) the
        weighted squared error of the mean weights.
    seconds : float
        Wall time of the training.
    cpu_seconds : float
        CPU time of the process during the training (all threads).
    """

    loss: torch.Tensor
    seconds: float
    cpu_seconds: float


def train_network(network: ViaPointNetwork, kinematics, *, steps: int = 2000,
                  batch_size: int = 256, lr: float = 3e-3, n_steps: int = 50,
                  radius: float = IIWA_TARGET_RADIUS, penalties: Penalties | None = None,
                  limit_margin: float = 0.02, limit_weight: float = 10.0,
                  generator: torch.Generator | None = None) -> TrainingLog:
    """Train a :class:`ViaPointNetwork` through the forward kinematics on random targets.

    Each step draws ``batch_size`` target sets uniformly in the cubes of
    :func:`sample_iiwa_targets` (without its IK check, which the training does not need),
    predicts their mean weights, and minimises the mean over the batch of the summed
    end-effector distances of the mean trajectories (``T = n_steps``) to the via points,
    plus ``penalties`` (e.g. RWPO's length and jerk penalties on the end-effector path,
    which keep the paths as short as RWPO's) and a
    :class:`~torch_rwpo.objectives.JointLimits` penalty (``limit_margin`` rad inside the
    limits, ``limit_weight``). Adam with a one-cycle learning-rate schedule peaking at
    ``lr``.

    Parameters
    ----------
    network : ViaPointNetwork
        Trained in place.
    kinematics : Kinematics
    steps, batch_size : int
        Optimiser steps and target sets per step.
    lr : float
        Peak learning rate.
    n_steps : int
        T of the training trajectories (evaluate on the grid you use, e.g. 100 steps).
    radius : float
        Half-width of the target cubes (m).
    penalties : Penalties, optional
        Added to every task's loss.
    limit_margin, limit_weight : float
        Of the joint limits' penalty.
    generator : torch.Generator, optional
        Source of the random targets (the network's initialisation uses torch's global
        generator: seed it with ``torch.manual_seed`` for a reproducible run).

    Returns
    -------
    TrainingLog
    """
    if not isinstance(network, ViaPointNetwork):
        raise TypeError(f"network must be a ViaPointNetwork, got {type(network).__name__}")
    check_int(steps, "steps", minimum=1)
    check_int(batch_size, "batch_size", minimum=1)
    lr = check_positive(lr, "lr")
    check_int(n_steps, "n_steps", minimum=2)
    radius = check_positive(radius, "radius")
    check_generator(generator)
    if penalties is not None and not isinstance(penalties, Penalties):
        raise TypeError(f"penalties must be a Penalties, got {type(penalties).__name__}")
    limits = JointLimits.of(kinematics, margin=limit_margin, weight=limit_weight)
    template = ProMP(network.n_dofs, network.n_basis, width=network.width,
                     dtype=network.base_mean.dtype, device=network.base_mean.device)
    basis = template.basis(n_steps)
    centre = network.centre

    def step_loss() -> torch.Tensor:
        targets = centre + radius * (2 * torch.rand(batch_size, *centre.shape,
                                                    generator=generator, dtype=centre.dtype,
                                                    device=centre.device) - 1)
        weights = network(targets)
        distances = via_point_distances(weights, targets, kinematics, basis)
        traj = weights_to_trajectory(weights, basis)
        cost = distances.sum(0) + limits(traj)
        return (cost if penalties is None else cost + penalties(traj)).mean()

    return optimise_network(network, step_loss, steps=steps, lr=lr)


def optimise_network(network: nn.Module, step_loss: Callable[[], torch.Tensor], *,
                     steps: int, lr: float) -> TrainingLog:
    """Minimise ``step_loss()`` (a new batch's scalar loss per call) over the network's
    parameters: ``steps`` Adam steps with a one-cycle learning-rate schedule peaking at
    ``lr``; the network is left in eval mode."""
    opt = torch.optim.Adam(network.parameters(), lr=lr)
    schedule = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps)
    losses = torch.empty(steps, dtype=torch.float64)
    tic, cpu = time.perf_counter(), time.process_time()
    network.train()
    for k in range(steps):
        loss = step_loss()
        opt.zero_grad()
        loss.backward()
        opt.step()
        schedule.step()
        losses[k] = float(loss.detach())
    network.eval()
    return TrainingLog(loss=losses, seconds=time.perf_counter() - tic,
                       cpu_seconds=time.process_time() - cpu)
