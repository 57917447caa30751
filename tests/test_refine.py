"""Gradient refinement of a ProMP's mean: via points reached, covariance kept, limits
kept, batches, the options, bad input."""

import warnings

import pytest
import torch

from torch_rwpo import RWPO, Penalties, ProMP, ViaPoint
from torch_rwpo.diagnostics import UnreachedWarning
from torch_rwpo.objectives import JointLimits
from torch_rwpo.refine import refine_mean
from torch_rwpo.tasks.iiwa import IIWA_N_STEPS, iiwa_promp, ik_conditioned
from torch_rwpo.tasks.scenarios import cartesian_scenario

F64 = torch.float64
pytestmark = pytest.mark.outcome


@pytest.fixture(scope="module")
def rwpo_3d():
    """A short RWPO run of the thesis' 3D task (3 via points, 1 m scale): mm off."""
    scenario = cartesian_scenario(3, seed=0)
    promp = scenario.promp(dtype=F64)
    objectives = [ViaPoint(v.to(F64), phase=z) for v, z in
                  zip(scenario.via_points, (0.0, 0.5, 1.0), strict=True)]
    opt = RWPO(promp, objectives, samples=60, n_steps=80,
               generator=torch.Generator().manual_seed(0))
    with warnings.catch_warnings():  # 10 iterations: within 1 cm, but not 0.1 mm
        warnings.simplefilter("ignore", UnreachedWarning)
        result = opt.run(10)
    return result, objectives


def test_refinement_reaches_the_via_points_and_keeps_the_covariance(rwpo_3d):
    result, objectives = rwpo_3d
    out = refine_mean(result, objectives, n_steps=80)
    assert (out.before > 1e-4).any(), out.before  # it had something to do
    assert (out.after < 1e-5).all(), out.after  # 10 um on a 1 m task, from millimetres
    assert torch.equal(out.promp.cov, result.promp.cov)
    assert float(out.loss_after) < float(out.loss_before)
    assert out.steps >= 1 and out.evaluations >= out.steps
    assert out.within_limits is None and out.clearance is None
    assert float(out.weight_change) > 0 and float(out.trajectory_change) > 0
    assert out.names == [o.name for o in objectives]


def test_weak_penalties_do_not_bias_the_result(rwpo_3d):
    # distances, not squared: an exact penalty, so smoothing penalties weaker than the via
    # points' pull leave the optimum on the via points
    result, objectives = rwpo_3d
    out = refine_mean(result, objectives, n_steps=80,
                      penalties=Penalties(length=0.01, jerk=100.0))
    assert (out.after < 1e-8).all(), out.after


def test_adam_gets_close_too(rwpo_3d):
    result, objectives = rwpo_3d
    out = refine_mean(result.promp, objectives, n_steps=80, optimizer="adam", steps=400)
    assert (out.after < 0.05 * out.before.clamp_min(1e-4)).all(), (out.before, out.after)
    assert out.steps == 400 and out.evaluations == 400


def test_limits_are_kept_when_a_via_point_lies_outside(rwpo_3d):
    result, objectives = rwpo_3d
    traj = result.promp.mean_trajectory(80)
    lower = traj.amin((0,)) - 0.05  # (3,): a box around the mean trajectory
    upper = traj.amax((0,)) + 0.05
    outside = ViaPoint(upper + torch.tensor([0.2, 0.0, 0.0], dtype=F64), phase=0.5)
    out = refine_mean(result, [objectives[0], outside, objectives[2]], n_steps=80,
                      limits=(lower, upper), margin=0.01)
    assert bool(out.within_limits_before) and bool(out.within_limits)
    assert 0 <= float(out.clearance) < 0.011  # pressed against the shrunk limit
    assert float(out.after[1]) > 0.19  # cannot get closer than the box allows
    free = refine_mean(result, [objectives[0], outside, objectives[2]], n_steps=80)
    assert float(free.after[1]) < 1e-5  # without the limits it would leave them


def test_batched_refinement_equals_the_loop(rwpo_3d):
    # batched ProMPs are refined by Adam ("auto"), whose per-weight updates keep the tasks
    # independent: the batch gives the loop's results
    result, objectives = rwpo_3d
    p = result.promp
    shift = torch.tensor([[0.0], [0.01]], dtype=F64)  # two tasks, the second moved 1 cm
    batched = p.with_distribution(p.mean + shift, p.cov.expand(2, *p.cov.shape))
    out = refine_mean(batched, objectives, n_steps=80)
    assert out.after.shape == (3, 2) and out.loss_after.shape == (2,)
    assert out.steps == 300 and (out.after < 1e-4).all(), out.after
    for b in range(2):
        single = refine_mean(p.with_distribution(p.mean + shift[b], p.cov), objectives,
                             n_steps=80, optimizer="adam")
        # equal to the rounding that Adam's normalised steps amplify near the kink at d = 0
        torch.testing.assert_close(out.after[:, b], single.after, atol=5e-6, rtol=0)
        torch.testing.assert_close(out.promp.mean[b], single.promp.mean, atol=1e-4, rtol=0)


def test_the_iiwa_mean_reaches_its_via_points_within_the_joint_limits(iiwa_kin,
                                                                     iiwa_scenario):
    # IK conditioning alone leaves the task-space via points a little off; refinement
    # through the forward kinematics closes the gap without leaving the joint limits
    promp = ik_conditioned(iiwa_promp(iiwa_scenario), iiwa_kin, iiwa_scenario.via_points,
                           iiwa_scenario.phases, n_steps=IIWA_N_STEPS)
    out = refine_mean(promp, iiwa_scenario.objectives(), n_steps=IIWA_N_STEPS,
                      limits=iiwa_kin, steps=5)
    # the README's "at most 0.004 mm": from up to 0.02 mm to at most 1e-7 m (measured on
    # both SIMD paths; float32 L-BFGS stops there)
    assert (out.before > 1e-5).any(), out.before  # it had something to do
    assert (out.after <= 4e-6).all(), out.after
    assert bool(out.within_limits) and float(out.clearance) > 0
    assert float(out.loss_after) <= float(out.loss_before)


def test_never_worse_and_zero_steps():
    vp = ViaPoint(torch.tensor([0.3, -0.2], dtype=F64), phase=0.5)
    p = ProMP(2, 4, dtype=F64)
    out = refine_mean(p, [vp], n_steps=20, steps=0)
    assert out.steps == 0 and torch.equal(out.promp.mean, p.mean)
    torch.testing.assert_close(out.after, out.before)


def test_bad_input_is_named():
    p = ProMP(2, 4)
    vp = ViaPoint(torch.zeros(2), phase=0.5)
    with pytest.raises(TypeError, match="source must be a ProMP or an RWPOResult"):
        refine_mean(object(), [vp])
    with pytest.raises(ValueError, match="objectives must hold at least one"):
        refine_mean(p, [])
    with pytest.raises(ValueError, match="optimizer must be one of"):
        refine_mean(p, [vp], optimizer="sgd")
    with pytest.raises(TypeError, match="limits must be a Kinematics"):
        refine_mean(p, [vp], limits="joints")
    with pytest.raises(ValueError, match=r"objective 'bad' must map the mean trajectory"):
        bad = type("Bad", (), {"name": "bad", "__call__": lambda self, y: y.sum(-1)})()
        refine_mean(p, [bad])
    with pytest.raises(TypeError, match="penalties must be a Penalties"):
        refine_mean(p, [vp], penalties=JointLimits(torch.zeros(2), torch.ones(2)))
