"""Joint limits as a penalty: closed form, margin, gradients, the Kinematics' limits, bad
input."""

import pytest
import torch

from torch_rwpo.objectives import JointLimits

F64 = torch.float64


def test_penalty_is_the_squared_violation_beyond_the_shrunk_limits():
    limits = JointLimits(torch.tensor([-1.0, 0.0], dtype=F64), torch.tensor([1.0, 2.0],
                         dtype=F64), margin=0.1, weight=3.0)
    traj = torch.tensor([[0.0, 1.0], [0.95, 1.0], [-1.2, 2.5]], dtype=F64)  # (T, D)
    # beyond 0.9: 0.05; beyond -0.9: 0.3; beyond 1.9: 0.6
    expected = 3.0 * (0.05**2 + 0.3**2 + 0.6**2)
    assert float(limits(traj)) == pytest.approx(expected)
    assert not bool(limits.within(traj))
    assert bool(limits.within(traj[:2]))  # 0.95 is inside the real limit: within
    assert float(limits.clearance(traj[:2])) == pytest.approx(0.05)
    assert float(limits.clearance(traj)) == pytest.approx(-0.5)
    inside = torch.zeros(4, 2, dtype=F64) + torch.tensor([0.0, 1.0], dtype=F64)
    assert float(limits(inside)) == 0.0


def test_batched_and_unlimited_dofs():
    limits = JointLimits(torch.tensor([-1.0, -torch.inf]), torch.tensor([1.0, torch.inf]))
    traj = torch.tensor([[[0.0, 1e6], [2.0, -1e6]], [[0.0, 0.0], [0.5, 0.0]]])  # (2, T, D)
    torch.testing.assert_close(limits(traj), torch.tensor([1.0, 0.0]))
    assert limits.within(traj).tolist() == [False, True]


def test_gradcheck_and_the_gradient_points_inside():
    limits = JointLimits(-torch.ones(3, dtype=F64), torch.ones(3, dtype=F64), margin=0.05)
    traj = torch.tensor([[0.2, 1.3, -0.4], [-1.7, 0.0, 0.99]], dtype=F64).requires_grad_()
    assert torch.autograd.gradcheck(limits, (traj,))
    limits(traj).backward()
    assert traj.grad[0, 1] > 0 and traj.grad[1, 0] < 0 and traj.grad[1, 2] > 0
    assert traj.grad[0, 0] == 0 and traj.grad[0, 2] == 0  # inside: no pull


def test_the_limits_of_a_robot(iiwa_kin):
    limits = JointLimits.of(iiwa_kin, margin=1e-3)
    lower, upper = iiwa_kin.joint_limits
    assert torch.equal(limits.lower, lower) and torch.equal(limits.upper, upper)
    assert bool(limits.within(torch.zeros(5, 7)))
    assert float(limits((upper + 0.1).expand(2, 7))) > 0


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="same shape"):
        JointLimits(torch.zeros(2), torch.ones(3))
    with pytest.raises(ValueError, match="lower must be <= upper"):
        JointLimits(torch.ones(2), torch.zeros(2))
    with pytest.raises(ValueError, match="margin must be at most half"):
        JointLimits(torch.zeros(2), torch.ones(2), margin=0.6)
    with pytest.raises(ValueError, match="weight must be a finite number > 0"):
        JointLimits(torch.zeros(2), torch.ones(2), weight=0.0)
    with pytest.raises(ValueError, match="the limits are for D = 2 DoFs"):
        JointLimits(torch.zeros(2), torch.ones(2))(torch.zeros(4, 3))
    with pytest.raises(TypeError, match="kinematics must have joint_limits"):
        JointLimits.of(object())
