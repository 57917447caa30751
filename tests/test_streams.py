"""Per-task random streams: a task's run in a batch equals the same task run alone."""

import warnings

import numpy as np
import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.diagnostics import UnreachedWarning
from torch_rwpo.numerics import ORDERED_BLOCK, ordered_bmm, ordered_matmul, ordered_sum
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.relevance import PCCRelevance, SigmoidRelevance
from torch_rwpo.rwpo import RWPO
from torch_rwpo.streams import TaskGenerators, normal

WAYPOINTS = torch.tensor([[0.0, 0.0, 1.0], [0.5, 0.3, 1.4], [1.0, -0.2, 1.1]])
TARGETS = torch.tensor([[0.05, -0.05, 1.02], [0.5, 0.35, 1.35], [0.95, -0.15, 1.15]])
SEEDS = [11, 3, 7, 5, 2]


@pytest.fixture(scope="module")
def promp():
    demos = synthetic_demos(WAYPOINTS, n=10, noise=0.08,
                            generator=torch.Generator().manual_seed(0))
    return ProMP(3, 9).fit(demos)


def task_targets(b: int) -> torch.Tensor:
    """Task b's three via points: the same task moved by b centimetres."""
    return TARGETS + 0.01 * b


def run(promp, targets, generator, iterations=6, **kw):
    """(*batch) tasks: via points at phase 0, anywhere (no phase) and at phase 1."""
    phases = (0.0, None, 1.0)
    objectives = [ViaPoint(targets[..., i, :], phase=ph) for i, ph in enumerate(phases)]
    kw.setdefault("relevance", PCCRelevance(samples=200))
    return RWPO(promp, objectives, samples=24, n_steps=30, generator=generator,
                penalties=Penalties(length=0.01, jerk=0.1), **kw).run(iterations)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_each_task_draws_what_it_draws_alone(dtype):
    gens = TaskGenerators.from_seeds(SEEDS[:4])
    eps = normal((2, 5), (2, 2), (3,), dtype=dtype, device="cpu", generator=gens)
    assert eps.shape == (2, 5, 2, 2, 3) and eps.dtype == dtype
    for b, seed in enumerate(SEEDS[:4]):  # row-major over the batch
        alone = torch.randn(2, 5, 3, dtype=dtype, generator=torch.Generator().manual_seed(seed))
        assert torch.equal(eps[:, :, b // 2, b % 2], alone)
    # one generator: one draw, as before
    one = normal((2,), (3,), (4,), dtype=dtype, device="cpu",
                 generator=torch.Generator().manual_seed(1))
    assert torch.equal(one, torch.randn(2, 3, 4, dtype=dtype,
                                        generator=torch.Generator().manual_seed(1)))


def test_states_round_trip_and_seeds():
    gens = TaskGenerators.from_seeds([4, 9])
    state = gens.get_state()
    first = normal((3,), (2,), (2,), dtype=torch.float32, device="cpu", generator=gens)
    gens.set_state(state)
    again = normal((3,), (2,), (2,), dtype=torch.float32, device="cpu", generator=gens)
    assert torch.equal(first, again)
    assert gens.initial_seed() == [4, 9] and len(gens) == 2 and len(gens[1:]) == 1
    with pytest.raises(ValueError, match="B = 2"):
        gens.set_state(state[:-1])
    with pytest.raises(ValueError, match="one generator per task"):
        normal((1,), (3,), (2,), dtype=torch.float32, device="cpu", generator=gens)
    with pytest.raises(TypeError, match=r"generator\[1\]"):
        TaskGenerators([torch.Generator(), 3])


def scalar_ordered_sum(values: list[float]) -> float:
    """ordered_sum's order on Python scalars, in float32 (numpy): each block of
    ORDERED_BLOCK added by halves (an odd entry out onto the first), then the blocks' sums
    one after the other in float64 (torch's CPU cumulative sum of float32), rounded."""
    def halves(v):
        v = [np.float32(a) for a in v]
        while len(v) > 1:
            h = len(v) // 2
            out = [np.float32(v[i] + v[h + i]) for i in range(h)]
            if len(v) % 2:
                out[0] = np.float32(out[0] + v[-1])
            v = out
        return v[0]

    blocks = [halves(values[i:i + ORDERED_BLOCK]) for i in range(0, len(values), ORDERED_BLOCK)]
    total = np.float64(0.0)
    for b in blocks:
        total += np.float64(b)
    return float(np.float32(total))


@pytest.mark.parametrize("n", [1, 5, 16, 64, 75, 300])
def test_ordered_sums_and_products_take_one_order_whatever_the_layout(n):
    x = torch.randn(n, 13, generator=torch.Generator().manual_seed(n)) * 1e3
    total = ordered_sum(x, 0)
    assert total.shape == (1, 13)
    ref = torch.tensor([scalar_ordered_sum(x[:, j].tolist()) for j in range(13)])
    assert torch.equal(total[0], ref)  # the order the docstring gives, bit for bit
    torch.testing.assert_close(total[0].double(), x.double().sum(0), rtol=1e-6, atol=1e-3)
    for b in range(13):  # a column alone (contiguous) gives the bits of the batch
        assert torch.equal(ordered_sum(x[:, b].contiguous(), 0), total[:, b])
    # along a middle dim of a strided view, and after a running total of earlier entries
    y = x.T.reshape(13, 1, n).expand(13, 2, n).transpose(1, 2)  # (13, n, 2), strided
    assert torch.equal(ordered_sum(y, 1)[:, 0, 1], total[0])
    start = torch.full((1, 13), 7.0, dtype=torch.float64)
    torch.testing.assert_close(ordered_sum(x.double(), 0, start=start), start + x.double().sum(0),
                               rtol=1e-12, atol=1e-9)
    # of products (weights): float64's sum to rounding, and a column alone is the batch's
    w = torch.rand(n, 1, generator=torch.Generator().manual_seed(2))
    weighted = ordered_sum(x, 0, weights=w)
    torch.testing.assert_close(weighted[0].double(), (w.double() * x.double()).sum(0),
                               rtol=1e-6, atol=1e-3)
    for b in range(13):
        assert torch.equal(ordered_sum(x[:, b].contiguous(), 0, weights=w[:, 0].contiguous()),
                           weighted[:, b])
    a, m = x[:18, :6], torch.randn(6, 40, generator=torch.Generator().manual_seed(1))
    product = ordered_matmul(a, m)
    torch.testing.assert_close(product.double(), a.double() @ m.double(), rtol=1e-6, atol=1e-3)
    for rows in (1, 3, 7):  # a row's bits do not depend on the rows beside it
        assert torch.equal(ordered_matmul(a[:rows], m), product[:rows])


@pytest.mark.parametrize("relevance", ["pcc", "uniform", "sigmoid"])
def test_a_task_in_a_batch_equals_the_task_alone_bit_for_bit(promp, relevance):
    """float32 (the default dtype): every number of a task's result, whatever its batch."""
    strategy = {"pcc": PCCRelevance(samples=200),
                "sigmoid": SigmoidRelevance(iterations=2, samples=4, inner_samples=3)
                }.get(relevance, relevance)
    b_tasks = len(SEEDS)
    targets = torch.stack([task_targets(b) for b in range(b_tasks)])  # (B, 3, 3)
    batched = run(promp.expand(b_tasks), targets, TaskGenerators.from_seeds(SEEDS),
                  relevance=strategy)
    # the first three tasks again, in another batch and order
    other = run(promp.expand(3), targets[[2, 0, 1]],
                [torch.Generator().manual_seed(SEEDS[i]) for i in (2, 0, 1)], relevance=strategy)
    for b, seed in enumerate(SEEDS):
        # alone: a sequence of its one generator (the sums of per-task streams)
        alone = run(promp, targets[b], [torch.Generator().manual_seed(seed)], relevance=strategy)
        cov = torch.diagonal(batched.promp.cov, dim1=-2, dim2=-1)
        assert torch.equal(batched.promp.mean[b], alone.promp.mean), b
        assert torch.equal(cov[b], torch.diagonal(alone.promp.cov))
        assert torch.equal(batched.relevances[:, b], alone.relevances)
        assert torch.equal(batched.history.cost_mean[..., b], alone.history.cost_mean)
        assert torch.equal(batched.report.distance[:, b], alone.report.distance)
        assert torch.equal(batched.report.tolerance[:, b], alone.report.tolerance)
        if b < 3:
            j = [2, 0, 1].index(b)
            assert torch.equal(other.promp.mean[j], alone.promp.mean)
    # and the tasks did move: the runs are not trivially equal
    assert not torch.equal(batched.promp.mean[0], batched.promp.mean[1])


def test_in_float64_a_batched_task_differs_from_alone_by_rounding_only(promp):
    """float64: MKL's matrix products round by the row count (the weights -> trajectory
    product), so a task's batched run is equal to its run alone to rounding, not bits."""
    p = promp.to(torch.float64)
    targets = torch.stack([task_targets(b) for b in range(3)]).double()
    batched = run(p.expand(3), targets, TaskGenerators.from_seeds(SEEDS[:3]))
    for b in range(3):
        alone = run(p, targets[b], [torch.Generator().manual_seed(SEEDS[b])])
        torch.testing.assert_close(batched.promp.mean[b], alone.promp.mean, rtol=0, atol=1e-10)


def test_a_batched_run_with_task_generators_resumes_bit_identically(promp, tmp_path):
    targets = torch.stack([task_targets(b) for b in range(3)])
    p = promp.expand(3)
    full = run(p, targets, TaskGenerators.from_seeds(SEEDS[:3]), iterations=6)
    path = tmp_path / "run.pt"
    objectives = [ViaPoint(targets[..., i, :], phase=ph) for i, ph in enumerate((0.0, None, 1.0))]

    def make():
        return RWPO(p, objectives, samples=24, n_steps=30,
                    generator=TaskGenerators.from_seeds(SEEDS[:3]),
                    penalties=Penalties(length=0.01, jerk=0.1),
                    relevance=PCCRelevance(samples=200))

    make().run(3, checkpoint=path)
    resumed = make().run(6, checkpoint=path, resume=True)
    assert torch.equal(resumed.promp.mean, full.promp.mean)
    assert torch.equal(resumed.promp.cov, full.promp.cov)
    # other seeds are another run: refused
    other = RWPO(p, objectives, samples=24, n_steps=30,
                 generator=TaskGenerators.from_seeds([1, 2, 3]),
                 penalties=Penalties(length=0.01, jerk=0.1), relevance=PCCRelevance(samples=200))
    with pytest.raises(ValueError, match="seed"):
        other.run(6, checkpoint=path, resume=True)


def test_one_generator_per_task_is_required(promp):
    with pytest.raises(ValueError, match="generator holds 2 task generators.*3 tasks"):
        RWPO(promp.expand(3), [ViaPoint(TARGETS[0])], generator=TaskGenerators.from_seeds([1, 2]))
    with pytest.raises(TypeError, match="generator must be"):
        RWPO(promp, [ViaPoint(TARGETS[0])], generator=3)


def test_reported_distances_between_steps_are_a_tasks_own_in_any_batch():
    """The report's distance of a via point without a phase is refined between the steps
    (the basis at substeps, times each sample's weights): with per-task streams a task's
    distances are the same bits in a batch of 64 as alone. A batched matrix product of
    the (substeps, K) @ (K, D) matrices (K = 21, D = 7: the iiwa's) rounded by the number
    of matrices (tasks 0 and 17 differed here; 1 sample in 3,000 of an iiwa task's
    report at B = 64). ``ordered_bmm`` is that product to float32 rounding."""
    g = torch.Generator().manual_seed(0)
    waypoints = torch.rand(3, 7, generator=g)
    promp = ProMP(7, 21).fit(synthetic_demos(waypoints, n=8, noise=0.05, generator=g))
    b, phases = 64, (0.0, None, 1.0)
    targets = waypoints + 0.02 * torch.randn(b, 3, 7, generator=g)  # (B, 3, 7)

    def opt(targets, generator):
        return RWPO(promp.expand(len(targets)) if targets.ndim == 3 else promp,
                    [ViaPoint(targets[..., i, :], phase=ph) for i, ph in enumerate(phases)],
                    samples=24, n_steps=50, generator=generator)

    w = promp.mean + 0.3 * torch.randn(64, b, promp.mean.shape[-1], generator=g)
    batch = opt(targets, TaskGenerators.from_seeds(range(b))).distances(w)  # (O, R, B)
    for k in (0, 17, 63):
        alone = opt(targets[k], [torch.Generator().manual_seed(k)]).distances(w[:, k])
        assert torch.equal(alone, batch[..., k])
    a, m = torch.rand(5, 3, 6, 21, generator=g), torch.randn(5, 3, 21, 7, generator=g)
    assert torch.allclose(ordered_bmm(a, m).double(), a.double() @ m.double(), rtol=1e-6,
                          atol=1e-6)


def test_a_joint_space_task_of_seven_dofs_in_a_batch_equals_the_task_alone():
    """Via points of 7 joint coordinates: their distances add the squares in order
    (``squared_norm``), so a task's run in a batch is its run alone bit for bit. torch's
    sum over 7 coordinates took an order that depended on the batch (3 of 3 tasks
    differed)."""
    g = torch.Generator().manual_seed(0)
    waypoints = torch.rand(3, 7, generator=g)
    promp = ProMP(7, 5).fit(synthetic_demos(waypoints, n=10, noise=0.05, generator=g))
    targets = torch.stack([waypoints[[0, 2]] + 0.01 * b for b in range(3)])  # (B, 2, 7)

    def opt(p, t, generator):
        objectives = [ViaPoint(t[..., 0, :], phase=0.0), ViaPoint(t[..., 1, :], phase=None)]
        return RWPO(p, objectives, samples=24, n_steps=30, generator=generator,
                    relevance=PCCRelevance(samples=200),
                    penalties=Penalties(length=0.01, jerk=0.1)).run(5)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnreachedWarning)  # 5 iterations: not converged
        batched = opt(promp.expand(3), targets, TaskGenerators.from_seeds(SEEDS[:3]))
        for b, seed in enumerate(SEEDS[:3]):
            alone = opt(promp, targets[b], [torch.Generator().manual_seed(seed)])
            assert torch.equal(batched.promp.mean[b], alone.promp.mean), b
            assert torch.equal(batched.history.cost_mean[..., b], alone.history.cost_mean)
            assert torch.equal(batched.report.distance[:, b], alone.report.distance)
