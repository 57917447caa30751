"""Time scaling: peaks of the continuous derivatives, and the shortest duration within
velocity, acceleration and jerk limits for the mean and for a fraction of the samples,
against fine grids and bisection."""

from __future__ import annotations

import copy
import math

import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.timing import TimeScaling, derivative_peaks, shortest_duration

FINE = 20001  # the reference grid: phase step 5e-5


def random_promp(n_dofs=3, n_basis=8, *, batch_shape=(), dtype=torch.float64, seed=0):
    g = torch.Generator().manual_seed(seed)
    n = n_dofs * n_basis
    mean = torch.randn(*batch_shape, n, generator=g, dtype=dtype)
    a = torch.randn(*batch_shape, n, n, generator=g, dtype=dtype) / math.sqrt(n)
    cov = 0.05 * a @ a.transpose(-1, -2) + 0.01 * torch.eye(n, dtype=dtype)
    return ProMP(n_dofs, n_basis, dtype=dtype).with_distribution(mean, cov)


LIMITS = {"velocity": torch.tensor([1.0, 2.0, 1.5], dtype=torch.float64),
          "acceleration": 6.0, "jerk": torch.tensor([40.0, math.inf, 30.0],
                                                    dtype=torch.float64)}


def fine_peaks(promp: ProMP, w: torch.Tensor) -> torch.Tensor:
    """``(..., 3, D)`` largest |velocity|, |acceleration|, |jerk| in phase units (duration 1)
    on the fine grid, from :meth:`ProMP.derivative_trajectory` (not derivative_peaks)."""
    return torch.stack([promp.derivative_trajectory(w, FINE, order=n).abs().amax(-2)
                        for n in (1, 2, 3)], dim=-2)


def ratio_at(peaks: torch.Tensor, duration: float) -> torch.Tensor:
    """``(...)`` the largest peak / limit over orders and DoFs at ``duration`` seconds."""
    limits = torch.stack([torch.as_tensor(LIMITS[k], dtype=peaks.dtype).expand(3)
                          for k in ("velocity", "acceleration", "jerk")])
    scale = torch.tensor([duration ** -n for n in (1, 2, 3)], dtype=peaks.dtype)[:, None]
    return (peaks * scale / limits).amax((-2, -1))


@pytest.mark.parametrize("n_basis", [4, 25])
def test_peaks_equal_a_fine_grid_and_never_exceed_it(n_basis):
    promp = random_promp(n_basis=n_basis, seed=n_basis)
    w = promp.sample_weights(10, generator=torch.Generator().manual_seed(1))
    peaks = derivative_peaks(promp, w, orders=(0, 1, 2, 3), duration=1.5)  # (S, 4, D)
    fine = 100001  # 25x finer than the default grid for K = 25
    ref = torch.stack([promp.derivative_trajectory(w, fine, order=n, duration=1.5)
                       .abs().amax(-2) for n in range(4)], dim=-2)
    assert peaks.shape == (10, 4, 3)
    rel = (peaks - ref) / ref
    assert float(rel.abs().max()) <= 1e-6
    # evaluated exactly where they are: above the grid's maximum only by the grid's misses
    assert float(rel.max()) <= 1e-7


def test_shortest_duration_of_the_mean_equals_bisection():
    promp = random_promp()
    timing = shortest_duration(promp, **LIMITS)
    duration = float(timing.duration)
    peaks = fine_peaks(promp, promp.mean)
    lo, hi = 1e-3, 1e3  # bisection on the fine grid, independent of derivative_peaks
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if float(ratio_at(peaks, mid)) > 1 else (lo, mid)
    assert abs(duration - hi) <= 1e-5 * hi
    assert bool(timing.within) and float(timing.ratios.max()) == pytest.approx(1.0, abs=1e-12)
    assert timing.peaks.shape == (3, 3) and timing.fraction is None


@pytest.mark.parametrize("fraction", [0.9, 1.0])
def test_shortest_duration_for_a_fraction_of_the_samples(fraction):
    promp = random_promp(seed=4)
    timing = shortest_duration(promp, **LIMITS, fraction=fraction, n_samples=60,
                               generator=torch.Generator().manual_seed(3))
    w = promp.sample_weights(60, generator=torch.Generator().manual_seed(3))  # the same
    duration = float(timing.duration)
    peaks = fine_peaks(promp, w)
    within = ratio_at(peaks, duration) <= 1 + 1e-6
    assert float(within.double().mean()) >= fraction
    assert torch.equal(within, timing.within)
    # 0.5% shorter, fewer samples than the fraction are within limits: the shortest
    shorter = ratio_at(peaks, 0.995 * duration) <= 1
    assert float(shorter.double().mean()) < fraction
    assert timing.durations.shape == (60,) and timing.peaks.shape == (60, 3, 3)
    # the same trajectories given as weights (what an export writes): the same duration
    given = shortest_duration(promp, **LIMITS, weights=w, fraction=fraction)
    assert torch.equal(given.duration, timing.duration) and given.fraction == fraction


def test_batched_promp_equals_loop_and_float32_close_to_float64():
    promp = random_promp(batch_shape=(2,))
    timing = shortest_duration(promp, **LIMITS)
    assert timing.duration.shape == (2,)
    for b in range(2):
        single = shortest_duration(promp.with_distribution(promp.mean[b], promp.cov[b]),
                                   **LIMITS)
        torch.testing.assert_close(timing.duration[b], single.duration)
    p32 = copy.deepcopy(promp).to(torch.float32)
    limits32 = {k: torch.as_tensor(v, dtype=torch.float32) for k, v in LIMITS.items()}
    t32 = shortest_duration(p32, **limits32)
    assert t32.duration.dtype == torch.float32
    torch.testing.assert_close(t32.duration.double(), timing.duration, rtol=1e-5, atol=0)


def test_report_states_each_peak_relative_to_its_limit():
    promp = random_promp()
    timing = shortest_duration(promp, velocity=1.0, acceleration=1e6)
    text = timing.report()
    assert text.startswith("shortest duration for the mean: ")
    assert "velocity: peak 100.0% of its limit" in text and "jerk" not in text
    ratio = float(timing.ratios[1].max())
    assert f"acceleration: peak {ratio:.1%} of its limit" in text
    assert isinstance(timing, TimeScaling)


def test_bad_input():
    promp = random_promp()
    with pytest.raises(ValueError, match="at least one finite limit is needed"):
        shortest_duration(promp)
    with pytest.raises(ValueError, match="velocity must be > 0"):
        shortest_duration(promp, velocity=-1.0)
    with pytest.raises(ValueError, match=r"acceleration must be a number or have shape \(D,\)"):
        shortest_duration(promp, acceleration=[1.0, 2.0])
    with pytest.raises(ValueError, match="fraction must lie in"):
        shortest_duration(promp, velocity=1.0, fraction=0.0)
    with pytest.raises(ValueError, match=r"weights must have shape \(S, \*batch, N\) = \(S, 24\)"):
        shortest_duration(promp, velocity=1.0, weights=promp.mean)
    assert shortest_duration(promp, velocity=1.0, weights=promp.mean[None]).fraction == 1.0
    with pytest.raises(ValueError, match="orders must be"):
        derivative_peaks(promp, promp.mean, orders=(4,))
    with pytest.raises(ValueError, match="constant trajectory"):
        shortest_duration(promp.with_distribution(torch.zeros(24, dtype=torch.float64),
                                                  promp.cov), velocity=1.0)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_phase_warp_keeps_the_speeds_within_limits_and_is_shorter_than_uniform(dtype):
    from torch_rwpo.basis import gaussian_basis, weights_to_trajectory
    from torch_rwpo.timing import phase_warp

    promp = random_promp(seed=5).to(dtype)
    velocity = LIMITS["velocity"].to(dtype)
    warp = phase_warp(promp, promp.mean, velocity=velocity)
    uniform = float(shortest_duration(promp, velocity=velocity).duration)
    assert warp.duration < 0.9 * uniform  # the path is not equally fast everywhere
    assert bool((warp.times.diff() > 0).all()) and float(warp.phases[-1]) == 1.0
    torch.testing.assert_close(warp.phase(warp.times), warp.phases)
    # joint speeds in time: central differences of the positions at z(t), in float64
    t = torch.linspace(0.0, warp.duration, FINE, dtype=torch.float64)
    z = warp.phase(t.to(dtype)).double()
    q = weights_to_trajectory(promp.mean.double(), gaussian_basis(z, promp.n_basis))
    speed = ((q[2:] - q[:-2]) / (2 * float(t[1]))).abs().amax(0)
    assert bool((speed <= velocity.double() * (1 + 1e-4)).all())
    assert float((speed / velocity.double()).max()) > 0.99  # a limit binds
    # at a pace no faster than uniform scaling's, nothing to slow: its duration
    slow = phase_warp(promp, promp.mean, velocity=velocity, duration=uniform)
    assert uniform <= slow.duration <= uniform * (1 + 1.5e-3)
    with pytest.raises(ValueError, match=r"w must have shape \(N,\) = \(24,\)"):
        phase_warp(promp, promp.mean[None], velocity=velocity)
    with pytest.raises(ValueError, match="stands still"):
        phase_warp(promp, torch.zeros(24, dtype=dtype), velocity=velocity)
