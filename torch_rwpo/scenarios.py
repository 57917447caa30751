"""The thesis' Cartesian (3D) experiments as reusable scenarios (thesis 2.2, 3.1).

A scenario is a set of synthetic demonstrations on a ~1 m scale and via points on or
away from them; the examples, tests and benchmarks share them.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_int
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.promp import ProMP

__all__ = ["Scenario", "cartesian_scenario"]

# A path above a table: start, rise, cross, lower to the end (metres).
_PATH = torch.tensor([[0.0, 0.0, 1.0], [0.3, 0.3, 1.4], [0.65, 0.15, 1.5], [1.0, -0.2, 1.1]])
# Offsets that move via points away from the demonstrations ("far", thesis 3.1.1): the
# second via point is the hardest.
_FAR = torch.tensor([[0.0, 0.1, 0.05], [0.0, 0.2, -0.15], [0.05, -0.1, -0.1],
                     [0.0, -0.08, 0.1], [0.0, 0.1, 0.05]])


def _along(path: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Points at arc-length fractions ``s`` (M,) of a polyline ``(P, 3)``."""
    seg = torch.linalg.vector_norm(torch.diff(path, dim=0), dim=-1)
    cum = torch.cat([seg.new_zeros(1), seg.cumsum(0)]) / seg.sum()
    i = torch.searchsorted(cum, s.clamp(0, 1), right=True).clamp(1, len(path) - 1) - 1
    frac = ((s - cum[i]) / (cum[i + 1] - cum[i]))[:, None]
    return path[i] + frac * (path[i + 1] - path[i])


@dataclass(frozen=True)
class Scenario:
    """Demonstrations ``(T_i, D)`` and via points ``(M, D)`` of one experiment."""

    name: str
    demos: list[torch.Tensor]
    via_points: torch.Tensor

    @property
    def n_dofs(self) -> int:
        return self.via_points.shape[-1]

    def promp(self, n_basis: int | None = None, *, dtype: torch.dtype | None = None) -> ProMP:
        """A ProMP fitted to the demonstrations; ``K = D * M`` by default (thesis 3.2.1)."""
        k = n_basis or self.n_dofs * self.via_points.shape[0]
        return ProMP(self.n_dofs, k, dtype=dtype).fit(self.demos)

    def objectives(self, *, dtype: torch.dtype | None = None) -> list[ViaPoint]:
        """One :class:`~torch_rwpo.objectives.ViaPoint` (minimum distance) per via point."""
        dtype = dtype or torch.get_default_dtype()
        return [ViaPoint(v.to(dtype), name=f"via point {i + 1}")
                for i, v in enumerate(self.via_points)]


def cartesian_scenario(n_via_points: int = 3, *, far: bool = False, n_demos: int = 10,
                       noise: float = 0.05, seed: int = 0) -> Scenario:
    """3D demonstrations along a path above a table and ``M`` via points on it.

    The via points are spread evenly along the nominal path, start and end included;
    with ``far=True`` they are moved off the demonstrations by 0.1-0.25 m (thesis 3.1.1).

    Parameters
    ----------
    n_via_points : int
        M, 2 to 5.
    far : bool
        Move the via points away from the demonstrations.
    n_demos, noise, seed
        Number of demonstrations, std of their waypoint noise (m), and the seed.
    """
    check_int(n_via_points, "n_via_points", minimum=2)
    if n_via_points > len(_FAR):
        raise ValueError(f"n_via_points must be <= {len(_FAR)}, got {n_via_points}")
    g = torch.Generator().manual_seed(seed)
    demos = synthetic_demos(_PATH, n=n_demos, noise=noise, generator=g)
    via = _along(_PATH, torch.linspace(0, 1, n_via_points))
    if far:
        via = via + _FAR[:n_via_points]
    kind = "far" if far else "near"
    return Scenario(name=f"3D, {n_via_points} via points ({kind})", demos=demos, via_points=via)
