"""The bar through the window (thesis chapter 5): 6D via points, two-stage RWPO, collisions.

- :mod:`~torch_rwpo.tasks.bar_window.solve`: the task, its geometry, demonstrations,
  collision check and the two-stage and one-stage solutions;
- :mod:`~torch_rwpo.tasks.bar_window.mujoco`: the same collision check in MuJoCo (the
  optional extra ``sim``).
"""

from torch_rwpo.tasks.bar_window.solve import (
    BAR_AXIS,
    Bar,
    BarCheck,
    BarWindowOutcome,
    BarWindowTask,
    Feasibility,
    TwoStageSettings,
    Wall,
    Window,
    WindowPassage,
    bar_clearance,
    bar_demos,
    bar_segment,
    check_bar_trajectories,
    densify,
    evaluate_trajectory,
    feasibility,
    kept_indices,
    one_stage,
    position_objectives,
    random_windows,
    two_stage,
    wall_boxes,
)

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
