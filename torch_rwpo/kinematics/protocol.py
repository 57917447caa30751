"""What task-space code needs of a robot: the :class:`KinematicsLike` protocol.

IK conditioning (:mod:`~torch_rwpo.kinematics.conditioning`) and the iiwa task
(:mod:`~torch_rwpo.tasks.iiwa`) take any object with these members;
:class:`~torch_rwpo.kinematics.robot.Kinematics` is the one this library builds.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import torch

from torch_rwpo.kinematics.ik import InverseResult

__all__ = ["KinematicsLike", "check_kinematics"]

_MEMBERS = ("n_joints", "dtype", "position", "inverse", "clamp")


@runtime_checkable
class KinematicsLike(Protocol):
    """A serial robot as task-space code uses it (``isinstance`` checks the members).

    Attributes
    ----------
    n_joints : int
        Number of joints, the last dim of ``q``.
    dtype : torch.dtype
        dtype of the results.
    """

    @property
    def n_joints(self) -> int: ...

    @property
    def dtype(self) -> torch.dtype: ...

    def position(self, q) -> torch.Tensor:
        """End-effector positions ``(..., 3)`` of configurations ``(..., n_joints)``."""

    def inverse(self, position, q0=None) -> InverseResult:
        """Configurations that reach positions ``(*batch, 3)``, started from ``q0``."""

    def clamp(self, q) -> torch.Tensor:
        """Configurations ``(..., n_joints)`` clamped to the joint limits."""


def check_kinematics(kinematics, name: str = "kinematics") -> KinematicsLike:
    """``kinematics`` if it is :class:`KinematicsLike`, else a TypeError naming ``name``."""
    if not isinstance(kinematics, KinematicsLike):
        missing = [m for m in _MEMBERS if not hasattr(kinematics, m)]
        raise TypeError(f"{name} must be a Kinematics (e.g. Kinematics.iiwa14()) or another "
                        f"KinematicsLike with {', '.join(_MEMBERS)}; "
                        f"{type(kinematics).__name__} has no {', '.join(missing)}")
    return kinematics
