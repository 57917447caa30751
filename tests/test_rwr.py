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


def test_rwr_update_keeps_irrelevant_parameters():
    g = torch.Generator().manual_seed(1)
    mean = torch.zeros(4, dtype=torch.float64)
    var = torch.full((4,), 2.0, dtype=torch.float64)
    f = torch.tensor([1.0, 0.5, 0.0, 0.0], dtype=torch.float64)
    samples = mean + (var * f).sqrt() * torch.randn(100, 4, generator=g, dtype=torch.float64)
    costs = samples[:, 0] ** 2 + samples[:, 1] ** 2
    new_mean, new_var = rwr_update(var, samples, costs, f, beta=1.0, var_floor=0.0)
    w = reward_weights(costs, 1.0)
    _, wvar = weighted_moments(samples, w)
    torch.testing.assert_close(new_var, (1 - f) * var + f * wvar)
    assert torch.equal(new_mean[2:], mean[2:]) and torch.equal(new_var[2:], var[2:])
    assert new_var[0] < var[0]


def test_rwr_update_variance_floor():
    samples = torch.ones(10, 3)
    _, var = rwr_update(torch.ones(3), samples, torch.zeros(10), torch.ones(3), beta=1.0,
                        var_floor=1e-6)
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
