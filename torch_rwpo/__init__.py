"""torch_rwpo: ProMPs and Relevance Weighted Policy Optimization on batched tensors.

Notation (see DESIGN.md): D degrees of freedom, K basis functions per DoF, N = D*K
weights flattened DoF-major (indices ``[d*K, (d+1)*K)`` belong to DoF d), T time steps.
Trajectories are ``(..., T, D)``, weight vectors ``(..., N)``; leading dims are batch
dims, and sampling puts the sample dim first: ``(S, *batch, ...)``. Phases z lie in
[0, 1]; a trajectory of T steps has ``z_t = t / (T - 1)``.

The public names below are imported when first used (PEP 562): ``import torch_rwpo``
imports neither torch nor matplotlib, pytorch-kinematics or MuJoCo, so that the command
line answers ``--help`` at once; ``from torch_rwpo import RWPO`` imports what RWPO needs,
and ``torch_rwpo.Kinematics`` pytorch-kinematics.
"""

# ruff: noqa: F401 - the TYPE_CHECKING imports re-export the public names for type checkers

import importlib as _importlib
import os as _os
import sys as _sys
from typing import TYPE_CHECKING

# MuJoCo picks its OpenGL backend when it is first imported (by torch_rwpo.sim, or by
# pytorch-kinematics with torch_rwpo.kinematics): on Linux without a display, render
# headless through EGL. Every import of either goes through this package first.
if _sys.platform.startswith("linux") and not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

from torch_rwpo._version import __version__  # noqa: E402

if TYPE_CHECKING:  # for type checkers and readers; at run time __getattr__ imports them
    from torch_rwpo.basis import block_basis, gaussian_basis, phase
    from torch_rwpo.conditioning import ConditioningReport, UnreachableViaPointWarning
    from torch_rwpo.demos import load_demos, synthetic_demos
    from torch_rwpo.diagnostics import UnreachedWarning
    from torch_rwpo.guidance import HapticGuidance
    from torch_rwpo.kinematics import Kinematics
    from torch_rwpo.objectives import Penalties, ViaPoint
    from torch_rwpo.promp import ProMP
    from torch_rwpo.relevance import (
        FixedRelevance,
        PCCRelevance,
        Relevance,
        SigmoidRelevance,
        UniformRelevance,
    )
    from torch_rwpo.restarts import run_restarting
    from torch_rwpo.runs.checkpoint import CheckpointWriteError
    from torch_rwpo.runs.interrupt import RunInterrupted
    from torch_rwpo.runs.results import load_result, save_result
    from torch_rwpo.rwpo import RWPO, RWPOResult
    from torch_rwpo.user_simulation import simulate_user

#: Where each public name lives: the module ``__getattr__`` imports on first use.
_PUBLIC = {
    "block_basis": "torch_rwpo.basis",
    "gaussian_basis": "torch_rwpo.basis",
    "phase": "torch_rwpo.basis",
    "ConditioningReport": "torch_rwpo.conditioning",
    "UnreachableViaPointWarning": "torch_rwpo.conditioning",
    "load_demos": "torch_rwpo.demos",
    "synthetic_demos": "torch_rwpo.demos",
    "UnreachedWarning": "torch_rwpo.diagnostics",
    "HapticGuidance": "torch_rwpo.guidance",
    "RunInterrupted": "torch_rwpo.runs.interrupt",
    "CheckpointWriteError": "torch_rwpo.runs.checkpoint",
    "Kinematics": "torch_rwpo.kinematics",
    "Penalties": "torch_rwpo.objectives",
    "ViaPoint": "torch_rwpo.objectives",
    "ProMP": "torch_rwpo.promp",
    "FixedRelevance": "torch_rwpo.relevance",
    "PCCRelevance": "torch_rwpo.relevance",
    "Relevance": "torch_rwpo.relevance",
    "SigmoidRelevance": "torch_rwpo.relevance",
    "UniformRelevance": "torch_rwpo.relevance",
    "run_restarting": "torch_rwpo.restarts",
    "load_result": "torch_rwpo.runs.results",
    "save_result": "torch_rwpo.runs.results",
    "RWPO": "torch_rwpo.rwpo",
    "RWPOResult": "torch_rwpo.rwpo",
    "simulate_user": "torch_rwpo.user_simulation",
}

__all__ = sorted(_PUBLIC) + ["__version__"]


def __getattr__(name: str):
    """Import a public name on first use and keep it in the package's namespace."""
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'torch_rwpo' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
