"""Lazy import of MuJoCo, the optional ``sim`` extra (:mod:`torch_rwpo._mujoco`)."""

from torch_rwpo._mujoco import require_mujoco

__all__ = ["require_mujoco"]
