"""The KinematicsLike protocol: what task-space code needs of a robot."""

import pytest
import torch

from torch_rwpo import Kinematics, ProMP
from torch_rwpo.kinematics import KinematicsLike, check_kinematics, condition_on_positions


class Stub:
    """A duck-typed robot with the five members: no Kinematics."""

    n_joints = 2
    dtype = torch.float64

    def position(self, q):
        return torch.zeros(*q.shape[:-1], 3, dtype=self.dtype)

    def inverse(self, position, q0=None):
        raise NotImplementedError

    def clamp(self, q):
        return q


def test_kinematics_and_duck_typed_robots_are_kinematics_like(iiwa_kin):
    assert isinstance(iiwa_kin, KinematicsLike) and check_kinematics(iiwa_kin) is iiwa_kin
    assert isinstance(Kinematics.iiwa14(backend="pk"), KinematicsLike)
    arm = Stub()
    assert isinstance(arm, KinematicsLike) and check_kinematics(arm) is arm


def test_a_robot_without_a_member_is_refused_by_name():
    members = {k: v for k, v in vars(Stub).items() if k != "clamp"}
    no_clamp = type("NoClamp", (), members)()
    assert not isinstance(no_clamp, KinematicsLike)
    with pytest.raises(TypeError, match=r"robot must be a Kinematics .*; NoClamp has no clamp$"):
        check_kinematics(no_clamp, "robot")
    with pytest.raises(TypeError, match=r"kinematics must be a Kinematics .*NoneType has no "
                                        r"n_joints, dtype, position, inverse, clamp"):
        condition_on_positions(ProMP(2, 3, dtype=torch.float64), None, torch.zeros(1, 3))
