"""ProMP: fitting, sampling, trajectory statistics, conditioning, batching, bad input,
degenerate data, properties, and the comparison with independent references."""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from movement_primitives.promp import ProMP as RefProMP
from movement_primitives.promp import via_points
from optional_deps import require

from torch_rwpo import ProMP, UnreachableViaPointWarning
from torch_rwpo.basis import block_basis, default_width
from torch_rwpo.promp import cov_sqrt

DTYPES = [torch.float32, torch.float64]


def random_promp(n_dofs=3, n_basis=6, *, batch_shape=(), dtype=torch.float64, seed=0):
    """A ProMP with a random full-rank weight distribution."""
    g = torch.Generator().manual_seed(seed)
    n = n_dofs * n_basis
    mean = torch.randn(*batch_shape, n, generator=g, dtype=dtype)
    a = torch.randn(*batch_shape, n, n, generator=g, dtype=dtype) / math.sqrt(n)
    cov = 0.1 * a @ a.transpose(-1, -2) + 0.01 * torch.eye(n, dtype=dtype)
    return ProMP(n_dofs, n_basis, dtype=dtype).with_distribution(mean, cov)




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
    # with noise = 1e-6 the density depends on the 121 directions the 20 demos never vary
    # in, whose float32 variance rounding sets: the float32 covariance lifts them by the
    # 2.4e-7 that rounding took (it is PSD as stored), which moves the log density by ~1%
    torch.testing.assert_close(lp.double(), p64.log_prob(demos[:2].double()), rtol=1e-2,
                               atol=1.0)
    # a noise that float32 resolves: as close as before the lift
    torch.testing.assert_close(p32.log_prob(demos[:2], noise=1e-4).double(),
                               p64.log_prob(demos[:2].double(), noise=1e-4), rtol=1e-3,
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


# ----------------------------------------------------------------------------- degenerate data
# documented in docs/errors.md
@pytest.mark.parametrize("dtype", DTYPES)
def test_single_demonstration_warns_and_uses_the_floor(dtype, curved_demos):
    demo = curved_demos(1, dtype=dtype)[0]
    promp = ProMP(2, 5, cov_floor=1e-3, dtype=dtype)
    with pytest.warns(UserWarning, match=r"a single demonstration has no sample covariance.*"
                                         r"only cov_floor \* I = 0.001 \* I.*std of 0.0316"):
        promp.fit([demo])
    assert torch.equal(promp.mean, promp.demo_weights([demo])[0])
    assert torch.allclose(promp.cov, 1e-3 * torch.eye(10, dtype=dtype), rtol=1e-6, atol=0)
    samples = promp.sample(2000, 30, generator=torch.Generator().manual_seed(0))
    assert bool(torch.isfinite(samples).all())
    # the weights' std is the floor's: sqrt(1e-3) per weight
    w = promp.sample_weights(4000, generator=torch.Generator().manual_seed(1))
    assert torch.allclose(w.std(0), torch.full((10,), 1e-3**0.5, dtype=dtype), rtol=0.06)


def test_single_demonstration_without_floor_samples_its_mean(curved_demos):
    demo = curved_demos(1)[0]
    with pytest.warns(UserWarning, match="single demonstration"):
        promp = ProMP(2, 4, cov_floor=0.0, dtype=torch.float64).fit(demo[None])
    assert torch.count_nonzero(promp.cov) == 0
    w = promp.sample_weights(5, generator=torch.Generator().manual_seed(0))
    assert torch.equal(w, promp.mean.expand(5, -1))


@pytest.mark.parametrize("dtype", DTYPES)
def test_identical_demonstrations_warn_and_use_the_floor(dtype, curved_demos):
    demo = curved_demos(1, dtype=dtype)[0]
    for same in ([demo] * 4, torch.stack([demo] * 4)):
        promp = ProMP(2, 5, dtype=dtype)
        with pytest.warns(UserWarning, match=r"the demonstrations are identical \(zero sample "
                                             r"covariance\)"):
            promp.fit(same)
        assert torch.allclose(promp.cov, 1e-8 * torch.eye(10, dtype=dtype), rtol=1e-6, atol=0)
        assert torch.allclose(promp.mean, promp.demo_weights([demo])[0], rtol=1e-6, atol=1e-7)


def test_distinct_demonstrations_do_not_warn(curved_demos):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        promp = ProMP(2, 5, cov_floor=1.0).fit(curved_demos(3))  # a floor above the spread is fine
    assert bool((torch.linalg.eigvalsh(promp.cov.double()) >= 1.0 - 1e-5).all())


def test_nan_rows_are_named_and_can_be_dropped(curved_demos):
    good = curved_demos(3)
    bad = good[1].clone()
    bad[3, 0] = float("nan")
    bad[7] = float("inf")
    with pytest.raises(ValueError, match=r"demos\[1\] must be finite, but 2 of the 30 rows of "
                                         r"demos\[1\] hold NaN/Inf \(rows 3, 7\); drop them"):
        ProMP(2, 4).fit([good[0], bad, good[2]])
    with pytest.raises(ValueError, match=r"demos must be finite, but 2 of the 30 rows of "
                                         r"demos\[1\] hold NaN/Inf \(rows 3, 7\)"):
        ProMP(2, 4).fit(torch.stack([good[0], bad, good[2]]))
    kept = bad[torch.isfinite(bad).all(-1)]  # the recipe of ProMP.demo_weights' docstring
    assert kept.shape == (28, 2)
    promp = ProMP(2, 4, dtype=torch.float64).fit([good[0], kept, good[2]])
    assert bool(torch.isfinite(promp.mean).all() and torch.isfinite(promp.cov).all())


def test_conditioning_a_promp_without_variance_there_keeps_its_mean(curved_demos):
    promp = ProMP(2, 4, dtype=torch.float64).fit(curved_demos())
    frozen = promp.with_distribution(promp.mean, torch.zeros(8, 8, dtype=torch.float64))
    y = torch.tensor([3.0, -3.0], dtype=torch.float64)
    with pytest.raises(ValueError, match=r"exact via points cannot all be met: via point 0 "
                                         r"\(phase 0.5, target \[3, -3\]\) missed by"):
        frozen.condition(0.5, y)  # exact via point, no variance: no solution
    with pytest.warns(UnreachableViaPointWarning, match=r"cannot reach via point 0 \(phase "
                                                        r"0.5, target \[3, -3\]\)"):
        soft = frozen.condition(0.5, y, 1e-4 * torch.eye(2, dtype=torch.float64))
    assert torch.equal(soft.mean, promp.mean)  # not reached: the mean stays where it was
    assert torch.count_nonzero(soft.cov) == 0


@pytest.mark.parametrize("dtype", DTYPES)
def test_sampling_a_rank_deficient_covariance(dtype, curved_demos):
    d = [x.to(dtype) for x in curved_demos(3)]
    fitted = ProMP(2, 6, cov_floor=0.0, dtype=dtype).fit(d)  # N = 12, rank 2
    # fit stores a covariance that is PSD in its dtype; torch.cov's own is rounded there
    # and indefinite by round-off, the case the eigen square root is for
    raw = torch.cov(fitted.demo_weights(d).double().T).to(dtype)
    promp = fitted.with_distribution(fitted.mean, raw)
    cov = promp.cov.double()
    eigvals, eigvecs = torch.linalg.eigh(cov)
    assert int((eigvals > 1e-6 * eigvals.max()).sum()) == 2
    assert int((torch.linalg.eigvalsh(fitted.cov.double()) > 1e-6 * eigvals.max()).sum()) == 2
    assert not bool(torch.linalg.cholesky_ex(promp.cov)[1] == 0)  # Cholesky fails ...
    chol = cov_sqrt(promp.cov)  # ... the eigen square root does not
    tol = 1e-4 if dtype == torch.float32 else 1e-10
    scale = float(cov.abs().max())
    assert torch.allclose(chol.double() @ chol.double().mT, cov, atol=tol * scale)
    w = promp.sample_weights(500, generator=torch.Generator().manual_seed(0)).double()
    assert bool(torch.isfinite(w).all())
    null = eigvecs[:, eigvals < 1e-6 * eigvals.max()]  # directions without variance
    off = (w - promp.mean.double()) @ null
    spread = (w - promp.mean.double()).abs().max()
    assert float(off.abs().max()) < (1e-3 if dtype == torch.float32 else 1e-6) * float(spread)
    sample_cov = torch.cov((w - promp.mean.double()).T)
    assert torch.allclose(sample_cov, cov, atol=0.25 * float(cov.abs().max()))


# ----------------------------------------------------------------------------- properties
@settings(max_examples=50, deadline=None)
@given(st.integers(1, 4), st.integers(1, 8), st.lists(st.integers(2, 60), min_size=1,
                                                      max_size=4), st.integers(0, 2**31 - 1))
def test_fit_recovers_weights_of_trajectories_it_generated(n_dofs, n_basis, lengths, seed):
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64, ridge=0.0)
    w = torch.randn(len(lengths), n_dofs * n_basis, dtype=torch.float64,
                    generator=torch.Generator().manual_seed(seed))
    demos = [promp.trajectory(wi, n) for wi, n in zip(w, lengths, strict=True)]
    # with at least K distinct phases the regression is exact; then the round trip is too
    recovered = promp.demo_weights(demos)
    for wi, ri, n, demo in zip(w, recovered, lengths, demos, strict=True):
        torch.testing.assert_close(promp.trajectory(ri, n), demo, rtol=0, atol=1e-6)
        if n >= 3 * n_basis:
            torch.testing.assert_close(ri, wi, rtol=0, atol=1e-5)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 3), st.integers(1, 5), st.integers(1, 4), st.integers(2, 30))
def test_batched_trajectory_equals_loop(n_dofs, n_basis, batch, n_steps):
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64)
    w = torch.randn(batch, 2, n_dofs * n_basis, dtype=torch.float64)
    traj = promp.trajectory(w, n_steps)
    for i in range(batch):
        for j in range(2):
            torch.testing.assert_close(traj[i, j], promp.trajectory(w[i, j], n_steps))


# ============================================================================= references
# torch_rwpo's ProMP against independent references.
#
# The main reference is ``movement_primitives.promp.ProMP`` (numpy, dense block matrices,
# ``pinv`` regression, ``inv`` conditioning); ``mp_pytorch``'s ProMP (torch, its own basis
# generator) is a second one for the operations it has (per-demo regression and the
# trajectory standard deviation; it has no conditioning).
#
# Both references use the same basis as ours once configured alike: K centres
# ``linspace(0, 1, K)`` and ``exp(-(z - c)^2 / (2 h))`` normalised over the centres, with
# ``h = -1 / (8 K^2 ln 0.7)`` (movement_primitives' ``overlap=0.7``). movement_primitives
# normalises each demo's time grid to [0, 1] (``t / max(t)``), which for ``t_i = i * dt`` is
# our phase ``i / (T - 1)``. mp_pytorch's width is ``h = spacing^2 / basis_bandwidth_factor``
# with ``spacing = 1 / (K - 1)``; we pass the factor that gives our ``h``.
#
# Tolerances. Everything is float64 and every system solved is well conditioned (the
# regression Gram matrix has condition number ~5-13 for K <= 30 and T >= 2K; the via-point
# innovation covariance is a D x D PD matrix). The libraries evaluate the same closed forms
# in a different order (SVD pseudo-inverse vs LU solve, dense ``kron(I_D, Psi)`` products vs
# per-DoF einsums, explicit inverse vs solve), so they agree to tens of ulps times the
# condition number: the worst error measured over these tests is 6e-15 relative to the
# quantity's scale. We assert ``rtol = 1e-12`` (elementwise, plus an absolute term of
# 1e-12 times the quantity's max), ~200x headroom over round-off, while every modelling
# difference we guard against (width, centres, phase grid, weight ordering, biased ``1/n``
# vs unbiased ``1/(n-1)`` covariance, the 1e-8 covariance floor) shows up at 1e-8 or more;
# even our ridge 1e-11 against movement_primitives' default 1e-12 moves the weights by
# 5e-12 and fails. Sequential conditioning on three via points gets 10x the tolerance.
# Float32 runs (regression solved in float64, results cast) are held to ``1e-5``: measured
# worst 2.3e-7, float32 eps 1.2e-7 times short sums.
RIDGE = 1e-11  # ours by default; movement_primitives' default is 1e-12, so we pass it
FLOOR = 1e-8  # ours by default; added to the reference covariance by hand
RTOL64 = 1e-12
RTOL32 = 1e-5


def smooth_demos(n: int, lengths, n_dofs: int, seed: int) -> list[np.ndarray]:
    """``n`` random smooth ``(T_i, D)`` demos: trend + 3 sines, varied per demo.

    ``lengths`` is one int (all demos equally long) or a sequence of ``n`` ints.
    """
    rng = np.random.default_rng(seed)
    if isinstance(lengths, int):
        lengths = [lengths] * n
    base = rng.normal(size=(n_dofs, 5))
    demos = []
    for n_steps in lengths:
        z = np.linspace(0.0, 1.0, n_steps)[:, None]  # (T, 1)
        coef = base + 0.3 * rng.normal(size=base.shape)  # (D, 5) per demo
        freq = np.array([1.0, 2.0, 3.5])
        shift = rng.uniform(0, 2 * np.pi, size=(n_dofs, 3))
        y = coef[:, 0] + coef[:, 1] * z  # (T, D)
        for j in range(3):
            y = y + coef[:, 2 + j] * np.sin(np.pi * freq[j] * z + shift[:, j])
        demos.append(y)
    return demos


def ref_time(n_steps: int, dt: float = 0.01) -> np.ndarray:
    """A time grid in seconds; movement_primitives normalises it to [0, 1] itself.

    A fresh array every call: movement_primitives divides its ``T`` argument in place.
    """
    return np.arange(n_steps) * dt


def ref_fit(demos, n_dofs: int, n_basis: int):
    """movement_primitives' per-demo weights, their mean and unbiased covariance + floor."""
    ref = RefProMP(n_dofs, n_basis)
    w = np.stack([ref.weights(ref_time(len(y)), y, lmbda=RIDGE) for y in demos])  # (n, N)
    mean = w.mean(0)
    cov = np.cov(w, rowvar=False) + FLOOR * np.eye(ref.n_weights)  # np.cov: 1/(n-1)
    ref.from_weight_distribution(mean, cov)
    return ref, w


def assert_close(actual: torch.Tensor, expected: np.ndarray, rtol: float, what: str) -> None:
    """``|a - e| <= rtol * (|e| + scale)`` elementwise, scale = max |e|."""
    expected = np.asarray(expected, dtype=np.float64)
    actual = actual.detach().double().numpy()
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    scale = float(np.abs(expected).max())
    err = np.abs(actual - expected)
    bound = rtol * (np.abs(expected) + scale)
    worst = float((err / (np.abs(expected) + scale)).max())
    assert bool((err <= bound).all()), f"{what}: max relative error {worst:.3g} > {rtol:g}"


# ---------------------------------------------------------------------- basis


@pytest.mark.parametrize("n_basis,n_steps", [(5, 50), (10, 100), (20, 100), (30, 200)])
def test_basis_equals_reference(n_basis, n_steps):
    ref = RefProMP(2, n_basis)
    expected = ref._rbfs_1d_sequence(ref_time(n_steps)).T  # (T, K)
    ours = ProMP(2, n_basis, dtype=torch.float64).basis(n_steps)
    assert_close(ours, expected, RTOL64, "basis")


# ---------------------------------------------------------------------- (a), (b): fit


@pytest.mark.parametrize("n_dofs,n_basis,n_steps,n_demos",
                         [(3, 10, 100, 25), (7, 20, 100, 20), (2, 30, 150, 8)])
def test_demo_weights_and_fit_equal_reference(n_dofs, n_basis, n_steps, n_demos):
    demos = smooth_demos(n_demos, n_steps, n_dofs, seed=n_basis)
    ref, w_ref = ref_fit(demos, n_dofs, n_basis)

    promp = ProMP(n_dofs, n_basis, dtype=torch.float64)
    as_torch = torch.as_tensor(np.stack(demos))
    # (a) per-demo weights, DoF-major on both sides (theirs: Y.T.ravel())
    assert_close(promp.demo_weights(as_torch), w_ref, RTOL64, "demo weights")
    # the list input of equal lengths gives the same
    assert_close(promp.demo_weights([torch.as_tensor(y) for y in demos]), w_ref, RTOL64,
                 "demo weights (list)")
    # (b) mean and unbiased covariance + floor
    promp.fit(as_torch)
    assert_close(promp.mean, ref.weight_mean, RTOL64, "mean")
    assert_close(promp.cov, ref.weight_cov, RTOL64, "cov")


def test_fit_is_not_biased_covariance():
    """Guard the tolerance: the biased covariance would fail the comparison above."""
    demos = smooth_demos(10, 80, 2, seed=3)
    ref, w_ref = ref_fit(demos, 2, 8)
    biased = np.cov(w_ref, rowvar=False, bias=True) + FLOOR * np.eye(16)
    promp = ProMP(2, 8, dtype=torch.float64).fit(torch.as_tensor(np.stack(demos)))
    assert_close(promp.cov, ref.weight_cov, RTOL64, "cov")
    err = np.abs(promp.cov.numpy() - biased).max() / np.abs(biased).max()
    assert err > 1e-3


def test_fit_float32_equals_reference():
    demos = smooth_demos(20, 100, 7, seed=11)
    ref, w_ref = ref_fit(demos, 7, 20)
    promp = ProMP(7, 20, dtype=torch.float32)
    as_torch = torch.as_tensor(np.stack(demos), dtype=torch.float32)
    assert promp.demo_weights(as_torch).dtype == torch.float32
    assert_close(promp.demo_weights(as_torch), w_ref, RTOL32, "demo weights float32")
    promp.fit(as_torch)
    assert promp.mean.dtype == promp.cov.dtype == torch.float32
    assert_close(promp.mean, ref.weight_mean, RTOL32, "mean float32")
    assert_close(promp.cov, ref.weight_cov, RTOL32, "cov float32")
    n_steps = 100
    assert_close(promp.mean_trajectory(n_steps), ref.mean_trajectory(ref_time(n_steps)),
                 RTOL32, "mean trajectory float32")
    assert_close(promp.std_trajectory(n_steps) ** 2, ref.var_trajectory(ref_time(n_steps)),
                 RTOL32, "var trajectory float32")


def test_demos_of_different_lengths_equal_reference_per_demo():
    """Each demo regressed on its own grid, then pooled (theirs: one ``weights()`` each)."""
    n_dofs, n_basis = 3, 12
    lengths = [40, 100, 73, 100, 150, 40, 61, 100, 88, 129, 40, 100]
    demos = smooth_demos(len(lengths), lengths, n_dofs, seed=5)
    ref, w_ref = ref_fit(demos, n_dofs, n_basis)
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64)
    as_list = [torch.as_tensor(y) for y in demos]
    assert_close(promp.demo_weights(as_list), w_ref, RTOL64, "demo weights (mixed lengths)")
    promp.fit(as_list)
    assert_close(promp.mean, ref.weight_mean, RTOL64, "mean (mixed lengths)")
    assert_close(promp.cov, ref.weight_cov, RTOL64, "cov (mixed lengths)")


# ---------------------------------------------------------------------- (c): trajectories


@pytest.mark.parametrize("n_steps", [100, 37, 250])
def test_trajectory_distribution_equals_reference(n_steps):
    """mean/var/cov trajectory of one weight distribution, on grids other than the demos'."""
    n_dofs, n_basis = 4, 15
    demos = smooth_demos(30, 100, n_dofs, seed=7)
    ref, _ = ref_fit(demos, n_dofs, n_basis)
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64).with_distribution(
        torch.as_tensor(ref.weight_mean), torch.as_tensor(ref.weight_cov))

    assert_close(promp.mean_trajectory(n_steps), ref.mean_trajectory(ref_time(n_steps)),
                 RTOL64, "mean trajectory")
    var = ref.var_trajectory(ref_time(n_steps))  # (T, D)
    assert_close(promp.std_trajectory(n_steps) ** 2, var, RTOL64, "var trajectory")
    assert_close(promp.std_trajectory(n_steps), np.sqrt(var), RTOL64, "std trajectory")
    # cross-DoF covariance per step: theirs is the (D*T, D*T) DoF-major matrix
    full = ref.cov_trajectory(ref_time(n_steps)).reshape(n_dofs, n_steps, n_dofs, n_steps)
    steps = np.arange(n_steps)
    per_step = full[:, steps, :, steps]  # advanced indices first: (T, D, D)
    assert_close(promp.cov_trajectory(n_steps), per_step, RTOL64, "cov trajectory")


def test_trajectory_of_weights_equals_reference(generator):
    n_dofs, n_basis, n_steps = 3, 10, 64
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64)
    w = torch.randn(5, n_dofs * n_basis, dtype=torch.float64, generator=generator)
    ref = RefProMP(n_dofs, n_basis)
    expected = np.stack([ref.trajectory_from_weights(ref_time(n_steps), wi) for wi in w.numpy()])
    assert_close(promp.trajectory(w, n_steps), expected, RTOL64, "trajectory of weights")


# ---------------------------------------------------------------------- (d): conditioning


@pytest.mark.parametrize("phase", [0.0, 0.37, 0.5, 1.0])
@pytest.mark.parametrize("noisy", [False, True])
def test_condition_equals_reference(phase, noisy):
    n_dofs, n_basis = 3, 10
    demos = smooth_demos(25, 100, n_dofs, seed=13)
    ref, _ = ref_fit(demos, n_dofs, n_basis)
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64).fit(torch.as_tensor(np.stack(demos)))

    y = np.array([0.3, -1.2, 2.0])
    if noisy:
        a = np.array([[0.2, 0.05, 0.0], [0.0, 0.1, 0.03], [0.01, 0.0, 0.3]])
        y_cov = a @ a.T
    else:
        y_cov = None
    expected = ref.condition_position(y, y_cov, t=phase, t_max=1.0)
    cond = promp.condition(phase, torch.as_tensor(y),
                           None if y_cov is None else torch.as_tensor(y_cov))
    assert_close(cond.mean, expected.weight_mean, RTOL64, "conditioned mean")
    # their cov' = cov - cov H^T S^-1 H cov is not symmetrised; the asymmetry is round-off
    assert_close(cond.cov, expected.weight_cov, RTOL64, "conditioned cov")
    n_steps = 100
    assert_close(cond.mean_trajectory(n_steps), expected.mean_trajectory(ref_time(n_steps)),
                 RTOL64, "conditioned mean trajectory")
    # variances: subtractive cancellation at the via point (V - V S^-1 V ~ 0 when exact)
    # makes the relative error there meaningless, so compare with the prior's scale
    var_ref = expected.var_trajectory(ref_time(n_steps))
    var_ours = cond.std_trajectory(n_steps).numpy() ** 2
    scale = promp.std_trajectory(n_steps).max().item() ** 2
    assert np.abs(var_ours - var_ref).max() <= RTOL64 * scale


def test_condition_several_via_points_equals_sequential_reference():
    """Joint conditioning on M via points == the reference conditioning one after another."""
    n_dofs, n_basis = 2, 12
    demos = smooth_demos(20, 120, n_dofs, seed=17)
    ref, _ = ref_fit(demos, n_dofs, n_basis)
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64).fit(torch.as_tensor(np.stack(demos)))
    phases = np.array([0.1, 0.55, 0.9])
    ys = np.array([[0.5, -0.5], [1.0, 0.2], [-0.3, 0.8]])
    covs = np.stack([0.01 * np.eye(2), np.diag([0.02, 0.005]), 0.03 * np.eye(2)])

    expected = ref
    for p, y, c in zip(phases, ys, covs, strict=True):
        expected = expected.condition_position(y, c, t=p, t_max=1.0)
    cond = promp.condition(torch.as_tensor(phases), torch.as_tensor(ys), torch.as_tensor(covs))
    # sequential updates accumulate round-off of three rank-D updates: 10x the tolerance
    assert_close(cond.mean, expected.weight_mean, 10 * RTOL64, "mean after 3 via points")
    assert_close(cond.cov, expected.weight_cov, 10 * RTOL64, "cov after 3 via points")

    # exact via points through movement_primitives' own helper
    expected_exact = via_points(ref, phases, ys)
    cond_exact = promp.condition(torch.as_tensor(phases), torch.as_tensor(ys))
    assert_close(cond_exact.mean, expected_exact.weight_mean, 10 * RTOL64,
                 "mean after 3 exact via points")
    assert_close(cond_exact.mean_trajectory(101)[[10, 55, 90]], ys, 10 * RTOL64,
                 "exact via points are hit")


# ---------------------------------------------------------------------- mp_pytorch


def _mp_pytorch_promp(n_dofs: int, n_basis: int):
    factory = require("mp_pytorch.mp", "dev").MPFactory
    h = 1.0 / (8.0 * n_basis**2 * math.log(1.0 / 0.7))  # movement_primitives' width
    # mp_pytorch: exp(-(z - c)^2 * bandwidth / 2), bandwidth = factor / spacing^2
    factor = (1.0 / (n_basis - 1)) ** 2 / h
    return factory.init_mp(mp_type="promp", num_dof=n_dofs, tau=1.0, dtype=torch.float64,
                           mp_args={"num_basis": n_basis, "basis_bandwidth_factor": factor,
                                    "num_basis_outside": 0})


def test_mp_pytorch_weights_and_std_equal_ours():
    n_dofs, n_basis, n_steps = 3, 10, 100
    demos = torch.as_tensor(np.stack(smooth_demos(12, n_steps, n_dofs, seed=19)))
    mp = _mp_pytorch_promp(n_dofs, n_basis)
    times = torch.linspace(0, 1, n_steps, dtype=torch.float64)
    w_ref = mp.learn_mp_params_from_trajs(times.expand(len(demos), -1), demos,
                                          reg=RIDGE)["params"]  # (n, N), DoF-major

    promp = ProMP(n_dofs, n_basis, dtype=torch.float64)
    assert_close(promp.basis(n_steps), mp.basis_gn.basis(times).numpy(), RTOL64,
                 "basis vs mp_pytorch")
    assert_close(promp.demo_weights(demos), w_ref.numpy(), RTOL64, "weights vs mp_pytorch")

    promp.fit(demos)
    chol = torch.linalg.cholesky(promp.cov)
    mp.update_inputs(times=times, params=promp.mean, params_L=chol)
    # mp_pytorch adds reg * max variance to the trajectory covariance (reg = 1e-4 by
    # default), and get_traj_pos_std does not pass its own reg on (0.1.4): build the
    # covariance with reg=0 first, which get_traj_pos_std then reuses from its cache
    mp.get_traj_pos_cov(reg=0.0)
    std_ref = mp.get_traj_pos_std()
    assert_close(promp.std_trajectory(n_steps), std_ref.numpy(), RTOL64, "std vs mp_pytorch")
    mean_ref = mp.get_traj_pos()
    assert_close(promp.mean_trajectory(n_steps), mean_ref.numpy(), RTOL64, "mean vs mp_pytorch")


# ----------------------------------------------------------------------------- as a layer
@pytest.mark.parametrize("dtype", DTYPES)
def test_from_distribution_keeps_the_graph_dtype_and_device(dtype):
    n = 6
    raw = torch.randn(3, n, dtype=dtype, generator=torch.Generator().manual_seed(0),
                      requires_grad=True)
    mean = 2.0 * raw  # a function of a leaf: must stay in the graph
    cov = (0.1 * torch.eye(n, dtype=dtype)).expand(3, n, n)
    p = ProMP.from_distribution(mean, cov, n_dofs=2, width=0.05)
    assert (p.n_dofs, p.n_basis, p.width, p.batch_shape) == (2, 3, 0.05, (3,))
    assert p.dtype == dtype and p.device == mean.device
    assert p.mean.grad_fn is not None
    p.mean_trajectory(9).sum().backward(retain_graph=True)
    # d/d raw of sum_t sum_k psi_tk * 2 raw_k = 2 * sum_t psi_tk (per DoF)
    expected = 2 * p.basis(9).sum(0).repeat(2).expand(3, n)
    torch.testing.assert_close(raw.grad, expected)
    # .to() is differentiable as well: the graph reaches the leaf through the conversion
    other = torch.float64 if dtype == torch.float32 else torch.float32
    raw.grad = None
    p.to(other).mean.sum().backward()
    torch.testing.assert_close(raw.grad, torch.full_like(raw, 2.0))


def test_from_distribution_state_dict_round_trip():
    mean = torch.randn(2, 6, dtype=torch.float64, requires_grad=True) * 1.0
    cov = torch.eye(6, dtype=torch.float64).expand(2, 6, 6) * 0.2
    p = ProMP.from_distribution(mean, cov, n_dofs=3)
    state = p.state_dict()
    assert not any(t.requires_grad for t in state.values())  # detached copies
    fresh = ProMP(3, 2, batch_shape=(2,), dtype=torch.float64)
    fresh.load_state_dict(state)
    torch.testing.assert_close(fresh.mean, mean.detach())
    torch.testing.assert_close(fresh.cov, cov)
    torch.testing.assert_close(fresh.sample(4, 5, generator=torch.Generator().manual_seed(1)),
                               p.sample(4, 5, generator=torch.Generator().manual_seed(1)))


def test_from_distribution_follows_the_device_and_dtype():
    device = "cuda" if torch.cuda.is_available() else "cpu"  # the GPU where there is one
    mean = torch.zeros(4, device=device, dtype=torch.float64, requires_grad=True)
    p = ProMP.from_distribution(mean, torch.eye(4, device=device, dtype=torch.float64),
                                n_dofs=2)
    traj = p.mean_trajectory(5)
    assert p.device.type == device and traj.device.type == device
    assert p.dtype == torch.float64 and traj.dtype == torch.float64


def test_from_distribution_bad_input():
    with pytest.raises(ValueError, match="multiple of n_dofs = 4"):
        ProMP.from_distribution(torch.zeros(6), torch.eye(6), n_dofs=4)
    with pytest.raises(TypeError, match="cov .* must have the dtype and device of mean"):
        ProMP.from_distribution(torch.zeros(6), torch.eye(6, dtype=torch.float64), n_dofs=2)
    with pytest.raises(ValueError, match="mean must be a floating tensor"):
        ProMP.from_distribution(torch.zeros(6, dtype=torch.long), torch.eye(6), n_dofs=2)
    with pytest.raises(ValueError, match=r"cov must have shape \(\*batch, N, N\)"):
        ProMP.from_distribution(torch.zeros(6), torch.eye(5), n_dofs=2)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("n_basis", [50, 200])
def test_more_basis_functions_than_steps_gives_the_minimum_norm_fit(n_basis, dtype):
    # 10 steps and K = 50 (or 200) weights per DoF without a ridge: the normal equations are
    # singular in exact arithmetic but not to round-off, and the solve returned weights of
    # 3e13 (K = 50) or NaN blamed on float32 (K = 200). The reference is numpy's
    # pseudo-inverse, the minimum-norm least-squares solution.
    t = torch.linspace(0, 1, 10, dtype=torch.float64)[:, None]
    demos = [torch.cat([t, t**2, torch.sin(3 * t)], -1) + 0.01 * i for i in range(4)]
    promp = ProMP(3, n_basis, ridge=0.0, dtype=dtype)
    w = promp.demo_weights(demos).double()
    # demo_weights solves on the float64 basis whatever the dtype: so does the reference
    # (the float32 basis, upcast, gave a pseudo-inverse 2e-5 off under ATEN_CPU_CAPABILITY=
    # default, whose float32 softmax rounds differently)
    psi = ProMP(3, n_basis, dtype=torch.float64).basis(10).numpy()
    expected = np.stack([(np.linalg.pinv(psi) @ d.numpy()).T.reshape(-1) for d in demos])
    tol = 1e-6 if dtype == torch.float64 else 1e-5
    # float32: the round-off in the weights of this ill-conditioned fit depends on the SIMD
    # path (K = 200, of the largest weight: 4e-6 on AVX2, 2e-5 on ATEN_CPU_CAPABILITY=default)
    weight_tol = tol if dtype == torch.float64 else 1e-4
    np.testing.assert_allclose(w.numpy(), expected, atol=weight_tol * np.abs(expected).max())
    assert float(w.abs().max()) < 10  # the trajectories are of size ~1
    promp.fit(demos)
    mean = promp.mean_trajectory(10).double()
    torch.testing.assert_close(mean, torch.stack(demos).mean(0), atol=50 * tol, rtol=0)


def test_ridge_fit_is_unchanged_where_it_is_well_posed():
    # the minimum-norm fallback does not touch the thesis' ridge fit: with lambda = 1e-11
    # the normal equations are far from singular, and the weights are the ridge solution
    t = torch.linspace(0, 1, 60, dtype=torch.float64)[:, None]
    demo = torch.cat([t, torch.cos(2 * t)], -1)
    promp = ProMP(2, 12, dtype=torch.float64)
    psi = promp.basis(60)
    gram = psi.T @ psi + 1e-11 * torch.eye(12, dtype=torch.float64)
    expected = torch.linalg.solve(gram, psi.T @ demo).T.reshape(-1)
    assert torch.equal(promp.demo_weights([demo])[0], expected)
