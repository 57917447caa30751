"""The bar through the window (thesis chapter 5): 6D via points, two-stage RWPO, collisions.

A wall stands in the plane ``x = wall.x`` (thickness along x) with a rectangular window at
a random position. A bar (a capsule: a segment of ``length`` along its body y axis, with a
round cross-section of diameter ``thickness``) is carried from a start before the wall to
an end behind it. Carried in its start orientation (the identity: the bar horizontal,
parallel to the wall) it does not fit through the window; rolled about the wall normal (x)
by the angle :func:`~torch_rwpo.tasks.bar_window.geometry.feasibility` finds, it does.
Four 6D via points say so: the start, a pose ``approach`` before the wall's mid-plane in
front of the window's centre with the bar turned, the same pose ``approach`` behind it,
and the end, with the bar turned back.

Trajectories are 6D, ``(..., T, 6)``: the bar's centre (DoFs 0-2) and the xyz part of its
orientation quaternion (DoFs 3-5, ``w >= 0`` recovered; :mod:`torch_rwpo.rotations`).

- :mod:`~torch_rwpo.tasks.bar_window.geometry`: the wall, the window, the bar, feasibility;
- :mod:`~torch_rwpo.tasks.bar_window.task`: task instances and demonstrations;
- :mod:`~torch_rwpo.tasks.bar_window.collision`: the batched collision check (the wall a
  :class:`~torch_rwpo.collision.scene.Scene`, the bar a held capsule);
- :mod:`~torch_rwpo.tasks.bar_window.objectives`: the window passage objective;
- :mod:`~torch_rwpo.tasks.bar_window.evaluation`: errors and checks of a result;
- :mod:`~torch_rwpo.tasks.bar_window.solve`: the two-stage and one-stage solutions;
- :mod:`~torch_rwpo.tasks.bar_window.mujoco`: the collision check in MuJoCo (the
  optional extra ``sim``).

Lengths are in metres, angles in radians unless a name says degrees.
"""

from torch_rwpo.tasks.bar_window.collision import (
    WALL_NAMES,
    BarCheck,
    bar_clearance,
    bar_segment,
    check_bar_trajectories,
    densify,
    wall_boxes,
    wall_scene,
)
from torch_rwpo.tasks.bar_window.evaluation import BarWindowOutcome, evaluate_trajectory
from torch_rwpo.tasks.bar_window.geometry import (
    BAR_AXIS,
    Bar,
    Feasibility,
    Wall,
    Window,
    feasibility,
)
from torch_rwpo.tasks.bar_window.objectives import WindowPassage, position_objectives
from torch_rwpo.tasks.bar_window.solve import TwoStageSettings, kept_indices, one_stage, two_stage
from torch_rwpo.tasks.bar_window.task import BarWindowTask, bar_demos, random_windows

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
    "WALL_NAMES",
    "wall_boxes",
    "wall_scene",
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
