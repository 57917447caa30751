"""A batched geometric collision check of the bar's poses against the wall.

The wall is a :class:`~torch_rwpo.collision.scene.Scene` of four boxes around the window
(:func:`wall_scene`), the bar a capsule: the signed distances are those of the collision
layer (:meth:`Scene.distances <torch_rwpo.collision.scene.Scene.distances>`, closed form
for capsule-box), the same the robot's links have to a scene. What is the bar's own: it is
a held object, not a robot link, so its capsule is posed by the trajectory itself (its
centre and orientation, :func:`bar_segment`) rather than by forward kinematics, and the
check asks whether its centre crosses the wall plane inside the window
(:func:`check_bar_trajectories`). :mod:`torch_rwpo.tasks.bar_window.mujoco` checks the same
poses in MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torch_rwpo.collision.objective import densify
from torch_rwpo.collision.scene import Obstacle, Scene
from torch_rwpo.rotations import quaternion_from_xyz, rotate_vector
from torch_rwpo.tasks.bar_window.geometry import BAR_AXIS, Bar, Wall, Window, check_window
from torch_rwpo.tasks.bar_window.task import BarWindowTask

__all__ = ["WALL_NAMES", "wall_boxes", "wall_scene", "bar_segment", "bar_clearance",
           "densify", "BarCheck", "crossings", "check_bar_trajectories"]

#: The names of the wall's boxes, in the order of :func:`wall_boxes`.
WALL_NAMES = ("wall_left", "wall_right", "wall_below", "wall_above")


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


def wall_scene(wall: Wall, window: Window, *, dtype: torch.dtype | None = None,
               device=None) -> Scene:
    """The wall as a :class:`~torch_rwpo.collision.scene.Scene` of the 4 boxes of
    :func:`wall_boxes`, named :data:`WALL_NAMES`."""
    lo, hi = wall_boxes(wall, window, dtype=torch.float64)
    boxes = [Obstacle(name, "box", tuple(((a + b) / 2).tolist()), size=tuple(((b - a) / 2)
                                                                           .tolist()))
             for name, a, b in zip(WALL_NAMES, lo, hi, strict=True)]
    return Scene(boxes, dtype=dtype or torch.get_default_dtype(), device=device)


def bar_segment(positions: torch.Tensor, quaternions: torch.Tensor,
                bar: Bar) -> tuple[torch.Tensor, torch.Tensor]:
    """The two ends ``(..., 3)`` each of the bar's axis at poses ``(..., 3)``, ``(..., 4)``."""
    axis = positions.new_tensor(BAR_AXIS)
    half = 0.5 * bar.length * rotate_vector(quaternions, axis)
    return positions - half, positions + half


def bar_clearance(positions: torch.Tensor, quaternions: torch.Tensor, wall: Wall,
                  window: Window, bar: Bar) -> torch.Tensor:
    """Clearance ``(...)`` of the bar at poses ``(..., 3)``, ``(..., 4)`` from the wall.

    The smallest signed distance of the bar's capsule to the wall's boxes
    (:func:`wall_scene`, :func:`torch_rwpo.collision.distances.capsule_box`): the exact
    distance when free, <= 0 on contact; with the axis inside the wall, minus the depth of
    its deepest point in a box and the radius. Batched, branch-free, differentiable; the
    quaternions need not be canonical.
    """
    scene = wall_scene(wall, window, dtype=positions.dtype, device=positions.device)
    a, b = bar_segment(positions, quaternions, bar)
    radius = positions.new_full((1,), bar.radius)
    return scene.distances(a[..., None, :], b[..., None, :], radius).amin((-2, -1))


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


def crossings(traj: torch.Tensor, wall_x: float):
    """Where the centre crosses ``x = wall_x``: mask ``(..., T-1)`` and the interpolated
    steps ``(..., T-1, D)``."""
    s = traj[..., 0] - wall_x
    cross = (s[..., :-1] < 0) != (s[..., 1:] < 0)
    denom = s[..., :-1] - s[..., 1:]
    frac = torch.where(cross, s[..., :-1] / torch.where(cross, denom, torch.ones_like(denom)),
                       torch.zeros_like(s[..., :-1]))
    at = traj[..., :-1, :] + frac[..., None] * (traj[..., 1:, :] - traj[..., :-1, :])
    return cross, at


def check_bar_trajectories(traj: torch.Tensor, task: BarWindowTask, *,
                           substeps: int = 4) -> BarCheck:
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
    clear = bar_clearance(dense[..., :3], q, task.wall, task.window, task.bar)  # (..., T')
    hit_steps = clear <= 0
    hit = hit_steps.any(-1)
    first = torch.where(hit, hit_steps.to(torch.int8).argmax(-1), torch.full_like(
        hit, -1, dtype=torch.long))
    cross, at = crossings(dense, task.wall.x)
    w = task.window
    inside = (((at[..., 1] - w.y).abs() < w.width / 2)
              & ((at[..., 2] - w.z).abs() < w.height / 2))
    through = cross.any(-1) & (inside | ~cross).all(-1)
    return BarCheck(clearance=clear.amin(-1), hit=hit, first_hit=first,
                    through_window=through, success=through & ~hit)
