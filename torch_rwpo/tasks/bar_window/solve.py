"""The bar through the window (thesis chapter 5): 6D via points, two-stage RWPO, collisions.

A wall stands in the plane ``x = wall.x`` (thickness along x) with a rectangular window at
a random position. A bar (a capsule: a segment of ``length`` along its body y axis, with a
round cross-section of diameter ``thickness``) is carried from a start before the wall to
an end behind it. Carried in its start orientation (the identity: the bar horizontal,
parallel to the wall) it does not fit through the window; rolled about the wall normal (x)
by the angle :func:`feasibility` finds, it does. Four 6D via points say so: the start, a
pose ``approach`` before the wall's mid-plane in front of the window's centre with the bar
turned, the same pose ``approach`` behind it, and the end, with the bar turned back.

Trajectories are 6D, ``(..., T, 6)``: the bar's centre (DoFs 0-2) and the xyz part of its
orientation quaternion (DoFs 3-5, ``w >= 0`` recovered; :mod:`torch_rwpo.objectives.orientation`).

- :func:`two_stage` is the thesis' solution (5.2): RWPO on the position in 3D; keep the
  weight indices that were relevant for each via point and the phase at which the
  optimised mean passes it; a 6D ProMP from the optimised positions and the demonstrated
  orientations; RWPO on the orientation at those phases, with relevances only on the
  orientation weights at the kept indices (the coupling of position and orientation).
  Two additions, each measured to be needed (:class:`TwoStageSettings`): a
  :class:`WindowPassage` objective keeps the path straight between the window's via
  points, and the window via points hold the turned orientation up to the wall.
- :func:`one_stage` is the variant the thesis found to fail: one 6D ProMP and RWPO with
  the 6D pose via points (and the passage) at once.
- :func:`check_bar_trajectories` is a batched geometric collision check of the bar's poses
  along trajectories against the wall (the exact distance of the bar's axis segment to the
  wall's four boxes, by golden-section search on the convex distance), and whether the
  bar's centre crosses the wall plane inside the window. :mod:`torch_rwpo.tasks.bar_window.mujoco`
  checks the same poses in MuJoCo.

Lengths are in metres, angles in radians unless a name says degrees.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import torch

from torch_rwpo._checks import check_int, check_positive
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.objectives.orientation import OrientationViaPoint, PoseViaPoint
from torch_rwpo.promp import ProMP
from torch_rwpo.rotations import (
    _norm,
    geodesic_angle,
    quaternion_from_axis_angle,
    quaternion_from_xyz,
    quaternion_multiply,
    quaternion_to_xyz,
    rotate_vector,
)
from torch_rwpo.rwpo import RWPO, RWPOResult

__all__ = [
    "BAR_AXIS",
    "Wall",
    "Window",
    "Bar",
    "BarWindowTask",
    "Feasibility",
    "feasibility",
    "random_windows",
    "bar_demos",
    "wall_boxes",
    "bar_segment",
    "bar_clearance",
    "densify",
    "BarCheck",
    "check_bar_trajectories",
    "TwoStageSettings",
    "BarWindowOutcome",
    "evaluate_trajectory",
    "kept_indices",
    "WindowPassage",
    "position_objectives",
    "two_stage",
    "one_stage",
]

#: The bar's axis in its body frame: with the identity orientation it lies along world y.
BAR_AXIS = (0.0, 1.0, 0.0)
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


# ---------------------------------------------------------------------- geometry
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


# ---------------------------------------------------------------------- the task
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
        Whether the bar may roll about the wall normal; see :func:`feasibility`.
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


# ---------------------------------------------------------------------- collision check
def wall_boxes(wall: Wall, window: Window, *, dtype: torch.dtype | None = None,
               device=None) -> tuple[torch.Tensor, torch.Tensor]:
    """The wall as 4 axis-aligned boxes around the window: lower and upper corners
    ``(4, 3)`` each (left, right, below, above)."""
    check_window(wall, window)
    x0, x1 = wall.x - wall.thickness / 2, wall.x + wall.thickness / 2
    (ya, yb), (za, zb) = wall.y_range, wall.z_range
    wy0, wy1 = window.y - window.width / 2, window.y + window.width / 2
    wz0, wz1 = window.z - window.height / 2, window.z + window.height / 2
    lo = [[x0, ya, za], [x0, wy1, za], [x0, wy0, za], [x0, wy0, wz1]]
    hi = [[x1, wy0, zb], [x1, yb, zb], [x1, wy1, wz0], [x1, wy1, zb]]
    dtype = dtype or torch.get_default_dtype()
    return (torch.tensor(lo, dtype=dtype, device=device),
            torch.tensor(hi, dtype=dtype, device=device))


def bar_segment(positions: torch.Tensor, quaternions: torch.Tensor,
                bar: Bar) -> tuple[torch.Tensor, torch.Tensor]:
    """The two ends ``(..., 3)`` each of the bar's axis at poses ``(..., 3)``, ``(..., 4)``."""
    axis = positions.new_tensor(BAR_AXIS)
    half = 0.5 * bar.length * rotate_vector(quaternions, axis)
    return positions - half, positions + half


def _point_box_distance(p: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
    """Euclidean distance ``(...)`` of points ``(..., 3)`` to boxes ``[lo, hi]`` (broadcast);
    0 inside."""
    gap = torch.maximum(lo - p, p - hi).clamp_min(0.0)
    return _norm(gap)


def _segment_box_distance(a: torch.Tensor, b: torch.Tensor, lo: torch.Tensor,
                          hi: torch.Tensor, iterations: int) -> torch.Tensor:
    """Distance ``(..., M)`` of segments ``[a, b]`` ``(..., 3)`` to M boxes ``(M, 3)``.

    ``t -> dist(a + t (b - a), box)`` is convex on [0, 1], so golden-section search finds
    its minimum (to ``0.618^iterations`` of the segment); the ends are checked too.
    """
    a, b = a[..., None, :], b[..., None, :]
    d = b - a

    def f(t):
        return _point_box_distance(a + t[..., None] * d, lo, hi)

    shape = torch.broadcast_shapes(a.shape[:-1], lo.shape[:-1])
    t0 = a.new_zeros(shape)
    t1 = a.new_ones(shape)
    for _ in range(iterations):
        c = t1 - _GOLDEN * (t1 - t0)
        e = t0 + _GOLDEN * (t1 - t0)
        left = f(c) <= f(e)  # a minimiser lies in [t0, e]
        t1 = torch.where(left, e, t1)
        t0 = torch.where(left, t0, c)
    best = f(0.5 * (t0 + t1))
    return torch.minimum(best, torch.minimum(f(torch.zeros_like(t0)), f(torch.ones_like(t0))))


def bar_clearance(positions: torch.Tensor, quaternions: torch.Tensor, wall: Wall,
                  window: Window, bar: Bar, *, iterations: int = 40) -> torch.Tensor:
    """Clearance ``(...)`` of the bar at poses ``(..., 3)``, ``(..., 4)`` from the wall.

    The distance of the bar's axis segment to the nearest of the wall's boxes minus the
    bar's radius: positive when free, <= 0 on contact (down to ``-radius`` when the axis
    enters the wall). Batched, branch-free; the quaternions need not be canonical.
    """
    lo, hi = wall_boxes(wall, window, dtype=positions.dtype, device=positions.device)
    a, b = bar_segment(positions, quaternions, bar)
    return _segment_box_distance(a, b, lo, hi, iterations).amin(-1) - bar.radius


def densify(traj: torch.Tensor, substeps: int) -> torch.Tensor:
    """``(..., T, D) -> (..., (T - 1) * substeps + 1, D)``: ``substeps - 1`` linearly
    interpolated steps between each pair (the xyz encoding is interpolated as such)."""
    check_int(substeps, "substeps", minimum=1)
    if substeps == 1:
        return traj
    frac = torch.arange(substeps, dtype=traj.dtype, device=traj.device) / substeps
    a, b = traj[..., :-1, None, :], traj[..., 1:, None, :]  # (..., T-1, 1, D)
    mid = a + frac[:, None] * (b - a)  # (..., T-1, substeps, D)
    return torch.cat([mid.flatten(-3, -2), traj[..., -1:, :]], -2)


@dataclass(frozen=True)
class BarCheck:
    """Collision check of bar trajectories ``(..., T, 6)``; every field is ``(...)``.

    Attributes
    ----------
    clearance : torch.Tensor
        Smallest clearance of the bar from the wall over the trajectory (m; <= 0: contact).
    hit : torch.Tensor
        bool, the bar touches or enters the wall at some checked pose.
    first_hit : torch.Tensor
        Index of the first checked pose in contact (on the densified grid), -1 if none.
    through_window : torch.Tensor
        bool, the bar's centre crosses the wall's mid-plane, and every crossing lies inside
        the window.
    success : torch.Tensor
        bool, ``through_window & ~hit``.
    """

    clearance: torch.Tensor
    hit: torch.Tensor
    first_hit: torch.Tensor
    through_window: torch.Tensor
    success: torch.Tensor


def _crossings(traj: torch.Tensor, wall_x: float):
    """Where the centre crosses ``x = wall_x``: mask ``(..., T-1)`` and the interpolated
    steps ``(..., T-1, D)``."""
    s = traj[..., 0] - wall_x
    cross = (s[..., :-1] < 0) != (s[..., 1:] < 0)
    denom = s[..., :-1] - s[..., 1:]
    frac = torch.where(cross, s[..., :-1] / torch.where(cross, denom, torch.ones_like(denom)),
                       torch.zeros_like(s[..., :-1]))
    at = traj[..., :-1, :] + frac[..., None] * (traj[..., 1:, :] - traj[..., :-1, :])
    return cross, at


def check_bar_trajectories(traj: torch.Tensor, task: BarWindowTask, *, substeps: int = 4,
                           iterations: int = 40) -> BarCheck:
    """Check bar trajectories ``(..., T, 6)`` against the wall, batched.

    Every step and ``substeps - 1`` interpolated poses between steps are checked with
    :func:`bar_clearance` (a discrete check: steps must be short compared to the wall's
    thickness, which the default densification ensures for T ~ 100 on a 1 m path).
    """
    if traj.ndim < 2 or traj.shape[-1] != 6 or traj.shape[-2] < 2:
        raise ValueError(f"traj must have shape (..., T, 6) with T >= 2, got "
                         f"{tuple(traj.shape)}")
    dense = densify(traj, substeps)
    q = quaternion_from_xyz(dense[..., 3:])
    clear = bar_clearance(dense[..., :3], q, task.wall, task.window, task.bar,
                          iterations=iterations)  # (..., T')
    hit_steps = clear <= 0
    hit = hit_steps.any(-1)
    first = torch.where(hit, hit_steps.to(torch.int8).argmax(-1), torch.full_like(
        hit, -1, dtype=torch.long))
    cross, at = _crossings(dense, task.wall.x)
    w = task.window
    inside = (((at[..., 1] - w.y).abs() < w.width / 2)
              & ((at[..., 2] - w.z).abs() < w.height / 2))
    through = cross.any(-1) & (inside | ~cross).all(-1)
    return BarCheck(clearance=clear.amin(-1), hit=hit, first_hit=first,
                    through_window=through, success=through & ~hit)


class WindowPassage:
    """Cost of not passing straight through the window: ``max(d_c, d_zone)``.

    ``d_c`` is the smallest distance of the path to the window's centre (a via point at
    the centre of the wall's mid-plane window, Ewerton et al.'s), ``d_zone`` the largest
    distance, in the wall plane (y, z), of the path from the window's axis while it is in
    the approach zone ``|x - wall.x| <= task.approach`` (0 outside it). Zero exactly when
    the path reaches the window's centre and runs along its axis through the zone.

    Why: the min-distance via points before and after the window (thesis eq. 2.6) leave
    the path between them free. On this task RWR settles on W-shaped paths that touch
    both via points and cross the wall off the window's axis: without this objective the
    optimised means of the example's 20 windows crossed 4.5 cm (mean) and up to 20 cm
    off it, beyond the 3.6 cm the turned bar has on each side, and 9 of 20 failed
    (with it: 1.4 cm, at most 4 cm, none). No min-distance cost can see it.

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
        off = _norm(p[..., 1:] - axis)  # (..., T)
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


# ---------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class BarWindowOutcome:
    """The outcome of :func:`two_stage` or :func:`one_stage` for one task.

    Attributes
    ----------
    status : str
        "success", "collision", "missed window" (the centre does not cross inside the
        window) or "infeasible" (nothing was optimised).
    feasibility : Feasibility
    trajectory : torch.Tensor or None
        ``(T, 6)`` mean trajectory of the optimised 6D ProMP.
    promp : ProMP or None
        The optimised 6D ProMP.
    check : BarCheck or None
        Of the mean trajectory.
    window_error_deg : float
        Rotation angle (degrees) between the mean's orientation where its centre crosses
        the wall's mid-plane and the turned orientation (nan if it never crosses).
    position_errors : torch.Tensor or None
        ``(4,)`` distances (m) of the mean to the via points (at their phases or the
        minimum over the trajectory).
    orientation_errors_deg : torch.Tensor or None
        ``(4,)`` rotation angles (degrees) to the via points' orientations, at the phase
        where the position is closest.
    results : dict of str to RWPOResult
        ``{"position": ..., "orientation": ...}`` or ``{"6d": ...}``.
    phases : tuple of float
        Phases at which the orientation via points were measured (two-stage) or the mean
        passed the via points (one-stage).
    seconds : float
        Wall time of the optimisation.
    """

    status: str
    feasibility: Feasibility
    trajectory: torch.Tensor | None = None
    promp: ProMP | None = None
    check: BarCheck | None = None
    window_error_deg: float = float("nan")
    position_errors: torch.Tensor | None = None
    orientation_errors_deg: torch.Tensor | None = None
    results: dict[str, RWPOResult] = field(default_factory=dict)
    phases: tuple[float, ...] = ()
    seconds: float = 0.0

    @property
    def success(self) -> bool:
        return self.status == "success"


def _closest_phases(traj: torch.Tensor, positions: torch.Tensor) -> list[float]:
    """Phase of the step of ``traj`` ``(T, >=3)`` closest to each position ``(M, 3)``."""
    d = torch.cdist(positions.to(traj.dtype), traj[:, :3])  # (M, T)
    return (d.argmin(-1).to(torch.float64) / (traj.shape[0] - 1)).tolist()


def evaluate_trajectory(traj: torch.Tensor, task: BarWindowTask, *,
                        substeps: int = 4) -> dict:
    """Errors and collision check of one mean trajectory ``(T, 6)``.

    Returns a dict with ``check`` (:class:`BarCheck`), ``window_error_deg``,
    ``position_errors`` ``(4,)`` and ``orientation_errors_deg`` ``(4,)`` (at the step
    closest to each via point's position; start and end at phases 0 and 1), ``phases``
    and ``status``.
    """
    pos, quat = task.via_points(dtype=traj.dtype)
    phases = _closest_phases(traj, pos)
    phases[0], phases[-1] = 0.0, 1.0
    idx = [round(z * (traj.shape[0] - 1)) for z in phases]
    q_traj = quaternion_from_xyz(traj[..., 3:])
    position_errors = torch.linalg.vector_norm(traj[idx, :3] - pos, dim=-1)
    orientation_errors = torch.rad2deg(geodesic_angle(q_traj[idx], quat))
    check = check_bar_trajectories(traj, task, substeps=substeps)
    cross, at = _crossings(traj, task.wall.x)
    if bool(cross.any()):
        first = int(cross.to(torch.int8).argmax())
        q_at = quaternion_from_xyz(at[first, 3:])
        window_error = math.degrees(float(geodesic_angle(q_at, quat[1])))
    else:
        window_error = float("nan")
    status = ("missed window" if not bool(check.through_window)
              else "collision" if bool(check.hit) else "success")
    return {"check": check, "window_error_deg": window_error,
            "position_errors": position_errors, "orientation_errors_deg": orientation_errors,
            "phases": tuple(phases), "status": status}


# ---------------------------------------------------------------------- optimisation
@dataclass(frozen=True)
class TwoStageSettings:
    """Hyperparameters of :func:`two_stage` and :func:`one_stage` (tuned on this task,
    measured in ``examples/bar_through_window.py``).

    Attributes
    ----------
    n_basis : int
        K of the 3D position ProMP and of the one-stage 6D ProMP.
    n_basis_orientation : int
        K of the 6D ProMP of stage 2 (the thesis: 30 and 31 for its T = 400-800). With
        another K than ``n_basis`` the optimised positions are refitted on the new basis
        and the kept indices mapped by phase.
    iterations : (int, int)
        RWPO iterations of stage 1 and stage 2; the one-stage run gets their sum.
    samples : int
        Samples per objective update (200; with the thesis' 120, 1 of the example's 20
        windows failed, 2 with other seeds).
    beta : float
        beta_policy of the position stage (and of the one-stage run), per metre of cost.
        With the thesis' 200 the first updates are nearly greedy (the demonstrations start
        0.1-0.3 m off the window's via points), the variances collapse around the path
        they pick, and 7 of 20 windows failed; 50 converges.
    beta_orientation : float, optional
        beta_policy of stage 2, per radian; ``beta`` when None. 20/rad is 100/m at the
        bar's 0.2 m half-length.
    relevance_samples : int
        Of the PCC relevances (thesis rescaling "threshold").
    n_steps : int
        T of the optimised trajectories.
    length, jerk : float
        beta_1, beta_2 of the length and jerk penalties on the position path (thesis eq.
        4.1); the thesis' 0.1 and 1000 (for its T = 80) pulled the path up to 7 cm off the
        window's via points here. (All of the thesis' settings together, without the two
        additions below: 3 of 20 windows passed.)
    passage : bool
        Add the :class:`WindowPassage` objective to the position stage (and to the
        one-stage run); False gives the thesis' 4 via points alone.
    hold_orientation : bool
        In stage 2 the window via points hold the turned orientation from where the
        optimised path passes them to where it crosses the wall's mid-plane
        (:class:`~torch_rwpo.objectives.orientation.OrientationViaPoint` over a phase interval);
        False measures it at their phases only: RWR then leaves the orientation between
        them free, 8.9 degrees (mean) and up to 23 degrees off at the wall, and 6 of the
        example's 20 windows failed.
    keep_threshold : float
        A basis index k is kept for a via point when its stage-1 relevance on some
        position DoF is at least this.
    orientation_relevance : {"pcc", "indices"}
        Stage-2 relevances on the orientation weights at the kept indices: the
        threshold-rescaled PCC relevances of the orientation objectives, or 1.
    orientation_weight : float
        Metres per radian of the one-stage 6D pose via points (the bar's half-length: both
        errors move its ends alike).
    cov_floor : float
        Of the fitted ProMPs.
    """

    n_basis: int = 15
    n_basis_orientation: int = 15
    iterations: tuple[int, int] = (150, 60)
    samples: int = 200
    beta: float = 50.0
    beta_orientation: float | None = 20.0
    relevance_samples: int = 10_000
    n_steps: int = 100
    length: float = 0.05
    jerk: float = 30.0
    passage: bool = True
    hold_orientation: bool = True
    keep_threshold: float = 0.5
    orientation_relevance: str = "pcc"
    orientation_weight: float = 0.2
    cov_floor: float = 1e-8

    def __post_init__(self):
        check_int(self.n_basis, "n_basis", minimum=2)
        check_int(self.n_basis_orientation, "n_basis_orientation", minimum=2)
        for i in self.iterations:
            check_int(i, "iterations", minimum=1)
        if not 0.0 < self.keep_threshold <= 1.0:
            raise ValueError(f"keep_threshold must lie in (0, 1], got {self.keep_threshold}")
        if self.orientation_relevance not in ("pcc", "indices"):
            raise ValueError(f"orientation_relevance must be 'pcc' or 'indices', got "
                             f"{self.orientation_relevance!r}")


def kept_indices(relevances: torch.Tensor, *, n_dofs: int, threshold: float = 0.5
                 ) -> torch.Tensor:
    """Basis indices relevant for each objective: ``(O, D*K)`` -> bool ``(O, K)``.

    Index k is kept for objective o when ``relevances[o, d*K + k] >= threshold`` for some
    DoF d (DoF-major weights).
    """
    o, n = relevances.shape
    if n % n_dofs:
        raise ValueError(f"relevances (O, D*K) = {tuple(relevances.shape)} is not a multiple "
                         f"of n_dofs = {n_dofs}")
    return (relevances.reshape(o, n_dofs, n // n_dofs) >= threshold).any(1)


def _crossing_phase(traj: torch.Tensor, wall_x: float) -> float | None:
    """Phase at which the centre of ``traj`` ``(T, >=1)`` first crosses ``x = wall_x``."""
    s = traj[:, 0] - wall_x
    cross = ((s[:-1] < 0) != (s[1:] < 0)).nonzero()
    if not len(cross):
        return None
    i = int(cross[0])
    frac = float(s[i] / (s[i] - s[i + 1]))
    return (i + frac) / (traj.shape[0] - 1)


def _resample_indices(keep: torch.Tensor, n_basis: int) -> torch.Tensor:
    """Kept indices ``(O, K1)`` on another basis of K2 centres, by the nearest phase."""
    k1 = keep.shape[-1]
    if k1 == n_basis:
        return keep
    src = torch.linspace(0, 1, k1, dtype=torch.float64)
    dst = torch.linspace(0, 1, n_basis, dtype=torch.float64)
    nearest = (dst[:, None] - src).abs().argmin(-1)
    return keep[:, nearest]


def _infeasible(task: BarWindowTask) -> BarWindowOutcome | None:
    f = task.feasibility()
    return None if f.feasible else BarWindowOutcome(status="infeasible", feasibility=f)


def _outcome(task, promp6, settings, results, seconds, phases=None) -> BarWindowOutcome:
    traj = promp6.mean_trajectory(2 * settings.n_steps)
    ev = evaluate_trajectory(traj, task)
    return BarWindowOutcome(status=ev["status"], feasibility=task.feasibility(),
                            trajectory=traj, promp=promp6, check=ev["check"],
                            window_error_deg=ev["window_error_deg"],
                            position_errors=ev["position_errors"],
                            orientation_errors_deg=ev["orientation_errors_deg"],
                            results=results, phases=tuple(phases or ev["phases"]),
                            seconds=seconds)


def _check_demos(demos) -> list[torch.Tensor]:
    demos = list(demos)
    for i, d in enumerate(demos):
        if not isinstance(d, torch.Tensor) or d.ndim != 2 or d.shape[-1] != 6:
            shape = tuple(d.shape) if isinstance(d, torch.Tensor) else type(d).__name__
            raise ValueError(f"demos[{i}] must be a (T_i, 6) tensor (position, quaternion "
                             f"xyz), got {shape}")
    return demos


def two_stage(task: BarWindowTask, demos: Sequence[torch.Tensor], *,
              settings: TwoStageSettings | None = None,
              generator: torch.Generator | None = None) -> BarWindowOutcome:
    """The thesis' two-stage solution (5.2): position in 3D, then orientation in 6D.

    1. A 3D ProMP on the demonstrations' positions; RWPO (PCC, threshold rescaling,
       length and jerk penalties) towards the 4 via points' positions, and the
       :class:`WindowPassage` (``settings.passage``). For each via point keep the basis
       indices whose relevance reached ``keep_threshold`` (:func:`kept_indices`) and the
       phase at which the optimised mean passes closest.
    2. A 6D ProMP: its position block fitted to trajectories sampled from the optimised 3D
       ProMP (its mean to the optimised mean), its orientation block to the
       demonstrations' orientations, independent of each other. RWPO towards the 4 via
       points' orientations (:class:`~torch_rwpo.objectives.orientation.OrientationViaPoint` at the
       kept phases; the window ones held up to the wall, ``settings.hold_orientation``)
       with a given relevance tensor: 0 on every position weight (the optimised positions
       stay), and on the orientation weights the PCC relevance (or 1) at the kept indices
       only, 0 elsewhere: the kept indices couple position and orientation.

    An infeasible task (:func:`feasibility`) returns status "infeasible" at once.

    Parameters
    ----------
    task : BarWindowTask
    demos : sequence of torch.Tensor
        ``(T_i, 6)`` demonstrations (:func:`bar_demos`).
    settings : TwoStageSettings, optional
    generator : torch.Generator, optional
    """
    s = settings or TwoStageSettings()
    bad = _infeasible(task)
    if bad is not None:
        return bad
    demos = _check_demos(demos)
    tic = time.perf_counter()
    dtype = demos[0].dtype
    pos, quat = task.via_points(dtype=dtype)
    # ---- stage 1: the position in 3D
    promp3 = ProMP(3, s.n_basis, cov_floor=s.cov_floor, dtype=dtype).fit(
        [d[:, :3] for d in demos])
    objectives = position_objectives(task, passage=s.passage, dtype=dtype)
    opt = RWPO(promp3, objectives, samples=s.samples, beta=s.beta, n_steps=s.n_steps,
               relevance_samples=s.relevance_samples,
               penalties=Penalties(length=s.length, jerk=s.jerk, map=_position),
               generator=generator)
    first = opt.run(s.iterations[0])
    rows = [i for i, o in enumerate(objectives) if isinstance(o, ViaPoint)]  # the 4 via points
    keep = kept_indices(first.relevances[rows], n_dofs=3, threshold=s.keep_threshold)
    mean3 = first.promp.mean_trajectory(2 * s.n_steps)
    phases = _closest_phases(mean3, pos)
    phases[0], phases[-1] = 0.0, 1.0
    # ---- the 6D ProMP: optimised positions, demonstrated orientations
    k2 = s.n_basis_orientation
    samples3 = first.promp.sample(max(len(demos), 10), s.n_steps, generator=generator)
    block_p = ProMP(3, k2, cov_floor=s.cov_floor, dtype=dtype).fit(samples3)
    mean_p = block_p.demo_weights(mean3[None])[0]
    block_q = ProMP(3, k2, cov_floor=s.cov_floor, dtype=dtype).fit([d[:, 3:] for d in demos])
    promp6 = ProMP(6, k2, cov_floor=s.cov_floor, dtype=dtype).with_distribution(
        torch.cat([mean_p, block_q.mean]), torch.block_diag(block_p.cov, block_q.cov))
    # ---- stage 2: the orientation at the kept phases and indices
    crossing = _crossing_phase(mean3, task.wall.x)
    held = list(phases)
    if s.hold_orientation and crossing is not None and phases[1] < crossing < phases[2]:
        # the window via points hold the turned orientation up to the wall's mid-plane
        held[1], held[2] = (phases[1], crossing), (crossing, phases[2])
    objectives = [OrientationViaPoint(q, phase=z, name=f"{name} (orientation)")
                  for q, z, name in zip(quat, held, task.names, strict=True)]
    keep2 = _resample_indices(keep, k2)
    mask = torch.zeros(len(objectives), 6, k2, dtype=dtype)
    mask[:, 3:] = keep2[:, None, :].to(dtype)
    mask = mask.flatten(1)
    if s.orientation_relevance == "pcc":
        probe = RWPO(promp6, objectives, n_steps=s.n_steps,
                     relevance_samples=s.relevance_samples, generator=generator)
        var = torch.diagonal(promp6.cov, dim1=-2, dim2=-1)
        mask = mask * probe.compute_relevances(promp6.mean, var)
    opt = RWPO(promp6, objectives, samples=s.samples,
               beta=s.beta if s.beta_orientation is None else s.beta_orientation,
               n_steps=s.n_steps, relevance=mask, generator=generator)
    second = opt.run(s.iterations[1])
    return _outcome(task, second.promp, s, {"position": first, "orientation": second},
                    time.perf_counter() - tic, phases)


def one_stage(task: BarWindowTask, demos: Sequence[torch.Tensor], *,
              settings: TwoStageSettings | None = None,
              generator: torch.Generator | None = None) -> BarWindowOutcome:
    """The one-stage 6D variant (thesis 5.2, Fig. 5.2): one 6D ProMP (``n_basis``) and
    RWPO with PCC relevances towards 4 :class:`~torch_rwpo.objectives.orientation.PoseViaPoint`
    (``orientation_weight`` m/rad; start and end at phases 0 and 1, the window ones the
    minimum over the trajectory) and the :class:`WindowPassage` (``settings.passage``) at
    once, for the sum of both stages' iterations, with the same length and jerk penalties
    on the position path. An infeasible task returns status "infeasible" at once."""
    s = settings or TwoStageSettings()
    bad = _infeasible(task)
    if bad is not None:
        return bad
    demos = _check_demos(demos)
    tic = time.perf_counter()
    dtype = demos[0].dtype
    pos, quat = task.via_points(dtype=dtype)
    promp6 = ProMP(6, s.n_basis, cov_floor=s.cov_floor, dtype=dtype).fit(demos)
    objectives = [PoseViaPoint(p, q, phase=z, orientation_weight=s.orientation_weight,
                               name=name)
                  for p, q, z, name in zip(pos, quat, task.phases, task.names, strict=True)]
    if s.passage:
        objectives.insert(2, WindowPassage(task))
    opt = RWPO(promp6, objectives, samples=s.samples, beta=s.beta, n_steps=s.n_steps,
               relevance_samples=s.relevance_samples,
               penalties=Penalties(length=s.length, jerk=s.jerk, map=_position),
               generator=generator)
    result = opt.run(sum(s.iterations))
    return _outcome(task, result.promp, s, {"6d": result}, time.perf_counter() - tic)


def _position(traj: torch.Tensor) -> torch.Tensor:
    """The position DoFs ``(..., T, 3)`` of 3D or 6D trajectories (a view)."""
    return traj[..., :3]

