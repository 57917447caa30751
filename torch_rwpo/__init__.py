"""torch_rwpo: ProMPs and Relevance Weighted Policy Optimization on batched tensors.

Notation (see DESIGN.md): D degrees of freedom, K basis functions per DoF, N = D*K
weights flattened DoF-major (indices ``[d*K, (d+1)*K)`` belong to DoF d), T time steps.
Trajectories are ``(..., T, D)``, weight vectors ``(..., N)``; leading dims are batch
dims, and sampling puts the sample dim first: ``(S, *batch, ...)``. Phases z lie in
[0, 1]; a trajectory of T steps has ``z_t = t / (T - 1)``.
"""

import os as _os
import sys as _sys

# MuJoCo picks its OpenGL backend when it is first imported, and pytorch-kinematics imports
# it together with this package: on Linux without a display, render headless through EGL.
if _sys.platform.startswith("linux") and not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

from torch_rwpo._version import __version__  # noqa: E402
from torch_rwpo.basis import block_basis, gaussian_basis, phase  # noqa: E402
from torch_rwpo.demos import load_demos, synthetic_demos  # noqa: E402
from torch_rwpo.diagnostics import UnreachedWarning  # noqa: E402
from torch_rwpo.guidance import HapticGuidance  # noqa: E402
from torch_rwpo.interrupt import RunInterrupted  # noqa: E402
from torch_rwpo.kinematics import Kinematics  # noqa: E402
from torch_rwpo.objectives import Penalties, ViaPoint  # noqa: E402
from torch_rwpo.promp import ProMP  # noqa: E402
from torch_rwpo.relevance import (  # noqa: E402
    FixedRelevance,
    PCCRelevance,
    Relevance,
    SigmoidRelevance,
    UniformRelevance,
)
from torch_rwpo.results import load_result, save_result  # noqa: E402
from torch_rwpo.rwpo import RWPO, RWPOResult  # noqa: E402
from torch_rwpo.user_simulation import simulate_user  # noqa: E402

__all__ = [
    "RWPO",
    "HapticGuidance",
    "Kinematics",
    "Penalties",
    "ProMP",
    "RWPOResult",
    "RunInterrupted",
    "FixedRelevance",
    "PCCRelevance",
    "Relevance",
    "SigmoidRelevance",
    "UniformRelevance",
    "UnreachedWarning",
    "ViaPoint",
    "block_basis",
    "gaussian_basis",
    "load_demos",
    "load_result",
    "phase",
    "save_result",
    "simulate_user",
    "synthetic_demos",
    "__version__",
]
