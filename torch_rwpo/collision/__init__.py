"""Collision avoidance of the whole arm: signed distances between the robot's primitives
and a scene's (:mod:`~torch_rwpo.collision.distances`)."""
