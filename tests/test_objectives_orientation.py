"""Orientation and 6D pose via points: phases and intervals, batching, weighting, RWPO."""

import pytest
import torch

from torch_rwpo import RWPO, ProMP
from torch_rwpo.objectives.orientation import OrientationViaPoint, PoseViaPoint
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.rotations import quaternion_from_axis_angle, quaternion_to_xyz

F64 = torch.float64


def roll_trajectory(angles, dtype=F64):
    """A 6D trajectory ``(T, 6)`` at the origin, rolled about x by ``angles`` (T,)."""
    q = quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0], dtype=dtype),
                                   torch.as_tensor(angles, dtype=dtype))
    return torch.cat([torch.zeros(len(angles), 3, dtype=dtype), quaternion_to_xyz(q)], -1)


def test_orientation_via_point_phase_min_and_interval():
    angles = torch.linspace(0.0, 1.0, 11, dtype=F64)  # roll 0 .. 1 rad over T = 11
    traj = roll_trajectory(angles)
    target = quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0], dtype=F64), 0.5)
    at = OrientationViaPoint(target, phase=0.0)
    torch.testing.assert_close(at(traj), torch.tensor(0.5, dtype=F64))
    # the minimum over the trajectory: the step rolled by 0.5 exactly
    assert float(OrientationViaPoint(target)(traj)) < 1e-12
    # held over [0.6, 0.9]: the largest error, at 0.9 (interpolated xyz, ~0.4 rad)
    held = OrientationViaPoint(target, phase=(0.6, 0.9))
    torch.testing.assert_close(held(traj), torch.tensor(0.4, dtype=F64), atol=2e-3, rtol=0)
    # the target's sign does not matter
    torch.testing.assert_close(OrientationViaPoint(-target, phase=0.0)(traj), at(traj))
    with pytest.raises(ValueError, match="lo < hi"):
        OrientationViaPoint(target, phase=(0.5, 0.5))
    with pytest.raises(ValueError, match=r"phase must lie in \[0, 1\]"):
        OrientationViaPoint(target, phase=1.5)


def test_orientation_via_point_batched_and_dofs():
    targets = quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0], dtype=F64),
                                         torch.tensor([0.0, 1.0], dtype=F64))  # (B=2, 4)
    traj = roll_trajectory(torch.zeros(5, dtype=F64)).expand(3, 2, 5, 6)  # (S, B, T, D)
    d = OrientationViaPoint(targets, phase=1.0)(traj)
    assert d.shape == (3, 2)
    torch.testing.assert_close(d[0], torch.tensor([0.0, 1.0], dtype=F64))
    # orientation in other DoFs
    moved = traj[..., [3, 4, 5, 0, 1, 2]]
    torch.testing.assert_close(OrientationViaPoint(targets, phase=1.0, dofs=(0, 1, 2))(moved),
                               d)
    with pytest.raises(ValueError, match="has D = 6 DoFs but its orientation DoFs"):
        OrientationViaPoint(targets, dofs=(5, 6, 7))(traj)
    with pytest.raises(ValueError, match="3 distinct DoF indices"):
        OrientationViaPoint(targets, dofs=(3, 3, 4))
    with pytest.raises(ValueError, match="unit quaternions"):
        OrientationViaPoint(torch.tensor([2.0, 0.0, 0.0, 0.0]))


def test_pose_via_point_weighting():
    traj = roll_trajectory(torch.zeros(5, dtype=F64))
    traj[:, 0] = torch.linspace(0, 1, 5, dtype=F64)  # x from 0 to 1
    q = quaternion_from_axis_angle(torch.tensor([0.0, 0.0, 1.0], dtype=F64), 0.3)
    vp = PoseViaPoint(torch.tensor([1.0, 0.4, 0.0], dtype=F64), q, phase=1.0,
                      orientation_weight=0.2)
    torch.testing.assert_close(vp(traj), torch.tensor(0.4 + 0.2 * 0.3, dtype=F64))
    dp, dq = vp.errors(traj)
    torch.testing.assert_close(dp, torch.tensor(0.4, dtype=F64))
    torch.testing.assert_close(dq, torch.tensor(0.3, dtype=F64))
    assert vp.target.shape == (7,) and vp.name.startswith("pose")
    # without a phase: the minimum of the combined cost (at x = 1 here)
    free = PoseViaPoint(torch.tensor([1.0, 0.4, 0.0], dtype=F64), q, orientation_weight=0.2)
    torch.testing.assert_close(free(traj), vp(traj))
    with pytest.raises(ValueError, match="must not overlap"):
        PoseViaPoint(torch.zeros(3), q, orientation_dofs=(2, 3, 4))
    with pytest.raises(ValueError, match="share the batch shape"):
        PoseViaPoint(torch.zeros(2, 3), q)
    with pytest.raises(ValueError, match="orientation_weight"):
        PoseViaPoint(torch.zeros(3), q, orientation_weight=-1.0)


def test_pose_via_point_gradcheck(generator, random_quaternions):
    q = random_quaternions(1, generator)[0]
    vp = PoseViaPoint(torch.tensor([0.1, 0.2, 0.3], dtype=F64), q, phase=0.5)
    traj = torch.cat([torch.randn(6, 3, dtype=F64, generator=generator),
                      0.3 * random_quaternions(6, generator)[:, 1:]], -1).requires_grad_()
    assert torch.autograd.gradcheck(vp, (traj,))


def test_orientation_via_point_drives_rwpo(generator):
    """Used as an RWPO objective, it turns a 6D ProMP to the target orientation."""
    t = torch.linspace(0, 1, 40, dtype=torch.float32)[:, None]
    demos = [torch.cat([t, 0 * t, 0 * t, 0.1 * i * t, 0 * t, 0 * t], -1) for i in range(6)]
    promp = ProMP(6, 6, cov_floor=1e-3).fit(demos)
    target = quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0]), 1.0)  # qx = 0.479
    vp = OrientationViaPoint(target, phase=1.0, name="turned")
    before = float(vp(promp.mean_trajectory(50)))
    result = RWPO(promp, [vp], samples=60, beta=20.0, n_steps=50,
                  relevance=PCCRelevance(samples=500), generator=generator).run(30)
    after = float(vp(result.promp.mean_trajectory(50)))
    assert result.objective_names == ["turned"]
    assert before > 0.3 and after < 0.05 * before, (before, after)
