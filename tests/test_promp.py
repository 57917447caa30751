"""ProMP: fitting, sampling, trajectory statistics, conditioning, batching, bad input."""

import copy
import math

import pytest
import torch

from torch_rwpo import ProMP, gaussian_basis, phase
from torch_rwpo.basis import block_basis, default_width


def random_promp(n_dofs=3, n_basis=6, *, batch_shape=(), dtype=torch.float64, seed=0):
    """A ProMP with a random full-rank weight distribution."""
    g = torch.Generator().manual_seed(seed)
    n = n_dofs * n_basis
    mean = torch.randn(*batch_shape, n, generator=g, dtype=dtype)
    a = torch.randn(*batch_shape, n, n, generator=g, dtype=dtype) / math.sqrt(n)
    cov = 0.1 * a @ a.transpose(-1, -2) + 0.01 * torch.eye(n, dtype=dtype)
    return ProMP(n_dofs, n_basis, dtype=dtype).with_distribution(mean, cov)


# ----------------------------------------------------------------------------- basis
def test_basis_closed_form_and_normalised():
    z = torch.linspace(0, 1, 37, dtype=torch.float64)
    k, h = 7, 0.01
    psi = gaussian_basis(z, k, width=h)
    centres = torch.linspace(0, 1, k, dtype=torch.float64)
    b = torch.exp(-((z[:, None] - centres) ** 2) / (2 * h))
    torch.testing.assert_close(psi, b / b.sum(-1, keepdim=True), rtol=1e-12, atol=1e-15)
    torch.testing.assert_close(psi.sum(-1), torch.ones(37, dtype=torch.float64))


def test_basis_has_no_denormals_and_no_nan_when_narrow():
    z = phase(500, dtype=torch.float32)
    psi = gaussian_basis(z, 50)
    tiny = torch.finfo(torch.float32).tiny
    assert not ((psi > 0) & (psi < tiny)).any(), "denormal entries left in the basis"
    # a very narrow basis underflows every b_k far from its centre; the softmax still
    # normalises without 0/0
    psi = gaussian_basis(z, 5, width=1e-6)
    assert torch.isfinite(psi).all()
    torch.testing.assert_close(psi.sum(-1), torch.ones(500))


def test_block_basis_matches_kron():
    psi = gaussian_basis(phase(9, dtype=torch.float64), 4)
    phi = block_basis(psi, 3)
    for t in range(9):
        torch.testing.assert_close(phi[t], torch.kron(torch.eye(3, dtype=torch.float64),
                                                      psi[t][None]))


def test_default_width_overlap():
    k = 10
    h = default_width(k)
    # neighbouring Gaussians meet at exp(-(dc/2)^2 / (2h)) of their peak
    dc = 1 / (k - 1)
    assert 0.5 < math.exp(-((dc / 2) ** 2) / (2 * h)) < 1.0


# ----------------------------------------------------------------------------- fit
def test_fit_recovers_known_weights_from_noise_free_demos():
    g = torch.Generator().manual_seed(0)
    d, k = 2, 5
    promp = ProMP(d, k, dtype=torch.float64, ridge=1e-12)
    true_w = torch.randn(6, d * k, generator=g, dtype=torch.float64)
    lengths = [40, 55, 70, 40, 91, 60]  # different lengths, each on its own phase grid
    demos = [promp.trajectory(w, n) for w, n in zip(true_w, lengths, strict=True)]
    torch.testing.assert_close(promp.demo_weights(demos), true_w, rtol=0, atol=1e-6)
    promp.fit(demos)
    torch.testing.assert_close(promp.mean, true_w.mean(0), rtol=0, atol=1e-6)
    expected_cov = torch.cov(true_w.T) + promp.cov_floor * torch.eye(d * k, dtype=torch.float64)
    torch.testing.assert_close(promp.cov, expected_cov, rtol=0, atol=1e-6)


def test_fit_accepts_tensor_and_list_alike():
    g = torch.Generator().manual_seed(1)
    demos = torch.randn(4, 30, 3, generator=g).cumsum(1)
    a = ProMP(3, 6).fit(demos)
    b = ProMP(3, 6).fit(list(demos))
    torch.testing.assert_close(a.mean, b.mean)
    torch.testing.assert_close(a.cov, b.cov)
    assert a.fit(demos) is a


def test_fit_on_batched_promp_fills_every_entry():
    demos = torch.randn(5, 20, 2, generator=torch.Generator().manual_seed(2))
    p = ProMP(2, 4, batch_shape=(3,)).fit(demos)
    single = ProMP(2, 4).fit(demos)
    assert p.mean.shape == (3, 8) and p.cov.shape == (3, 8, 8)
    torch.testing.assert_close(p.mean, single.mean.expand(3, 8))


# ----------------------------------------------------------------------------- sampling
def test_sample_moments_match_analytic(generator):
    promp = random_promp(2, 4)
    w = promp.sample_weights(200_000, generator=generator)
    assert w.shape == (200_000, 8)
    # standard errors: sd(mean) ~ sqrt(var / S) <~ 1e-3; sd(cov) ~ var * sqrt(2 / S) <~ 1e-3
    torch.testing.assert_close(w.mean(0), promp.mean, rtol=0, atol=5e-3)
    torch.testing.assert_close(torch.cov(w.T), promp.cov, rtol=0, atol=5e-3)
    y = promp.sample(50_000, 25, generator=generator)
    assert y.shape == (50_000, 25, 2)
    torch.testing.assert_close(y.mean(0), promp.mean_trajectory(25), rtol=0, atol=1e-2)
    torch.testing.assert_close(y.std(0), promp.std_trajectory(25), rtol=0.03, atol=1e-3)


def test_sample_shape_follows_torch_distributions(generator):
    promp = random_promp(3, 4, batch_shape=(2, 5), dtype=torch.float32)
    assert promp.sample_weights(7, generator=generator).shape == (7, 2, 5, 12)
    assert promp.sample(7, 11, generator=generator).shape == (7, 2, 5, 11, 3)


def test_sampling_is_reproducible_with_a_seed():
    promp = random_promp()
    a = promp.sample(10, 20, generator=torch.Generator().manual_seed(5))
    b = promp.sample(10, 20, generator=torch.Generator().manual_seed(5))
    assert torch.equal(a, b)


def test_sampling_a_semidefinite_cov_falls_back_to_eigh(generator):
    promp = random_promp(2, 3)
    v = torch.randn(6, 1, dtype=torch.float64, generator=generator)
    singular = promp.with_distribution(promp.mean, v @ v.T)  # rank 1
    w = singular.sample_weights(20_000, generator=generator)
    assert torch.isfinite(w).all()
    torch.testing.assert_close(torch.cov(w.T), v @ v.T, rtol=0, atol=0.05 * float(v.norm()) ** 2)


def test_cov_trajectory_closed_form():
    promp = random_promp(3, 5)
    n_steps = 13
    phi = block_basis(promp.basis(n_steps), 3)  # (T, D, N)
    expected = phi @ promp.cov @ phi.transpose(-1, -2)
    torch.testing.assert_close(promp.cov_trajectory(n_steps), expected)
    torch.testing.assert_close(promp.std_trajectory(n_steps),
                               torch.diagonal(expected, dim1=-2, dim2=-1).sqrt())


def test_log_prob_in_float32_from_a_fitted_promp():
    # the 700 x 700 trajectory covariance is not positive definite in float32 precision
    g = torch.Generator().manual_seed(0)
    z = torch.linspace(0, 1, 100)[None, :, None]
    demos = (1 + torch.rand(20, 1, 7, generator=g)) * torch.sin(
        3 * z + 6 * torch.rand(20, 1, 7, generator=g))
    p32 = ProMP(7, 20, dtype=torch.float32).fit(demos)
    p64 = ProMP(7, 20, dtype=torch.float64).fit(demos.double())
    lp = p32.log_prob(demos[:2])
    assert lp.dtype == torch.float32 and torch.isfinite(lp).all()
    torch.testing.assert_close(lp.double(), p64.log_prob(demos[:2].double()), rtol=1e-3,
                               atol=1.0)


def test_log_prob_against_explicit_gaussian():
    promp = random_promp(2, 4)
    y = promp.sample(3, 10, generator=torch.Generator().manual_seed(3))
    phi = block_basis(promp.basis(10), 2).reshape(20, 8)
    cov = phi @ promp.cov @ phi.T + 1e-4 * torch.eye(20, dtype=torch.float64)
    diff = y.reshape(3, 20) - phi @ promp.mean
    expected = -0.5 * (diff @ torch.linalg.solve(cov, diff.T)).diagonal() \
        - 0.5 * torch.logdet(cov) - 10 * math.log(2 * math.pi)
    torch.testing.assert_close(promp.log_prob(y, noise=1e-4), expected)


# ----------------------------------------------------------------------------- conditioning
def closed_form_condition(mean, cov, h, y, r):
    """Textbook Gaussian conditioning in float64: the joint of (w, Hw + e) conditioned on y."""
    mean, cov, h, y, r = (x.double() for x in (mean, cov, h, y, r))
    s = h @ cov @ h.T + r
    k = cov @ h.T @ torch.linalg.inv(s)
    return mean + k @ (y - h @ mean), cov - k @ s @ k.T


def test_condition_matches_closed_form_and_passes_through():
    promp = random_promp(3, 6)
    phases = [0.0, 0.37, 1.0]
    y = torch.tensor([[0.5, -0.2, 1.0], [0.1, 0.2, 0.3], [-1.0, 0.0, 2.0]], dtype=torch.float64)
    r = 1e-8 * torch.eye(3, dtype=torch.float64)
    cond = promp.condition(phases, y, r)
    # observation matrix assembled independently: rows (m, d), column d*K + k
    h = torch.zeros(9, 18, dtype=torch.float64)
    centres = torch.linspace(0, 1, 6, dtype=torch.float64)
    for m, z in enumerate(phases):
        b = torch.exp(-((z - centres) ** 2) / (2 * default_width(6)))
        for d in range(3):
            h[3 * m + d, 6 * d:6 * d + 6] = b / b.sum()
    mean, cov = closed_form_condition(promp.mean, promp.cov, h, y.reshape(-1),
                                      torch.block_diag(r, r, r))
    torch.testing.assert_close(cond.mean, mean, rtol=1e-7, atol=1e-7)
    torch.testing.assert_close(cond.cov, cov, rtol=1e-6, atol=1e-7)
    # the conditioned mean trajectory passes through the via points
    traj = cond.mean_trajectory(101)
    torch.testing.assert_close(traj[[0, 37, 100]], y, rtol=0, atol=1e-5)


def test_condition_analytic_variance_at_via_point():
    promp = random_promp(2, 5)
    z, idx, n_steps = 0.5, 20, 41
    r = torch.tensor([[0.02, 0.005], [0.005, 0.01]], dtype=torch.float64)
    v = promp.cov_trajectory(n_steps)[idx]  # prior (D, D) at the via point
    cond = promp.condition(z, torch.zeros(2, dtype=torch.float64), r)
    expected = v - v @ torch.linalg.solve(v + r, v)
    torch.testing.assert_close(cond.cov_trajectory(n_steps)[idx], expected)
    exact = promp.condition(z, torch.zeros(2, dtype=torch.float64))
    assert exact.std_trajectory(n_steps)[idx].max() < 1e-6


def test_condition_float32_close_to_float64():
    p64 = random_promp(2, 5)
    p32 = copy.deepcopy(p64).to(torch.float32)  # Module.to works in place
    assert p32.mean.dtype == torch.float32
    y = torch.tensor([0.3, -0.4])
    c32 = p32.condition(0.6, y, 1e-4 * torch.eye(2))
    c64 = p64.condition(0.6, y.double(), 1e-4 * torch.eye(2, dtype=torch.float64))
    torch.testing.assert_close(c32.mean.double(), c64.mean, rtol=0, atol=1e-4)
    torch.testing.assert_close(c32.mean_trajectory(30).double(), c64.mean_trajectory(30),
                               rtol=0, atol=1e-4)


# ----------------------------------------------------------------------------- batching
def test_batch_equals_loop():
    batched = random_promp(2, 4, batch_shape=(3,))
    y = torch.tensor([[[0.1, 0.2]], [[0.0, -1.0]], [[2.0, 0.5]]], dtype=torch.float64)
    cond = batched.condition([0.4], y, 1e-3 * torch.eye(2, dtype=torch.float64))
    for b in range(3):
        single = ProMP(2, 4, dtype=torch.float64).with_distribution(batched.mean[b],
                                                                    batched.cov[b])
        torch.testing.assert_close(batched.mean_trajectory(15)[b], single.mean_trajectory(15))
        torch.testing.assert_close(batched.std_trajectory(15)[b], single.std_trajectory(15))
        c = single.condition([0.4], y[b], 1e-3 * torch.eye(2, dtype=torch.float64))
        torch.testing.assert_close(cond.mean[b], c.mean)
        torch.testing.assert_close(cond.cov[b], c.cov)


def test_expand_repeats_the_distribution():
    p = random_promp(2, 3)
    e = p.expand(4)
    assert e.batch_shape == (4,)
    torch.testing.assert_close(e.cov[2], p.cov)


def test_one_via_point_per_batch_entry_broadcasts():
    p = random_promp(2, 3)
    y = torch.randn(5, 1, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    cond = p.condition(0.5, y)
    assert cond.batch_shape == (5,)
    torch.testing.assert_close(cond.mean_trajectory(21)[:, 10], y[:, 0], rtol=0, atol=1e-6)


# ----------------------------------------------------------------------------- module
def test_state_dict_round_trip_and_to():
    p = random_promp(2, 4, batch_shape=(2,))
    q = ProMP(2, 4, batch_shape=(2,), dtype=torch.float64)
    q.load_state_dict(p.state_dict())
    torch.testing.assert_close(q.mean_trajectory(10), p.mean_trajectory(10))
    assert set(p.state_dict()) == {"mean", "cov"}
    f = p.to(torch.float32)
    assert f.mean_trajectory(10).dtype == torch.float32


# ----------------------------------------------------------------------------- gradients
def test_gradcheck_trajectory():
    p = ProMP(2, 3, dtype=torch.float64)
    w = torch.randn(4, 6, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda w: p.trajectory(w, 7), (w,))


def test_gradcheck_condition():
    p = random_promp(2, 3)
    mean = p.mean.clone().requires_grad_()
    y = torch.tensor([0.2, -0.1], dtype=torch.float64, requires_grad=True)
    r = 1e-2 * torch.eye(2, dtype=torch.float64)

    def f(mean, y):
        c = p.with_distribution(mean, p.cov).condition(0.3, y, r)
        return c.mean, c.cov

    assert torch.autograd.gradcheck(f, (mean, y))


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("demos", "match"),
    [
        ([], "at least one demonstration"),
        ([torch.zeros(10, 2), torch.zeros(10, 3)], r"demos\[1\] must have shape \(T_i, D\)"),
        ([torch.zeros(10, 2), torch.full((8, 2), float("nan"))], r"demos\[1\] must be finite"),
        ([torch.zeros(1, 2), torch.zeros(10, 2)], "at least T_i = 2"),
        (torch.zeros(10, 2), r"\(n, T, D\)"),
        (torch.zeros(3, 10, 3), r"demos must have shape \(n, T, D\) = \(n, T >= 2, 2\)"),
        (torch.full((3, 10, 2), float("inf")), "demos must be finite"),
    ],
)
def test_fit_bad_input(demos, match):
    with pytest.raises((ValueError, TypeError), match=match):
        ProMP(2, 4).fit(demos)


def test_constructor_bad_input():
    with pytest.raises(ValueError, match="n_basis must be >= 1"):
        ProMP(2, 0)
    with pytest.raises(ValueError, match="width"):
        ProMP(2, 3, width=-1.0)
    with pytest.raises(ValueError, match="n_steps must be an int >= 2"):
        ProMP(2, 3).mean_trajectory(1)


def test_condition_bad_input():
    p = random_promp(2, 3)
    with pytest.raises(ValueError, match=r"phase must lie in \[0, 1\]"):
        p.condition(1.5, torch.zeros(2))
    with pytest.raises(ValueError, match="positive semi-definite"):
        p.condition(0.5, torch.zeros(2), torch.tensor([[1.0, 0.0], [0.0, -1.0]]))
    with pytest.raises(ValueError, match="symmetric"):
        p.condition(0.5, torch.zeros(2), torch.tensor([[1.0, 0.5], [0.0, 1.0]]))
    with pytest.raises(ValueError, match=r"y must have shape \(\*batch, M, D\)"):
        p.condition([0.2, 0.5], torch.zeros(2))
    with pytest.raises(ValueError, match="cov must have shape"):
        p.condition(0.5, torch.zeros(2), torch.eye(3))


def test_with_distribution_bad_shapes():
    p = ProMP(2, 3)
    with pytest.raises(ValueError, match=r"mean must have shape \(\*batch, N\)"):
        p.with_distribution(torch.zeros(5), torch.eye(6))
    with pytest.raises(ValueError, match="share the batch shape"):
        p.with_distribution(torch.zeros(2, 6), torch.eye(6))
