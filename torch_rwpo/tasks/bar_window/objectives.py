"""The task's objectives: the window passage, and the via points of the position stage."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from torch_rwpo.numerics import safe_norm
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.tasks.bar_window.task import BarWindowTask

__all__ = ["WindowPassage", "position_objectives"]


class WindowPassage:
    """Cost of not passing straight through the window: ``max(d_c, d_zone)``.

    ``d_c`` is the smallest distance of the path to the window's centre (a via point at
    the centre of the wall's mid-plane window, Ewerton et al.'s), ``d_zone`` the largest
    distance, in the wall plane (y, z), of the path from the window's axis while it is in
    the approach zone ``|x - wall.x| <= task.approach`` (0 outside it). Zero exactly when
    the path reaches the window's centre and runs along its axis through the zone.

    Why: the min-distance via points before and after the window (thesis eq. 2.6) leave
    the path between them free. On this task RWR settles on W-shaped paths that touch
    both via points and cross the wall off the window's axis, farther than the turned bar
    has room on each side (docs/experiments.md has the numbers). No min-distance cost can
    see it.

    Parameters
    ----------
    task : BarWindowTask
    dofs : sequence of 3 ints
        The position DoFs of the trajectory.
    """

    name = "window passage"

    def __init__(self, task: BarWindowTask, *, dofs: Sequence[int] = (0, 1, 2)):
        self.task = task
        self.dofs = tuple(dofs)
        w = task.window
        self.centre = ViaPoint(torch.tensor([task.wall.x, w.y, w.z], dtype=torch.float64),
                               map=self._position,
                               name="window centre")

    def _position(self, traj: torch.Tensor) -> torch.Tensor:
        return traj[..., list(self.dofs)]

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Costs ``(...)`` of trajectories ``(..., T, D)``."""
        p = self._position(traj)
        axis = p.new_tensor([self.task.window.y, self.task.window.z])
        off = safe_norm(p[..., 1:] - axis)  # (..., T)
        zone = (p[..., 0] - self.task.wall.x).abs() <= self.task.approach
        d_zone = torch.where(zone, off, torch.zeros_like(off)).amax(-1)
        return torch.maximum(d_zone, self.centre(traj))


def position_objectives(task: BarWindowTask, *, passage: bool = True,
                        dtype: torch.dtype | None = None) -> list:
    """Stage-1 objectives: a :class:`~torch_rwpo.ViaPoint` per via point (start and end at
    phases 0 and 1, the window ones as the minimum over the trajectory) and, with
    ``passage``, the :class:`WindowPassage` between the window ones (5 objectives)."""
    pos, _ = task.via_points(dtype=dtype)
    objectives = [ViaPoint(p, phase=z, name=name)
                  for p, z, name in zip(pos, task.phases, task.names, strict=True)]
    if passage:
        objectives.insert(2, WindowPassage(task))
    return objectives
