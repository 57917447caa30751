"""Lazy import of MuJoCo, the optional ``sim`` extra: the MuJoCo check (:mod:`torch_rwpo.sim`)
and MJCF robot descriptions (:mod:`torch_rwpo.kinematics.mjcf`) need it."""

from __future__ import annotations


def require_mujoco(purpose: str = "torch_rwpo.sim"):
    """The ``mujoco`` module (with ``mujoco.rollout``), or an ImportError saying how to get it.

    ``purpose`` names what needs it in the message ("torch_rwpo.sim", "reading MJCF").
    """
    try:
        import mujoco
        import mujoco.rollout  # noqa: F401  (a submodule that ``import mujoco`` skips)
    except ImportError as err:
        raise ImportError(f"{purpose} needs MuJoCo, the optional extra 'sim': "
                          f"pip install 'torch-rwpo[sim]'") from err
    return mujoco
