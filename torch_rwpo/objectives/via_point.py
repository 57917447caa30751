"""Via points (thesis eq. 2.6), and the objective protocol of RWPO.

The objective protocol
----------------------
An objective is any callable ``objective(traj) -> cost`` that maps trajectories
``(..., T, D)`` to one finite cost per trajectory ``(...)``, lower is better: e.g. a
distance to a via point, or an obstacle clearance penalty. Give it a ``name`` attribute to
have it named in histories and error messages. :class:`ViaPoint` is the built-in one.

Objectives and penalties run on every RWPO step, so they check shapes and dtypes (free)
but not values (a device synchronisation): NaN/Inf trajectories give NaN/Inf costs, which
:class:`~torch_rwpo.rwpo.RWPO` reports once per iteration, naming the objective.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch

from torch_rwpo._checks import (
    as_tensor,
    broadcast_shapes,
    check_callable,
    check_finite,
    check_phase_value,
    check_trajectory,
)
from torch_rwpo.numerics import squared_norm

__all__ = ["ViaPoint", "at_phase", "check_objectives"]

TrajectoryMap = Callable[[torch.Tensor], torch.Tensor]


def at_phase(traj: torch.Tensor, z: float) -> torch.Tensor:
    """Linear interpolation of trajectories at phase ``z``: ``(..., T, D) -> (..., D)``.

    ``traj`` needs T >= 2 steps (phases ``t / (T - 1)``) and ``z`` must lie in [0, 1].
    """
    check_trajectory(traj, "traj", min_steps=2)
    z = check_phase_value(z, "z")
    n_steps = traj.shape[-2]
    s = z * (n_steps - 1)
    i = min(int(s), n_steps - 2)
    frac = s - i
    return (1.0 - frac) * traj[..., i, :] + frac * traj[..., i + 1, :]


class ViaPoint:
    """Distance of each trajectory to a via point ``target``.

    With a ``phase``, the distance is measured at that phase (linear interpolation between
    the two nearest steps); without, it is the minimum distance over the whole trajectory
    (thesis eq. 2.6). ``map`` turns the trajectory into the target's space first, e.g.
    ``Kinematics.position`` for a 3D via point of a joint-space trajectory. With a phase, only
    the interpolated configuration is mapped.

    Differentiable with respect to the trajectory (and the target): the distance at a
    phase is smooth except where it is 0, the minimum distance except where two steps tie
    for the minimum (almost everywhere, as for any minimum); an exact hit has the
    gradient 0, never NaN.

    Parameters
    ----------
    target : torch.Tensor
        ``(*batch, P)`` via point (one per batched task, or ``(P,)`` shared), P >= 1,
        finite, floating (a list of numbers becomes the default dtype).
    phase : float, optional
        Phase in [0, 1] at which the trajectory should pass through the target.
    map : callable, optional
        ``(..., T, D) -> (..., T, P)``; identity by default.
    name : str, optional
        Shown in histories and errors.
    unit : str, optional
        The unit of the target's space, for what is printed (:mod:`torch_rwpo.units`):
        ``"m"`` for positions, ``"rad"`` for joint angles. By default the ``unit``
        attribute of ``map`` (``"m"`` for :meth:`Kinematics.position
        <torch_rwpo.kinematics.Kinematics.position>`), else None: distances are printed
        as bare numbers.

    Examples
    --------
    >>> import torch
    >>> vp = ViaPoint(torch.tensor([1.0, 0.0]), phase=1.0)
    >>> traj = torch.stack([torch.linspace(0, 1, 5), torch.zeros(5)], -1)  # (T=5, D=2)
    >>> float(vp(traj))
    0.0
    """

    def __init__(self, target, *, phase: float | None = None, map: TrajectoryMap | None = None,
                 name: str | None = None, unit: str | None = None):
        if not isinstance(target, torch.Tensor):
            target = as_tensor(target, "target", dtype=torch.get_default_dtype(), device=None)
        if target.ndim < 1 or not target.is_floating_point() or target.shape[-1] < 1:
            raise ValueError(f"target must be a floating tensor of shape (*batch, P) with "
                             f"P >= 1, got {target!r}")
        check_finite(target, "target")
        self.target = target
        if phase is not None:
            phase = check_phase_value(phase, "phase")
        self.phase = phase
        if map is not None:
            check_callable(map, "map", "(..., T, D) -> (..., T, P)")
        self.map = map
        if name is None:
            name = (f"via point {[round(v, 3) for v in target.tolist()]}" if target.ndim == 1
                    else f"via point (batch {tuple(target.shape[:-1])})")
        self.name = name
        if unit is None:
            unit = getattr(map, "unit", None)
        if unit is not None and (not isinstance(unit, str) or not unit):
            raise TypeError(f"unit must be a non-empty string such as 'm' or 'rad', or None, "
                            f"got {unit!r}")
        self.unit = unit

    def __repr__(self) -> str:
        return f"ViaPoint(name={self.name!r}, phase={self.phase})"

    def step(self, n_steps: int) -> int | None:
        """The step of a ``n_steps`` trajectory that the phase falls on exactly, or None (no
        phase, or one between two steps). There, the interpolation of :func:`at_phase` is
        that step's value, so the distance can be read off a trajectory mapped whole
        (``distance(mapped_whole[..., step, :])`` equals ``self(traj)``)."""
        if self.phase is None or n_steps < 2:
            return None
        s = self.phase * (n_steps - 1)
        return int(s) if s == int(s) else None

    def mapped(self, traj: torch.Tensor) -> torch.Tensor:
        """The trajectory in the target's space: ``(..., T, P)``, or ``(..., P)`` at the phase."""
        traj = check_trajectory(traj, "traj", min_steps=1 if self.phase is None else 2)
        x = traj if self.phase is None else at_phase(traj, self.phase)
        return x if self.map is None else self.map(x)

    def distance(self, mapped: torch.Tensor) -> torch.Tensor:
        """Distances ``(...)`` of trajectories already passed through :meth:`mapped`."""
        p = self.target.shape[-1]
        at = self.phase is not None
        if not isinstance(mapped, torch.Tensor) or mapped.ndim < (1 if at else 2):
            shape = tuple(mapped.shape) if isinstance(mapped, torch.Tensor) else type(mapped)
            raise ValueError(f"{self.name}: the mapped trajectory must have shape "
                             f"{'(..., P)' if at else '(..., T, P)'}, got {shape}")
        if mapped.shape[-1] != p:
            raise ValueError(f"{self.name}: target has P = {p} coordinates but the trajectory "
                             f"map gives {mapped.shape[-1]} (map output {tuple(mapped.shape)});"
                             f" give a target in the map's output space")
        if self.target.ndim > 1:  # a batched target must broadcast with the trajectories
            batch = mapped.shape[:-1] if self.phase is not None else mapped.shape[:-2]
            try:
                broadcast_shapes(self.target.shape[:-1], batch)
            except RuntimeError as err:
                raise ValueError(f"{self.name}: the target's batch shape "
                                 f"{tuple(self.target.shape[:-1])} does not broadcast with the "
                                 f"trajectories' batch shape {tuple(batch)}") from err
        target = self.target.to(dtype=mapped.dtype, device=mapped.device)
        if self.phase is not None:
            return _sqrt0(squared_norm(mapped - target))
        return _sqrt0(squared_profile(mapped, target).amin(-1))

    def squared_profile(self, mapped: torch.Tensor) -> torch.Tensor:
        """Squared distances ``(..., T)`` of every step of trajectories ``(..., T, P)``
        already passed through :meth:`mapped` (or :attr:`map`) to the target; shapes as in
        :meth:`distance` (unchecked: for loops whose shapes :meth:`distance` checked)."""
        return squared_profile(mapped, self.target.to(dtype=mapped.dtype, device=mapped.device))

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Distances ``(...)`` of trajectories ``(..., T, D)``."""
        return self.distance(self.mapped(traj))


def check_objectives(objectives) -> tuple[list, list[str]]:
    """Objectives (one callable or a sequence) as a non-empty list, and their names.

    A name is the objective's ``name`` attribute, or ``"objective i"``.

    Raises
    ------
    ValueError
        If there is no objective.
    TypeError
        If one is not callable (the message gives its index).
    """
    objectives = list(objectives) if isinstance(objectives, Sequence) else [objectives]
    if not objectives:
        raise ValueError("objectives must hold at least one objective, got an empty list")
    for i, obj in enumerate(objectives):
        if not callable(obj):
            raise TypeError(f"objectives[{i}] must be callable (..., T, D) -> (...), got "
                            f"{type(obj).__name__}")
    names = [getattr(obj, "name", None) or f"objective {i}" for i, obj in enumerate(objectives)]
    return objectives, names


def squared_profile(traj: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """``|traj_t - target|^2`` for every step: ``(..., T, P)`` and ``(..., P)`` -> ``(..., T)``.

    The minimum distance is the square root of its minimum, one per trajectory. Where the
    steps are contiguous (``traj.stride(-2) == 1``: the joint-major trajectories of
    :func:`~torch_rwpo.basis.weights_to_trajectory` and the positions that
    :meth:`~torch_rwpo.kinematics.Kinematics.position` maps them to) it works in the
    coordinate-major layout ``(P, ..., T)``, where the sum over P adds contiguous rows
    instead of strided ones (docs/performance.md).
    """
    if traj.stride(-2) == 1:
        # (P, ..., T) and (P, ..., 1) views, batch dims right-aligned as in (..., T, P)
        n = max(traj.ndim - 2, target.ndim - 1)
        coords = _coordinates_first(traj, n)
        t = _coordinates_first(target[..., None, :], n)
        return squared_norm(coords - t, dim=0)
    return squared_norm(traj - target[..., None, :])


def _coordinates_first(x: torch.Tensor, n_batch: int) -> torch.Tensor:
    """``(*batch, T, P)`` as a ``(P, 1, ..., 1, *batch, T)`` view with ``n_batch`` batch dims."""
    x = x.movedim(-1, 0)
    return x.reshape(x.shape[0], *(1,) * (n_batch + 2 - x.ndim), *x.shape[1:])


def _sqrt0(squared: torch.Tensor) -> torch.Tensor:
    """``sqrt`` of squared distances, with a zero gradient (not NaN) at a distance of 0.

    Exactly ``sqrt`` in value (an exact hit stays 0); where the squared distance is 0 and a
    gradient is wanted, the square root is taken of 1 instead and discarded, so its
    backward never divides by 0 and the hit gets the subgradient 0, the minimum's. Without
    a gradient (RWPO's updates) it is the plain square root, one operation.
    """
    if not squared.requires_grad:
        return squared.sqrt()
    hit = squared <= 0
    return torch.where(hit, 0.0, torch.where(hit, 1.0, squared).sqrt())
