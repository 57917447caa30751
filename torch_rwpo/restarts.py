"""A run that stalled in a local optimum, run again where the route constrains it less.

Via points without a phase keep their order along the path, each ``phase_gap`` from the
next (:mod:`torch_rwpo.objectives.path_order`): the gap keeps two via points from pulling
the same weights, which most often helps. Where two via points are best met closer together
than the gap, it holds one of them away from its target: its distance stops improving while
its samples still explore (``ObjectiveReport.stalled``), and more iterations do not help.
:func:`rerun_stalled` runs such a task a second time with a smaller gap (by default 0: the
order alone) and keeps the better of the two results; :func:`run_restarting` is a run
followed by it. A run that did not stall is returned as it is, at no extra cost.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from torch_rwpo._checks import check_fraction
from torch_rwpo.diagnostics import ObjectiveReport, UnreachedWarning, unreached_message
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.runs.interrupt import RunInterrupted
from torch_rwpo.rwpo import RWPO, RWPOResult

__all__ = ["RESTART_GAPS", "Restart", "rerun_stalled", "run_restarting", "score",
           "with_phase_gap"]

#: The phase gaps :func:`run_restarting` tries, in turn, after a run that stalled.
RESTART_GAPS = (0.0,)


def with_phase_gap(opt: RWPO, phase_gap: float) -> RWPO:
    """An optimiser with the settings of ``opt`` (its generator included) but ``phase_gap``."""
    return RWPO(opt.promp, opt.objectives, samples=opt.samples, beta=opt.beta,
                n_steps=opt.n_steps, relevance=opt.relevance,
                relevance_every=opt.relevance_every, penalties=opt.penalties,
                var_floor=opt.var_floor, tol=opt.tol, window=opt.window,
                reach_tolerance=opt.reach_tolerance, variance_update=opt.variance_update,
                temperature=opt.temperature, phase_gap=phase_gap, compile=opt.compile,
                generator=opt.generator)


def score(report: ObjectiveReport) -> tuple[int, float]:
    """How far a result is from done, smaller is better: the number of via points (over
    all tasks of a batch) not reached, then the sum of their distances over tolerances."""
    missed = ~report.reached
    ratio = (report.distance / report.tolerance).nan_to_num(0.0)
    return int(missed.sum()), float(ratio[missed].sum())


@dataclass(frozen=True)
class Restart:
    """A stalled run run again: its ``result`` and the ``phase_gap`` it ran at."""

    result: RWPOResult
    phase_gap: float


def _check_gaps(gaps: Sequence[float]) -> list[float]:
    """``gaps`` as floats, each in [0, 0.5) (else a TypeError or ValueError naming it)."""
    gaps = [check_fraction(g, "gaps") for g in gaps]
    if any(g >= 0.5 for g in gaps):
        raise ValueError(f"gaps must lie in [0, 0.5), got {list(gaps)}")
    return gaps


def rerun_stalled(opt: RWPO, result: RWPOResult, iterations: int, *,
                  gaps: Sequence[float] = RESTART_GAPS, callback=None,
                  progress: bool = False, checkpoint=None) -> Restart | None:
    """The better result of ``opt``'s task run again at smaller phase gaps, or None.

    Where a via point of ``result`` (a run of ``opt``) stalled
    (:attr:`~torch_rwpo.diagnostics.ObjectiveReport.stalled`) and the task has a via point
    without a phase, the task runs again from the same initial distribution at each phase
    gap of ``gaps`` smaller than ``opt``'s, in turn, until one reaches every via point. The
    best of these runs is returned where it is better than ``result`` (fewer via points
    missed, then a smaller sum of distances over tolerances: :func:`score`; for a batch of
    tasks, over the whole batch); None where nothing stalled or no run was better. The runs
    draw from ``opt``'s generator where ``result``'s run left it, so that a seed gives the
    same outcome; they write no checkpoint, and their warnings are not shown. Ctrl-C (or
    SIGTERM) during one raises :class:`~torch_rwpo.runs.interrupt.RunInterrupted` with
    ``result``, the finished run, and ``checkpoint``, the file that holds it.

    Parameters
    ----------
    opt : RWPO
        The optimiser that produced ``result``.
    result : RWPOResult
        Its finished run.
    iterations : int
        Iterations of each run.
    gaps : sequence of float
        The phase gaps to try, each in [0, 0.5).
    callback, progress
        As for :meth:`~torch_rwpo.rwpo.RWPO.run`.
    checkpoint : str or Path, optional
        The checkpoint of ``result``'s run, for :class:`RunInterrupted`.

    Returns
    -------
    Restart or None
    """
    if not isinstance(opt, RWPO):
        raise TypeError(f"opt must be an RWPO, got {type(opt).__name__}")
    gaps = _check_gaps(gaps)
    free = any(isinstance(o, ViaPoint) and o.phase is None for o in opt.objectives)
    if not free or not bool(result.report.stalled.any()):
        return None
    best = None
    for gap in (g for g in gaps if g < opt.phase_gap):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnreachedWarning)
            try:
                again = with_phase_gap(opt, gap).run(iterations, callback=callback,
                                                     progress=progress)
            except RunInterrupted as err:  # the finished first run is the work to keep
                err.result = result
                err.checkpoint = None if checkpoint is None else Path(checkpoint)
                raise
        if score(again.report) < score(result.report if best is None else best.result.report):
            best = Restart(again, gap)
            if bool(again.report.reached.all()):
                break
    return best


def run_restarting(opt: RWPO, iterations: int, *, gaps: Sequence[float] = RESTART_GAPS,
                   **run_options) -> RWPOResult:
    """``opt.run(iterations, **run_options)``, run again at smaller phase gaps if it stalled
    (:func:`rerun_stalled`): the better result, with only its
    :class:`~torch_rwpo.diagnostics.UnreachedWarning`.

    ``run_options`` go to the first run (callback, progress, checkpoint, checkpoint_every,
    resume); the later runs get callback and progress, and write no checkpoint:
    ``checkpoint=`` holds the first run, and resuming from it repeats the same later runs.
    Ctrl-C (or SIGTERM) during a later run raises
    :class:`~torch_rwpo.runs.interrupt.RunInterrupted` with the first run's result.

    Returns
    -------
    RWPOResult
        The best result.
    """
    if not isinstance(opt, RWPO):
        raise TypeError(f"opt must be an RWPO, got {type(opt).__name__}")
    gaps = _check_gaps(gaps)  # before the first run, not after it
    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("always")
        result = opt.run(iterations, **run_options)
    later = {k: v for k, v in run_options.items() if k in ("callback", "progress")}
    try:
        restart = rerun_stalled(opt, result, iterations, gaps=gaps, **later)
    except RunInterrupted:
        _show(shown)
        raise
    if restart is None:
        _show(shown)
        return result
    _show([w for w in shown if not issubclass(w.category, UnreachedWarning)])
    message = unreached_message(restart.result.report, restart.result.objective_names,
                                restart.result.units)
    if message is not None:
        warnings.warn(message, UnreachedWarning, stacklevel=2)
    return restart.result


def _show(caught) -> None:
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
