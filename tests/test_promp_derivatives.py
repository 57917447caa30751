"""ProMP derivatives in physical units: velocities, accelerations and jerks of weights,
of the mean, and the closed-form covariance of derivatives, against finite differences of
a fine float64 grid, movement_primitives and sample estimates."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch
from movement_primitives.promp import ProMP as RefProMP

from torch_rwpo import ProMP

DTYPES = [torch.float32, torch.float64]


def random_promp(n_dofs=3, n_basis=8, *, batch_shape=(), dtype=torch.float64, seed=0):
    """A ProMP with a random full-rank weight distribution."""
    g = torch.Generator().manual_seed(seed)
    n = n_dofs * n_basis
    mean = torch.randn(*batch_shape, n, generator=g, dtype=dtype)
    a = torch.randn(*batch_shape, n, n, generator=g, dtype=dtype) / math.sqrt(n)
    cov = 0.1 * a @ a.transpose(-1, -2) + 0.01 * torch.eye(n, dtype=dtype)
    return ProMP(n_dofs, n_basis, dtype=dtype).with_distribution(mean, cov)


def relative_error(a: torch.Tensor, ref: torch.Tensor) -> float:
    return float((a - ref).abs().max() / ref.abs().max())


@pytest.mark.parametrize("duration", [2.5, 0.4])
def test_velocity_and_acceleration_equal_finite_differences_of_a_fine_grid(duration):
    promp = random_promp()
    n_fine = 20001  # step 5e-5 of the phase
    w = promp.sample_weights(3, generator=torch.Generator().manual_seed(2))
    pos = promp.trajectory(w, n_fine)  # (3, T, D), float64
    dt = duration / (n_fine - 1)
    vel_fd = (pos[:, 2:] - pos[:, :-2]) / (2 * dt)
    acc_fd = (pos[:, 2:] - 2 * pos[:, 1:-1] + pos[:, :-2]) / dt**2
    vel = promp.derivative_trajectory(w, n_fine, order=1, duration=duration)[:, 1:-1]
    acc = promp.derivative_trajectory(w, n_fine, order=2, duration=duration)[:, 1:-1]
    assert relative_error(vel, vel_fd) <= 1e-6
    assert relative_error(acc, acc_fd) <= 1e-6
    # jerk: central differences of the analytic acceleration (a third difference of the
    # positions would lose the digits to round-off)
    acc_all = promp.derivative_trajectory(w, n_fine, order=2, duration=duration)
    jerk_fd = (acc_all[:, 2:] - acc_all[:, :-2]) / (2 * dt)
    jerk = promp.derivative_trajectory(w, n_fine, order=3, duration=duration)[:, 1:-1]
    assert relative_error(jerk, jerk_fd) <= 1e-6


def test_velocities_equal_movement_primitives():
    # movement_primitives differentiates in normalised time, our phase: duration 1
    promp = random_promp(n_dofs=2, n_basis=10)
    ref = RefProMP(2, 10)
    ref.from_weight_distribution(promp.mean.numpy(), promp.cov.numpy())
    t = np.linspace(0.0, 3.0, 60)
    mean = promp.mean_derivative(60, order=1)
    np.testing.assert_allclose(mean.numpy(), ref.mean_velocities(t.copy()), rtol=1e-10,
                               atol=1e-10 * float(mean.abs().max()))
    var = torch.diagonal(promp.derivative_cov_trajectory(60, order=1), dim1=-2, dim2=-1)
    np.testing.assert_allclose(var.numpy(), ref.var_velocities(t.copy()), rtol=1e-10,
                               atol=1e-10 * float(var.max()))


@pytest.mark.parametrize("order", [1, 2, 3])
def test_derivative_covariance_equals_sample_estimates(order):
    promp = random_promp(n_dofs=2, n_basis=6, seed=3)
    n_samples, n_steps, duration = 4000, 9, 1.7
    w = promp.sample_weights(n_samples, generator=torch.Generator().manual_seed(5))
    x = promp.derivative_trajectory(w, n_steps, order=order, duration=duration)  # (S, T, D)
    cov = promp.derivative_cov_trajectory(n_steps, order=order, duration=duration)
    centred = x - x.mean(0)
    est = torch.einsum("std,ste->tde", centred, centred) / (n_samples - 1)
    # standard error of a Gaussian sample covariance: sqrt((S_dd S_ee + S_de^2) / (S - 1))
    var = torch.diagonal(cov, dim1=-2, dim2=-1)
    se = ((var[..., :, None] * var[..., None, :] + cov**2) / (n_samples - 1)).sqrt()
    assert bool(((est - cov).abs() <= 3 * se).all())
    # the mean of the derivatives is the derivative of the mean, within 3 standard errors
    mean = promp.mean_derivative(n_steps, order=order, duration=duration)
    assert bool(((x.mean(0) - mean).abs() <= 3 * (var / n_samples).sqrt()).all())


def test_physical_units_scale_with_the_duration():
    promp = random_promp()
    for order in range(4):
        per_phase = promp.mean_derivative(30, order=order)
        torch.testing.assert_close(promp.mean_derivative(30, order=order, duration=2.0),
                                   per_phase / 2.0**order)
        torch.testing.assert_close(
            promp.derivative_cov_trajectory(30, order=order, duration=2.0),
            promp.derivative_cov_trajectory(30, order=order) / 4.0**order)
    torch.testing.assert_close(promp.mean_derivative(30, order=0), promp.mean_trajectory(30))
    torch.testing.assert_close(promp.derivative_cov_trajectory(30, order=0),
                               promp.cov_trajectory(30))


@pytest.mark.parametrize("order", [1, 2, 3])
def test_derivatives_float32_close_to_float64_and_batch_equals_loop(order):
    p64 = random_promp(batch_shape=(2,))
    p32 = copy.deepcopy(p64).to(torch.float32)
    d64 = p64.mean_derivative(25, order=order, duration=1.3)
    d32 = p32.mean_derivative(25, order=order, duration=1.3)
    assert d32.dtype == torch.float32 and d64.shape == (2, 25, 3)
    torch.testing.assert_close(d32.double(), d64, rtol=1e-4, atol=1e-5 * float(d64.abs().max()))
    c64 = p64.derivative_cov_trajectory(25, order=order)
    assert c64.shape == (2, 25, 3, 3)
    for b in range(2):
        single = p64.with_distribution(p64.mean[b], p64.cov[b])
        torch.testing.assert_close(d64[b], single.mean_derivative(25, order=order, duration=1.3))
        torch.testing.assert_close(c64[b], single.derivative_cov_trajectory(25, order=order))


def test_gradcheck_derivative_trajectory():
    promp = random_promp(n_dofs=2, n_basis=4)
    w = torch.randn(3, 8, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(
        lambda v: promp.derivative_trajectory(v, 7, order=2, duration=0.8), (w,))


def test_derivative_bad_input():
    promp = random_promp()
    with pytest.raises(ValueError, match="duration"):
        promp.mean_derivative(10, order=1, duration=0.0)
    with pytest.raises(ValueError, match="order"):
        promp.mean_derivative(10, order=7)
    with pytest.raises(ValueError, match=r"w must have shape \(\.\.\., N\)"):
        promp.derivative_trajectory(torch.zeros(5), 10, order=1)
    with pytest.raises(ValueError, match="n_steps"):
        promp.derivative_cov_trajectory(1, order=1)


def test_derivative_at_time_stamps_equals_the_grid_and_finite_differences():
    promp = random_promp()
    w = promp.sample_weights(2, generator=torch.Generator().manual_seed(4))
    duration, rate = 2.0, 50.0
    t = torch.arange(0, duration + 1e-9, 1 / rate, dtype=torch.float64)  # 101 stamps
    for order in range(4):
        at = promp.derivative_at(w, t / duration, order=order, duration=duration)
        grid = promp.derivative_trajectory(w, 101, order=order, duration=duration)
        torch.testing.assert_close(at, grid, rtol=1e-12, atol=1e-12 * float(grid.abs().max()))
    # between the stamps: central differences of the positions in time
    t = torch.tensor([0.123, 0.77, 1.5], dtype=torch.float64)
    dt = 1e-6
    pos = [promp.derivative_at(w, (t + s * dt) / duration, order=0) for s in (1, -1)]
    vel = promp.derivative_at(w, t / duration, order=1, duration=duration)
    assert relative_error(vel, (pos[0] - pos[1]) / (2 * dt)) <= 1e-6
    with pytest.raises(ValueError, match=r"phase must lie in \[0, 1\]"):
        promp.derivative_at(w, [1.5], order=1)
