"""RWR: log-domain reward weights, weighted moments, the relevance-weighted update."""

import numpy as np
import pytest
import torch

from torch_rwpo.rwr import reward_weights, rwr_update, weighted_moments


def test_reward_weights_equal_thesis_formula_in_float64():
    costs = torch.tensor([0.1, 0.2, 0.05, 0.4], dtype=torch.float64)
    r = np.exp(-200 * costs.numpy())
    torch.testing.assert_close(reward_weights(costs, 200.0), torch.from_numpy(r / r.sum()))


@pytest.mark.parametrize("beta", [200.0, 1e4])
def test_reward_weights_never_underflow_in_float32(beta):
    # exp(-beta * c) underflows to 0 for every sample here: the naive ratio would be 0/0
    costs = torch.tensor([[3.0, 5.0], [3.1, 7.0], [4.0, 9.0]], dtype=torch.float32)
    w = reward_weights(costs, beta)
    assert torch.isfinite(w).all()
    torch.testing.assert_close(w.sum(0), torch.ones(2))
    assert w[0, 0] == w[:, 0].max()


def test_weighted_moments_against_numpy():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(50, 3, 4, generator=g, dtype=torch.float64)  # (S, B, N)
    w = torch.rand(50, 3, generator=g, dtype=torch.float64)
    w = w / w.sum(0)
    mean, var = weighted_moments(x, w)
    for b in range(3):
        xs, ws = x[:, b].numpy(), w[:, b].numpy()
        m = np.average(xs, axis=0, weights=ws)
        np.testing.assert_allclose(mean[b].numpy(), m)
        np.testing.assert_allclose(var[b].numpy(), np.average((xs - m) ** 2, axis=0, weights=ws))


def _authors_update(mean, var, f, samples, costs, beta):
    """The RWPO authors' update, transcribed from MATLAB main.m (Relevance_Weighted_Policy_
    Optimization) in NumPy float64: reward exp(-beta c), the new mean the reward-weighted
    mean, Sigma the reward-weighted outer products of ``samples - mu`` with mu the mean
    BEFORE the update, then ``var <- (1 - f) var + f diag(Sigma)``."""
    mean, var, f, samples, costs = (np.asarray(a, dtype=np.float64)
                                    for a in (mean, var, f, samples, costs))
    reward = np.exp(-beta * costs)
    new_mean = samples.T @ reward / reward.sum()
    centred = samples - mean  # W_minus_mu = bsxfun(@minus, samples, promp.mu')
    sigma = sum(r * np.outer(c, c) for r, c in zip(reward, centred, strict=True)) / reward.sum()
    return new_mean, (1 - f) * var + f * np.diag(sigma)


def _fixed_update_problem():
    g = torch.Generator().manual_seed(1)
    mean = torch.tensor([0.3, -0.2, 1.0, 0.5], dtype=torch.float64)
    var = torch.tensor([2.0, 1.0, 0.5, 3.0], dtype=torch.float64)
    f = torch.tensor([1.0, 0.5, 0.2, 0.0], dtype=torch.float64)
    samples = mean + (var * f).sqrt() * torch.randn(100, 4, generator=g, dtype=torch.float64)
    costs = (samples[:, 0] - 1.0) ** 2 + samples[:, 1] ** 2
    return mean, var, f, samples, costs


def test_rwr_update_equals_the_authors_formula_on_fixed_samples():
    mean, var, f, samples, costs = _fixed_update_problem()
    new_mean, new_var = rwr_update(mean, var, samples, costs, f, beta=1.0, var_floor=0.0)
    ref_mean, ref_var = _authors_update(mean, var, f, samples, costs, 1.0)
    np.testing.assert_allclose(new_mean.numpy(), ref_mean, rtol=1e-12)
    np.testing.assert_allclose(new_var.numpy(), ref_var, rtol=1e-12)
    # irrelevant parameters keep mean and variance; the relevant ones moved
    torch.testing.assert_close(new_mean[3], mean[3], rtol=1e-15, atol=0)
    assert new_var[3] == var[3]
    assert abs(float(new_mean[0] - mean[0])) > 0.1


def test_weighted_mean_variance_update_is_smaller_by_the_squared_step():
    mean, var, f, samples, costs = _fixed_update_problem()
    new_mean, sampling = rwr_update(mean, var, samples, costs, f, beta=1.0, var_floor=0.0)
    _, weighted = rwr_update(mean, var, samples, costs, f, beta=1.0, var_floor=0.0,
                             variance_update="weighted_mean")
    # E_w[(x - mu)^2] = Var_w[x] + (mean_w - mu)^2, blended with weight f
    torch.testing.assert_close(sampling - weighted, f * (new_mean - mean) ** 2)
    w = reward_weights(costs, 1.0)
    _, wvar = weighted_moments(samples, w)
    torch.testing.assert_close(weighted, (1 - f) * var + f * wvar)


def test_weighted_moments_around_a_given_centre():
    g = torch.Generator().manual_seed(2)
    x = torch.randn(30, 2, 3, generator=g, dtype=torch.float64)
    w = torch.softmax(torch.randn(30, 2, generator=g, dtype=torch.float64), 0)
    centre = torch.randn(2, 3, generator=g, dtype=torch.float64)
    mean, second = weighted_moments(x, w, centre)
    torch.testing.assert_close(second, (w[..., None] * (x - centre) ** 2).sum(0))
    torch.testing.assert_close(mean, (w[..., None] * x).sum(0))


def test_relative_temperature_does_not_depend_on_the_units_of_the_costs():
    costs = torch.tensor([[0.1, 3.0], [0.2, 1.0], [0.05, 2.0], [0.4, 2.5]], dtype=torch.float64)
    w = reward_weights(costs, 3.0, temperature="relative")
    torch.testing.assert_close(reward_weights(1000 * costs + 7.0, 3.0, temperature="relative"),
                               w)
    # the same as the absolute weights of the costs divided by their spread
    torch.testing.assert_close(w, reward_weights(costs / costs.std(0), 3.0))
    # equal costs: equal weights, not NaN
    torch.testing.assert_close(reward_weights(torch.ones(5), 3.0, temperature="relative"),
                               torch.full((5,), 0.2))


def test_rwr_update_variance_floor():
    samples = torch.ones(10, 3)
    _, var = rwr_update(torch.ones(3), torch.ones(3), samples, torch.zeros(10), torch.ones(3),
                        beta=1.0, var_floor=1e-6)
    torch.testing.assert_close(var, torch.full((3,), 1e-6))


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16, torch.float32, torch.float64])
def test_flush_tiny_zeroes_below_the_root_of_tiny_and_keeps_nan(dtype):
    from torch_rwpo.numerics import flush_tiny

    root = torch.finfo(dtype).tiny ** 0.5
    x = torch.tensor([float("nan"), 0.5 * root, 2.0 * root, 0.5, -1.0, float("inf")],
                     dtype=torch.float64).to(dtype)
    out = flush_tiny(x)
    assert torch.isnan(out[0]) and out[1] == 0 and out[2] == x[2] and out[3] == x[3]
    assert out[4] == 0 and out[5] == float("inf") and out.dtype == dtype


@pytest.mark.parametrize("temperature", ["absolute", "relative"])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_ordered_update_equals_the_authors_formula_and_is_the_same_bits_in_any_batch(
        temperature, dtype):
    """``ordered=True`` (per-task streams): the authors' update to rounding, and a task's
    update in a batch of 5 (tasks in the middle of the layout) is its update alone."""
    g = torch.Generator().manual_seed(2)
    s, b, n = 37, 5, 6  # S not a multiple of the block: a short last block
    mean = torch.randn(b, n, generator=g, dtype=dtype)
    var = torch.rand(b, n, generator=g, dtype=dtype) + 0.5
    f = torch.rand(b, n, generator=g, dtype=dtype)
    samples = mean + (var * f).sqrt() * torch.randn(s, b, n, generator=g, dtype=dtype)
    costs = (samples[..., 0] - 1.0) ** 2 + samples[..., 1] ** 2
    kw = {"beta": 1.0, "var_floor": 0.0, "temperature": temperature, "ordered": True}
    new_mean, new_var = rwr_update(mean, var, samples, costs, f, **kw)
    for k in range(b):
        alone = rwr_update(mean[k], var[k], samples[:, k].contiguous(), costs[:, k].contiguous(),
                           f[k], **kw)
        assert torch.equal(alone[0], new_mean[k]) and torch.equal(alone[1], new_var[k])
        if temperature == "absolute":
            ref_mean, ref_var = _authors_update(mean[k], var[k], f[k], samples[:, k],
                                                costs[:, k], 1.0)
            tol = 1e-5 if dtype == torch.float32 else 1e-12
            np.testing.assert_allclose(new_mean[k].double().numpy(), ref_mean, rtol=tol, atol=tol)
            np.testing.assert_allclose(new_var[k].double().numpy(), ref_var, rtol=tol, atol=tol)
    # the relative temperature: torch's variance and softmax to rounding
    plain = rwr_update(mean, var, samples, costs, f, **{**kw, "ordered": False})
    torch.testing.assert_close(new_mean, plain[0])
    torch.testing.assert_close(new_var, plain[1])
