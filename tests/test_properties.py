"""Property-based tests (hypothesis): invariants that must hold for any valid input."""

import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from torch_rwpo import RWPO, ProMP, ViaPoint
from torch_rwpo.relevance import PCCRelevance, pcc_relevance, rescale_relevance
from torch_rwpo.rwr import reward_weights

finite32 = st.floats(allow_nan=False, allow_infinity=False, width=32)


@settings(max_examples=200, deadline=None)
@given(arrays("float32", st.integers(2, 50), elements=finite32),
       st.floats(min_value=1e-3, max_value=1e4))
def test_reward_weights_are_a_distribution_for_any_finite_costs(costs, beta):
    w = reward_weights(torch.from_numpy(costs), beta)
    assert torch.isfinite(w).all() and (w >= 0).all()
    assert abs(float(w.double().sum()) - 1.0) < 1e-5
    assert w[int(costs.argmin())] == w.max()


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 3), st.integers(2, 6), st.integers(0, 2**31 - 1),
       st.sampled_from(["none", "max", "threshold"]))
def test_relevances_lie_in_unit_interval(n_dofs, n_basis, seed, rescale):
    g = torch.Generator().manual_seed(seed)
    n = n_dofs * n_basis
    a = torch.randn(2, n, generator=g)

    def evaluate(w):  # (R, N) -> (2, R): a linear and a non-linear objective
        return torch.stack([w @ a[0], (w @ a[1]).abs().sqrt()])

    rel = rescale_relevance(pcc_relevance(torch.randn(n, generator=g), evaluate, samples=64,
                                          generator=g), rescale)
    assert rel.shape == (2, n) and torch.isfinite(rel).all()
    assert ((rel >= 0) & (rel <= 1)).all()


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([torch.float32, torch.float64]))
def test_covariance_stays_psd_finite_and_above_the_floor_through_1000_iterations(seed, dtype):
    g = torch.Generator().manual_seed(seed)
    demos = torch.randn(6, 30, 2, generator=g, dtype=dtype).cumsum(1) * 0.1
    promp = ProMP(2, 4, dtype=dtype).fit(demos)
    target = torch.randn(2, generator=g, dtype=dtype)
    opt = RWPO(promp, [ViaPoint(target), ViaPoint(target + 1, phase=1.0)], samples=16,
               n_steps=20, beta=1e4, temperature="absolute",
               relevance=PCCRelevance(samples=50),
               var_floor=1e-12, generator=g)
    result = opt.run(1000)
    cov = result.promp.cov
    var = cov.diagonal()
    assert torch.isfinite(result.promp.mean).all() and torch.isfinite(var).all()
    floor = 1e-12 * torch.diagonal(promp.cov).mean()  # relative to the initial variance
    assert (var >= floor * (1 - 1e-6)).all()
    assert torch.equal(cov, cov.mT)
    assert torch.linalg.eigvalsh(cov.double()).min() >= 0


