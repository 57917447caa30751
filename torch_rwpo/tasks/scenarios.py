"""The thesis' experiments as reusable scenarios (thesis 2.2, 3.1, 4.4).

A scenario is a set of synthetic demonstrations and via points; the examples, tests,
benchmarks and the command line share them. Cartesian scenarios are on a ~1 m scale; the
iiwa scenario (:func:`~torch_rwpo.tasks.iiwa.iiwa_table_scenario`) has 7-DoF joint-space
demonstrations and 3D via points for its end effector.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from torch_rwpo._checks import as_float, check_bool, check_callable, check_int
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.promp import ProMP

__all__ = ["Scenario", "cartesian_scenario", "THESIS_PATH", "along_path"]

#: The thesis' 3D path above a table: start, rise, cross, lower to the end (metres).
THESIS_PATH = torch.tensor([[0.0, 0.0, 1.0], [0.3, 0.3, 1.4], [0.65, 0.15, 1.5], [1.0, -0.2, 1.1]])
# Offsets that move via points away from the demonstrations ("far", thesis 3.1.1): the
# second via point is the hardest.
_FAR = torch.tensor([[0.0, 0.1, 0.05], [0.0, 0.2, -0.15], [0.05, -0.1, -0.1],
                     [0.0, -0.08, 0.1], [0.0, 0.1, 0.05]])


def along_path(path: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Points at arc-length fractions ``s`` (M,) of a polyline ``(P, 3)``."""
    seg = torch.linalg.vector_norm(torch.diff(path, dim=0), dim=-1)
    cum = torch.cat([seg.new_zeros(1), seg.cumsum(0)]) / seg.sum()
    i = torch.searchsorted(cum, s.clamp(0, 1), right=True).clamp(1, len(path) - 1) - 1
    frac = ((s - cum[i]) / (cum[i + 1] - cum[i]))[:, None]
    return path[i] + frac * (path[i + 1] - path[i])


@dataclass(frozen=True)
class Scenario:
    """Demonstrations ``(T_i, D)`` and via points ``(M, P)`` of one experiment.

    ``phases`` gives each via point's phase (None: the minimum distance over the
    trajectory) and ``map`` takes trajectories into the via points' space (None: they are
    in the trajectory's own space). ``names`` names the via points ("via point 1", ... by
    default) and ``unit`` is the unit of their space (:mod:`torch_rwpo.units`; by default
    ``map``'s ``unit``).

    Checked on construction: at least one demonstration, each a ``(T_i, D)`` tensor with
    the same D; ``via_points`` ``(M, P)`` with M >= 1; ``phases`` None or one entry per
    via point; ``map`` callable.
    """

    name: str
    demos: list[torch.Tensor]
    via_points: torch.Tensor
    phases: tuple[float | None, ...] | None = None
    map: Callable[[torch.Tensor], torch.Tensor] | None = None
    names: tuple[str, ...] | None = None
    unit: str | None = None

    def __post_init__(self):
        demos = self.demos
        if isinstance(demos, (str, bytes, torch.Tensor)) or not isinstance(demos, list):
            raise TypeError(f"demos must be a list of (T_i, D) tensors, got "
                            f"{type(demos).__name__}")
        if not demos:
            raise ValueError("demos must hold at least one demonstration, got an empty list")
        for i, d in enumerate(demos):
            if not isinstance(d, torch.Tensor) or d.ndim != 2:
                what = tuple(d.shape) if isinstance(d, torch.Tensor) else type(d).__name__
                raise ValueError(f"demos[{i}] must be a (T_i, D) tensor, got {what}")
            if d.shape[1] != demos[0].shape[1]:
                raise ValueError(f"demos[{i}] has D = {d.shape[1]}, demos[0] has "
                                 f"{demos[0].shape[1]}: every demonstration needs the same DoFs")
        via = as_float(self.via_points, "via_points")
        if via.ndim != 2 or via.shape[0] < 1:
            raise ValueError(f"via_points must have shape (M, P) with M >= 1, got "
                             f"{tuple(via.shape)}")
        object.__setattr__(self, "via_points", via)
        if self.phases is not None and len(self.phases) != via.shape[0]:
            raise ValueError(f"phases must have one entry per via point ({via.shape[0]}), got "
                             f"{len(self.phases)}")
        if self.map is not None:
            check_callable(self.map, "map", "(..., T, D) -> (..., T, P)")
        if self.names is not None:
            names = tuple(self.names)
            if len(names) != via.shape[0] or not all(isinstance(n, str) for n in names):
                raise ValueError(f"names must be one string per via point ({via.shape[0]}), "
                                 f"got {self.names!r}")
            object.__setattr__(self, "names", names)

    @property
    def via_point_names(self) -> tuple[str, ...]:
        """The via points' names: ``names``, or "via point 1", ... ."""
        return self.names or tuple(f"via point {i + 1}" for i in range(len(self.via_points)))

    @property
    def n_dofs(self) -> int:
        return self.demos[0].shape[-1]

    def promp(self, n_basis: int | None = None, *, dtype: torch.dtype | None = None) -> ProMP:
        """A ProMP fitted to the demonstrations; ``K = D * M`` by default (thesis 3.2.1)."""
        k = self.n_dofs * self.via_points.shape[0] if n_basis is None else n_basis
        return ProMP(self.n_dofs, k, dtype=dtype).fit(self.demos)

    def objectives(self, *, dtype: torch.dtype | None = None) -> list[ViaPoint]:
        """One :class:`~torch_rwpo.objectives.via_point.ViaPoint` (minimum distance) per via
        point."""
        dtype = dtype or torch.get_default_dtype()
        phases = self.phases or (None,) * len(self.via_points)
        return [ViaPoint(v.to(dtype), phase=z, map=self.map, name=name, unit=self.unit)
                for v, z, name in zip(self.via_points, phases, self.via_point_names,
                                      strict=True)]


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
    check_bool(far, "far")
    check_int(n_demos, "n_demos", minimum=1)
    check_int(seed, "seed", minimum=0)
    g = torch.Generator().manual_seed(seed)
    demos = synthetic_demos(THESIS_PATH, n=n_demos, noise=noise, generator=g)
    via = along_path(THESIS_PATH, torch.linspace(0, 1, n_via_points))
    if far:
        via = via + _FAR[:n_via_points]
    kind = "far" if far else "near"
    return Scenario(name=f"3D, {n_via_points} via points ({kind})", demos=demos, via_points=via,
                    unit="m")
