"""A stalled run, run again at a smaller phase gap: the better result, its warning only."""

import warnings

import pytest
import torch

from torch_rwpo import RWPO, UnreachedWarning
from torch_rwpo.restarts import rerun_stalled, run_restarting, score, with_phase_gap
from torch_rwpo.runs.interrupt import RunInterrupted
from torch_rwpo.tasks.families import thesis_3d


def _opt(task, **options):
    return RWPO(task.promp, task.objectives, samples=task.samples, n_steps=task.n_steps,
                penalties=task.penalties, generator=torch.Generator().manual_seed(task.seed),
                **options)


@pytest.fixture(scope="module")
def stalling():
    """bench_quality's "3D far, 5 via" task 10: via points 1 and 2 are best met 4 steps
    apart, closer than the default gap (0.125, 10 steps), and stall 10-20% of the scale
    off at 6 of 8 seeds (measured); with the order alone both are met."""
    return thesis_3d(10, n_via_points=5, far=True)


@pytest.fixture(scope="module")
def stalled_run(stalling):
    """The stalling task run once at the default gap: the RWPO (its generator where the run
    left it), the result and the UnreachedWarnings it gave."""
    opt = _opt(stalling)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = opt.run(stalling.iterations)
    return opt, result, [str(w.message) for w in caught if w.category is UnreachedWarning]


@pytest.mark.outcome
def test_a_stalled_run_is_run_again_without_the_gap_and_reaches_every_via_point(
        stalling, stalled_run):
    task = stalling
    opt, first, messages = stalled_run
    assert any("local optimum" in m for m in messages), messages
    assert bool(first.report.stalled.any())
    # more than 10% of the scale off (the tolerance is 1% of it; measured 13.5%, 14.8% in
    # bench_quality's table): docs/guarantees.md's number
    assert float(first.report.distance.amax()) > 10 * float(first.report.tolerance.amax())
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnreachedWarning)  # the first run's is not shown
        best = run_restarting(_opt(task), task.iterations)
    assert bool(best.report.reached.all())
    assert score(best.report) < score(first.report)
    # the same seed, the same outcome; rerun_stalled says at which gap
    restart = rerun_stalled(opt, first, task.iterations)
    assert restart.phase_gap == 0.0
    assert torch.equal(restart.result.promp.mean, best.promp.mean)


def test_a_run_that_did_not_stall_is_returned_as_it_is(monkeypatch):
    task = thesis_3d(0, n_via_points=3)
    plain = _opt(task).run(task.iterations)
    assert not bool(plain.report.stalled.any())

    def refuse(*args, **kwargs):
        raise AssertionError("a second run")

    monkeypatch.setattr("torch_rwpo.restarts.with_phase_gap", refuse)
    assert rerun_stalled(_opt(task), plain, task.iterations) is None
    result = run_restarting(_opt(task), task.iterations)
    assert torch.equal(result.promp.mean, plain.promp.mean)
    assert torch.equal(result.promp.cov, plain.promp.cov)


def test_the_second_run_keeps_every_setting_but_the_gap(stalling):
    opt = _opt(stalling, beta=3.0, window=7, tol=1e-4, reach_tolerance=0.02)
    other = with_phase_gap(opt, 0.05)
    assert other.phase_gap == 0.05 and opt.phase_gap != 0.05
    for name in ("samples", "beta", "n_steps", "relevance", "relevance_every", "penalties",
                 "var_floor", "tol", "window", "reach_tolerance", "variance_update",
                 "temperature", "compile", "generator", "promp", "objectives", "names"):
        assert getattr(other, name) == getattr(opt, name) or getattr(other, name) is \
            getattr(opt, name), name


def test_score_counts_missed_via_points_then_their_distances():
    from torch_rwpo.diagnostics import ObjectiveReport

    def report(d):
        return ObjectiveReport.from_distances(torch.tensor(d)[:, None].repeat(1, 4),
                                              torch.tensor([1.0, 1.0, float("nan")]))

    assert score(report([0.5, 3.0, 9.0])) == (1, 3.0)  # NaN tolerance: not a via point
    assert score(report([2.0, 2.0, 0.0])) > score(report([0.5, 30.0, 0.0]))
    assert score(report([0.5, 0.9, 0.0])) == (0, 0.0)


def test_an_interrupted_second_run_hands_back_the_first(stalling, monkeypatch):
    task = stalling

    class Interrupted:
        def run(self, iterations, **kwargs):
            partial = _opt(task).run(1)
            raise RunInterrupted(partial, None, iterations)

    monkeypatch.setattr("torch_rwpo.restarts.with_phase_gap", lambda opt, gap: Interrupted())
    with pytest.raises(RunInterrupted) as caught, pytest.warns(UnreachedWarning):
        run_restarting(_opt(task), task.iterations)
    assert caught.value.result.iterations == task.iterations
    assert bool(caught.value.result.report.stalled.any())


def test_bad_arguments_are_refused_by_name(stalling):
    with pytest.raises(TypeError, match="opt must be an RWPO"):
        run_restarting(stalling.promp, 10)
    with pytest.raises(TypeError, match="opt must be an RWPO"):
        rerun_stalled(stalling.promp, None, 10)
    opt = _opt(stalling)

    def refuse(*args, **kwargs):
        raise AssertionError("ran before its arguments were checked")

    opt.run = refuse  # refused before the first run, not after 10 iterations of it
    for gaps in ([0.5], [-0.1], ["a"]):
        with pytest.raises((ValueError, TypeError), match="gaps"):
            run_restarting(opt, 10, gaps=gaps)
