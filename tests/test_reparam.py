"""Reparameterised weight samples: moments, gradients (gradcheck), vmap, the ProMP's
sampling, bad input."""

import math

import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.reparam import rsample_weights, weights_from_noise

F64 = torch.float64


def factor(n, *batch, seed=0):
    """A random lower-triangular factor with a positive diagonal ``(*batch, n, n)``."""
    g = torch.Generator().manual_seed(seed)
    a = torch.randn(*batch, n, n, generator=g, dtype=F64) / math.sqrt(n)
    return torch.tril(a, -1) + torch.diag_embed(0.5 + torch.rand(*batch, n, generator=g,
                                                                  dtype=F64))


def test_sample_moments_match_the_parameters(generator):
    n = 4
    mean = torch.tensor([0.5, -1.0, 2.0, 0.0], dtype=F64)
    scale = factor(n)
    w = rsample_weights(mean, 200_000, scale=scale, generator=generator)
    torch.testing.assert_close(w.mean(0), mean, atol=0.02, rtol=0)
    torch.testing.assert_close(torch.cov(w.T), scale @ scale.T, atol=0.02, rtol=0)
    std = torch.tensor([0.1, 1.0, 2.0, 0.5], dtype=F64)
    w = rsample_weights(mean, 200_000, std=std, generator=generator)
    torch.testing.assert_close(w.std(0), std, atol=0.01, rtol=0.01)


def test_a_diagonal_scale_equals_std():
    eps = torch.randn(5, 2, 3, dtype=F64, generator=torch.Generator().manual_seed(0))
    mean = torch.randn(2, 3, dtype=F64, generator=torch.Generator().manual_seed(1))
    std = torch.rand(2, 3, dtype=F64, generator=torch.Generator().manual_seed(2))
    torch.testing.assert_close(weights_from_noise(mean, eps, std=std),
                               weights_from_noise(mean, eps, scale=torch.diag_embed(std)))


def test_batched_parameters_equal_the_loop():
    mean = torch.randn(3, 4, dtype=F64, generator=torch.Generator().manual_seed(0))
    scale = factor(4, 3)
    eps = torch.randn(6, 3, 4, dtype=F64, generator=torch.Generator().manual_seed(1))
    w = weights_from_noise(mean, eps, scale=scale)
    for b in range(3):
        torch.testing.assert_close(w[:, b], weights_from_noise(mean[b], eps[:, b],
                                                               scale=scale[b]))


def test_gradcheck_mean_scale_std_and_noise():
    mean = torch.randn(2, 3, dtype=F64, requires_grad=True)
    scale = factor(3, 2).requires_grad_()
    std = torch.rand(2, 3, dtype=F64).add(0.1).requires_grad_()
    eps = torch.randn(4, 2, 3, dtype=F64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda m, s, e: weights_from_noise(m, e, scale=s),
                                    (mean, scale, eps))
    assert torch.autograd.gradcheck(lambda m, s, e: weights_from_noise(m, e, std=s),
                                    (mean, std, eps))

    def seeded(m, s):  # the same noise on every call: a deterministic function of m, s
        return rsample_weights(m, 5, scale=s, generator=torch.Generator().manual_seed(3))

    assert torch.autograd.gradcheck(seeded, (mean, scale))


def test_the_promp_samples_through_the_same_kernel_and_are_differentiable():
    p = ProMP(2, 3, dtype=F64)
    a = factor(6, seed=4)
    mean = torch.randn(6, dtype=F64, generator=torch.Generator().manual_seed(5))
    promp = p.with_distribution(mean, a @ a.T)
    w = promp.sample_weights(7, generator=torch.Generator().manual_seed(6))
    eps = torch.randn(7, 6, dtype=F64, generator=torch.Generator().manual_seed(6))
    # the Cholesky factor of a a^T is a (positive diagonal): the same samples
    torch.testing.assert_close(w, weights_from_noise(mean, eps, scale=a))

    def through_the_covariance(m, b):  # a ProMP from graph tensors, sampled
        cov = b @ b.mT + 1e-3 * torch.eye(6, dtype=F64)
        return p.with_distribution(m, cov).sample_weights(
            4, generator=torch.Generator().manual_seed(7))

    assert torch.autograd.gradcheck(through_the_covariance,
                                    (mean.clone().requires_grad_(), a.clone().requires_grad_()))


def test_vmap_and_grad_equal_the_batched_call():
    mean = torch.randn(5, 3, dtype=F64, generator=torch.Generator().manual_seed(0))
    std = torch.rand(5, 3, dtype=F64, generator=torch.Generator().manual_seed(1))
    eps = torch.randn(4, 5, 3, dtype=F64, generator=torch.Generator().manual_seed(2))
    mapped = torch.func.vmap(lambda m, s, e: weights_from_noise(m, e, std=s),
                             in_dims=(0, 0, 1), out_dims=1)(mean, std, eps)
    torch.testing.assert_close(mapped, weights_from_noise(mean, eps, std=std))
    grad = torch.func.grad(lambda m: weights_from_noise(m, eps, std=std).square().sum())(mean)
    torch.testing.assert_close(grad, 2 * weights_from_noise(mean, eps, std=std).sum(0))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"scale": torch.eye(3)}, "scale must have shape .* N = 4"),
    ({"std": torch.ones(3)}, "std must have shape .* N = 4"),
    ({}, "exactly one of scale"),
    ({"std": torch.ones(4), "scale": torch.eye(4)}, "exactly one of scale"),
    ({"std": torch.ones(3, 4)}, "do not broadcast"),
])
def test_bad_parameters_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rsample_weights(torch.zeros(2, 4), 3, **kwargs)


def test_bad_dtype_noise_and_count():
    with pytest.raises(TypeError, match="std .* must have the dtype and device of mean"):
        rsample_weights(torch.zeros(4), 3, std=torch.ones(4, dtype=F64))
    with pytest.raises(ValueError, match="eps must have shape .* N = 4"):
        weights_from_noise(torch.zeros(4), torch.zeros(3, 5), std=torch.ones(4))
    with pytest.raises(ValueError, match="mean must be a floating tensor"):
        rsample_weights([0.0, 1.0], 3, std=torch.ones(2))
    with pytest.raises(ValueError, match="n_samples must be >= 1"):
        rsample_weights(torch.zeros(4), 0, std=torch.ones(4))
