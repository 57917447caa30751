"""A machine-readable certificate of an execution check: what was checked, the peaks, what not.

:func:`certificate` turns the :class:`~torch_rwpo.sim.report.ExecutionReport`\\ s of
timed joint trajectories into a dictionary of plain JSON values (no NaN or Infinity: a
limit the robot's description lacks is ``null``); :func:`write_certificate` writes it.
Its layout (``"format": "torch_rwpo.check/1"``) is documented in docs/cli.md.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from torch_rwpo._version import __version__
from torch_rwpo.export import JointTrajectory
from torch_rwpo.sim.model import SimModel
from torch_rwpo.sim.report import PLAN_AGREEMENT, ExecutionReport

__all__ = ["CERTIFICATE_FORMAT", "NOT_CHECKED", "certificate", "write_certificate"]

#: The ``"format"`` entry of a certificate.
CERTIFICATE_FORMAT = "torch_rwpo.check/1"

#: What the check never checks, whatever the robot.
NOT_CHECKED = (
    "acceleration limits: not enforced (URDF and MJCF describe none)",
    "jerk limits: not enforced (URDF and MJCF describe none)",
    "effort limits: the actuators are limited to the description's effort, but their "
    "peaks are not reported",
    "self-collisions: not checked (contacts are between robot links and scene geoms)",
)


def _number(x) -> float | None:
    """A float for JSON, None where it is not finite (a limit the description lacks)."""
    x = float(x)
    return x if np.isfinite(x) else None


def _ratio(peak: float, limit: float) -> float | None:
    return _number(peak / limit) if np.isfinite(limit) and limit > 0 else None


def _joint_limits(report: ExecutionReport, sim: SimModel) -> list[dict]:
    """Per joint: the position and velocity limits, and the peaks planned and executed."""
    out = []
    planned_v = (report.reference_velocity if report.reference_velocity is not None
                 else np.gradient(report.reference, report.time, axis=0))
    for j, name in enumerate(sim.joint_names):
        lower, upper = float(sim.lower[j]), float(sim.upper[j])
        q_plan, q_done = report.reference[:, j], report.joint_path[:, j]
        half = (upper - lower) / 2
        mid = (upper + lower) / 2

        def position_ratio(q, mid=mid, half=half):  # 1 at a limit, > 1 beyond it
            return _ratio(float(np.abs(q - mid).max()), half)

        limit_v = float(sim.velocity_limit[j])
        v_plan = float(np.abs(planned_v[:, j]).max())
        v_done = float(np.abs(report.joint_velocity[:, j]).max())
        out.append({
            "joint": name,
            "position": {"lower": _number(lower), "upper": _number(upper),
                         "planned": [float(q_plan.min()), float(q_plan.max())],
                         "executed": [float(q_done.min()), float(q_done.max())],
                         "planned_ratio": position_ratio(q_plan),
                         "executed_ratio": position_ratio(q_done)},
            "velocity": {"limit": _number(limit_v), "planned_peak": v_plan,
                         "executed_peak": _number(v_done),
                         "planned_ratio": _ratio(v_plan, limit_v),
                         "executed_ratio": _ratio(v_done, limit_v)},
        })
    return out


def _via_points(report: ExecutionReport, phases: Sequence[float | None]) -> list[dict]:
    return [{"name": name, "target": [float(x) for x in target], "phase": phase,
             "planned": _number(plan), "executed": _number(done),
             "difference": _number(done - plan),
             "agree": bool(abs(done - plan) <= PLAN_AGREEMENT)}
            for name, target, phase, plan, done in zip(
                report.via_names, report.via_points, phases, report.via_planned,
                report.via_distances, strict=True)]


def certificate(reports: Sequence[ExecutionReport], trajectory: JointTrajectory, *,
                names: Sequence[str], sim: SimModel, phases: Sequence[float | None] = (),
                sources: dict | None = None) -> dict:
    """The certificate of the execution of ``trajectory``'s S trajectories.

    Parameters
    ----------
    reports : sequence of ExecutionReport
        The S reports of :func:`~torch_rwpo.sim.execute` of ``trajectory``.
    trajectory : JointTrajectory
        What was executed: its time stamps and joints.
    names : sequence of str
        S trajectory names ("mean", "sample 1", ...).
    sim : SimModel
        The model that executed them (:func:`~torch_rwpo.sim.load_model`): its limits.
    phases : sequence of float or None
        Each via point's phase (None: the minimum over the path), in the reports' order.
    sources : dict, optional
        Plain values naming where the trajectories came from (the result file, the
        exported file), copied into ``"source"``.

    Returns
    -------
    dict
        Plain JSON values; the layout of docs/cli.md.
    """
    reports = list(reports)
    if len(reports) != trajectory.n_trajectories or len(names) != len(reports):
        raise ValueError(f"reports and names must have one entry per trajectory "
                         f"({trajectory.n_trajectories}), got {len(reports)} and {len(names)}")
    phases = list(phases) or [None] * len(reports[0].via_names)
    robot = sim.robot
    thresholds = reports[0].thresholds
    n = len(trajectory.time_ns)
    return {
        "format": CERTIFICATE_FORMAT,
        "version": __version__,
        "source": dict(sources or {}),
        "passed": all(r.passed for r in reports),
        "robot": {"format": robot.format, "path": str(robot.path), "end_link": robot.end_link,
                  "root_link": robot.root_link, "joints": list(sim.joint_names)},
        "scene": str(sim.scene),
        "timing": {"duration": trajectory.duration, "samples": n,
                   "rate": (n - 1) / trajectory.duration,
                   "time_ns": [int(trajectory.time_ns[0]), int(trajectory.time_ns[-1])],
                   "simulation_timestep": sim.timestep},
        "thresholds": {"via_distance": thresholds.via_distance, "ee_rms": thresholds.ee_rms,
                       "allow_contacts": thresholds.allow_contacts,
                       "allow_limit_violations": thresholds.allow_limit_violations,
                       "plan_agreement": PLAN_AGREEMENT},
        "trajectories": [{
            "name": name, "passed": r.passed, "failures": list(r.failures),
            "stable": r.stable, "instability": r.instability,
            "tracking": {"ee_rms": _number(r.ee_rms), "ee_max": _number(r.ee_max),
                         "joint_rms": _number(r.joint_rms), "joint_max": _number(r.joint_max)},
            "limits": _joint_limits(r, sim),
            "via_points": _via_points(r, phases),
            "contacts": [{"link": c.link, "geom": c.geom, "start": c.start, "end": c.end,
                          "depth": c.depth} for c in r.contacts],
            "limit_violations": [{"joint": v.joint, "kind": v.kind, "time": v.time,
                                  "excess": _number(v.excess)} for v in r.limit_violations],
        } for name, r in zip(names, reports, strict=True)],
        "not_checked": [*sim.notes, *NOT_CHECKED],
    }


def write_certificate(data: dict, path) -> Path:
    """Write a :func:`certificate` to ``path`` as JSON (atomically, strict JSON: no NaN)."""
    from torch_rwpo.runs.files import atomic_write

    text = (json.dumps(data, indent=2, allow_nan=False) + "\n").encode()
    return atomic_write(Path(path), lambda f: f.write(text))
