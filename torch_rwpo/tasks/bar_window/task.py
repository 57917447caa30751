"""Instances of the task (wall, window, bar, start, end, via points) and their
demonstrations (thesis Fig. 5.1)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import torch

from torch_rwpo._checks import check_int, check_positive
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.rotations import quaternion_from_axis_angle, quaternion_multiply, quaternion_to_xyz
from torch_rwpo.tasks.bar_window.geometry import (
    Bar,
    Feasibility,
    Wall,
    Window,
    check_window,
    feasibility,
)

__all__ = ["BarWindowTask", "random_windows", "bar_demos"]


def _point(value, name: str) -> tuple[float, float, float]:
    p = tuple(float(v) for v in value)
    if len(p) != 3 or not all(math.isfinite(v) for v in p):
        raise ValueError(f"{name} must be 3 finite coordinates, got {value!r}")
    return p


@dataclass(frozen=True)
class BarWindowTask:
    """One instance of the task: wall, window, bar, start and end, via point offsets.

    Parameters
    ----------
    window : Window
        Must lie strictly inside the wall (else ValueError).
    wall : Wall
    bar : Bar
    start, end : 3 floats
        The bar's centre at the start (before the wall, ``x < wall.x``) and at the end
        (behind it); the bar is in its carried orientation (identity) at both.
    approach : float
        Distance of the 2nd and 3rd via points from the wall's mid-plane; must leave the
        turned bar clear of the wall (``> thickness/2 + radius``).
    can_turn : bool
        Whether the bar may roll about the wall normal; see
        :func:`~torch_rwpo.tasks.bar_window.geometry.feasibility`.
    """

    window: Window
    wall: Wall = field(default_factory=Wall)
    bar: Bar = field(default_factory=Bar)
    start: tuple[float, float, float] = (0.0, 0.0, 1.0)
    end: tuple[float, float, float] = (1.0, 0.0, 1.0)
    approach: float = 0.07
    can_turn: bool = True

    def __post_init__(self):
        check_window(self.wall, self.window)
        start, end = _point(self.start, "start"), _point(self.end, "end")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)
        check_positive(self.approach, "approach")
        clear = self.wall.thickness / 2 + self.bar.radius
        if self.approach <= clear:
            raise ValueError(f"approach must exceed wall thickness / 2 + bar radius = "
                             f"{clear:g} m (the turned bar would touch the wall at the via "
                             f"points), got {self.approach:g}")
        if not (start[0] < self.wall.x - clear and end[0] > self.wall.x + clear):
            raise ValueError(f"start must lie before the wall (x < {self.wall.x - clear:g}) "
                             f"and end behind it (x > {self.wall.x + clear:g}), got start x = "
                             f"{start[0]:g}, end x = {end[0]:g}")

    def feasibility(self) -> Feasibility:
        return feasibility(self.window, self.bar, can_turn=self.can_turn)

    @property
    def turned(self) -> torch.Tensor:
        """``(4,)`` the orientation at the window: the roll of :meth:`feasibility` about x."""
        roll = self.feasibility().roll
        return quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64),
                                          roll)

    #: Via point names, in order.
    names = ("start", "before window", "after window", "end")
    #: Via point phases: start and end at the ends, the window ones as the minimum over the
    #: trajectory (thesis eq. 2.6).
    phases = (0.0, None, None, 1.0)

    def via_points(self, *, dtype: torch.dtype | None = None
                   ) -> tuple[torch.Tensor, torch.Tensor]:
        """Positions ``(4, 3)`` and unit quaternions ``(4, 4)`` (``w >= 0``) of the 4 via
        points."""
        dtype = dtype or torch.get_default_dtype()
        w = self.wall
        before = (w.x - self.approach, self.window.y, self.window.z)
        after = (w.x + self.approach, self.window.y, self.window.z)
        pos = torch.tensor([self.start, before, after, self.end], dtype=torch.float64)
        ident = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=torch.float64)
        quat = torch.stack([ident, self.turned, self.turned, ident])
        return pos.to(dtype), quat.to(dtype)


def random_windows(n: int, *, wall: Wall | None = None, width: float = 0.15,
                   height: float = 0.5, y_range: tuple[float, float] = (-0.3, 0.3),
                   z_range: tuple[float, float] = (0.7, 1.3),
                   generator: torch.Generator | None = None) -> list[Window]:
    """``n`` windows with centres uniform in ``y_range x z_range`` (each checked to lie in
    the wall)."""
    check_int(n, "n", minimum=1)
    wall = wall or Wall()
    u = torch.rand(n, 2, dtype=torch.float64, generator=generator)
    ys = y_range[0] + (y_range[1] - y_range[0]) * u[:, 0]
    zs = z_range[0] + (z_range[1] - z_range[0]) * u[:, 1]
    out = []
    for y, z in zip(ys.tolist(), zs.tolist(), strict=True):
        window = Window(y, z, width, height)
        check_window(wall, window)
        out.append(window)
    return out


def bar_demos(*, n: int = 20, wall: Wall | None = None,
              start: Sequence[float] = (0.0, 0.0, 1.0), end: Sequence[float] = (1.0, 0.0, 1.0),
              y_range: tuple[float, float] = (-0.35, 0.35),
              z_range: tuple[float, float] = (0.65, 1.35), approach: float = 0.07,
              max_roll: float = math.radians(110.0), tilt: float = math.radians(4.0),
              noise: float = 0.02, lengths: tuple[int, int] = (90, 110),
              generator: torch.Generator | None = None,
              dtype: torch.dtype | None = None) -> list[torch.Tensor]:
    """6D demonstrations that explore the space of window positions (thesis Fig. 5.1).

    Each demonstration carries the bar from near ``start`` to near ``end`` and crosses the
    wall plane at a random point of ``y_range x z_range``, rolled about x by a random angle
    in ``[0, max_roll]`` there (and slightly tilted, std ``tilt`` about y and z); at the
    ends the bar is near its carried orientation. The waypoints are blended by
    :func:`~torch_rwpo.demos.synthetic_demos` (minimum jerk, std ``noise`` on the
    positions).

    Returns
    -------
    list of torch.Tensor
        ``n`` demonstrations ``(T_i, 6)``: position and quaternion xyz (``w >= 0``).
    """
    check_int(n, "n", minimum=2)
    dtype = dtype or torch.get_default_dtype()
    wall = wall or Wall()
    start, end = _point(start, "start"), _point(end, "end")
    f64 = torch.float64
    x_axis = torch.tensor([1.0, 0.0, 0.0], dtype=f64)
    demos = []
    for _ in range(n):
        u = torch.rand(3, dtype=f64, generator=generator)
        y = y_range[0] + (y_range[1] - y_range[0]) * u[0]
        z = z_range[0] + (z_range[1] - z_range[0]) * u[1]
        pos = torch.tensor([start, [wall.x, y, z], end], dtype=f64)
        pos = pos + noise * torch.randn(pos.shape, dtype=f64, generator=generator)
        ends = 0.5 * tilt * torch.randn(2, dtype=f64, generator=generator)
        rolls = torch.stack([ends[0], max_roll * u[2], ends[1]])
        q = quaternion_from_axis_angle(x_axis.expand(3, 3), rolls)
        tilts = tilt * torch.randn(3, 2, dtype=f64, generator=generator)
        wobble = torch.cat([torch.zeros(3, 1, dtype=f64), tilts], -1)  # about y and z
        angle = torch.linalg.vector_norm(wobble, dim=-1)
        axis = torch.where(angle[:, None] > 0, wobble, x_axis)
        q = quaternion_multiply(quaternion_from_axis_angle(axis, angle), q)
        waypoints = torch.cat([pos, quaternion_to_xyz(q)], -1)
        demos.append(synthetic_demos(waypoints, n=1, lengths=lengths, noise=0.0,
                                     generator=generator, dtype=f64)[0].to(dtype))
    return demos
