"""Collision avoidance of the whole arm.

- :mod:`~torch_rwpo.collision.distances`: signed distances between the robot's capsules
  and scene primitives, batched and differentiable.
- :mod:`~torch_rwpo.collision.model`: :class:`~torch_rwpo.collision.model.RobotCollision`,
  the robot's collision capsules from its own file, and its self-collision pairs.
"""

from torch_rwpo.collision.model import RobotCollision

__all__ = ["RobotCollision"]
