"""Collision avoidance of the whole arm.

- :mod:`~torch_rwpo.collision.distances`: signed distances between the robot's capsules
  and scene primitives, batched and differentiable.
- :mod:`~torch_rwpo.collision.model`: :class:`~torch_rwpo.collision.model.RobotCollision`,
  the robot's collision capsules from its own file, and its self-collision pairs.
- :mod:`~torch_rwpo.collision.scene`: :class:`~torch_rwpo.collision.scene.Scene`, the
  obstacles, from Python or a MuJoCo scene file.
- :mod:`~torch_rwpo.collision.sweep`: the clearance cost's broad phase, bounds swept over
  each trajectory's steps, which keeps only the pairs whose exact distance can add to the
  cost.
- :mod:`~torch_rwpo.collision.objective`: :class:`~torch_rwpo.collision.objective.Clearance`,
  the clearance cost over the whole path, and its report.
"""

from torch_rwpo.collision.model import RobotCollision
from torch_rwpo.collision.objective import Clearance, ClearanceReport
from torch_rwpo.collision.scene import Obstacle, Scene

__all__ = ["Clearance", "ClearanceReport", "Obstacle", "RobotCollision", "Scene"]
