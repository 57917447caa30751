"""sincos: one range reduction for sine and cosine, against float64 torch.sin/cos."""

import math

import pytest
import torch

from torch_rwpo.kinematics.sincos import ACCURATE_BOUND, sincos

ONE_ULP = 2.0 ** -23  # a float32 ulp of 1


def exact(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """sin and cos of the float32 numbers ``x``, in float64."""
    return torch.sin(x.double()), torch.cos(x.double())


def ulps(got: torch.Tensor, want: torch.Tensor) -> torch.Tensor:
    """``|got - want|`` in float32 ulps of ``want`` (of its float32 rounding)."""
    w = want.float().abs()
    spacing = torch.nextafter(w, torch.tensor(math.inf)) - w
    return (got.double() - want).abs() / spacing.double()


def uniform(n: int, bound: float, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return ((2 * torch.rand(n, generator=g, dtype=torch.float64) - 1) * bound).float()


def quadrant_edges(n_max: int) -> torch.Tensor:
    """Float32 numbers at and next to ``k pi/2`` and ``(k + 1/2) pi/2``, |k| <= n_max: the
    zeros of sin and cos and the ties of the quadrant rounding."""
    k = torch.arange(-n_max, n_max + 1, dtype=torch.float64)
    x = torch.cat([k, k + 0.5]).mul(math.pi / 2).float()
    inf = torch.tensor(math.inf)
    return torch.cat([x, torch.nextafter(x, inf), torch.nextafter(x, -inf)])


def test_relative_error_within_two_ulp_on_a_turn():
    x = torch.cat([uniform(200_000, math.pi), torch.tensor([0.0, 1e-30, 1e-10, -1e-5, 1e-3])])
    s, c = sincos(x)
    es, ec = exact(x)
    assert float(ulps(s, es).max()) <= 2.0
    assert float(ulps(c, ec).max()) <= 2.0


@pytest.mark.parametrize("bound", [10.0, 1000.0, ACCURATE_BOUND])
def test_absolute_error_within_one_ulp_of_one_up_to_the_bound(bound):
    n_edges = int(bound / (math.pi / 2))
    x = torch.cat([uniform(200_000, bound, seed=1), quadrant_edges(min(n_edges, 2000)),
                   torch.tensor([bound, -bound])])
    s, c = sincos(x)
    es, ec = exact(x)
    assert s.dtype == c.dtype == torch.float32 and s.shape == c.shape == x.shape
    assert float((s.double() - es).abs().max()) <= ONE_ULP
    assert float((c.double() - ec).abs().max()) <= ONE_ULP


def test_large_arguments_stay_bounded():
    x = torch.cat([uniform(10_000, 1e6, seed=2), torch.tensor([1e7, -1e10, 3e38, -3e38])])
    s, c = sincos(x)
    assert bool(torch.isfinite(s).all() and torch.isfinite(c).all())
    assert float(s.abs().max()) <= 1.0 and float(c.abs().max()) <= 1.0


def test_nan_and_infinities_give_nan():
    s, c = sincos(torch.tensor([math.nan, math.inf, -math.inf]))
    assert bool(s.isnan().all() and c.isnan().all())


def test_float64_input_is_float32_accurate_and_keeps_its_dtype():
    x = uniform(10_000, 10.0, seed=3).double()
    s, c = sincos(x)
    assert s.dtype == c.dtype == torch.float64
    assert float((s - torch.sin(x)).abs().max()) <= ONE_ULP
    assert float((c - torch.cos(x)).abs().max()) <= ONE_ULP


def test_batch_shapes_are_elementwise():
    x = uniform(60, 5.0, seed=4)
    s, c = sincos(x.reshape(3, 4, 5))
    s1, c1 = sincos(x)
    assert torch.equal(s.reshape(-1), s1) and torch.equal(c.reshape(-1), c1)
