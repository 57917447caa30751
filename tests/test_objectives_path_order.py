"""Via points without a phase along the route: windows, the ordered assignment, in RWPO."""

import itertools

import pytest
import torch

from torch_rwpo import RWPO, ProMP, ViaPoint
from torch_rwpo.basis import gaussian_basis
from torch_rwpo.objectives.path_order import (
    ordered_steps,
    outside,
    phase_windows,
    window_steps,
)


def _brute_force(costs, first, last, gap):
    """The best ordered assignment by enumeration: ``costs`` ``(M, T)``."""
    m, t = costs.shape
    best, arg = None, None
    for steps in itertools.product(range(t), repeat=m):
        if any(not first[j] <= steps[j] <= last[j] for j in range(m)):
            continue
        if any(steps[j] < steps[j - 1] + gap for j in range(1, m)):
            continue
        total = float(sum(costs[j, s] for j, s in enumerate(steps)))
        if best is None or total < best:
            best, arg = total, steps
    return best, arg


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_ordered_steps_equals_enumeration(dtype):
    g = torch.Generator().manual_seed(0)
    checked = 0
    for _ in range(150):
        m = int(torch.randint(1, 4, (1,), generator=g))
        t = int(torch.randint(3, 10, (1,), generator=g))
        gap = int(torch.randint(0, 3, (1,), generator=g))
        first = [int(torch.randint(0, 2, (1,), generator=g)) for _ in range(m)]
        last = [t - 1 - int(torch.randint(0, 2, (1,), generator=g)) for _ in range(m)]
        costs = torch.rand(m, 3, t, generator=g, dtype=dtype)  # three trajectories
        steps = ordered_steps(costs, first, last, gap)
        assert steps.shape == (m, 3) and steps.dtype == torch.long
        for b in range(3):
            best, _ = _brute_force(costs[:, b], first, last, gap)
            if best is None:  # no ordered assignment: each via point alone in its window
                alone = [(costs[j, b] + outside(t, first[j], last[j], costs)).argmin()
                         for j in range(m)]
                assert steps[:, b].tolist() == [int(a) for a in alone]
                continue
            got = steps[:, b].tolist()
            assert all(first[j] <= s <= last[j] for j, s in enumerate(got))
            assert all(got[j] >= got[j - 1] + gap for j in range(1, m))
            total = float(sum(costs[j, b, s] for j, s in enumerate(got)))
            assert total == pytest.approx(best, rel=1e-6)
            checked += 1
    assert checked > 300


def test_phase_windows_between_phased_neighbours():
    # the gen3 task: a at phase 0, b free, c at phase 1
    assert phase_windows([0.0, None, 1.0], 0.05) == [None, (0.05, 0.95), None]
    # two free via points between phased ones leave room for each other
    w = phase_windows([0.2, None, None, 0.8], 0.1)
    assert w[1] == pytest.approx((0.3, 0.6)) and w[2] == pytest.approx((0.4, 0.7))
    # without phased neighbours: the path's ends, less the others' gaps
    w = phase_windows([None, None, None], 0.1)
    assert w[0] == pytest.approx((0.0, 0.8)) and w[2] == pytest.approx((0.2, 1.0))
    # phased via points out of phase order are not a route: they bound nothing
    w = phase_windows([1.0, None, 0.0], 0.05)
    assert w == [None, (0.0, 1.0), None]


def test_window_steps_and_empty_windows():
    assert window_steps((0.05, 0.95), 101) == (5, 95)
    assert window_steps((0.0, 1.0), 2) == (0, 1)
    first, last = window_steps((0.6, 0.4), 11)  # no room: the middle step
    assert first == last == 5


def test_outside_masks_a_window_per_trajectory():
    values = torch.tensor([[5.0, 1.0, 3.0, 0.5], [0.1, 2.0, 3.0, 4.0]])
    mask = outside(4, torch.tensor([0, 1]), torch.tensor([2, 3]), values)
    assert mask.dtype == values.dtype and mask.tolist() == [[0, 0, 0, float("inf")],
                                                            [float("inf"), 0, 0, 0]]
    low, step = (values + mask).min(-1)
    assert low.tolist() == [1.0, 2.0] and step.tolist() == [1, 1]
    assert outside(3, 1, 1, values).tolist() == [float("inf"), 0.0, float("inf")]


def _line_promp(dtype=torch.float64):
    """A 2D ProMP of straight demonstrations from (0, 0) to (1, 0)."""
    z = torch.linspace(0, 1, 60, dtype=dtype)
    g = torch.Generator().manual_seed(3)
    demos = [torch.stack([z, 0.02 * torch.randn(1, generator=g, dtype=dtype)
                          * torch.sin(torch.pi * z)], -1) for _ in range(6)]
    return ProMP(2, 8, cov_floor=1e-3, dtype=dtype).fit(demos)


def test_phase_between_steps_measured_at_that_phase():
    promp = _line_promp()
    target = torch.tensor([0.5, 0.1], dtype=torch.float64)
    via = ViaPoint(target, phase=0.503)  # between steps 49 and 50 of 100
    opt = RWPO(promp, [via], n_steps=100, generator=torch.Generator().manual_seed(0))
    w = promp.sample_weights(7, generator=torch.Generator().manual_seed(1))
    # the reference: the trajectory at the phase from the basis, in float64
    psi = gaussian_basis(torch.tensor([0.503], dtype=torch.float64), 8, width=promp.width)
    x = (w.view(7, 2, 8) * psi).sum(-1)  # (7, 2)
    expected = (x - target).norm(dim=-1)
    torch.testing.assert_close(opt.distances(w)[0], expected, rtol=1e-12, atol=1e-14)


def test_phase_free_distance_is_the_continuous_path():
    promp = _line_promp()
    # a target just off the path: its distance is that of the continuous path
    target = torch.tensor([0.4321, 0.0005], dtype=torch.float64)
    vias = [ViaPoint(torch.tensor([0.0, 0.0], dtype=torch.float64), phase=0.0),
            ViaPoint(target), ViaPoint(torch.tensor([1.0, 0.0], dtype=torch.float64), phase=1.0)]
    opt = RWPO(promp, vias, n_steps=12, generator=torch.Generator().manual_seed(0))
    w = promp.sample_weights(5, generator=torch.Generator().manual_seed(2))
    fine = promp.trajectory(w, 20_001)  # (5, T, 2): the reference path, 1,800x finer
    continuous = (fine - target).norm(dim=-1).amin(-1)
    steps = (promp.trajectory(w, 12) - target).norm(dim=-1).amin(-1)
    got = opt.distances(w)[1]
    at_steps = opt.distances(w, between_steps=False)[1]
    torch.testing.assert_close(at_steps, steps, rtol=1e-12, atol=1e-14)
    assert bool((got <= at_steps).all()) and bool((got >= continuous - 1e-12).all())
    # four times finer than the steps: within a sixteenth of the grid's own error
    assert float((got - continuous).max()) <= float((steps - continuous).max()) / 8


@pytest.mark.outcome
def test_phase_free_next_to_a_phased_via_point_is_reached():
    """A via point without a phase whose closest point on the demonstrations is the start,
    where a phased via point must be: without the route both pull the first weights and
    the start is missed (every seed); with it (the default gap) all three are reached."""
    promp = _line_promp()

    def run(seed, **options):
        vias = [ViaPoint(torch.tensor([0.0, 0.0], dtype=torch.float64), phase=0.0),
                ViaPoint(torch.tensor([-0.05, 0.25], dtype=torch.float64)),
                ViaPoint(torch.tensor([1.0, 0.0], dtype=torch.float64), phase=1.0)]
        opt = RWPO(promp, vias, samples=100, n_steps=80,
                   generator=torch.Generator().manual_seed(seed), **options)
        return opt.run(60).report

    reports = [run(seed) for seed in range(3)]
    assert all(bool(r.reached.all()) for r in reports), [r.distance for r in reports]
    unordered = [run(seed, phase_gap=0.0) for seed in range(3)]
    assert all(float(r.distance[0]) > 10 * float(r.tolerance[0]) for r in unordered)


def test_phase_gap_is_checked_and_fingerprinted():
    promp = _line_promp()
    via = [ViaPoint(torch.tensor([0.5, 0.1], dtype=torch.float64))]
    with pytest.raises(ValueError, match="phase_gap"):
        RWPO(promp, via, phase_gap=0.5)
    with pytest.raises(ValueError, match="phase_gap"):
        RWPO(promp, via, phase_gap=-0.1)
    fp = {g: RWPO(promp, via, phase_gap=g)._fingerprint()["phase_gap"] for g in (0.0, 0.1)}
    assert fp == {0.0: 0.0, 0.1: 0.1}


def test_route_windows_as_masks_equal_the_slices_of_an_unbatched_run():
    """A batched run (windows as additive masks) of one task equals the unbatched run
    (windows as slices of the steps)."""
    promp = _line_promp()
    targets = [torch.tensor(t, dtype=torch.float64) for t in
               ([0.2, 0.12], [0.5, -0.1], [0.8, 0.12])]

    def run(p, batch=False):
        vias = [ViaPoint(t[None] if batch else t) for t in targets]
        opt = RWPO(p, vias, samples=50, n_steps=60, generator=torch.Generator().manual_seed(4))
        return opt.run(15)

    single, batched = run(promp), run(promp.expand(1), batch=True)
    torch.testing.assert_close(batched.promp.mean[0], single.promp.mean, rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(batched.report.distance[:, 0], single.report.distance,
                               rtol=1e-9, atol=1e-12)
