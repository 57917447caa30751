"""Relevance Weighted Policy Optimization (Ewerton et al. 2018; thesis 2.2 and 3)."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from torch_rwpo._checks import (
    broadcast_shapes,
    check_bool,
    check_callable,
    check_fraction,
    check_int,
    check_positive,
    first_line,
)
from torch_rwpo._memory import check_history_size, check_rwpo_sizes
from torch_rwpo.basis import (
    gaussian_basis,
    unchecked_weights_to_trajectory,
    weights_to_trajectory,
)
from torch_rwpo.compiling import CompiledOrEager
from torch_rwpo.diagnostics import (
    REPORT_SAMPLES,
    ObjectiveReport,
    PrecisionWarning,
    UnreachedWarning,
    task_scale,
    unreached_message,
    unresolved_message,
)
from torch_rwpo.numerics import ordered_bmm, ordered_matmul, squared_norm
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.objectives.path_order import (
    default_phase_gap,
    ordered_steps,
    outside,
    phase_windows,
    window_steps,
)
from torch_rwpo.objectives.via_point import check_objectives
from torch_rwpo.packaged import PackagedOrEager
from torch_rwpo.progress import Progress
from torch_rwpo.promp import ProMP
from torch_rwpo.relevance import (
    FixedRelevance,
    PCCRelevance,
    Relevance,
    SigmoidRelevance,
    UniformRelevance,
    check_relevances,
)
from torch_rwpo.runs.checkpoint import (
    Checkpoint,
    CheckpointWriteError,
    CheckpointWriter,
    check_checkpoint_path,
    expected_sizes,
    read_checkpoint,
    refuse_existing,
)
from torch_rwpo.runs.fingerprint import differences, fingerprint, seed_fingerprint
from torch_rwpo.runs.history import HistoryRecorder
from torch_rwpo.runs.interrupt import RunInterrupted, StopRequest
from torch_rwpo.rwr import TEMPERATURES, VARIANCE_UPDATES, unchecked_rwr_update
from torch_rwpo.streams import TaskGenerators, normal, task_generators
from torch_rwpo.units import units_of

__all__ = ["RWPO", "RWPOResult", "History", "IterationInfo"]

Objective = Callable[[torch.Tensor], torch.Tensor]

REFINE_SUBSTEPS = 4
"""How much finer than the steps the path around a via point without a phase is evaluated
for its reported distance (:meth:`RWPO.distances`)."""
# the phases between a step and its neighbours, in steps: -3/4, ..., -1/4, 1/4, ..., 3/4
_SUBSTEP_OFFSETS = tuple(k / REFINE_SUBSTEPS for k in range(1 - REFINE_SUBSTEPS, REFINE_SUBSTEPS)
                         if k)


@dataclass(frozen=True)
class History:
    """Per iteration and objective statistics over the samples of that objective's update.

    Each field is ``(iterations, O, *batch)``, float64. The samples of objective o's
    update are drawn with the relevance-scaled variances ``var * f_o``, so they spread
    less than samples of the whole distribution (:attr:`RWPOResult.report`). ``cost`` is
    what the rewards are computed from: the distance plus the penalties.
    """

    cost_mean: torch.Tensor
    cost_min: torch.Tensor
    cost_max: torch.Tensor
    distance_mean: torch.Tensor
    distance_min: torch.Tensor
    distance_max: torch.Tensor


@dataclass(frozen=True)
class IterationInfo:
    """What a ``callback`` sees after each iteration: return True from it to stop."""

    iteration: int
    mean: torch.Tensor
    var: torch.Tensor
    distance_mean: torch.Tensor


@dataclass(frozen=True)
class RWPOResult:
    """The outcome of :meth:`RWPO.run`.

    Attributes
    ----------
    promp : ProMP
        The optimised ProMP, ``N(mean, diag(var))``.
    relevances : torch.Tensor
        ``(O, *batch, N)``, the last ones used.
    history : History
        Per iteration and objective statistics.
    objective_names : list of str
    n_steps : int
        T of the trajectories the objectives saw.
    targets : list of torch.Tensor or None
        Per objective, the via point's target ``(P,)`` or ``(*batch, P)``; None for
        objectives that are not :class:`~torch_rwpo.objectives.ViaPoint`.
    phases : list of float or None
        Per objective, the via point's phase (None: the closest point, or not a via point).
    iterations : int
        Iterations run (fewer than asked when it converged or a callback stopped it).
    converged : bool
        Whether the convergence test stopped the run.
    seconds : float
        Wall time of the run, relevances included.
    relevance_seconds : float
        The part of ``seconds`` spent computing relevances.
    report : ObjectiveReport
        How each objective ended: the distances of trajectories sampled from ``promp``,
        and which via points were reached (:mod:`torch_rwpo.diagnostics`).
    units : list of str or None, optional
        Per objective, the unit of its distances (:func:`torch_rwpo.units.unit_of`: "m"
        for end-effector via points), for what is printed; None (a result loaded from a
        file): bare numbers.
    """

    promp: ProMP
    relevances: torch.Tensor
    history: History
    objective_names: list[str]
    n_steps: int
    targets: list[torch.Tensor | None]
    phases: list[float | None]
    iterations: int
    converged: bool
    seconds: float
    relevance_seconds: float
    report: ObjectiveReport
    units: list[str | None] | None = None

    def __repr__(self) -> str:
        """A summary: the run, the ProMP and how each objective ended (the tensors are
        the attributes)."""
        state = "converged" if self.converged else "not converged"
        lines = [f"RWPOResult({self.iterations} iterations, {state}, {self.seconds:.2f} s "
                 f"(relevances {self.relevance_seconds:.2f} s), {self.promp!r}"]
        lines += [f"  {line}" for line in self.report.summary(self.objective_names,
                                                                 self.units)]
        return "\n".join(lines) + ")"


class RWPO:
    """Relevance Weighted Policy Optimization of a ProMP towards objectives.

    Per iteration and per objective o in order: sample ``samples`` weight vectors from
    ``N(mean, diag(var * f_o))``, cost ``c = d_o + penalties``, normalised rewards
    ``softmax(-beta c / std(c))`` (``temperature="relative"``) or ``softmax(-beta c)``
    (``"absolute"``, the thesis'), RWR update of the mean, and
    ``var <- (1 - f_o) var + f_o v`` with ``v`` the reward-weighted second moment of the
    samples around the mean they were drawn from (irrelevant weights keep their variance).
    The ProMP's diagonal variances start the run.

    At the defaults nothing depends on the units of the task: the temperature is relative
    to the spread of the costs, and the PCC perturbation and the variance floor are
    relative to the initial variance of the weights. A task in millimetres gives the result
    of the same task in metres, times 1000.

    Parameters
    ----------
    promp : ProMP
        Initial distribution (e.g. fitted to demonstrations), any ``batch_shape``.
    objectives : sequence of callables
        :class:`~torch_rwpo.objectives.ViaPoint` or any ``(..., T, D) -> (...)`` cost.
    samples : int
        Weight samples per objective update (thesis: 120).
    beta : float
        Inverse temperature of the rewards. With ``temperature="relative"`` (default) it
        is dimensionless: the costs are divided by their standard deviation over the
        samples of each update, so the selection pressure stays the same as the costs
        shrink and whatever their units. With ``"absolute"`` it is the thesis'
        beta_policy in 1 / cost units (thesis: 200 for 1 m tasks).
    temperature : {"relative", "absolute"}
        How ``beta`` applies to the costs (:func:`~torch_rwpo.rwr.reward_weights`).
    n_steps : int
        T of the trajectories the objectives see (thesis 3D tasks: 80).
    relevance : Relevance, {"pcc", "sigmoid", "uniform"} or torch.Tensor
        How relevances are found (:mod:`torch_rwpo.relevance`): a strategy such as
        ``PCCRelevance(samples=100_000, rescale="max")``; "pcc", "sigmoid" and "uniform"
        are ``PCCRelevance()`` (thesis 3.1, threshold-rescaled), ``SigmoidRelevance()`` and
        ``UniformRelevance()`` (plain RWR); a ``(O, N)`` / ``(O, *batch, N)`` tensor in
        [0, 1] is ``FixedRelevance(tensor)``.
    relevance_every : int, optional
        Recompute the relevances every k iterations; once at the start when None.
    penalties : Penalties, optional
        Length and jerk penalties added to every objective's cost.
    var_floor : float
        Lower bound of the variances, relative to the mean initial variance of the
        weights, so that the distribution never collapses to a point.
    reach_tolerance : float
        A via point counts as reached when the trajectories sampled from the optimised
        distribution end, on average, within this fraction of the task's scale (the extent
        of the initial mean trajectory in the via point's space, its target included).
        A run that leaves one short says so in :attr:`RWPOResult.report` and in one
        :class:`~torch_rwpo.diagnostics.UnreachedWarning`.
    variance_update : {"sampling_mean", "weighted_mean"}
        Where ``v`` is centred (:func:`~torch_rwpo.rwr.rwr_update`): around the mean the
        samples were drawn from, as both of the RWPO authors' implementations do (default),
        or around the new weighted mean, which shrinks ``v`` by the squared step and
        freezes the optimiser short of far via points.
    phase_gap : float, optional
        The least phase between consecutive via points along the path, in [0, 0.5); by
        default two spacings of the basis functions, at most ``1 / (2 (M - 1))`` for M
        via points (:func:`~torch_rwpo.objectives.path_order.default_phase_gap`). Via
        points without a phase are measured where the trajectory passes closest to them
        (thesis eq. 2.6), but in the order the list gives them: each at least
        ``phase_gap`` after the via point listed before it and before the one listed after
        it, phased or not (:mod:`~torch_rwpo.objectives.path_order`: an exact ordered
        assignment per trajectory, between the steps too). Alone, the closest point can
        settle on a neighbour's phase, where both pull the same weights and neither is
        reached. A lone via point without a phase and without phased neighbours is the
        plain minimum over the path.
    tol, window : float, int
        Convergence stop: after at least ``2 * window`` iterations, stop once the mean
        distance of every objective, averaged over the last ``window`` iterations, changed by
        less than ``tol`` from the ``window`` before. Off when ``tol`` is None.
    compile : bool or "package"
        True: ``torch.compile`` the relevance evaluation (:meth:`distances`) and the
        iteration (every objective's update, one graph): fused kernels instead of many
        small ops and passes over memory, after a one-off compilation of a few seconds
        (cached on disk by inductor for later processes, which still import dynamo and
        trace the iteration); docs/performance.md says when it pays off. ``"package"``:
        the iteration and the relevance evaluation as AOTInductor packages
        (:class:`~torch_rwpo.packaged.PackagedOrEager`), compiled by the first process on
        a machine (about a minute each) and loaded by every later one with the same task,
        shapes, dtype, torch and ATen capability in milliseconds, without dynamo. Either
        way the random numbers are drawn outside the graph, so ``generator`` keeps its
        meaning and the results equal eager ones to rounding; and either falls back to
        eager, with a warning, where compiling fails.
    generator : torch.Generator or sequence of torch.Generator, optional
        Source of all randomness: the same seed gives the same run. Checked here (a
        ``torch.Generator`` on the ProMP's device type), not at the first iteration. A
        sequence (or :class:`~torch_rwpo.streams.TaskGenerators`) of one generator per task
        of a batched ProMP (row-major over ``batch_shape``) gives each task its own random
        stream: task b draws exactly the noise it draws unbatched with generator b, and
        every sum over samples, the report's included, adds in an order fixed by the
        number of samples (:func:`~torch_rwpo.numerics.ordered_sum`), so its run does not
        depend on the tasks beside it: in float32 task b's result is bit for bit the
        unbatched run with the one-generator sequence ``[generator b]`` (a checkpoint saves
        all the states). One ``torch.Generator`` takes torch's faster reductions instead.
    """

    def __init__(self, promp: ProMP, objectives: Sequence[Objective], *, samples: int = 120,
                 beta: float = 4.0, n_steps: int = 100, relevance="pcc",
                 relevance_every: int | None = None,
                 penalties: Penalties | None = None, var_floor: float = 1e-10,
                 tol: float | None = None, window: int = 10, reach_tolerance: float = 0.01,
                 variance_update: str = "sampling_mean", temperature: str = "relative",
                 phase_gap: float | None = None,
                 compile: bool = False,
                 generator: torch.Generator | None = None):
        if not isinstance(promp, ProMP):
            raise TypeError(f"promp must be a ProMP, got {type(promp).__name__}")
        objectives, self.names = check_objectives(objectives)
        self.promp = promp
        self.objectives = objectives
        self.samples = check_int(samples, "samples", minimum=2)
        self.beta = check_positive(beta, "beta")
        if temperature not in TEMPERATURES:
            raise ValueError(f"temperature must be one of {TEMPERATURES}, got {temperature!r}")
        self.temperature = temperature
        if temperature == "relative" and self.beta > 50:
            warnings.warn(f"beta = {self.beta:g} with temperature='relative': beta is "
                          f"relative to the spread of the costs, and values above ~10 keep "
                          f"only the best few samples. The thesis' beta = 200 is absolute: "
                          f"pass temperature='absolute' for it.", stacklevel=2)
        self.n_steps = check_int(n_steps, "n_steps", minimum=2)
        self.relevance = _relevance_strategy(relevance)
        self.relevance.check(len(self.objectives), promp.mean)
        self.relevance_every = (None if relevance_every is None
                                else check_int(relevance_every, "relevance_every", minimum=1))
        if penalties is not None and not isinstance(penalties, Penalties):
            raise TypeError(f"penalties must be a Penalties, got {type(penalties).__name__}")
        self.penalties = penalties
        self.var_floor = check_positive(var_floor, "var_floor", allow_zero=True)
        self.tol = None if tol is None else check_positive(tol, "tol")
        self.window = check_int(window, "window", minimum=1)
        self.reach_tolerance = check_positive(reach_tolerance, "reach_tolerance")
        if variance_update not in VARIANCE_UPDATES:
            raise ValueError(f"variance_update must be one of {VARIANCE_UPDATES}, got "
                             f"{variance_update!r}")
        self.variance_update = variance_update
        if phase_gap is None:
            phase_gap = default_phase_gap(promp.n_basis, sum(isinstance(o, ViaPoint)
                                                             for o in self.objectives))
        self.phase_gap = check_fraction(phase_gap, "phase_gap")
        if not self.phase_gap < 0.5:
            raise ValueError(f"phase_gap must lie in [0, 0.5), got {phase_gap!r}")
        generator = task_generators(generator)
        if generator is not None and generator.device.type != promp.device.type:
            raise ValueError(f"generator is on {generator.device} but the ProMP on "
                             f"{promp.device}: pass torch.Generator(device="
                             f"{str(promp.device)!r})")
        tasks = math.prod(promp.batch_shape)
        if isinstance(generator, TaskGenerators) and len(generator) != tasks:
            raise ValueError(f"generator holds {len(generator)} task generators but the "
                             f"ProMP's batch_shape {tuple(promp.batch_shape)} has {tasks} "
                             f"tasks: give one generator per task")
        if not (isinstance(compile, bool) or isinstance(compile, str) and compile == "package"):
            raise TypeError(f"compile must be True, False or 'package', got "
                            f"{type(compile).__name__} {compile!r}")
        self.compile = compile
        self.generator = generator
        # per-task streams ask for batch invariance: sums over samples in a fixed order
        self._ordered = isinstance(generator, TaskGenerators)
        self._seed_fingerprint = seed_fingerprint(self._rng())  # before anything draws
        check_rwpo_sizes(self)  # before allocating: sizes that cannot fit are refused
        self.basis = promp.basis(self.n_steps)
        # the task's own variance scale (*batch, 1): what the PCC perturbation and the
        # variance floor are relative to
        variance = torch.diagonal(promp.cov, dim1=-2, dim2=-1).mean(-1, keepdim=True)
        self._weight_variance = variance.clamp_min(torch.finfo(promp.dtype).tiny)
        self._var_floor = self.var_floor * self._weight_variance
        self._check_objective_shapes()
        self._tolerance = self._tolerances()
        # each configuration is mapped once: via points that read their distance off
        # trajectories mapped whole (no phase, or a phase on a step) share them with the
        # penalties in each update if they measure in the penalties' space (e.g. both
        # through Kinematics.position), and with each other in `distances`
        reads = [_reads_whole(o, self.n_steps) for o in objectives]
        self._steps = [o.step(self.n_steps) if r else None for o, r in zip(objectives, reads,
                                                                              strict=True)]
        self._shares_penalty_map = [
            r and penalties is not None and penalties.map is not None
            and _same_map(o.map, penalties.map) for o, r in zip(objectives, reads, strict=True)]
        whole = [o.map for o in objectives if isinstance(o, ViaPoint) and o.phase is None]
        self._whole_map = [  # index into `whole` of the map a via point reads, or None
            next((k for k, m in enumerate(whole) if _same_map(m, o.map)), None) if r else None
            for o, r in zip(objectives, reads, strict=True)]
        self._set_route(objectives)
        # on CPU, inductor's cpp_wrapper calls a graph's kernels from C++ instead of Python,
        # which pays off for the small per-iteration graphs (docs/performance.md)
        options = {"cpp_wrapper": True} if promp.device.type == "cpu" else None
        # the warning of a failed compilation points at the caller of run/compute_relevances
        if compile == "package":
            # AOTInductor packages: only the first process on a machine compiles, a later
            # one loads them without dynamo (docs/performance.md, "The compile cache")
            self._package_key: dict | None = None
            self._packaged_distances = PackagedOrEager(
                self._step_distances_tuple, what="the RWPO distances",
                structure=self._package_structure, stacklevel=3)
            self._evaluate = self._packaged_step_distances
            self._packaged = PackagedOrEager(self._stacked_iteration, what="the RWPO iteration",
                                             structure=self._package_structure, stacklevel=2)
            self._update = self._packaged_iteration
        elif compile:
            self._evaluate = CompiledOrEager(self._step_distances, what="the RWPO distances",
                                             options=options, stacklevel=3)
            self._update = CompiledOrEager(self._iteration, what="the RWPO iteration",
                                           options=options, stacklevel=2)
        else:
            self._evaluate, self._update = self._step_distances, self._iteration


    def _set_route(self, objectives) -> None:
        """The via points measured exactly between the steps and along the route.

        ``_phase_basis``: per objective, the ``(1, K)`` basis at the phase of a via point
        whose phase falls between two steps (its distance is taken at that phase from the
        weights, not from the steps around it), else None. ``_route``: the indices of the
        via points without a phase whose ordered assignment matters (several, or one with
        a window narrower than the path), in the list's order; ``_route_steps``: their
        windows of steps; ``_gap_steps``: the phase gap in steps.
        """
        n = self.n_steps
        self._phase_basis = [
            self.promp.basis_at(o.phase) if isinstance(o, ViaPoint) and o.phase is not None
            and o.step(n) is None else None for o in objectives]
        vias = [i for i, o in enumerate(objectives) if isinstance(o, ViaPoint)]
        windows: list = [None] * len(objectives)
        for i, w in zip(vias, phase_windows([objectives[i].phase for i in vias], self.phase_gap),
                        strict=True):
            windows[i] = None if w is None else window_steps(w, n)
        route = [i for i, w in enumerate(windows) if w is not None]
        if len(route) == 1 and windows[route[0]] == (0, n - 1):
            route = []
        self._route = route
        self._route_steps = [windows[i] for i in route]
        # (M, 1, ..., 1) each, a 1 per batch dim: the windows' first and last steps
        shape = (len(route), *(1,) * len(self.promp.batch_shape))
        self._route_bounds = tuple(torch.tensor([w[e] for w in self._route_steps],
                                                device=self.promp.device).reshape(shape)
                                   for e in (0, 1))
        tiny = torch.finfo(self.promp.dtype).tiny
        self._route_scale = (1.0 / self._tolerance[route].clamp_min(tiny))[..., None] if route \
            else None
        self._route_mask = outside(n, *self._route_bounds, self.promp.mean)  # (M, 1.., T)
        self._unbatched = not self.promp.batch_shape
        # the route's targets by the map they share: (their places on the route, the targets
        # stacked (m, *target batch, P), the map), for its profiles on the mean
        groups: dict[int, list[int]] = {}
        for j, i in enumerate(route):
            groups.setdefault(self._whole_map[i], []).append(j)
        self._route_groups = [
            (places, torch.stack(torch.broadcast_tensors(
                *(objectives[route[j]].target.to(dtype=self.promp.dtype, device=self.promp.device)
                  for j in places))), objectives[route[places[0]]].map)
            for places in groups.values()]
        self._gap_steps = round(self.phase_gap * (n - 1))

    # ------------------------------------------------------------------ validation
    def _check_objective_shapes(self):
        p = self.promp
        for name, obj in zip(self.names, self.objectives, strict=True):
            # a via point's targets (*batch, P) must be one per task of the ProMP's batch
            # (or shared): (2, 3) for an unbatched ProMP broadcast against the probe's
            # samples below, and failed later, far from its cause
            if isinstance(obj, ViaPoint):
                batch = tuple(obj.target.shape[:-1])
                try:
                    fits = broadcast_shapes(batch, p.batch_shape) == p.batch_shape
                except RuntimeError:
                    fits = False
                if not fits:
                    size = obj.target.shape[-1]
                    wanted = (f"one target ({size},)" if not p.batch_shape else
                              f"one target per task {(*p.batch_shape, size)} or one for "
                              f"all ({size},)")
                    raise ValueError(
                        f"objective {name!r}: its target has shape (*batch, P) = "
                        f"{tuple(obj.target.shape)}, whose batch dims {batch} do not fit the "
                        f"ProMP's batch_shape {tuple(p.batch_shape)}: give {wanted}, or "
                        f"batch the ProMP (ProMP(..., batch_shape={batch}))")
        traj = weights_to_trajectory(p.mean.expand(2, *p.mean.shape), self.basis)
        for name, obj in zip(self.names, self.objectives, strict=True):
            try:
                cost = obj(traj)
            except Exception as err:  # noqa: BLE001 - a user's objective: say which one failed
                raise ValueError(f"objective {name!r} failed on trajectories (S, *batch, T, D) ="
                                 f" {tuple(traj.shape)}: {type(err).__name__}: {err}") from err
            if isinstance(cost, torch.Tensor) and not cost.is_floating_point():
                raise TypeError(f"objective {name!r} must return floating costs, got dtype "
                                f"{cost.dtype}")
            if not isinstance(cost, torch.Tensor) or cost.shape != (2, *p.batch_shape):
                shape = tuple(cost.shape) if isinstance(cost, torch.Tensor) else type(cost)
                raise ValueError(f"objective {name!r} must map trajectories (S, *batch, T, D) ="
                                 f" {tuple(traj.shape)} to costs (S, *batch) = "
                                 f"{(2, *p.batch_shape)}, got {shape}")
        if self.penalties is not None:  # its map must keep the steps (Penalties.mapped)
            self.penalties(traj)

    def _tolerances(self) -> torch.Tensor:
        """``(O, *batch)``: ``reach_tolerance`` times each via point's task scale (NaN for
        other objectives)."""
        p = self.promp
        mean = _mean_trajectory(p.mean, self.basis, self._ordered)  # (*batch, T, D)
        nan = torch.full(tuple(p.batch_shape), float("nan"), dtype=p.dtype, device=p.device)
        out = []
        for name, obj in zip(self.names, self.objectives, strict=True):
            if isinstance(obj, ViaPoint):
                mapped = mean if obj.map is None else obj.map(mean)
                target = obj.target.to(device=p.device)
                scale = task_scale(mapped, target, ordered=self._ordered)
                out.append(self.reach_tolerance * scale.expand_as(nan).to(p.dtype))
                message = unresolved_message(name, mapped, target, out[-1])
                if message is not None:  # called by __init__: the warning points at its caller
                    warnings.warn(message, PrecisionWarning, stacklevel=3)
            else:
                out.append(nan)
        return torch.stack(out)

    def report(self, mean: torch.Tensor, var: torch.Tensor,
               history: torch.Tensor | None = None) -> ObjectiveReport:
        """How each objective ends for ``N(mean, diag(var))`` (``(*batch, N)`` each):
        distances of :data:`~torch_rwpo.diagnostics.REPORT_SAMPLES` trajectories sampled
        with a fixed seed, against the via points' tolerances; ``history``, the run's mean
        distances per iteration ``(iterations, O, *batch)``, tells which stalled."""
        generator = torch.Generator(device=mean.device).manual_seed(0)
        distances = []
        # every task gets the same noise, the noise an unbatched run draws: a task's report
        # does not depend on the batch it ran in
        ones = (1,) * (mean.ndim - 1)
        for _ in range(0, REPORT_SAMPLES, 125):  # chunks: large batches stay in memory
            eps = torch.randn(125, *ones, mean.shape[-1], dtype=mean.dtype,
                              device=mean.device, generator=generator)
            distances.append(self.distances(torch.addcmul(mean, var.sqrt(), eps)))
        return ObjectiveReport.from_distances(torch.cat(distances, 1), self._tolerance,
                                              history, ordered=self._ordered)

    # ------------------------------------------------------------------ evaluation
    def distances(self, w: torch.Tensor, *, between_steps: bool = True) -> torch.Tensor:
        """Distances ``(O, R, *batch)`` of the trajectories of weights ``(R, *batch, N)``.

        Via points without a phase map the trajectories once per map, and via points with
        a phase on a step read their distance off those mapped trajectories; a phase
        between two steps is evaluated exactly there. Via points without a phase along the
        route (``phase_gap``) get the ordered assignment of each trajectory, and, with
        ``between_steps``, their distance is refined between the steps around it: the
        basis evaluated :data:`REFINE_SUBSTEPS` times finer there, so the distance is that
        of the continuous path, not of its steps (the report's). Without, it is the
        distance of the closest step (the cost the updates optimise, which the relevances
        are computed on).
        """
        traj = weights_to_trajectory(w, self.basis)
        mapped: dict[int, torch.Tensor] = {}  # index of a shared map: mapped trajectories
        out = []
        for obj, step, k, psi in zip(self.objectives, self._steps, self._whole_map,
                                     self._phase_basis, strict=True):
            if psi is not None:
                out.append(_distance_at_phase(obj, w, psi))
                continue
            if k is None:
                out.append(obj(traj))
                continue
            if k not in mapped:
                mapped[k] = traj if obj.map is None else obj.map(traj)
            out.append(_read_distance(obj, step, mapped[k]))
        if self._route:
            profiles = [self.objectives[i].squared_profile(mapped[self._whole_map[i]])
                        for i in self._route]  # (R, *batch, T) each
            steps = ordered_steps(self._route_costs(profiles),
                                  *zip(*self._route_steps, strict=True), self._gap_steps)
            for i, profile, step, window in zip(self._route, profiles, steps,
                                                self._route_steps, strict=True):
                out[i] = (self._refined(self.objectives[i], w, profile, step, window)
                          if between_steps
                          else torch.gather(profile, -1, step[..., None])[..., 0].sqrt())
        return torch.stack(out)

    def _step_distances(self, w: torch.Tensor) -> torch.Tensor:
        """:meth:`distances` at the steps (``between_steps=False``): what the updates
        optimise, and so what the relevances are computed on."""
        return self.distances(w, between_steps=False)

    def _step_distances_tuple(self, w: torch.Tensor) -> tuple[torch.Tensor]:
        """:meth:`_step_distances` as a one-tuple, for the package."""
        return (self._step_distances(w),)

    def _packaged_step_distances(self, w: torch.Tensor) -> torch.Tensor:
        """:meth:`_step_distances` run from its package (``compile="package"``), one per
        shape of ``w`` (the relevance strategies call it with one shape)."""
        return self._packaged_distances(w)[0]

    def _route_costs(self, profiles) -> torch.Tensor:
        """``(M, ..., T)``: the route's distances per step, each divided by its via point's
        tolerance, so that via points in different units count alike; ``profiles``, the
        squared distances: a sequence of M ``(..., T)`` tensors, or one ``(M, ..., T)``."""
        if not isinstance(profiles, torch.Tensor):
            profiles = torch.stack(torch.broadcast_tensors(*profiles))
        costs = profiles.sqrt()  # (M, ..., T)
        scale = self._route_scale  # (M, *batch, 1), aligned right after M
        return costs * scale.reshape(len(scale), *(1,) * (costs.ndim - scale.ndim),
                                     *scale.shape[1:])

    def _refined(self, objective: ViaPoint, w: torch.Tensor, profile: torch.Tensor,
                 step: torch.Tensor, window: tuple[int, int]) -> torch.Tensor:
        """The distance ``(R, *batch)`` of the trajectories of ``w`` ``(R, *batch, N)`` to
        ``objective`` near their steps ``step``: the smaller of the step's (``profile``,
        squared, ``(R, *batch, T)``) and of the path between it and its neighbours inside
        the ``window``, evaluated :data:`REFINE_SUBSTEPS` times finer."""
        p = self.promp
        offsets = torch.tensor(_SUBSTEP_OFFSETS, dtype=w.dtype, device=w.device)
        at = (step[..., None].to(w.dtype) + offsets).clamp(*window)  # (R, *batch, n)
        psi = gaussian_basis(at / (self.n_steps - 1), p.n_basis, width=p.width)
        # (R, *batch, n, K) @ (R, *batch, K, D) -> (R, *batch, n, D); with per-task
        # streams in an order that does not depend on the batch (a batched product's does)
        x = (ordered_bmm if self._ordered else torch.matmul)(
            psi, w.unflatten(-1, (p.n_dofs, p.n_basis)).transpose(-1, -2))
        between = objective.squared_profile(x if objective.map is None else objective.map(x))
        at_step = torch.gather(profile, -1, step[..., None])[..., 0]
        return torch.minimum(at_step, between.amin(-1)).sqrt()

    def _route_windows(self, mean: torch.Tensor) -> list:
        """Per objective, the window of steps that its update searches, or None: for a via
        point on the route, between the steps the ordered assignment gives its neighbours
        on the mean trajectory of ``mean`` ``(*batch, N)``, ``phase_gap`` from each, inside
        its own window.

        The windows are ``(first, last)`` ints (the updates take those steps as a view)
        for a lone via point on the route, which needs no assignment, and for an unbatched
        run in eager mode; otherwise additive masks ``(*batch, T)``
        (:func:`~torch_rwpo.objectives.path_order.outside`). In an unbatched eager run,
        where each via point's own closest step already keeps the order and the gaps, that
        is the assignment (the lower bound of every other), and the dynamic programme is
        skipped.
        """
        out: list = [None] * len(self.objectives)
        if len(self._route) == 1:
            out[self._route[0]] = self._route_steps[0]
        if len(self._route) < 2:
            return out
        traj = _mean_trajectory(mean, self.basis, self._ordered)  # (*batch, T, D)
        groups = []
        for _, targets, map in self._route_groups:  # one map, one profile per group
            x = traj if map is None else map(traj)
            # (m, *batch, T): (1, *batch, T, P) - (m, *target batch, 1, P)
            groups.append(squared_norm(x[None] - targets[..., None, :]))
        if len(groups) > 1:  # the via points back in the route's order
            profiles: list = [None] * len(self._route)
            for (places, _, _), profile in zip(self._route_groups, groups, strict=True):
                for j, p in zip(places, profile.unbind(0), strict=True):
                    profiles[j] = p
            groups = [torch.stack(torch.broadcast_tensors(*profiles))]
        profile = groups[0]  # (M, *batch, T) squared distances
        firsts, lasts = zip(*self._route_steps, strict=True)
        g = self._gap_steps
        if not torch.compiler.is_compiling() and self._unbatched:
            # each alone in its window (the squared distances have the costs' minima); the
            # programme only where that breaks the order
            t = (profile + self._route_mask).argmin(-1).tolist()
            if any(b - a < g for a, b in zip(t, t[1:], strict=False)):
                t = ordered_steps(self._route_costs(profile), firsts, lasts, g).tolist()
            for j, i in enumerate(self._route):
                low = min(max(t[j - 1] + g if j else 0, firsts[j]), lasts[j])
                high = t[j + 1] - g if j + 1 < len(t) else self.n_steps - 1
                out[i] = (low, max(min(high, lasts[j]), low))
            return out
        steps = ordered_steps(self._route_costs(profile), firsts, lasts, g)  # (M, *batch)
        # each window: from the step before (or the start) to the step after (or the end),
        # the gap from each, inside the via point's own window
        batch = (0, 0) * (steps.ndim - 1)  # F.pad's pairs run from the last dim to the first
        low = torch.nn.functional.pad(steps[:-1] + g, (*batch, 1, 0))
        high = torch.nn.functional.pad(steps[1:] - g, (*batch, 0, 1), value=self.n_steps - 1)
        own_first, own_last = self._route_bounds
        first = torch.minimum(torch.maximum(low, own_first), own_last)
        last = torch.maximum(torch.minimum(high, own_last), first)
        masks = outside(self.n_steps, first, last, mean)  # (M, *batch, T)
        for j, i in enumerate(self._route):
            out[i] = masks[j]
        return out

    def sample_distances(self, promp: ProMP, samples: int, *,
                         generator: torch.Generator | None = None) -> torch.Tensor:
        """Distances ``(O, S, *batch)`` of ``samples`` trajectories drawn from ``promp``."""
        return self.distances(promp.sample_weights(samples, generator=generator))

    def compute_relevances(self, mean: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
        """Relevances ``(O, *batch, N)`` around ``N(mean, diag(var))``, by the strategy,
        checked (:func:`~torch_rwpo.relevance.check_relevances`: the shape, finite, in
        [0, 1]; a ValueError or TypeError names the strategy otherwise)."""
        values = self.relevance(mean, var, self._evaluate, n_objectives=len(self.objectives),
                                n_basis=self.promp.n_basis,
                                weight_variance=self._weight_variance, generator=self.generator)
        return check_relevances(values, self.relevance, n_objectives=len(self.objectives),
                                mean=mean)

    def _iteration(self, mean: torch.Tensor, var: torch.Tensor, eps: torch.Tensor,
                   sd_relevances: Sequence[torch.Tensor], relevances: Sequence[torch.Tensor]):
        """One iteration: the RWR update of every objective in order.

        ``eps`` is ``(O, S, *batch, N)`` standard normal noise; ``relevances`` and their
        square roots ``sd_relevances`` hold one ``(*batch, N)`` tensor per objective.
        Returns the new ``mean`` and ``var`` and the distances and costs ``(O, S, *batch)``
        of the samples of each update.
        """
        windows = self._route_windows(mean)
        distances, costs = [], []
        for i, e in enumerate(eps.unbind(0)):
            mean, var, distance, cost = self._objective_update(
                i, mean, var, e, sd_relevances[i], relevances[i], windows[i])
            distances.append(distance)
            costs.append(cost)
        distances = torch.stack(distances)
        return mean, var, distances, distances if self.penalties is None else torch.stack(costs)

    def _stacked_iteration(self, mean, var, eps, sd_relevances, relevances):
        """:meth:`_iteration` with the relevances and their square roots stacked
        ``(O, *batch, N)``: a function of tensors alone, for the package."""
        return self._iteration(mean, var, eps, sd_relevances.unbind(0), relevances.unbind(0))

    def _packaged_iteration(self, mean, var, eps, sd_relevances, relevances):
        """The iteration run from its AOTInductor package (``compile="package"``)."""
        return self._packaged(mean, var, eps, torch.stack(sd_relevances),
                              torch.stack(relevances))

    def _package_structure(self) -> dict:
        """What the packaged iteration and distances read besides their inputs (their
        constants): the run's fingerprint without the settings that do not reach them (the
        seed, the relevance strategy, the stop), with the summation order and the
        tolerance of the route's costs. Computed once, by the first package's call."""
        if self._package_key is None:
            out = {k: v for k, v in fingerprint(self).items()
                   if not k.startswith("relevance") and k not in
                   ("seed", "generator state", "tol", "window", "compile")}
            out.update(ordered=self._ordered, reach_tolerance=self.reach_tolerance)
            self._package_key = out
        return self._package_key

    def _objective_update(self, i: int, mean, var, eps, sd_relevance, relevance, window):
        """The update of objective ``i``: samples ``w ~ N(mean, diag(var * f_o))`` from
        ``eps`` ``(S, *batch, N)``, their distances and costs ``(S, *batch)``, and the RWR
        update. A via point on the route searches its ``window`` of steps
        (:meth:`_route_windows`). Returns the new mean and var, the distances and the
        costs."""
        objective, step, psi = self.objectives[i], self._steps[i], self._phase_basis[i]
        w = torch.addcmul(mean, var.sqrt() * sd_relevance, eps)  # (S, *batch, N)
        traj = unchecked_weights_to_trajectory(w, self.basis)  # checked at construction
        if self._shares_penalty_map[i]:
            mapped = self.penalties.map(traj)
            distance = (_read_distance(objective, step, mapped) if window is None
                        else _window_distance(objective, mapped, window))
            cost = distance + self.penalties.of_mapped(mapped)
            if self.penalties.costs:
                cost = cost + self.penalties.of_trajectory(traj)
        else:
            if psi is not None:
                distance = _distance_at_phase(objective, w, psi)
            elif window is not None:
                mapped = traj if objective.map is None else objective.map(traj)
                distance = _window_distance(objective, mapped, window)
            else:
                distance = objective(traj)
            cost = distance if self.penalties is None else distance + self.penalties(traj)
        mean, var = unchecked_rwr_update(mean, var, w, cost, relevance, beta=self.beta,
                                         var_floor=self._var_floor,
                                         variance_update=self.variance_update,
                                         temperature=self.temperature, ordered=self._ordered)
        return mean, var, distance, cost

    def _raise_non_finite(self, iteration: int, mean, var, eps, sd_relevances,
                          relevances) -> None:
        """Replay the iteration that made the distribution NaN/Inf from the ``mean`` and
        ``var`` it started with, objective by objective, and name the first objective whose
        distances, penalties or update went non-finite."""
        def finite(t: torch.Tensor) -> bool:
            return bool(torch.isfinite(t).all())

        windows = self._route_windows(mean)
        for i, (name, e) in enumerate(zip(self.names, eps.unbind(0), strict=True)):
            mean, var, distance, cost = self._objective_update(
                i, mean, var, e, sd_relevances[i], relevances[i], windows[i])
            if not finite(distance):
                raise ValueError(f"objective {name!r} returned NaN/Inf at iteration "
                                 f"{iteration}: objectives must give finite costs")
            if not finite(cost):
                raise ValueError(f"the penalties of objective {name!r} are NaN/Inf at "
                                 f"iteration {iteration}")
            if not (finite(mean) and finite(var)):
                scale = ("relative to the spread of the costs" if self.temperature == "relative"
                         else f"times costs up to {float(cost.abs().max()):.3g}")
                raise ValueError(f"the update of objective {name!r} at iteration {iteration} "
                                 f"made the weight distribution NaN/Inf: its reward weights "
                                 f"overflow {mean.dtype} with beta = {self.beta:g} ({scale}); "
                                 f"use a smaller beta")
        raise ValueError(f"the weight distribution became NaN/Inf at iteration {iteration}")

    # ------------------------------------------------------------------ optimisation
    def run(self, iterations: int, *, callback: Callable[[IterationInfo], bool | None] | None
            = None, progress: bool = False, checkpoint=None, checkpoint_every: int | None = None,
            resume: bool = False, overwrite: bool = False) -> RWPOResult:
        """Optimise for up to ``iterations`` iterations.

        Parameters
        ----------
        iterations : int
            Maximum number of iterations (each updates every objective once), counted from
            the start of the run, resumed iterations included.
        callback : callable, optional
            Called with an :class:`IterationInfo` after each iteration; returning True stops.
            The run (objectives and callback included) executes under
            ``torch.inference_mode()``: clone what the callback keeps before using it with
            autograd. The result holds ordinary tensors.
        progress : bool
            Show the progress on stderr (:class:`~torch_rwpo.progress.Progress`: a bar
            with the rate and the ETA on a terminal, a line every 10 s in a log).
        checkpoint : str or Path, optional
            File for checkpoints (:mod:`torch_rwpo.runs.checkpoint`; the history goes to
            ``checkpoint.history`` next to it), written atomically every
            ``checkpoint_every`` iterations, when the run ends, when Ctrl-C or SIGTERM
            stops it, and, with the last good iterations, when an iteration fails (an
            objective that turns NaN, or raises). Before anything runs, its folder is
            checked to be writable, neither file may be a symbolic link, the file system
            must have room for the files' expected size (and the file-size limit allow
            them), and temporary files that killed writers left there are removed. A file
            already there is refused unless ``resume`` or ``overwrite`` is given. A
            checkpoint's cost does not grow with the run's length.
        checkpoint_every : int, optional
            Checkpoint interval; only at the end when None.
        resume : bool
            Continue from ``checkpoint`` instead of starting afresh: the result is
            bit-identical to an uninterrupted run of ``iterations`` iterations. The
            checkpoint must have been written by a run with the same settings
            (:mod:`torch_rwpo.runs.fingerprint`: objectives and their targets, phases and
            maps, basis, initial distribution, penalties, relevance strategy, seed, ...);
            otherwise, or if it holds no fingerprint, a ValueError names each differing
            setting. ``iterations`` counts from the start of the run: a checkpoint that
            holds as many is returned as it is (a finished run), fewer are continued, and
            more are refused (a run cannot go back). Without a ``generator``, the default
            generator's state is restored (its seed must be the one the run started with).
        overwrite : bool
            Start afresh even if ``checkpoint`` exists, replacing it (and its history) at
            the first checkpoint. Without it (and without ``resume``), an existing
            checkpoint is refused, so that forgetting ``resume=True`` never loses a run.

        Returns
        -------
        RWPOResult

        Raises
        ------
        RunInterrupted
            When Ctrl-C (SIGINT) or SIGTERM, in the main thread, stopped the run: after the
            iteration it was in, with the checkpoint written; the exception carries the
            result so far and the signal (:mod:`torch_rwpo.runs.interrupt`). A second
            signal stops at once, without saving.
        CheckpointWriteError
            When a checkpoint cannot be written during or at the end of the run (a full
            disk, a file-size limit, a folder turned read-only): the run stops there; the
            exception (an ``OSError``) carries the result so far, or the finished one, and
            names the last good checkpoint
            (:class:`~torch_rwpo.runs.checkpoint.CheckpointWriteError`).
        FileExistsError
            If ``checkpoint`` exists and neither ``resume`` nor ``overwrite`` is given.
        ValueError
            If an objective, its penalties or an update gives NaN/Inf (naming the objective
            whose update did, and beta when its rewards overflow; with a checkpoint, the
            iterations before it are saved and the message says so), the relevance strategy
            returns relevances of the wrong shape or outside [0, 1]
            (:func:`~torch_rwpo.relevance.check_relevances`), the checkpoint cannot be
            written (before the first iteration), or it cannot be resumed (see ``resume``).
        """
        check_int(iterations, "iterations", minimum=1)
        if callback is not None:
            check_callable(callback, "callback", "(IterationInfo) -> bool | None")
        check_bool(progress, "progress")
        check_bool(resume, "resume")
        check_bool(overwrite, "overwrite")
        if checkpoint is not None and not isinstance(checkpoint, (str, os.PathLike)):
            raise TypeError(f"checkpoint must be a file path (str or Path), got "
                            f"{type(checkpoint).__name__}")
        if checkpoint_every is not None:
            check_int(checkpoint_every, "checkpoint_every", minimum=1)
        if checkpoint is None and (checkpoint_every is not None or resume or overwrite):
            raise ValueError("checkpoint_every, resume and overwrite need a checkpoint file: "
                             "pass checkpoint=path")
        if resume and overwrite:
            raise ValueError("resume=True continues the checkpoint and overwrite=True "
                             "replaces it: pass one of them")
        check_history_size(iterations, len(self.objectives), self.promp.batch_shape)
        if checkpoint is not None:  # before any work: a run must not end unable to save
            self._check_checkpoint(checkpoint, iterations, resume=resume, overwrite=overwrite)
        start = time.perf_counter()
        p = self.promp
        n_obj = len(self.objectives)
        rng = self._rng()
        fingerprint = None if checkpoint is None else self._fingerprint()
        # inference mode: no autograd bookkeeping per op (docs/performance.md); the
        # result is built outside it from copies, so it holds ordinary tensors
        with torch.inference_mode(), StopRequest() as stop:
            if resume:
                state, log = self._load(checkpoint, fingerprint, iterations, rng)
                mean, var = state.mean.to(p.device), state.var.to(p.device)
                relevances = state.relevances.to(p.device)
                history = state.history.to(p.device)
                done, converged = state.iteration, state.converged
                earlier, relevance_seconds = state.seconds, state.relevance_seconds
            else:
                mean = p.mean.clone()
                var = torch.diagonal(p.cov, dim1=-2, dim2=-1).clamp_min(self._var_floor)
                history = HistoryRecorder(n_obj, p.batch_shape)
                log = None
                relevances = self.compute_relevances(mean, var)
                done, converged, earlier = 0, False, 0.0
                relevance_seconds = time.perf_counter() - start
            writer = (None if checkpoint is None else
                      CheckpointWriter(checkpoint, log, saved=done if resume else None))

            def save(rng_state=None, relevances_in_use=None) -> OSError | None:
                """Write the checkpoint; the OSError of a failed write, None if written."""
                try:
                    writer.save(Checkpoint(
                        iteration=done, mean=mean, var=var,
                        relevances=relevances if relevances_in_use is None
                        else relevances_in_use, history=history,
                        rng_state=rng.get_state() if rng_state is None else rng_state,
                        converged=converged, seconds=earlier + time.perf_counter() - start,
                        relevance_seconds=relevance_seconds, fingerprint=fingerprint))
                except OSError as err:
                    return err
                return None

            interrupted, failure = False, None
            rel, sd_rel = relevances.unbind(0), relevances.sqrt().unbind(0)
            bar = Progress(iterations, initial=done) if progress else None
            # closed also when an iteration raises: the bar ends on its own line
            with bar if bar is not None else contextlib.nullcontext():
                for it in range(done, done if converged else iterations):
                    if stop.requested:  # a signal: stop between iterations, with a checkpoint
                        interrupted = True
                        break
                    # the state this iteration starts from, which a failure saves
                    good = None if writer is None else (_clone_state(rng), relevances)
                    try:
                        if self.relevance_every and it and it % self.relevance_every == 0:
                            tic = time.perf_counter()
                            relevances = self.compute_relevances(mean, var)
                            rel, sd_rel = relevances.unbind(0), relevances.sqrt().unbind(0)
                            relevance_seconds += time.perf_counter() - tic
                        eps = normal((n_obj, self.samples), mean.shape[:-1], mean.shape[-1:],
                                     dtype=mean.dtype, device=mean.device,
                                     generator=self.generator)
                        new_mean, var_new, distance, cost = self._update(mean, var, eps,
                                                                         sd_rel, rel)
                        if not bool(torch.isfinite(new_mean).all()):
                            self._raise_non_finite(it, mean, var, eps, sd_rel, rel)
                    except Exception as err:
                        if writer is None:
                            raise
                        lost = save(_state_of(good[0]), good[1])
                        replacement = _with_saved(err, checkpoint, done, lost)
                        if replacement is err:
                            raise
                        raise replacement from err
                    mean, var = new_mean, var_new
                    history.add(distance, cost)
                    done = it + 1
                    if bar is not None:
                        bar.update(done)
                    if checkpoint_every and done % checkpoint_every == 0 and done < iterations:
                        failure = save()
                        if failure is not None:  # the disk filled up: stop, keep the result
                            break
                    if callback is not None or self.tol is not None:
                        recent = distance.mean(1)  # (O, *batch)
                        if callback is not None and callback(IterationInfo(it, mean, var, recent)):
                            break
                        if self.tol is not None:
                            history.remember(recent, 2 * self.window)
                            if self._converged(history):
                                converged = True
                                break
            if writer is not None and failure is None:
                failure = save()
            report = self.report(mean, var, history.fields()["distance_mean"])
        report = ObjectiveReport(*(t.clone() for t in dataclasses.astuple(report)))
        message = (None if interrupted or failure is not None
                   else unreached_message(report, self.names, units_of(self.objectives)))
        if message is not None:
            warnings.warn(message, UnreachedWarning, stacklevel=2)
        result = RWPOResult(promp=p.with_distribution(mean.clone(), torch.diag_embed(var)),
                            relevances=relevances.clone(), history=History(**history.fields()),
                            objective_names=list(self.names), n_steps=self.n_steps,
                            targets=[o.target.clone() if isinstance(o, ViaPoint) else None
                                     for o in self.objectives],
                            phases=[o.phase if isinstance(o, ViaPoint) else None
                                    for o in self.objectives],
                            iterations=done,
                            converged=converged,
                            seconds=earlier + time.perf_counter() - start,
                            relevance_seconds=relevance_seconds, report=report,
                            units=units_of(self.objectives))
        if failure is not None:
            raise CheckpointWriteError(result, checkpoint, writer.saved, iterations,
                                       failure) from failure
        if interrupted:
            raise RunInterrupted(result, checkpoint, iterations, stop.signal)
        return result

    # ------------------------------------------------------------------ checkpoints
    def _rng(self) -> torch.Generator:
        """The generator whose state a checkpoint saves: ``generator`` or the default one."""
        if self.generator is not None:
            return self.generator
        device = self.promp.device
        if device.type == "cuda":
            return torch.cuda.default_generators[device.index if device.index is not None
                                                 else torch.cuda.current_device()]
        return torch.default_generator

    def _fingerprint(self) -> dict:
        """What determines this run (:func:`~torch_rwpo.runs.fingerprint.fingerprint`): a
        resumed run must share it with the run that wrote the checkpoint."""
        return fingerprint(self)

    def _check_checkpoint(self, path, iterations: int, *, resume: bool,
                          overwrite: bool) -> None:
        """Before any work: the checkpoint files can be written, with room for their
        expected size, and a fresh run does not replace a checkpoint unasked."""
        p = self.promp
        state, history = expected_sizes(
            n_weights=p.n_weights, n_objectives=len(self.objectives),
            batch_shape=p.batch_shape, samples=self.samples, iterations=iterations,
            itemsize=p.mean.element_size(), rng_bytes=self._rng().get_state().numel())
        check_checkpoint_path(path, state=state, history=history)
        if not resume and not overwrite:
            refuse_existing(path)

    def _load(self, path, mine: dict, iterations: int, rng: torch.Generator):
        """The checkpoint at ``path`` and its history log, after checking that it belongs to
        this run (fingerprint ``mine``) and holds at most ``iterations`` iterations; puts
        its generator state into ``rng``."""
        state, log = read_checkpoint(path)
        lines = differences(state.fingerprint, mine)
        if lines:
            shown = "; ".join(lines[:4]) + (f"; and {len(lines) - 4} more" if len(lines) > 4
                                            else "")
            raise ValueError(f"checkpoint {path} was written by another run: {shown}. Resume "
                             f"with the settings that wrote it, or start afresh (without "
                             f"resume)")
        if state.iteration > iterations:
            raise ValueError(f"checkpoint {path} holds {state.iteration} iterations, more than "
                             f"the {iterations} asked for (iterations counts from the start of "
                             f"the run): ask for at least {state.iteration}, or start afresh")
        size = rng.get_state().numel()
        if state.rng_state.numel() != size:
            raise ValueError(f"checkpoint {path} is malformed: its rng_state has "
                             f"{state.rng_state.numel()} bytes, the state of a {rng.device} "
                             f"generator has {size}")
        try:
            rng.set_state(state.rng_state)
        except (RuntimeError, ValueError) as err:
            raise ValueError(f"checkpoint {path} is malformed: its rng_state is not a state "
                             f"of a {rng.device} generator ({first_line(err)})") from err
        return state, log

    def _converged(self, history: HistoryRecorder) -> bool:
        w = self.window
        if len(history.recent) < 2 * w:
            return False
        per_iteration = torch.stack(list(history.recent))  # (2w, O, *batch)
        before, recent = per_iteration[:w].mean(0), per_iteration[w:].mean(0)
        return bool(((recent - before).abs() < self.tol).all())


def _clone_state(rng: torch.Generator):
    """A cheap copy of ``rng``'s state (a generator, where it can be cloned), read by
    :func:`_state_of` only when an iteration fails."""
    try:
        return rng.clone_state()
    except (AttributeError, RuntimeError):
        return rng.get_state()


def _state_of(saved) -> torch.Tensor:
    return saved.get_state() if isinstance(saved, torch.Generator) else saved


def _with_saved(err: Exception, checkpoint, done: int, lost: OSError | None) -> Exception:
    """``err`` of a failed iteration, saying where the iterations before it are (or why
    they could not be saved). A ValueError (NaN/Inf, bad relevances) gets the words in its
    one-line message; other exceptions get a note."""
    if lost is not None:
        words = (f"the {done} iterations before it could not be saved in the checkpoint "
                 f"{checkpoint} ({lost.strerror or first_line(lost)})")
    else:
        words = (f"the {done} good iterations before it are saved in the checkpoint "
                 f"{checkpoint} (load_checkpoint reads them; resume=True continues them "
                 f"with the same settings)")
    if type(err) is ValueError:
        return ValueError(f"{err}; {words}")
    err.add_note(words)
    return err


def _mean_trajectory(mean: torch.Tensor, basis: torch.Tensor, ordered: bool) -> torch.Tensor:
    """The trajectories ``(*batch, T, D)`` of the weights ``mean`` ``(*batch, N)`` (one per
    task); with ``ordered`` summed over the basis functions in a fixed order
    (:func:`~torch_rwpo.numerics.ordered_matmul`): a task's mean trajectory does not
    change with its batch."""
    if not ordered:
        return unchecked_weights_to_trajectory(mean, basis)
    w = mean.unflatten(-1, (-1, basis.shape[-1]))  # (*batch, D, K)
    return ordered_matmul(w, basis.T).transpose(-1, -2)  # (*batch, D, T) -> (*batch, T, D)


def _reads_whole(objective, n_steps: int) -> bool:
    """Whether an objective is a via point that reads its distance off trajectories mapped
    whole: without a phase (the closest step), or with a phase on a step."""
    return isinstance(objective, ViaPoint) and (objective.phase is None
                                                or objective.step(n_steps) is not None)


def _window_distance(objective: ViaPoint, mapped: torch.Tensor, window) -> torch.Tensor:
    """The distance ``(...)`` of trajectories ``(..., T, P)`` mapped whole to a via point
    without a phase, at their closest step inside ``window``: ``(first, last)`` ints, or
    an additive mask ``(*batch, T)`` (:meth:`RWPO._route_windows`)."""
    if isinstance(window, tuple):  # a fixed window (first, last): its steps, as a view
        return objective.distance(mapped[..., window[0]:window[1] + 1, :])
    return (objective.squared_profile(mapped) + window).amin(-1).sqrt()


def _distance_at_phase(objective: ViaPoint, w: torch.Tensor, psi: torch.Tensor) -> torch.Tensor:
    """The distance ``(...)`` of the trajectories of weights ``w`` ``(..., N)`` to a via point
    at its phase, evaluated there exactly from the basis ``psi`` ``(1, K)`` at that phase."""
    x = unchecked_weights_to_trajectory(w, psi)[..., 0, :]  # (..., D)
    return objective.distance(x if objective.map is None else objective.map(x))


def _read_distance(objective: ViaPoint, step: int | None,
                   mapped: torch.Tensor) -> torch.Tensor:
    """The distance of ``objective`` from trajectories ``(..., T, P)`` mapped whole."""
    return objective.distance(mapped if step is None else mapped[..., step, :])


def _same_map(a, b) -> bool:
    """Whether two trajectory maps are the same function (bound methods of one object, e.g.
    ``kinematics.position`` taken twice, compare equal without being identical)."""
    return a is b or (a is not None and a == b)


_SHORTCUTS = {"pcc": PCCRelevance, "sigmoid": SigmoidRelevance, "uniform": UniformRelevance}


def _relevance_strategy(relevance) -> Relevance:
    """The strategy that ``RWPO(relevance=...)`` names."""
    if isinstance(relevance, Relevance):
        return relevance
    if isinstance(relevance, torch.Tensor):
        return FixedRelevance(relevance)
    if isinstance(relevance, str) and relevance in _SHORTCUTS:
        return _SHORTCUTS[relevance]()
    raise ValueError(f"relevance must be a Relevance (e.g. PCCRelevance()), one of "
                     f"{tuple(_SHORTCUTS)}, or an (O, N) tensor, got {relevance!r}")


