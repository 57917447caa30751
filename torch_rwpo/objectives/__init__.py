"""Objectives of RWPO: costs of trajectories, lower is better.

- :mod:`~torch_rwpo.objectives.via_point`: the objective protocol and
  :class:`~torch_rwpo.objectives.via_point.ViaPoint`;
- :mod:`~torch_rwpo.objectives.penalties`: length and jerk penalties;
- :mod:`~torch_rwpo.objectives.limits`: box (joint) limits as a smooth penalty;
- :mod:`~torch_rwpo.objectives.derivative_limits`: velocity, acceleration and jerk limits
  as a smooth penalty, from the basis' analytic derivatives;
- :mod:`~torch_rwpo.objectives.orientation`: orientation and 6D pose via points.
"""

from torch_rwpo.objectives.derivative_limits import DerivativeLimits
from torch_rwpo.objectives.limits import JointLimits
from torch_rwpo.objectives.orientation import OrientationViaPoint, PoseViaPoint
from torch_rwpo.objectives.penalties import Penalties, trajectory_jerk, trajectory_length
from torch_rwpo.objectives.via_point import TrajectoryMap, ViaPoint, at_phase

__all__ = ["DerivativeLimits", "JointLimits", "OrientationViaPoint", "Penalties",
           "PoseViaPoint", "TrajectoryMap", "ViaPoint", "at_phase", "trajectory_jerk",
           "trajectory_length"]
