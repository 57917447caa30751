"""Lazy import of MuJoCo, the optional ``sim`` extra."""

from __future__ import annotations


def require_mujoco():
    """The ``mujoco`` module (with ``mujoco.rollout``), or an ImportError saying how to get it."""
    try:
        import mujoco
        import mujoco.rollout  # noqa: F401  (a submodule that ``import mujoco`` skips)
    except ImportError as err:
        raise ImportError("torch_rwpo.sim needs MuJoCo, the optional extra 'sim': "
                          "pip install 'torch-rwpo[sim]'") from err
    return mujoco
