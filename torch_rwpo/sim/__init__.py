"""MuJoCo execution check for optimised trajectories (the optional extra ``sim``).

Joint trajectories of a robot (the iiwa by default, or any Kinematics loaded from a URDF
or MJCF file) are tracked by position servos in MuJoCo, in a scene of
``torch_rwpo/robots/scenes/``, and each execution is reported: tracking errors, distances to via
points, contacts with scene objects, limit violations, stability, pass/fail.

>>> import torch
>>> from torch_rwpo.sim import execute
>>> hold = torch.zeros(50, 7)  # (T, 7): the arm upright, for 1 s
>>> report = execute(hold, duration=1.0, scene="empty", via_points=[[0.0, 0.0, 1.306]])
>>> report.passed, report.ee_rms < 1e-4, report.via_distances.round(4).tolist()
(True, True, [0.0])

MuJoCo is imported only when a function here runs; without it they raise an ImportError
that says ``pip install 'torch-rwpo[sim]'``.
"""

from torch_rwpo.sim.execute import DIVERGENCE_FACTOR, execute
from torch_rwpo.sim.model import (
    BANDWIDTH_HZ,
    DAMPING_RATIO,
    PREFIX,
    SCENES_DIR,
    TIMESTEP,
    SimModel,
    load_model,
)
from torch_rwpo.sim.render import render_frames, save_gif, save_png
from torch_rwpo.sim.report import (
    Contact,
    ExecutionReport,
    LimitViolation,
    Thresholds,
    format_reports,
)

__all__ = [
    "BANDWIDTH_HZ",
    "DAMPING_RATIO",
    "DIVERGENCE_FACTOR",
    "PREFIX",
    "SCENES_DIR",
    "TIMESTEP",
    "Contact",
    "ExecutionReport",
    "LimitViolation",
    "SimModel",
    "Thresholds",
    "execute",
    "format_reports",
    "load_model",
    "render_frames",
    "save_gif",
    "save_png",
]
