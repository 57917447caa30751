"""torch_rwpo: ProMPs and Relevance Weighted Policy Optimization on batched tensors.

Notation (see DESIGN.md): D degrees of freedom, K basis functions per DoF, N = D*K
weights flattened DoF-major (indices ``[d*K, (d+1)*K)`` belong to DoF d), T time steps.
Trajectories are ``(..., T, D)``, weight vectors ``(..., N)``; leading dims are batch
dims, and sampling puts the sample dim first: ``(S, *batch, ...)``. Phases z lie in
[0, 1]; a trajectory of T steps has ``z_t = t / (T - 1)``.
"""

from torch_rwpo.basis import block_basis, gaussian_basis, phase
from torch_rwpo.demos import load_demos, synthetic_demos
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.promp import ProMP
from torch_rwpo.relevance import SigmoidRelevance
from torch_rwpo.rwpo import RWPO, RWPOResult

__version__ = "0.1.0"

__all__ = [
    "RWPO",
    "Kinematics",
    "Penalties",
    "ProMP",
    "RWPOResult",
    "SigmoidRelevance",
    "ViaPoint",
    "block_basis",
    "gaussian_basis",
    "load_demos",
    "phase",
    "synthetic_demos",
    "__version__",
]
