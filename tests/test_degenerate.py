"""Degenerate data: documented, tested behaviour, never NaN (docs/errors.md).

RWPO, its relevances and reward weights, and task-space conditioning (ProMP's own
degenerate data are tested in test_promp.py):

- RWPO from one demonstration explores with the covariance floor;
- a via point the ProMP or the robot cannot reach: finite results whose distances (or IK
  errors) say it was not reached;
- objectives that do not vary, huge costs: relevances and reward weights stay finite.
"""

from __future__ import annotations

import dataclasses
import warnings

import pytest
import torch

from torch_rwpo import Penalties, ProMP, SigmoidRelevance, ViaPoint
from torch_rwpo.diagnostics import UnreachedWarning
from torch_rwpo.kinematics.conditioning import condition_on_positions
from torch_rwpo.relevance import PCCRelevance, pcc_relevance, rescale_relevance
from torch_rwpo.rwpo import RWPO
from torch_rwpo.rwr import reward_weights

DTYPES = [torch.float32, torch.float64]


def assert_all_finite(result):
    """Mean, covariance, relevances and every history field of an RWPOResult are finite."""
    tensors = {"mean": result.promp.mean, "cov": result.promp.cov,
               "relevances": result.relevances}
    tensors.update({f.name: getattr(result.history, f.name)
                    for f in dataclasses.fields(result.history)})
    for name, x in tensors.items():
        assert bool(torch.isfinite(x).all()), f"{name} is not finite"


# ------------------------------------------------------------------ one / identical demos


def test_rwpo_from_a_single_demonstration_explores_with_the_floor(curved_demos):
    demo = curved_demos(1)[0]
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


# ------------------------------------------------------------------ unreachable via points
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("relevance", ["pcc", "uniform", "sigmoid"])
def test_rwpo_towards_an_unreachable_via_point_stays_finite(dtype, relevance, curved_demos):
    promp = ProMP(2, 4, dtype=dtype).fit([d.to(dtype) for d in curved_demos()])
    rel = {"sigmoid": SigmoidRelevance(iterations=2, samples=6, inner_samples=4),
           "pcc": PCCRelevance(samples=64), "uniform": "uniform"}[relevance]
    far = ViaPoint(torch.tensor([100.0, 0.0], dtype=dtype), name="100 m away")
    near = ViaPoint(torch.tensor([0.5, 0.25], dtype=dtype), phase=0.5)
    opt = RWPO(promp, [far, near], samples=16, n_steps=30, relevance=rel,
               penalties=Penalties(length=0.1, jerk=10.0),
               generator=torch.Generator().manual_seed(0))
    with pytest.warns(UnreachedWarning, match="'100 m away' ended 9[0-9.]+ from its target"):
        result = opt.run(6)
    assert_all_finite(result)
    far_distance = result.history.distance_mean[:, 0]
    assert bool((far_distance > 95.0).all())  # "not reached", and it says by how much
    assert float(result.history.distance_min[:, 0].min()) > 95.0
    assert not bool(result.report.reached[0]) and float(result.report.distance[0]) > 95.0


def test_task_space_via_point_outside_the_workspace(iiwa_kin):
    kin = iiwa_kin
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
               samples=16, n_steps=20, relevance=PCCRelevance(samples=64),
               penalties=Penalties(length=0.15, jerk=100.0, map=kin.position),
               generator=torch.Generator().manual_seed(0))
    result = opt.run(4)
    assert_all_finite(result)
    d = result.history.distance_mean[-1]
    assert float(d[0]) > 98.0 and float(d[1]) > 6.0  # the arm reaches ~1.3 m


# ------------------------------------------------------------------ rank-deficient covariances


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
