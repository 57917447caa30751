"""Relevance Weighted Policy Optimization (Ewerton et al. 2018; thesis 2.2 and 3)."""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_int, check_positive
from torch_rwpo.basis import unchecked_weights_to_trajectory, weights_to_trajectory
from torch_rwpo.checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from torch_rwpo.compiling import CompiledOrEager
from torch_rwpo.diagnostics import (
    REPORT_SAMPLES,
    ObjectiveReport,
    UnreachedWarning,
    task_scale,
    unreached_message,
)
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.progress import Progress
from torch_rwpo.promp import ProMP
from torch_rwpo.relevance import (
    FixedRelevance,
    PCCRelevance,
    Relevance,
    SigmoidRelevance,
    UniformRelevance,
)
from torch_rwpo.rwr import TEMPERATURES, VARIANCE_UPDATES, unchecked_rwr_update

__all__ = ["RWPO", "RWPOResult", "History", "IterationInfo"]

Objective = Callable[[torch.Tensor], torch.Tensor]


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

    def __repr__(self) -> str:
        """A summary: the run, the ProMP and how each objective ended (the tensors are
        the attributes)."""
        state = "converged" if self.converged else "not converged"
        lines = [f"RWPOResult({self.iterations} iterations, {state}, {self.seconds:.2f} s "
                 f"(relevances {self.relevance_seconds:.2f} s), {self.promp!r}"]
        lines += [f"  {line}" for line in self.report.summary(self.objective_names)]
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
    tol, window : float, int
        Convergence stop: after at least ``2 * window`` iterations, stop once the mean
        distance of every objective, averaged over the last ``window`` iterations, changed by
        less than ``tol`` from the ``window`` before. Off when ``tol`` is None.
    compile : bool
        ``torch.compile`` the relevance evaluation (:meth:`distances`) and the iteration
        (every objective's update, one graph): fused kernels instead of many small ops and
        passes over memory, after a one-off compilation of a few seconds (cached on disk
        by inductor for later processes); docs/performance.md says when it pays off. The
        random numbers are drawn outside the graph, so ``generator`` keeps its meaning
        and the results equal eager ones to rounding. Falls back to eager, with a
        warning, where compilation fails.
    generator : torch.Generator, optional
        Source of all randomness: the same seed gives the same run.
    """

    def __init__(self, promp: ProMP, objectives: Sequence[Objective], *, samples: int = 120,
                 beta: float = 4.0, n_steps: int = 100, relevance="pcc",
                 relevance_every: int | None = None,
                 penalties: Penalties | None = None, var_floor: float = 1e-10,
                 tol: float | None = None, window: int = 10, reach_tolerance: float = 0.01,
                 variance_update: str = "sampling_mean", temperature: str = "relative",
                 compile: bool = False,
                 generator: torch.Generator | None = None):
        if not isinstance(promp, ProMP):
            raise TypeError(f"promp must be a ProMP, got {type(promp).__name__}")
        objectives = list(objectives) if isinstance(objectives, Sequence) else [objectives]
        if not objectives:
            raise ValueError("objectives must hold at least one objective, got an empty list")
        for i, obj in enumerate(objectives):
            if not callable(obj):
                raise TypeError(f"objectives[{i}] must be callable (..., T, D) -> (...), got "
                                f"{type(obj).__name__}")
        self.promp = promp
        self.objectives = objectives
        self.names = [getattr(obj, "name", None) or f"objective {i}"
                      for i, obj in enumerate(objectives)]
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
        self.generator = generator
        self.basis = promp.basis(self.n_steps)
        # the task's own variance scale (*batch, 1): what the PCC perturbation and the
        # variance floor are relative to
        variance = torch.diagonal(promp.cov, dim1=-2, dim2=-1).mean(-1, keepdim=True)
        self._weight_variance = variance.clamp_min(torch.finfo(promp.dtype).tiny)
        self._var_floor = self.var_floor * self._weight_variance
        self._check_objective_shapes()
        self._tolerance = self._tolerances()
        # on CPU, inductor's cpp_wrapper calls a graph's kernels from C++ instead of Python,
        # which pays off for the small per-iteration graphs (docs/performance.md)
        options = {"cpp_wrapper": True} if promp.device.type == "cpu" else None
        # the warning of a failed compilation points at the caller of run/compute_relevances
        self._evaluate = (CompiledOrEager(self.distances, what="the RWPO distances",
                                          options=options, stacklevel=3)
                          if compile else self.distances)
        self._update = (CompiledOrEager(self._iteration, what="the RWPO iteration",
                                        options=options, stacklevel=2)
                        if compile else self._iteration)


    # ------------------------------------------------------------------ validation
    def _check_objective_shapes(self):
        p = self.promp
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

    def _tolerances(self) -> torch.Tensor:
        """``(O, *batch)``: ``reach_tolerance`` times each via point's task scale (NaN for
        other objectives)."""
        p = self.promp
        mean = weights_to_trajectory(p.mean, self.basis)  # (*batch, T, D)
        nan = torch.full(tuple(p.batch_shape), float("nan"), dtype=p.dtype, device=p.device)
        out = []
        for obj in self.objectives:
            if isinstance(obj, ViaPoint):
                mapped = mean if obj.map is None else obj.map(mean)
                scale = task_scale(mapped, obj.target.to(device=p.device))
                out.append(self.reach_tolerance * scale.expand_as(nan).to(p.dtype))
            else:
                out.append(nan)
        return torch.stack(out)

    def report(self, mean: torch.Tensor, var: torch.Tensor) -> ObjectiveReport:
        """How each objective ends for ``N(mean, diag(var))`` (``(*batch, N)`` each):
        distances of :data:`~torch_rwpo.diagnostics.REPORT_SAMPLES` trajectories sampled
        with a fixed seed, against the via points' tolerances."""
        generator = torch.Generator(device=mean.device).manual_seed(0)
        distances = []
        for _ in range(0, REPORT_SAMPLES, 125):  # chunks: large batches stay in memory
            eps = torch.randn(125, *mean.shape, dtype=mean.dtype, device=mean.device,
                              generator=generator)
            distances.append(self.distances(torch.addcmul(mean, var.sqrt(), eps)))
        return ObjectiveReport.from_distances(torch.cat(distances, 1), self._tolerance)

    # ------------------------------------------------------------------ evaluation
    def distances(self, w: torch.Tensor) -> torch.Tensor:
        """Distances ``(O, R, *batch)`` of the trajectories of weights ``(R, *batch, N)``.

        Via points that share a map and have no phase map the trajectories once.
        """
        traj = weights_to_trajectory(w, self.basis)
        shared: dict[int, torch.Tensor] = {}
        out = []
        for obj in self.objectives:
            if isinstance(obj, ViaPoint) and obj.phase is None:
                key = id(obj.map)
                if key not in shared:
                    shared[key] = obj.mapped(traj)
                out.append(obj.distance(shared[key]))
            else:
                out.append(obj(traj))
        return torch.stack(out)

    def sample_distances(self, promp: ProMP, samples: int, *,
                         generator: torch.Generator | None = None) -> torch.Tensor:
        """Distances ``(O, S, *batch)`` of ``samples`` trajectories drawn from ``promp``."""
        return self.distances(promp.sample_weights(samples, generator=generator))

    def compute_relevances(self, mean: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
        """Relevances ``(O, *batch, N)`` around ``N(mean, diag(var))``, by the strategy."""
        return self.relevance(mean, var, self._evaluate, n_objectives=len(self.objectives),
                              n_basis=self.promp.n_basis,
                              weight_variance=self._weight_variance, generator=self.generator)

    def _iteration(self, mean: torch.Tensor, var: torch.Tensor, eps: torch.Tensor,
                   sd_relevances: Sequence[torch.Tensor], relevances: Sequence[torch.Tensor]):
        """One iteration: the RWR update of every objective in order.

        ``eps`` is ``(O, S, *batch, N)`` standard normal noise; ``relevances`` and their
        square roots ``sd_relevances`` hold one ``(*batch, N)`` tensor per objective.
        Returns the new ``mean`` and ``var`` and the distances and costs ``(O, S, *batch)``
        of the samples of each update.
        """
        distances, costs = [], []
        for objective, e, sd_relevance, relevance in zip(self.objectives, eps.unbind(0),
                                                         sd_relevances, relevances,
                                                         strict=True):
            # w ~ N(mean, diag(var * f_o)): (S, *batch, N)
            w = torch.addcmul(mean, var.sqrt().mul_(sd_relevance), e)
            traj = unchecked_weights_to_trajectory(w, self.basis)  # checked at construction
            distance = objective(traj)
            cost = distance if self.penalties is None else distance + self.penalties(traj)
            mean, var = unchecked_rwr_update(mean, var, w, cost, relevance, beta=self.beta,
                                             var_floor=self._var_floor,
                                             variance_update=self.variance_update,
                                             temperature=self.temperature)
            distances.append(distance)
            costs.append(cost)
        distances = torch.stack(distances)
        return mean, var, distances, distances if self.penalties is None else torch.stack(costs)

    def _raise_non_finite(self, iteration: int, distances, costs) -> None:
        for name, distance, cost in zip(self.names, distances, costs, strict=True):
            if not bool(torch.isfinite(distance).all()):
                raise ValueError(f"objective {name!r} returned NaN/Inf at iteration "
                                 f"{iteration}: objectives must give finite costs")
            if not bool(torch.isfinite(cost).all()):
                raise ValueError(f"the penalties of objective {name!r} are NaN/Inf at "
                                 f"iteration {iteration}")
        raise ValueError(f"the weight distribution became NaN/Inf at iteration {iteration}")

    # ------------------------------------------------------------------ optimisation
    def run(self, iterations: int, *, callback: Callable[[IterationInfo], bool | None] | None
            = None, progress: bool = False, checkpoint=None, checkpoint_every: int | None = None,
            resume: bool = False) -> RWPOResult:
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
            File for checkpoints (:mod:`torch_rwpo.checkpoint`), written atomically every
            ``checkpoint_every`` iterations and when the run ends.
        checkpoint_every : int, optional
            Checkpoint interval; only at the end when None.
        resume : bool
            Continue from ``checkpoint`` instead of starting afresh: the result is
            bit-identical to an uninterrupted run with the same seed. The optimiser's
            settings must be those that wrote it. Without a ``generator``, the default
            generator's state is restored.

        Returns
        -------
        RWPOResult
        """
        check_int(iterations, "iterations", minimum=1)
        if checkpoint_every is not None:
            check_int(checkpoint_every, "checkpoint_every", minimum=1)
        if checkpoint is None and (checkpoint_every is not None or resume):
            raise ValueError("checkpoint_every and resume need a checkpoint file: pass "
                             "checkpoint=path")
        start = time.perf_counter()
        p = self.promp
        # inference mode: no autograd bookkeeping per op (docs/performance.md); the
        # result is built outside it from copies, so it holds ordinary tensors
        with torch.inference_mode():
            n_obj = len(self.objectives)
            rng = self._rng()
            if resume:
                state = self._load(checkpoint)
                mean, var = state.mean.to(p.device), state.var.to(p.device)
                relevances = state.relevances.to(p.device)
                distances = list(state.distances.to(p.device).unbind(0))
                costs = list(state.costs.to(p.device).unbind(0))
                rng.set_state(state.rng_state)
                done, converged = state.iteration, state.converged
                earlier, relevance_seconds = state.seconds, state.relevance_seconds
            else:
                mean = p.mean.clone()
                var = torch.diagonal(p.cov, dim1=-2, dim2=-1).clamp_min(self._var_floor)
                distances, costs = [], []  # per update (S, *batch), for the history
                relevances = self.compute_relevances(mean, var)
                done, converged, earlier = 0, False, 0.0
                relevance_seconds = time.perf_counter() - start

            def save() -> None:
                save_checkpoint(Checkpoint(
                    iteration=done, mean=mean, var=var, relevances=relevances,
                    distances=torch.stack(distances), costs=torch.stack(costs),
                    rng_state=rng.get_state(),
                    converged=converged, seconds=earlier + time.perf_counter() - start,
                    relevance_seconds=relevance_seconds, fingerprint=self._fingerprint()),
                    checkpoint)

            rel, sd_rel = relevances.unbind(0), relevances.sqrt().unbind(0)
            bar = Progress(iterations, initial=done) if progress else None
            for it in range(done, done if converged else iterations):
                if self.relevance_every and it and it % self.relevance_every == 0:
                    tic = time.perf_counter()
                    relevances = self.compute_relevances(mean, var)
                    rel, sd_rel = relevances.unbind(0), relevances.sqrt().unbind(0)
                    relevance_seconds += time.perf_counter() - tic
                eps = torch.randn(n_obj, self.samples, *mean.shape, dtype=mean.dtype,
                                  device=mean.device, generator=self.generator)
                mean, var, distance, cost = self._update(mean, var, eps, sd_rel, rel)
                distances.extend(distance.unbind(0))
                costs.extend(cost.unbind(0))
                if not bool(torch.isfinite(mean).all()):
                    self._raise_non_finite(it, distances[-n_obj:], costs[-n_obj:])
                done = it + 1
                if bar is not None:
                    bar.update(done)
                if checkpoint_every and done % checkpoint_every == 0 and done < iterations:
                    save()
                if callback is not None or self.tol is not None:
                    recent = torch.stack(distances[-n_obj:]).mean(1)  # (O, *batch)
                    if callback is not None and callback(IterationInfo(it, mean, var, recent)):
                        break
                    if self.tol is not None and self._converged(distances, n_obj):
                        converged = True
                        break
            if bar is not None:
                bar.close()
            if checkpoint is not None:
                save()
            report = self.report(mean, var)
        report = ObjectiveReport(*(t.clone() for t in dataclasses.astuple(report)))
        message = unreached_message(report, self.names)
        if message is not None:
            warnings.warn(message, UnreachedWarning, stacklevel=2)
        history = _history(torch.stack(distances), torch.stack(costs), done, n_obj)
        return RWPOResult(promp=p.with_distribution(mean.clone(), torch.diag_embed(var)),
                          relevances=relevances.clone(), history=history,
                          objective_names=list(self.names), n_steps=self.n_steps,
                          targets=[o.target.clone() if isinstance(o, ViaPoint) else None
                                   for o in self.objectives],
                          phases=[o.phase if isinstance(o, ViaPoint) else None
                                  for o in self.objectives],
                          iterations=done,
                          converged=converged,
                          seconds=earlier + time.perf_counter() - start,
                          relevance_seconds=relevance_seconds, report=report)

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
        """The settings a resumed run must share with the run that wrote the checkpoint."""
        p = self.promp
        rel = self.relevance
        return {"objectives": list(self.names), "samples": self.samples, "beta": self.beta,
                "temperature": self.temperature,
                "n_steps": self.n_steps, "n_weights": p.n_weights,
                "batch_shape": list(p.batch_shape), "dtype": str(p.dtype),
                "relevance": repr(rel),
                "relevance_every": self.relevance_every, "var_floor": self.var_floor,
                "variance_update": self.variance_update,
                "penalties": None if self.penalties is None
                else [self.penalties.length, self.penalties.jerk]}

    def _load(self, path) -> Checkpoint:
        state = load_checkpoint(path)
        mine = self._fingerprint()
        for key, value in state.fingerprint.items():
            if mine.get(key) != value:
                raise ValueError(f"checkpoint {path} was written by an RWPO with {key} = "
                                 f"{value!r}, this one has {mine.get(key)!r}")
        return state

    def _converged(self, distances: list[torch.Tensor], n_obj: int) -> bool:
        w = self.window
        if len(distances) < 2 * w * n_obj:
            return False
        per_iteration = torch.stack(distances[-2 * w * n_obj:]).mean(1)  # (2w*O, *batch)
        per_iteration = per_iteration.unflatten(0, (2 * w, n_obj))
        before, recent = per_iteration[:w].mean(0), per_iteration[w:].mean(0)
        return bool(((recent - before).abs() < self.tol).all())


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


def _history(distances: torch.Tensor, costs: torch.Tensor, iterations: int,
             n_obj: int) -> History:
    """History from the stacked ``(iterations * O, S, *batch)`` distances and costs."""
    d = distances.double().unflatten(0, (iterations, n_obj)).movedim(2, 0)  # (S, it, O, ...)
    c = costs.double().unflatten(0, (iterations, n_obj)).movedim(2, 0)
    return History(cost_mean=c.mean(0), cost_min=c.amin(0), cost_max=c.amax(0),
                   distance_mean=d.mean(0),
                   distance_min=d.amin(0), distance_max=d.amax(0))

