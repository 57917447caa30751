"""Held-out log-likelihood and reconstruction error: against a dense multivariate normal,
and on demonstrations of different speeds with and without alignment."""

import pytest
import torch
from test_fitting_phases import curve

from torch_rwpo import ProMP
from torch_rwpo.fitting.held_out import leave_one_out, log_likelihood
from torch_rwpo.fitting.phases import aligned_phases


def _demos(n=6, t=40, seed=0):
    g = torch.Generator().manual_seed(seed)
    z = torch.linspace(0, 1, t, dtype=torch.float64)
    return [curve(z) + 0.05 * torch.randn(2, dtype=torch.float64, generator=g)
            + 0.01 * torch.randn(t, 2, dtype=torch.float64, generator=g) for _ in range(n)]


def test_log_likelihood_equals_the_dense_normal():
    """The Woodbury evaluation against torch.distributions on the (T D, T D) covariance,
    at even and at uneven phases."""
    demos = _demos()
    p = ProMP(2, 7, dtype=torch.float64).fit(demos[:5])
    y = demos[5]
    g = torch.Generator().manual_seed(1)
    uneven = torch.sort(torch.rand(40, dtype=torch.float64, generator=g)).values
    for z in (torch.linspace(0, 1, 40, dtype=torch.float64), uneven):
        from torch_rwpo.basis import gaussian_basis

        psi = gaussian_basis(z, 7)
        a = torch.block_diag(psi, psi)
        cov = a @ p.cov @ a.T + 1e-4 * torch.eye(80, dtype=torch.float64)
        dense = torch.distributions.MultivariateNormal(a @ p.mean, cov).log_prob(y.T.reshape(-1))
        assert log_likelihood(p, y, z, noise=1e-4) == pytest.approx(float(dense) / 80,
                                                                      rel=1e-10)
    # even phases: the same as ProMP.log_prob (its observation noise)
    assert log_likelihood(p, y, noise=1e-4) == pytest.approx(
        float(p.log_prob(y, noise=1e-4)) / 80, rel=1e-9)
    with pytest.raises(ValueError, match="noise must be > 0"):
        log_likelihood(p, y, noise=0.0)


def test_the_noise_is_what_the_basis_leaves_of_the_others():
    """Each fold's observation variance: the mean squared residual of the other
    demonstrations' ridge fits, recomputed here from ProMP.demo_weights and the basis."""
    from torch_rwpo.basis import gaussian_basis

    demos = _demos(n=4, t=30)
    z = torch.linspace(0, 1, 30, dtype=torch.float64)
    for k in (3, 12):
        held = leave_one_out(demos, k)
        p = ProMP(2, k, dtype=torch.float64)
        w = p.demo_weights(demos).reshape(4, 2, k)
        residual = [(y - gaussian_basis(z, k) @ wi.T).square() for y, wi in
                    zip(demos, w, strict=True)]
        for i in range(4):
            expected = torch.cat([r for j, r in enumerate(residual) if j != i]).mean()
            assert float(held.noise[i]) == pytest.approx(float(expected), rel=1e-6)
    assert float(leave_one_out(demos, 3).noise.min()) > 10 * float(
        leave_one_out(demos, 12).noise.max())
    # demonstrations the basis represents exactly leave nothing: the floor, 1e-12 of their
    # variance, keeps the noise positive
    exact = [ProMP(2, 3, dtype=torch.float64).fit(demos).mean_trajectory(30).double() + c
             for c in (0.0, 0.1, 0.3)]
    floor = 1e-12 * float(torch.cat(exact[1:]).var())
    assert float(leave_one_out(exact, 3).noise[0]) == pytest.approx(floor, rel=1e-6)


def test_alignment_lowers_the_held_out_error_of_demonstrations_of_different_speeds():
    """The issue's target: the same path at six speed profiles (plus an offset each); the
    mean of the others at the held-out demo's phases is closer with aligned phases."""
    t = torch.linspace(0, 1, 80, dtype=torch.float64)
    warps = [t, t**1.6, t**0.7, 1 - (1 - t) ** 2, 0.5 - 0.5 * torch.cos(torch.pi * t),
             t**1.3]
    g = torch.Generator().manual_seed(2)
    demos = [curve(w) + 0.02 * torch.randn(2, dtype=torch.float64, generator=g)
             for w in warps]
    even = leave_one_out(demos, 10)
    aligned = leave_one_out(demos, 10, phases=aligned_phases(demos))
    assert float(aligned.error.median()) < 0.5 * float(even.error.median())
    assert float(aligned.error.max()) < float(even.error.max())
    assert float(aligned.log_likelihood.mean()) > float(even.log_likelihood.mean())


def test_leave_one_out_needs_three_demonstrations():
    with pytest.raises(ValueError, match="leave-one-out needs at least 3 demonstrations"):
        leave_one_out(_demos(n=2), 5)
    with pytest.raises(ValueError, match=r"phases must hold one \(T_i,\) tensor per "
                                         r"demonstration \(4\), got 1"):
        leave_one_out(_demos(n=4), 5, phases=[torch.linspace(0, 1, 40)])
