"""The geometry of the task: the wall, its window, the bar, and whether the bar fits.

Lengths are in metres, angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from torch_rwpo._checks import check_positive

__all__ = ["BAR_AXIS", "Wall", "Window", "Bar", "check_window", "Feasibility", "feasibility"]

#: The bar's axis in its body frame: with the identity orientation it lies along world y.
BAR_AXIS = (0.0, 1.0, 0.0)


@dataclass(frozen=True)
class Wall:
    """A wall: the slab ``|x - x| <= thickness / 2``, ``y`` in ``y_range``, ``z`` in
    ``z_range``."""

    x: float = 0.5
    thickness: float = 0.04
    y_range: tuple[float, float] = (-0.8, 0.8)
    z_range: tuple[float, float] = (0.2, 1.8)

    def __post_init__(self):
        check_positive(self.thickness, "wall thickness")
        for name, (lo, hi) in (("y_range", self.y_range), ("z_range", self.z_range)):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"wall {name} must be (min, max) with min < max, got "
                                 f"{(lo, hi)}")


@dataclass(frozen=True)
class Window:
    """A rectangular window centred at ``(y, z)``: ``width`` along y, ``height`` along z."""

    y: float
    z: float
    width: float = 0.15
    height: float = 0.5

    def __post_init__(self):
        check_positive(self.width, "window width")
        check_positive(self.height, "window height")
        if not (math.isfinite(self.y) and math.isfinite(self.z)):
            raise ValueError(f"window centre must be finite, got {(self.y, self.z)}")


@dataclass(frozen=True)
class Bar:
    """A bar: a capsule of ``length`` (its axis segment, along :data:`BAR_AXIS`) and round
    cross-section of diameter ``thickness``."""

    length: float = 0.4
    thickness: float = 0.03

    def __post_init__(self):
        check_positive(self.length, "bar length")
        check_positive(self.thickness, "bar thickness")

    @property
    def radius(self) -> float:
        return 0.5 * self.thickness


def check_window(wall: Wall, window: Window) -> None:
    """ValueError unless the window lies strictly inside the wall."""
    y0, y1 = window.y - window.width / 2, window.y + window.width / 2
    z0, z1 = window.z - window.height / 2, window.z + window.height / 2
    if not (wall.y_range[0] < y0 and y1 < wall.y_range[1]
            and wall.z_range[0] < z0 and z1 < wall.z_range[1]):
        raise ValueError(f"window y in [{y0:.3g}, {y1:.3g}], z in [{z0:.3g}, {z1:.3g}] lies "
                         f"(partly) outside the wall y in {wall.y_range}, z in "
                         f"{wall.z_range}: it must lie strictly inside")


@dataclass(frozen=True)
class Feasibility:
    """Whether a bar fits through a window, and how.

    Attributes
    ----------
    feasible : bool
    roll : float
        Rotation (rad) about the wall normal that gives the bar the largest clearance in
        the window; 0 when it cannot turn.
    margin : float
        The clearance (m) on each side of the bar in the window at that roll, if the bar's
        centre passes the window's centre; <= 0 when infeasible.
    reason : str
        "feasible", or why not.
    """

    feasible: bool
    roll: float
    margin: float
    reason: str


def feasibility(window: Window, bar: Bar, *, can_turn: bool = True) -> Feasibility:
    """Can the bar pass the window, in the wall plane, rolled about the wall normal?

    A bar rolled by ``theta`` about x spans ``L |cos theta| + 2r`` along y and
    ``L |sin theta| + 2r`` along z, so it passes a ``w x h`` window where both fit. The roll
    that maximises the smaller side clearance solves ``L (sin theta - cos theta) = h - w``,
    ``theta = pi/4 + asin((h - w) / (sqrt 2 L))`` (clipped to [0, pi/2]). Without turning
    (``can_turn=False``) the bar keeps its carried orientation (along y). A bar that can
    only pass pointing through the window (not a motion of this task) is infeasible.
    Closed form: no search, no loop.
    """
    length, r = bar.length, bar.radius
    room_y, room_z = window.width - 2 * r, window.height - 2 * r
    if can_turn:
        c = (window.height - window.width) / length
        roll = (math.pi / 2 if c >= math.sqrt(2) else 0.0 if c <= -math.sqrt(2)
                else math.pi / 4 + math.asin(c / math.sqrt(2)))
    else:
        roll = 0.0
    margin = 0.5 * min(room_y - length * abs(math.cos(roll)),
                       room_z - length * abs(math.sin(roll)))
    if margin > 0:
        return Feasibility(True, roll, margin, "feasible")
    how = "even rolled by the best angle" if can_turn else "without turning"
    return Feasibility(False, roll, margin,
                       f"infeasible: a bar of length {length:g} m and thickness "
                       f"{bar.thickness:g} m does not fit through a {window.width:g} x "
                       f"{window.height:g} m window {how} (it overlaps by {-margin:.3g} m)")
