"""Robot kinematics: a serial chain loaded from URDF or MJCF, and task space for joint-space
ProMPs.

- :mod:`~torch_rwpo.kinematics.robot`: :class:`~torch_rwpo.kinematics.robot.Kinematics`,
  batched differentiable forward kinematics, Jacobian and inverse kinematics of a serial
  chain; the built-in iiwa 14.
- :mod:`~torch_rwpo.kinematics.loading`: loading a Kinematics from a URDF or MJCF file.
- :mod:`~torch_rwpo.kinematics.source`: which file a robot comes from, URDF or MJCF.
- :mod:`~torch_rwpo.kinematics.description`: URDF reading and checks, mimic joints.
- :mod:`~torch_rwpo.kinematics.mjcf`: MJCF reading (through MuJoCo) and checks.
- :mod:`~torch_rwpo.kinematics.offsets`: the description's float64 offsets and axes for
  the chain.
- :mod:`~torch_rwpo.kinematics.fused`: the generated forward-kinematics kernels.
- :mod:`~torch_rwpo.kinematics.frames`: the poses of every link (all-link FK, joint-major).
- :mod:`~torch_rwpo.kinematics.ik`: damped least-squares inverse kinematics.
- :mod:`~torch_rwpo.kinematics.protocol`: :class:`~torch_rwpo.kinematics.protocol.KinematicsLike`,
  what task-space code needs of a robot.
- :mod:`~torch_rwpo.kinematics.conditioning`: IK conditioning of joint-space ProMPs on
  end-effector positions.
"""

from torch_rwpo.kinematics.conditioning import condition_on_positions
from torch_rwpo.kinematics.ik import InverseResult
from torch_rwpo.kinematics.protocol import KinematicsLike, check_kinematics
from torch_rwpo.kinematics.robot import IIWA14_HOME, IIWA14_URDF, Kinematics
from torch_rwpo.kinematics.source import RobotSource, description_format

__all__ = ["IIWA14_HOME", "IIWA14_URDF", "InverseResult", "Kinematics", "KinematicsLike",
           "RobotSource", "check_kinematics", "condition_on_positions", "description_format"]
