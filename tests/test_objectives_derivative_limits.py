"""Velocity, acceleration and jerk limits as a penalty: the continuous peaks and the
penalty's grid against a fine grid of the ProMP's derivatives, the penalty's closed form,
a peak between two steps, batch == loop, dtypes, gradients, and Penalties(costs=...)."""

from __future__ import annotations

import math

import pytest
import torch

from torch_rwpo import Kinematics, Penalties, ProMP
from torch_rwpo.objectives import DerivativeLimits

FINE = 20001


def random_promp(n_dofs=3, n_basis=8, *, dtype=torch.float64, seed=0):
    g = torch.Generator().manual_seed(seed)
    n = n_dofs * n_basis
    mean = torch.randn(n, generator=g, dtype=dtype)
    a = torch.randn(n, n, generator=g, dtype=dtype) / math.sqrt(n)
    cov = 0.05 * a @ a.T + 0.01 * torch.eye(n, dtype=dtype)
    return ProMP(n_dofs, n_basis, dtype=dtype).with_distribution(mean, cov)


LIMITS = dict(velocity=torch.tensor([1.0, 2.0, 1.5], dtype=torch.float64), acceleration=6.0,
              jerk=torch.tensor([40.0, math.inf, 30.0], dtype=torch.float64))


def fine_ratios(promp: ProMP, w: torch.Tensor, duration: float) -> torch.Tensor:
    """``(..., 3, D)`` peak / limit on the fine grid of ProMP.derivative_trajectory."""
    out = []
    for n, name in enumerate(("velocity", "acceleration", "jerk"), start=1):
        x = promp.derivative_trajectory(w, FINE, order=n, duration=duration).abs().amax(-2)
        out.append(x / torch.as_tensor(LIMITS[name], dtype=x.dtype))
    return torch.stack(out, dim=-2)


def test_peaks_and_penalty_equal_the_fine_grid():
    promp = random_promp()
    w = promp.sample_weights(20, generator=torch.Generator().manual_seed(1))
    limits = DerivativeLimits(promp, duration=1.2, margin=0.1, weight=3.0, **LIMITS)
    traj = promp.trajectory(w, 40)  # the cost sees 40 steps; the limits the continuum
    ratios = limits.ratios(traj)
    ref = fine_ratios(promp, w, 1.2)
    assert ratios.shape == (20, 3, 3) and limits.orders == (1, 2, 3)
    finite = torch.isfinite(ref) & (ref > 0)
    rel = (ratios - ref)[finite] / ref[finite]
    # the continuous peaks, evaluated exactly: within what the fine grid itself misses
    assert float(rel.abs().max()) <= 1e-6
    # the penalty's grid (48 points per basis width) is below the peaks by <= 3e-4 of them
    grid = limits.grid_ratios(traj)
    rel = (grid - ref)[finite] / ref[finite]
    assert float(rel.min()) >= -3e-4 and float(rel.max()) <= 1e-6

    def penalty(r):  # monotone in the ratios: bounds from the fine grid's
        return 3.0 * (r - 0.9).clamp_min(0).square().sum((-1, -2))

    cost = limits(traj)
    assert bool((cost >= penalty(ref * (1 - 3e-4)) - 1e-12).all())
    assert bool((cost <= penalty(ref * (1 + 1e-6)) + 1e-12).all()) and float(cost.max()) > 0
    assert torch.equal(limits.within(traj), (ratios <= 1).flatten(-2).all(-1))


def test_a_peak_between_two_steps_is_seen():
    # a trajectory whose velocity peaks between two of its T = 10 steps: finite
    # differences of the steps see less than the continuous peak, the limit sees it
    promp = ProMP(1, 10, dtype=torch.float64)
    w = torch.zeros(10, dtype=torch.float64)
    w[5] = 1.0  # a bump at phase 5/9: its speed peaks one basis width (0.06) before,
    # inside the step from 4/9 to 5/9
    traj = promp.trajectory(w, 10)
    steps = traj.diff(dim=-2).abs().amax() * 9  # finite-difference speed, duration 1
    true = promp.derivative_trajectory(w, FINE, order=1).abs().amax()
    limits = DerivativeLimits(promp, duration=1.0, velocity=float(true) * 0.999)
    assert float(steps) < 0.999 * float(true)  # the steps alone would pass the limit
    assert not bool(limits.within(traj)) and float(limits(traj)) > 0


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_batch_equals_loop_and_dtypes(dtype):
    promp = random_promp(dtype=dtype)
    limits = DerivativeLimits(promp, duration=0.8, **LIMITS)
    w = promp.sample_weights(6, generator=torch.Generator().manual_seed(2)).reshape(2, 3, -1)
    traj = promp.trajectory(w, 30)
    cost = limits(traj)
    assert cost.shape == (2, 3) and cost.dtype == dtype
    for i in range(2):
        for j in range(3):
            torch.testing.assert_close(cost[i, j], limits(traj[i, j]))
    if dtype == torch.float32:
        ref = DerivativeLimits(random_promp(), duration=0.8, **LIMITS)
        torch.testing.assert_close(cost.double(), ref(traj.double()), rtol=1e-4, atol=1e-6)


def test_gradcheck():
    promp = random_promp(n_dofs=1, n_basis=4)
    limits = DerivativeLimits(promp, duration=0.5, velocity=1.0, acceleration=4.0)
    w = promp.sample_weights(1, generator=torch.Generator().manual_seed(3))
    traj = promp.trajectory(w, 6).detach().requires_grad_(True)
    assert float(limits(traj).detach().min()) > 0  # every trajectory beyond its limits
    assert torch.autograd.gradcheck(limits, (traj,))


def test_of_a_robot_and_bad_input():
    kin = Kinematics.iiwa14(dtype=torch.float64, compile_mode="never")
    promp = ProMP(7, 6, dtype=torch.float64)
    limits = DerivativeLimits.of(kin, promp, duration=3.0, acceleration=10.0)
    assert torch.equal(limits.limits[0], kin.velocity_limits) and limits.orders == (1, 2)
    assert "velocity, acceleration" in repr(limits)
    with pytest.raises(ValueError, match="at least T = K = 6 steps"):
        limits(torch.zeros(5, 7, dtype=torch.float64))
    with pytest.raises(ValueError, match="D = 7 DoFs"):
        limits(torch.zeros(10, 3, dtype=torch.float64))
    with pytest.raises(ValueError, match="at least one finite limit"):
        DerivativeLimits(promp, duration=1.0)
    with pytest.raises(ValueError, match="margin"):
        DerivativeLimits(promp, duration=1.0, velocity=1.0, margin=1.0)
    with pytest.raises(TypeError, match="promp must be a ProMP"):
        DerivativeLimits(kin, duration=1.0, velocity=1.0)


def test_penalties_add_the_limits_to_length_and_jerk():
    # the extension point RWPO and refine_mean use: Penalties(costs=[...])
    promp = random_promp()
    limits = DerivativeLimits(promp, duration=0.7, **LIMITS)
    traj = promp.trajectory(promp.sample_weights(4, generator=torch.Generator().manual_seed(6)),
                            30)
    penalties = Penalties(length=0.5, costs=[limits])
    torch.testing.assert_close(penalties(traj), Penalties(length=0.5)(traj) + limits(traj))
    assert float(limits(traj).min()) > 0


def test_report_of_a_distribution_states_each_peak_relative_to_its_limit():
    promp = random_promp()
    limits = DerivativeLimits(promp, duration=15.0, **LIMITS)
    text = limits.report_distribution(promp, n_samples=50,
                                      generator=torch.Generator().manual_seed(7))
    w = promp.sample_weights(50, generator=torch.Generator().manual_seed(7))  # the same
    samples = fine_ratios(promp, w, 15.0)  # (S, 3, D), the fine grid's
    mean = fine_ratios(promp, promp.mean, 15.0)
    within = int((samples <= 1).flatten(-2).all(-1).sum())
    assert 0 < within < 50  # some samples beyond the limits, some within
    lines = text.splitlines()
    assert lines[0] == f"at 15 s: {within}/50 samples within every limit"
    for n, name in enumerate(("velocity", "acceleration", "jerk")):
        assert f"{name}: peak {float(mean[n].max()):.1%} of its limit" in lines[1 + n]
        assert f"{name}: peak {float(samples[:, n].max()):.1%} of its limit" in lines[4 + n]
    with pytest.raises(ValueError, match="built for D = 3"):
        limits.report_distribution(ProMP(2, 8, dtype=torch.float64))


@pytest.mark.outcome
def test_rwpo_with_the_default_limits_reaches_its_via_point_within_the_speed_limit():
    """RWPO with DerivativeLimits' defaults (weight "auto", margin 0.1): a 2-DoF via point
    1.3 away at mid-phase, which RWPO alone reaches at 3.4x the speed limit; with the cost
    the mean passes within RWPO's reach tolerance (1% of the task's scale) AND its peak
    speed (central differences of its positions on a fine grid) is within the limit, on
    at least 4 of 5 seeds."""
    import warnings

    from torch_rwpo import RWPO, ViaPoint
    from torch_rwpo.basis import gaussian_basis, phase, weights_to_trajectory

    limit, solved = 4.0, 0
    for seed in range(5):
        g = torch.Generator().manual_seed(100 + seed)
        mean = 0.05 * torch.randn(16, generator=g, dtype=torch.float64)
        promp = ProMP(2, 8, dtype=torch.float64).with_distribution(
            mean, 0.04 * torch.eye(16, dtype=torch.float64))
        target = torch.tensor([1.0, -0.8], dtype=torch.float64) + 0.1 * torch.randn(
            2, generator=g, dtype=torch.float64)
        limits = DerivativeLimits(promp, duration=1.0, velocity=limit)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an unreached via point is counted below
            result = RWPO(promp, [ViaPoint(target, phase=0.5)], samples=60, n_steps=50,
                          penalties=Penalties(costs=[limits]),
                          generator=torch.Generator().manual_seed(seed)).run(60)
        q = weights_to_trajectory(result.promp.mean, gaussian_basis(
            phase(FINE, dtype=torch.float64), 8))  # (FINE, 2), the mean at phase k/(FINE-1)
        speed = float(((q[2:] - q[:-2]) * (FINE - 1) / 2).abs().max())
        scale = float((promp.mean_trajectory(FINE)[FINE // 2] - target).norm())
        distance = float((q[FINE // 2] - target).norm())
        solved += distance <= 0.01 * scale and speed <= limit
    assert solved >= 4, solved
