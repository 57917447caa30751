"""RWPO: convergence, reproducibility, batched tasks, history, schedules, bad input."""

import math
import warnings

import pytest
import torch
from compile_checks import compiled

from torch_rwpo import ProMP
from torch_rwpo.basis import block_basis
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.objectives import Penalties, ViaPoint, trajectory_jerk
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.rwpo import RWPO

WAYPOINTS = torch.tensor([[0.0, 0.0, 1.0], [0.5, 0.3, 1.4], [1.0, -0.2, 1.1]])
TARGETS = torch.tensor([[0.05, -0.05, 1.02], [0.5, 0.35, 1.35], [0.95, -0.15, 1.15]])


@pytest.fixture(scope="module")
def promp():
    demos = synthetic_demos(WAYPOINTS, n=10, noise=0.08,
                            generator=torch.Generator().manual_seed(0))
    return ProMP(3, 9).fit(demos)


def via_points(targets=TARGETS):
    return [ViaPoint(t) for t in targets]


def make(promp, objectives=None, seed=1, **kw):
    kw.setdefault("samples", 60)
    kw.setdefault("n_steps", 50)
    kw.setdefault("relevance", PCCRelevance(samples=300))
    return RWPO(promp, objectives or via_points(), generator=torch.Generator().manual_seed(seed),
                **kw)


@pytest.mark.outcome
def test_rwpo_reaches_via_points(promp):
    opt = make(promp)
    result = opt.run(30)
    d = opt.sample_distances(result.promp, 500, generator=torch.Generator().manual_seed(9))
    assert d.shape == (3, 500)
    assert (d.mean(1) < 0.01).all(), d.mean(1)
    before = opt.sample_distances(promp, 500, generator=torch.Generator().manual_seed(9))
    assert (d.mean(1) < before.mean(1)).all()


def test_same_seed_same_numbers(promp):
    a = make(promp, seed=4).run(5)
    b = make(promp, seed=4).run(5)
    assert torch.equal(a.promp.mean, b.promp.mean) and torch.equal(a.promp.cov, b.promp.cov)
    assert torch.equal(a.history.distance_mean, b.history.distance_mean)
    c = make(promp, seed=5).run(5)
    assert not torch.equal(a.promp.mean, c.promp.mean)


def test_result_and_history(promp):
    result = make(promp).run(7)
    h = result.history
    assert result.iterations == 7 and not result.converged and result.seconds > 0
    assert result.relevances.shape == (3, 27)
    assert ((result.relevances >= 0) & (result.relevances <= 1)).all()
    for field in (h.cost_mean, h.cost_min, h.cost_max, h.distance_mean, h.distance_min,
                  h.distance_max):
        assert field.shape == (7, 3) and torch.isfinite(field).all()
    assert (h.distance_min <= h.distance_mean).all() and (h.distance_mean <= h.distance_max).all()
    assert (h.cost_min <= h.cost_mean).all() and (h.cost_mean <= h.cost_max).all()
    # no penalties: the cost is the distance
    assert torch.equal(h.cost_mean, h.distance_mean)
    assert result.objective_names[0].startswith("via point")
    # the optimised ProMP is N(mean, diag(var)) with this ProMP's basis
    assert result.promp.n_basis == promp.n_basis
    assert torch.equal(result.promp.cov, torch.diag_embed(result.promp.cov.diagonal()))


def test_zero_relevance_changes_nothing(promp):
    opt = make(promp, relevance=torch.zeros(3, 27))
    result = opt.run(3)
    torch.testing.assert_close(result.promp.mean, promp.mean)
    torch.testing.assert_close(result.promp.cov.diagonal(), promp.cov.diagonal())


def test_batched_tasks_are_independent(promp):
    """Task 0 of a batch evolves the same whatever task 1's target is."""
    batched = promp.expand(2)
    other = TARGETS + torch.tensor([0.0, 0.1, -0.1])
    first = make(batched, [ViaPoint(torch.stack([t, t])) for t in TARGETS]).run(5)
    second = make(batched, [ViaPoint(torch.stack([t, o])) for t, o in zip(TARGETS, other,
                                                                          strict=True)]).run(5)
    torch.testing.assert_close(first.promp.mean[0], second.promp.mean[0], rtol=1e-5, atol=1e-6)
    assert not torch.allclose(first.promp.mean[1], second.promp.mean[1])
    assert first.history.distance_mean.shape == (5, 3, 2)


@pytest.mark.outcome
def test_batched_tasks_all_converge(promp):
    b = 4
    shift = torch.linspace(-0.05, 0.05, b)[:, None]
    objectives = [ViaPoint(t + shift) for t in TARGETS]  # (B, 3) targets
    opt = make(promp.expand(b), objectives)
    result = opt.run(30)
    d = opt.sample_distances(result.promp, 300, generator=torch.Generator().manual_seed(0))
    assert d.shape == (3, 300, b)
    assert (d.mean(1) < 0.01).all(), d.mean(1)


@pytest.mark.outcome
def test_uniform_and_sigmoid_relevances_run(promp):
    # 3 iterations bring every via point closer: the mean sample distance falls to 17-61% of
    # the fitted ProMP's on seeds 1-5 for both strategies
    before = make(promp).sample_distances(promp, 500, generator=torch.Generator().manual_seed(9))
    for relevance in ("uniform", "sigmoid"):
        opt = make(promp, relevance=relevance)
        result = opt.run(3)  # (an UnreachedWarning: 3 iterations do not arrive)
        assert torch.isfinite(result.promp.mean).all()
        after = opt.sample_distances(result.promp, 500,
                                     generator=torch.Generator().manual_seed(9))
        assert (after.mean(1) < 0.75 * before.mean(1)).all(), (relevance, after.mean(1))
    assert torch.equal(make(promp, relevance="uniform").run(1).relevances, torch.ones(3, 27))


def test_relevance_schedule(promp, monkeypatch):
    opt = make(promp, relevance_every=4)
    calls = []
    original = opt.compute_relevances
    monkeypatch.setattr(opt, "compute_relevances", lambda m, v: calls.append(1) or original(m, v))
    opt.run(10)
    assert len(calls) == 3  # iterations 0, 4, 8
    once = make(promp)
    monkeypatch.setattr(once, "compute_relevances", lambda m, v: calls.append(1) or original(m, v))
    calls.clear()
    once.run(10)
    assert len(calls) == 1


def test_convergence_stop_and_callback(promp):
    result = make(promp, tol=1.0, window=2).run(50)
    assert result.converged and result.iterations == 4
    seen = []
    result = make(promp).run(50, callback=lambda info: seen.append(info.iteration) or
                             info.iteration == 2)
    assert seen == [0, 1, 2] and result.iterations == 3 and not result.converged


def test_penalties_make_smoother_trajectories(promp):
    plain = make(promp).run(20).promp.mean_trajectory(50)
    smooth = make(promp, penalties=Penalties(length=0.1, jerk=1000.0)).run(20)
    assert trajectory_jerk(smooth.promp.mean_trajectory(50)) < trajectory_jerk(plain)


def test_progress_bar_goes_to_stderr(promp, capsys):
    make(promp).run(2, progress=True)
    err = capsys.readouterr().err
    # stderr is captured, not a terminal: whole lines, no carriage returns
    assert "RWPO: 2/2 iterations (100%)" in err and "\r" not in err


def test_progress_bar_ends_its_line_when_an_iteration_raises(promp, capsys):
    calls = {"n": 0}

    def flaky(traj):  # NaN from iteration 2 on (call 1 checks shapes in the constructor)
        calls["n"] += 1
        d = traj[..., 0].amin(-1)
        return d if calls["n"] < 4 else d * float("nan")

    opt = make(promp, [ViaPoint(TARGETS[0]), flaky], relevance="uniform")
    with pytest.raises(ValueError, match="NaN/Inf at iteration 2"):
        opt.run(50, progress=True)
    # the bar was closed before the error propagated: its last line says where it stopped
    assert capsys.readouterr().err.splitlines()[-1].startswith("RWPO: 2/50 iterations (4%)")


def test_result_and_promp_print_as_short_summaries(promp):
    result = make(promp).run(3)
    text = repr(result)
    assert len(text) < 1000 and "tensor(" not in text
    assert text.startswith("RWPOResult(3 iterations, not converged, ")
    lines = text.splitlines()
    assert len(lines) == 1 + 3  # the run, then one line per via point
    for line, name, d in zip(lines[1:], result.objective_names, result.report.distance,
                             strict=True):
        assert line.startswith(f"  {name}: distance {float(d):.3g} (tolerance ")
        assert line.rstrip(")").endswith(("reached", "NOT reached, still exploring",
                                          "NOT reached, collapsed"))
    assert repr(promp) == ("ProMP(n_dofs=3, n_basis=9, width=None, batch_shape=(), "
                           "dtype=torch.float32, device=cpu)")
    assert "ProMP(n_dofs=3" in lines[0] and str(result) == text
    # batched: the mean and the worst distance, reached in how many tasks
    batched = make(promp.expand(2), via_points(TARGETS[:, None].expand(3, 2, 3))).run(2)
    assert "distance mean" in repr(batched) and "tasks" in repr(batched)


def test_non_finite_objective_is_named(promp):
    calls = {"n": 0}

    def flaky(traj):
        calls["n"] += 1
        d = traj[..., 0].amin(-1)
        return d if calls["n"] < 4 else d * float("nan")

    flaky.name = "flaky"
    opt = make(promp, [ViaPoint(TARGETS[0]), flaky], relevance="uniform")
    # call 1 checks shapes in the constructor; calls 2, 3, 4 are iterations 0, 1, 2
    with pytest.raises(ValueError, match="objective 'flaky' returned NaN/Inf at iteration 2"):
        opt.run(5)


def test_an_overflowing_update_is_blamed_on_its_objective_and_beta(promp):
    # with beta = 1e300 the first objective's update overflows and the second objective then
    # sees NaN trajectories: the error blamed the second objective for returning NaN
    opt = make(promp, [ViaPoint(TARGETS[0], name="first"), ViaPoint(TARGETS[2], name="second")],
               relevance="uniform", beta=1e300, temperature="absolute")
    with pytest.raises(ValueError, match=r"the update of objective 'first' at iteration 0 made "
                                         r"the weight distribution NaN/Inf: its reward weights "
                                         r"overflow torch.float32 with beta = 1e\+300 \(times "
                                         r"costs up to [\d.e+-]+\); use a smaller beta"):
        opt.run(3)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"beta": 0.0}, "beta must be a finite number > 0"),
        ({"samples": 1}, "samples must be >= 2"),
        ({"relevance": "magic"}, r"relevance must be a Relevance \(e.g. PCCRelevance\(\)\)"),
        ({"relevance": torch.ones(2, 27)}, r"relevance must have shape \(O, N\) = \(3, 27\)"),
        ({"relevance": torch.full((3, 27), 2.0)}, r"relevance values must lie in \[0, 1\]"),
        ({"penalties": {"length": 1}}, "penalties must be a Penalties"),
        ({"relevance_every": 0}, "relevance_every must be >= 1"),
    ],
)
def test_bad_options(promp, kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        make(promp, **kwargs)


def test_bad_objectives(promp):
    with pytest.raises(ValueError, match="at least one objective"):
        RWPO(promp, [])
    with pytest.raises(TypeError, match=r"objectives\[1\] must be callable"):
        RWPO(promp, [ViaPoint(TARGETS[0]), 3.0])
    with pytest.raises(ValueError, match="target has P = 2 coordinates"):
        RWPO(promp, [ViaPoint(torch.zeros(2))])
    with pytest.raises(ValueError, match=r"must map trajectories .* to costs \(S, \*batch\)"):
        RWPO(promp, [lambda traj: traj.sum(-1)])
    with pytest.raises(TypeError, match="promp must be a ProMP"):
        RWPO("promp", via_points())
    with pytest.raises(ValueError, match="iterations must be >= 1"):
        make(promp).run(0)


def test_compiled_relevances_equal_eager(promp):
    eager = make(promp, seed=3).compute_relevances(promp.mean, promp.cov.diagonal())
    with compiled():  # the compiled distances ran: no fallback to eager
        relevances = make(promp, seed=3, compile=True).compute_relevances(
            promp.mean, promp.cov.diagonal())
    torch.testing.assert_close(relevances, eager, rtol=1e-4, atol=1e-4)


def test_compile_failure_falls_back_to_eager(promp, monkeypatch):
    def broken(*args):
        raise RuntimeError("no compiler here")

    monkeypatch.setattr(torch, "compile", lambda fn, **kwargs: broken)
    opt = make(promp, seed=6, relevance="uniform", compile=True)
    with pytest.warns(RuntimeWarning, match="RWPO iteration failed.*no compiler here"):
        result = opt.run(3)
    eager = make(promp, seed=6, relevance="uniform").run(3)
    assert torch.equal(result.promp.mean, eager.promp.mean)


def test_compiled_run_matches_eager(promp):
    eager = make(promp, seed=6, relevance="uniform").run(3)
    with compiled():
        run = make(promp, seed=6, relevance="uniform", compile=True).run(3)
    # the kernels round otherwise than ATen's, and the reward weights amplify it: after 3
    # iterations the means (of size 1.4) differ by up to 6e-4 (seeds 6-8, AVX2 and
    # ATEN_CPU_CAPABILITY=default; seed 6: 2e-5 and 8e-5), the distances by 2e-4 of theirs
    torch.testing.assert_close(run.promp.mean, eager.promp.mean, rtol=0, atol=1e-3)
    torch.testing.assert_close(run.history.distance_mean, eager.history.distance_mean,
                               rtol=1e-3, atol=1e-5)


def test_compiled_batched_penalised_run_with_a_graph_breaking_objective_matches_eager(promp):
    # batched tasks, penalties, a phase via point and a user objective that dynamo cannot
    # trace in one graph (a Python side effect on every call): still equal to eager
    calls = []

    def clearance(traj):  # (S, B, T, 3) -> (S, B): stay above z = 1
        calls.append(1)
        return torch.relu(1.0 - traj[..., 2]).amax(-1)

    targets = TARGETS[:2, None] + torch.tensor([[0.0], [0.03]])  # (2 via, B = 2, 3)

    def objectives():
        return [ViaPoint(targets[0], phase=0.0), ViaPoint(targets[1]), clearance]

    kw = dict(relevance="uniform", penalties=Penalties(length=0.1, jerk=10.0))
    batched = promp.expand(2)
    eager = make(batched, objectives(), seed=8, **kw).run(3)
    with compiled(graphs=2):  # graphs on both sides of the break
        run = make(batched, objectives(), seed=8, compile=True, **kw).run(3)
    assert calls, "the user objective ran"
    torch.testing.assert_close(run.promp.mean, eager.promp.mean, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(run.history.distance_mean, eager.history.distance_mean,
                               rtol=1e-4, atol=1e-5)


def test_compiled_resume_is_bit_identical(promp, tmp_path):
    with compiled():
        whole = make(promp, seed=2, relevance="uniform", compile=True).run(4)
        path = tmp_path / "run.pt"
        make(promp, seed=2, relevance="uniform", compile=True).run(2, checkpoint=path)
        resumed = make(promp, seed=2, relevance="uniform", compile=True).run(
            4, checkpoint=path, resume=True)
    assert torch.equal(resumed.promp.mean, whole.promp.mean)
    assert torch.equal(resumed.history.distance_mean, whole.history.distance_mean)


def test_result_holds_ordinary_tensors_that_autograd_can_use(promp):
    result = make(promp).run(3)
    for t in (result.promp.mean, result.promp.cov, result.relevances,
              result.history.distance_mean):
        assert not t.is_inference()
    target = torch.tensor([0.5, 0.3, 1.4], requires_grad=True)
    cond = result.promp.condition(0.5, target, 1e-6 * torch.eye(3))
    cond.mean_trajectory(20).sum().backward()
    # the closed form in float64: mean' = mean + cov H^T S^-1 (y - H mean), S = H cov H^T +
    # R, so d sum(Phi mean') / dy = S^-1 H cov a with a the summed rows of Phi (20 steps)
    p = result.promp
    cov = p.cov.double()
    h = block_basis(p.basis(3).double(), 3)[1]  # (D, N) at phase 0.5
    a = block_basis(p.basis(20).double(), 3).sum((0, 1))  # (N,)
    s = h @ cov @ h.T + 1e-6 * torch.eye(3, dtype=torch.float64)
    expected = torch.linalg.solve(s, h @ cov @ a)
    torch.testing.assert_close(target.grad.double(), expected, rtol=1e-3, atol=1e-4)


# ------------------------------------------------------------------ units, report, warning
@pytest.mark.parametrize("factor", [1e-3, 1e3])
def test_the_same_task_in_other_units_gets_the_same_result(promp, factor):
    # the task in metres and in millimetres (or kilometres): at RWPO's defaults nothing
    # depends on the units, so the results are the same up to rounding
    p = promp.to(torch.float64)
    results = []
    for f in (1.0, factor):
        scaled = p.with_distribution(f * p.mean, f * f * p.cov)
        objectives = [ViaPoint(f * t.double(), phase=z) for t, z in
                      zip(TARGETS, (0.0, None, 1.0), strict=True)]
        results.append(make(scaled, objectives).run(20))
    metres, other = results
    torch.testing.assert_close(other.promp.mean, factor * metres.promp.mean, rtol=1e-6, atol=0)
    torch.testing.assert_close(other.report.distance, factor * metres.report.distance,
                               rtol=1e-6, atol=0)
    torch.testing.assert_close(other.relevances, metres.relevances, rtol=1e-6, atol=1e-9)


def test_a_task_fitted_in_millimetres_reaches_what_it_reaches_in_metres():
    # fitted from the demonstrations at defaults (the ProMP's cov_floor is in squared
    # trajectory units, so the two starting variances differ by 1e-5 of themselves): the
    # same verdicts, and distances of the same size
    demos = synthetic_demos(WAYPOINTS, n=10, noise=0.08, generator=torch.Generator().manual_seed(0))
    reports = []
    for f in (1.0, 1000.0):
        fitted = ProMP(3, 9).fit([f * d for d in demos])
        objectives = [ViaPoint(f * t, phase=z) for t, z in
                      zip(TARGETS, (0.0, None, 1.0), strict=True)]
        reports.append(make(fitted, objectives).run(30).report)
    metres, mm = reports
    assert bool(metres.reached.all()) and bool(mm.reached.all())
    torch.testing.assert_close(mm.tolerance, 1000 * metres.tolerance, rtol=1e-5, atol=0)
    ratio = mm.distance / (1000 * metres.distance)
    assert bool(((ratio > 0.5) & (ratio < 2.0)).all()), ratio


def test_the_report_judges_via_points_against_the_task_scale(promp):
    opt = make(promp, reach_tolerance=0.02)
    result = opt.run(30)
    # the tolerance is 2% of the extent of the initial mean path and the target
    mean = promp.mean_trajectory(50)
    for i, target in enumerate(TARGETS):
        points = torch.cat([mean, target[None]])
        extent = torch.linalg.vector_norm(points.amax(0) - points.amin(0))
        torch.testing.assert_close(result.report.tolerance[i], 0.02 * extent)
    assert bool(result.report.reached.all()) and not bool(result.report.collapsed.any())
    # the report's distances are those of 1,000 trajectories sampled from the result
    d = opt.sample_distances(result.promp, 20_000, generator=torch.Generator().manual_seed(3))
    torch.testing.assert_close(result.report.distance, d.mean(1), rtol=0.1, atol=0)


def test_a_via_point_left_behind_is_named_in_one_warning(promp):
    from torch_rwpo.diagnostics import UnreachedWarning

    targets = TARGETS.clone()
    targets[2] = torch.tensor([3.0, 2.0, 3.0])  # 3 m off the demonstrations
    objectives = [ViaPoint(t, name=n) for t, n in zip(targets, ("a", "b", "far"), strict=True)]
    with pytest.warns(UnreachedWarning) as caught:
        result = make(promp, objectives).run(30)
    assert len(caught) == 1
    message = str(caught[0].message)
    assert "'far' ended" in message and "'a'" not in message, message
    assert "still explore" in message or "no longer explore" in message
    assert result.report.reached.tolist()[0::2] == [True, False]
    # a callable objective has no target: nothing to judge, never named
    with pytest.warns(UnreachedWarning, match="'far'"):
        result = make(promp, objectives[:2] + [lambda traj: traj[..., 0].mean(-1)]
                      + objectives[2:]).run(3)
    assert bool(result.report.tolerance[2].isnan()) and bool(result.report.reached[2])


def test_a_collapsed_distribution_short_of_its_target_is_told_apart():
    from torch_rwpo.diagnostics import ObjectiveReport

    distances = torch.tensor([[1.0, 1.01, 0.99], [1.0, 2.0, 0.0], [0.01, 0.02, 0.0]])[:, :, None]
    report = ObjectiveReport.from_distances(distances.squeeze(-1),
                                            torch.tensor([0.1, 0.1, 0.1]))
    assert report.reached.tolist() == [False, False, True]
    assert report.collapsed.tolist() == [True, False, False]
    lines = report.messages(["narrow", "wide", "close"])
    assert len(lines) == 2 and "no longer explore" in lines[0] and "still explore" in lines[1]


def test_a_via_point_and_the_penalties_with_one_map_map_each_configuration_once(promp):
    class CountingMap:
        """x -> 2 x + 1, counting the configurations it maps."""

        def __init__(self):
            self.configurations = 0

        def __call__(self, traj):
            self.configurations += traj[..., 0].numel()
            return 2 * traj + 1

    def run(via_map, penalty_map):
        # phase 0 falls on a step, 0.37 between steps 18 and 19 of 50
        objectives = [ViaPoint(2 * TARGETS[0] + 1, phase=0.0, map=via_map),
                      ViaPoint(2 * TARGETS[1] + 1, map=via_map),
                      ViaPoint(2 * TARGETS[2] + 1, phase=0.37, map=via_map)]
        penalties = Penalties(length=0.01, jerk=1.0, map=penalty_map)
        return make(promp, objectives, penalties=penalties,
                    relevance=torch.ones(3, 27)).run(3)

    shared = CountingMap()
    a = run(shared, shared)
    apart = CountingMap(), CountingMap()
    b = run(*apart)
    assert torch.equal(a.promp.mean, b.promp.mean) and torch.equal(a.promp.cov, b.promp.cov)
    assert torch.equal(a.history.cost_mean, b.history.cost_mean)
    # per iteration, apart: the penalties map 60 samples x 50 steps in each update, the
    # via point without a phase 60 x 50 once more, the via point at phase 0 (on a step)
    # its 60 configurations at the phase; shared, both read the penalties' mapping. The
    # via point at phase 0.37 interpolates and maps its 60 configurations either way.
    separate = sum(m.configurations for m in apart)
    assert separate - shared.configurations == 3 * (60 * 50 + 60)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_each_configuration_costs_one_sine_and_cosine_per_joint_it_moves(
        iiwa_kin, iiwa_kin64, iiwa_scenario, dtype):
    # the iiwa recipe's objectives and penalties through one Kinematics.position: every
    # update maps its S x T configurations once for all of them, and the kernel takes the
    # sine and cosine of each joint the end position depends on, once (counted where
    # torch dispatches aten::sin / aten::cos, not by the kernel's own bookkeeping)
    from torch.utils._python_dispatch import TorchDispatchMode

    class Trig(TorchDispatchMode):
        """The elements of every sine and cosine computed in the block."""

        def __init__(self):
            super().__init__()
            self.elements = {"sin": 0, "cos": 0}

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            name = func.overloadpacket.__name__.rstrip("_")
            if name in self.elements:
                self.elements[name] += args[0].numel()
            return func(*args, **(kwargs or {}))

    kin = iiwa_kin if dtype == torch.float32 else iiwa_kin64  # small batches run eagerly
    q = torch.rand(7, dtype=torch.float64, generator=torch.Generator().manual_seed(0)) - 0.5
    jac = torch.autograd.functional.jacobian(iiwa_kin64.position, q)
    moved = int((jac.abs().amax(0) > 0).sum())  # joints that move the end position
    assert moved == 6  # the last joint turns the flange about the end point
    promp = ProMP(7, 5, cov_floor=1e-3, dtype=dtype).fit(
        [d.to(dtype) for d in iiwa_scenario.demos])
    objectives = [ViaPoint(t.to(dtype), phase=z, map=kin.position)
                  for t, z in zip(iiwa_scenario.via_points, iiwa_scenario.phases, strict=True)]
    samples, steps, chunk, relevance_samples = 12, 20, 64, 100

    def trig(fn):
        with Trig() as counted:
            fn()
        return list(counted.elements.values())

    def opt(relevance):
        return RWPO(promp, objectives, samples=samples, n_steps=steps, relevance=relevance,
                    penalties=Penalties(length=0.15, jerk=1.0, map=kin.position),
                    generator=torch.Generator().manual_seed(0))

    uniform = torch.ones(3, promp.n_weights, dtype=dtype)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a few iterations leave the via points short
        per_iteration = [b - a for a, b in zip(trig(lambda: opt(uniform).run(1)),
                                               trig(lambda: opt(uniform).run(2)),
                                               strict=True)]
    assert per_iteration == [3 * samples * steps * moved] * 2  # 3 updates
    pcc = opt(PCCRelevance(samples=relevance_samples, chunk=chunk))
    var = torch.diagonal(promp.cov, dim1=-2, dim2=-1)
    # the relevances' chunks: the last one padded to the chunk's size
    padded = math.ceil(relevance_samples / chunk) * chunk
    assert trig(lambda: pcc.compute_relevances(promp.mean, var)) == [padded * steps * moved] * 2


@pytest.mark.parametrize("batch", [(), (2,)])
def test_via_points_on_steps_share_the_kinematics_and_equal_the_interpolated_run(
        iiwa_kin64, iiwa_scenario, batch):
    # the iiwa recipe's objectives in float64: start (phase 0) and place (phase 1) fall on
    # steps, the grasp has no phase; with one map they all read the penalties' mapping
    promp = ProMP(7, 5, cov_floor=1e-3, dtype=torch.float64).fit(
        [d.double() for d in iiwa_scenario.demos])
    targets = iiwa_scenario.via_points.double()
    if batch:  # B tasks: the second one's targets 3 cm off
        promp = promp.expand(*batch)
        targets = torch.stack([targets, targets + 0.03], dim=1)  # (3, B, 3)

    def run(maps, penalty_map):
        objectives = [ViaPoint(t, phase=z, map=m) for t, z, m in
                      zip(targets, iiwa_scenario.phases, maps, strict=True)]
        opt = RWPO(promp, objectives, samples=40, n_steps=30, relevance=PCCRelevance(samples=200),
                   penalties=Penalties(length=0.15, map=penalty_map),
                   generator=torch.Generator().manual_seed(5))
        return opt, opt.run(4)

    shared_opt, shared = run([iiwa_kin64.position] * 3, iiwa_kin64.position)
    assert shared_opt._shares_penalty_map == [True, True, True]
    # distinct functions of the same value: nothing is shared, phases are interpolated
    maps = [lambda t: iiwa_kin64.position(t) for _ in range(3)]
    apart_opt, apart = run(maps, lambda t: iiwa_kin64.position(t))
    assert apart_opt._shares_penalty_map == [False, False, False]
    torch.testing.assert_close(shared.promp.mean, apart.promp.mean, rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(shared.promp.cov, apart.promp.cov, rtol=1e-9, atol=1e-15)
    torch.testing.assert_close(shared.history.cost_mean, apart.history.cost_mean,
                               rtol=1e-9, atol=1e-12)
    w = promp.sample_weights(16, generator=torch.Generator().manual_seed(6))
    torch.testing.assert_close(shared_opt.distances(w), apart_opt.distances(w),
                               rtol=1e-12, atol=1e-14)
