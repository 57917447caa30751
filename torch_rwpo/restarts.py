"""A run that stalled in a local optimum, run again where the route constrains it less.

Via points without a phase keep their order along the path, each ``phase_gap`` from the
next (:mod:`torch_rwpo.objectives.path_order`): the gap keeps two via points from pulling
the same weights, which most often helps. Where two via points are best met closer together
than the gap, it holds one of them away from its target: its distance stops improving while
its samples still explore (``ObjectiveReport.stalled``), and more iterations do not help.
:func:`run_restarting` runs such a task a second time with a smaller gap (by default 0: the
order alone) and keeps the better of the two results; a run that did not stall is returned
as it is, at no extra cost.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

from torch_rwpo._checks import check_fraction
from torch_rwpo.diagnostics import ObjectiveReport
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.runs.interrupt import RunInterrupted
from torch_rwpo.rwpo import RWPO, RWPOResult

__all__ = ["RESTART_GAPS", "run_restarting", "with_phase_gap"]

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


def run_restarting(opt: RWPO, iterations: int, *, gaps: Sequence[float] = RESTART_GAPS,
                   **run_options) -> RWPOResult:
    """``opt.run(iterations, **run_options)``, run again at smaller phase gaps if it stalled.

    When a via point of the result stalled (:attr:`~torch_rwpo.diagnostics.ObjectiveReport.
    stalled`) and the task has a via point without a phase, the task runs again from the
    same initial distribution with each phase gap of ``gaps`` smaller than ``opt``'s, in
    turn, until one reaches every via point; the result with the fewest via points missed
    (then the smallest sum of distances over tolerances) is returned, and only its
    :class:`~torch_rwpo.diagnostics.UnreachedWarning` is shown. For a batch of tasks the
    whole batch runs again and the better batch is kept.

    The runs after the first draw from ``opt``'s generator where the first left it, so that
    a seed gives the same outcome. They write no checkpoint: ``checkpoint=`` holds the first
    run, and resuming from it repeats the same second run. Ctrl-C (or SIGTERM) during a
    second run raises :class:`~torch_rwpo.runs.interrupt.RunInterrupted` with the best
    finished result.

    Parameters
    ----------
    opt : RWPO
        The optimiser of the first run.
    iterations : int
        Iterations of each run.
    gaps : sequence of float
        The phase gaps to try after a stalled run, each in [0, 0.5).
    **run_options
        Passed to the first :meth:`~torch_rwpo.rwpo.RWPO.run` (callback, progress,
        checkpoint, checkpoint_every, resume); the later runs get callback and progress.

    Returns
    -------
    RWPOResult
        The best result.
    """
    if not isinstance(opt, RWPO):
        raise TypeError(f"opt must be an RWPO, got {type(opt).__name__}")
    gaps = [check_fraction(g, "gaps") for g in gaps]
    if any(g >= 0.5 for g in gaps):
        raise ValueError(f"gaps must lie in [0, 0.5), got {list(gaps)}")
    result, shown = _recorded(lambda: opt.run(iterations, **run_options))
    free = any(isinstance(o, ViaPoint) and o.phase is None for o in opt.objectives)
    if not free or not bool(result.report.stalled.any()):
        _show(shown)
        return result
    later = {k: v for k, v in run_options.items() if k in ("callback", "progress")}
    for gap in (g for g in gaps if g < opt.phase_gap):
        try:
            again, recorded = _recorded(lambda g=gap: with_phase_gap(opt, g).run(
                iterations, **later))
        except RunInterrupted as err:
            _show(shown)
            err.result, err.checkpoint = result, None
            raise
        if score(again.report) < score(result.report):
            result, shown = again, recorded
        if bool(result.report.reached.all()):
            break
    _show(shown)
    return result


def _recorded(run):
    """``run()`` and the warnings it raised, not shown yet."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = run()
    return result, caught


def _show(caught) -> None:
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
