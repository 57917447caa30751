"""Degenerate data: documented, tested behaviour, never NaN (docs/errors.md).

- one demonstration, identical demonstrations: a warning, and a covariance of only the floor;
- demonstrations with NaN/Inf rows: an error naming the demonstration and its rows;
- a via point the ProMP or the robot cannot reach: finite results whose distances (or IK
  errors) say it was not reached;
- a covariance that is only positive semi-definite: sampling works and stays in its range.
"""

from __future__ import annotations

import dataclasses
import warnings

import pytest
import torch

from torch_rwpo import Kinematics, Penalties, ProMP, SigmoidRelevance, ViaPoint
from torch_rwpo.kinematics.conditioning import condition_on_positions
from torch_rwpo.promp import cov_sqrt
from torch_rwpo.relevance import pcc_relevance, rescale_relevance
from torch_rwpo.rwpo import RWPO
from torch_rwpo.rwr import reward_weights

DTYPES = [torch.float32, torch.float64]


def demos(n=5, steps=30, dtype=torch.float64):
    t = torch.linspace(0, 1, steps, dtype=dtype)[:, None]
    return [torch.cat([t, t**2], -1) + 0.02 * i * torch.sin(3 * t + i) for i in range(n)]


def assert_all_finite(result):
    """Mean, covariance, relevances and every history field of an RWPOResult are finite."""
    tensors = {"mean": result.promp.mean, "cov": result.promp.cov,
               "relevances": result.relevances}
    tensors.update({f.name: getattr(result.history, f.name)
                    for f in dataclasses.fields(result.history)})
    for name, x in tensors.items():
        assert bool(torch.isfinite(x).all()), f"{name} is not finite"


@pytest.fixture(scope="module")
def kin():
    return Kinematics.iiwa14()


# ------------------------------------------------------------------ one / identical demos
@pytest.mark.parametrize("dtype", DTYPES)
def test_single_demonstration_warns_and_uses_the_floor(dtype):
    demo = demos(1, dtype=dtype)[0]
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


def test_single_demonstration_without_floor_samples_its_mean():
    demo = demos(1)[0]
    with pytest.warns(UserWarning, match="single demonstration"):
        promp = ProMP(2, 4, cov_floor=0.0, dtype=torch.float64).fit(demo[None])
    assert torch.count_nonzero(promp.cov) == 0
    w = promp.sample_weights(5, generator=torch.Generator().manual_seed(0))
    assert torch.equal(w, promp.mean.expand(5, -1))


@pytest.mark.parametrize("dtype", DTYPES)
def test_identical_demonstrations_warn_and_use_the_floor(dtype):
    demo = demos(1, dtype=dtype)[0]
    for given in ([demo] * 4, torch.stack([demo] * 4)):
        promp = ProMP(2, 5, dtype=dtype)
        with pytest.warns(UserWarning, match=r"the demonstrations are identical \(zero sample "
                                             r"covariance\)"):
            promp.fit(given)
        assert torch.allclose(promp.cov, 1e-8 * torch.eye(10, dtype=dtype), rtol=1e-6, atol=0)
        assert torch.allclose(promp.mean, promp.demo_weights([demo])[0], rtol=1e-6, atol=1e-7)


def test_distinct_demonstrations_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        promp = ProMP(2, 5, cov_floor=1.0).fit(demos(3))  # a floor above the spread is fine
    assert bool((torch.linalg.eigvalsh(promp.cov.double()) >= 1.0 - 1e-5).all())


def test_rwpo_from_a_single_demonstration_explores_with_the_floor():
    demo = demos(1)[0]
    with pytest.warns(UserWarning):
        promp = ProMP(2, 4, cov_floor=1e-2, dtype=torch.float64).fit([demo])
    target = torch.tensor([0.6, 0.2], dtype=torch.float64)
    opt = RWPO(promp, [ViaPoint(target, phase=0.5)], samples=32, n_steps=30,
               relevance="uniform", generator=torch.Generator().manual_seed(0))
    result = opt.run(15)
    assert_all_finite(result)
    d = result.history.distance_mean[:, 0]
    assert float(d[-1]) < 0.5 * float(d[0])  # the floor's exploration is enough to move


# ------------------------------------------------------------------ NaN rows
def test_nan_rows_are_named_and_can_be_dropped():
    good = demos(3)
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


# ------------------------------------------------------------------ unreachable via points
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("relevance", ["pcc", "uniform", "sigmoid"])
def test_rwpo_towards_an_unreachable_via_point_stays_finite(dtype, relevance):
    promp = ProMP(2, 4, dtype=dtype).fit([d.to(dtype) for d in demos()])
    rel = (SigmoidRelevance(iterations=2, samples=6, inner_samples=4)
           if relevance == "sigmoid" else relevance)
    far = ViaPoint(torch.tensor([100.0, 0.0], dtype=dtype), name="100 m away")
    near = ViaPoint(torch.tensor([0.5, 0.25], dtype=dtype), phase=0.5)
    opt = RWPO(promp, [far, near], samples=16, n_steps=30, relevance=rel,
               relevance_samples=64, penalties=Penalties(length=0.1, jerk=10.0),
               generator=torch.Generator().manual_seed(0))
    result = opt.run(6)
    assert_all_finite(result)
    far_distance = result.history.distance_mean[:, 0]
    assert bool((far_distance > 95.0).all())  # "not reached", and it says by how much
    assert float(result.history.distance_min[:, 0].min()) > 95.0
    # the rewards exp(-beta * cost) underflow to 0 in float64, which is finite
    assert float(result.history.reward_max[:, 0].max()) == 0.0


def test_task_space_via_point_outside_the_workspace(kin):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # identical demos: only the floor
        promp = ProMP(7, 4, cov_floor=1e-2).fit([torch.zeros(20, 7) + 0.05 * i
                                                  for i in range(3)])
    target = torch.tensor([[100.0, 0.0, 0.5], [0.5, 0.0, 0.6]])
    conditioned, q, phases, error = condition_on_positions(promp, kin, target, [0.3, 1.0])
    assert float(error[0]) > 98.0 and float(error[1]) < 1e-3  # reported, not NaN
    for x in (conditioned.mean, conditioned.cov, q, error):
        assert bool(torch.isfinite(x).all())
    assert bool(((q >= kin.lower) & (q <= kin.upper)).all())
    opt = RWPO(promp, [ViaPoint(target[0], map=kin.position),
                       ViaPoint(torch.tensor([5.0, 5.0, 5.0]), phase=1.0, map=kin.position)],
               samples=16, n_steps=20, relevance_samples=64,
               penalties=Penalties(length=0.15, jerk=100.0, map=kin.position),
               generator=torch.Generator().manual_seed(0))
    result = opt.run(4)
    assert_all_finite(result)
    d = result.history.distance_mean[-1]
    assert float(d[0]) > 98.0 and float(d[1]) > 6.0  # the arm reaches ~1.3 m


def test_conditioning_a_promp_without_variance_there_keeps_its_mean():
    promp = ProMP(2, 4, dtype=torch.float64).fit(demos())
    frozen = promp.with_distribution(promp.mean, torch.zeros(8, 8, dtype=torch.float64))
    y = torch.tensor([3.0, -3.0], dtype=torch.float64)
    with pytest.raises(ValueError, match="singular"):
        frozen.condition(0.5, y)  # exact via point, no variance: no solution
    soft = frozen.condition(0.5, y, 1e-4 * torch.eye(2, dtype=torch.float64))
    assert torch.equal(soft.mean, promp.mean)  # not reached: the mean stays where it was
    assert torch.count_nonzero(soft.cov) == 0


# ------------------------------------------------------------------ rank-deficient covariances
@pytest.mark.parametrize("dtype", DTYPES)
def test_sampling_a_rank_deficient_covariance(dtype):
    d = [x.to(dtype) for x in demos(3)]
    promp = ProMP(2, 6, cov_floor=0.0, dtype=dtype).fit(d)  # N = 12, rank 2
    cov = promp.cov.double()
    eigvals, eigvecs = torch.linalg.eigh(cov)
    assert int((eigvals > 1e-6 * eigvals.max()).sum()) == 2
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


def test_relevances_of_objectives_that_do_not_vary_are_zero_not_nan():
    mean = torch.zeros(6, dtype=torch.float64)

    def evaluate(w):  # the first objective is constant, the second depends on w[0]
        return torch.stack([torch.full(w.shape[:-1], 100.0, dtype=w.dtype), w[..., 0]])

    rel = pcc_relevance(mean, evaluate, samples=200, generator=torch.Generator().manual_seed(0))
    assert torch.equal(rel[0], torch.zeros(6, dtype=torch.float64))
    assert float(rel[1, 0]) > 0.99
    for mode in ("max", "threshold", "none"):
        out = rescale_relevance(rel, mode)
        assert bool(torch.isfinite(out).all()) and torch.equal(out[0], rel[0])


@pytest.mark.parametrize("dtype", DTYPES)
def test_reward_weights_of_huge_costs_are_finite(dtype):
    costs = torch.tensor([1e30, 1e30 + 1e25, 3e30], dtype=dtype)
    w = reward_weights(costs, 200.0)
    assert bool(torch.isfinite(w).all()) and float(w[0]) == 1.0 and float(w.sum()) == 1.0
