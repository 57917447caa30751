"""A machine-readable certificate of an execution check: what was checked, the peaks, what not.

:func:`certificate` turns the :class:`~torch_rwpo.sim.report.ExecutionReport`\\ s of
timed joint trajectories into a dictionary of plain JSON values (no NaN or Infinity: a
limit the robot's description lacks is ``null``); :func:`write_certificate` writes it.
Beside the executed peaks it gives the planned ones of the ProMP's continuous trajectories
(velocity, acceleration and jerk from the basis' derivatives,
:func:`torch_rwpo.timing.derivative_peaks`) where they are known, against the robot file's
velocity limits and the acceleration and jerk limits a user gives
(:func:`derivative_failures`). Its layout (``"format": "torch_rwpo.check/1"``) is
documented in docs/cli.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from torch_rwpo._version import __version__
from torch_rwpo.export import JointTrajectory
from torch_rwpo.sim.model import SimModel
from torch_rwpo.sim.report import PLAN_AGREEMENT, ExecutionReport

__all__ = ["CERTIFICATE_FORMAT", "NOT_CHECKED", "certificate", "derivative_failures",
           "write_certificate"]

#: The ``"format"`` entry of a certificate.
CERTIFICATE_FORMAT = "torch_rwpo.check/1"

#: What the check never checks, whatever the robot.
NOT_CHECKED = (
    "effort limits: the actuators are limited to the description's effort, but their "
    "peaks are not reported",
    "self-collisions: not checked (contacts are between robot links and scene geoms)",
)


#: Units of the velocity, acceleration and jerk limits (of a revolute joint).
_UNITS = ("rad/s", "rad/s^2", "rad/s^3")

#: The derivative orders whose limits a user gives (the robot file has none).
_GIVEN = ("acceleration", "jerk")


def derivative_failures(planned_peaks, limits: dict, joint_names: Sequence[str]
                        ) -> list[list[str]]:
    """Per trajectory, a line for each joint whose planned acceleration or jerk peak is
    beyond the limit given for it.

    Parameters
    ----------
    planned_peaks : array-like
        ``(S, 3, n)`` the peak ``|velocity|``, ``|acceleration|``, ``|jerk|`` of each
        trajectory and joint (:func:`torch_rwpo.timing.derivative_peaks` at the duration).
    limits : dict
        ``{"acceleration": (n,), "jerk": (n,)}``, either left out or None for none.
    joint_names : sequence of str
        The n joints.
    """
    peaks = np.asarray(planned_peaks, dtype=float)
    out = [[] for _ in range(peaks.shape[0])]
    for order, name in enumerate(_GIVEN, start=1):
        limit = limits.get(name)
        if limit is None:
            continue
        limit = np.asarray(limit, dtype=float)
        for s, j in zip(*np.nonzero(peaks[:, order] > limit), strict=True):
            out[s].append(f"{joint_names[j]}: planned {name} peak {peaks[s, order, j]:.4g} "
                          f"{_UNITS[order]} beyond its limit {limit[j]:.4g}")
    return out


def _number(x) -> float | None:
    """A float for JSON, None where it is not finite (a limit the description lacks)."""
    x = float(x)
    return x if np.isfinite(x) else None


def _ratio(peak: float, limit: float) -> float | None:
    return _number(peak / limit) if np.isfinite(limit) and limit > 0 else None


def _joint_limits(report: ExecutionReport, sim: SimModel, analytic, limits: dict
                  ) -> list[dict]:
    """Per joint: the position, velocity, acceleration and jerk limits, and the peaks
    planned (``analytic``: ``(3, n)`` or None) and executed."""
    out = []
    planned_v = (report.reference_velocity if report.reference_velocity is not None
                 else np.gradient(report.reference, report.time, axis=0))
    executed_a = np.gradient(report.joint_velocity, report.time, axis=0)
    executed = [np.abs(executed_a).max(0),
                np.abs(np.gradient(executed_a, report.time, axis=0)).max(0)]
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
        def rate(order: int, limit: float, j=j) -> dict:  # acceleration (1) or jerk (2)
            plan = None if analytic is None else float(analytic[order, j])
            done = _number(executed[order - 1][j])
            return {"limit": _number(limit), "planned_peak": plan, "executed_peak": done,
                    "planned_ratio": None if plan is None else _ratio(plan, limit),
                    "executed_ratio": None if done is None else _ratio(done, limit)}

        given = [math.inf if limits.get(n) is None else float(limits[n][j]) for n in _GIVEN]
        v_analytic = None if analytic is None else float(analytic[0, j])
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
                         "executed_ratio": _ratio(v_done, limit_v),
                         "planned_analytic_peak": v_analytic,
                         "planned_analytic_ratio": None if v_analytic is None
                         else _ratio(v_analytic, limit_v)},
            "acceleration": rate(1, given[0]),
            "jerk": rate(2, given[1]),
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
                sources: dict | None = None, planned_peaks=None,
                acceleration_limit=None, jerk_limit=None) -> dict:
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
    planned_peaks : array-like, optional
        ``(S, 3, n)`` each trajectory's peak velocity, acceleration and jerk per joint over
        the continuous trajectory (:func:`torch_rwpo.timing.derivative_peaks` of its
        ProMP weights at the duration); None where they are not known (a file's
        trajectories): the planned acceleration and jerk peaks are null then.
    acceleration_limit, jerk_limit : array-like, optional
        ``(n,)`` limits (rad/s^2, rad/s^3; inf for none), which the robot file cannot
        give. A trajectory whose planned peak is beyond one fails
        (:func:`derivative_failures`).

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
    n_joints = len(sim.joint_names)
    limits = {}
    for name, value in zip(_GIVEN, (acceleration_limit, jerk_limit), strict=True):
        if value is not None:
            limits[name] = np.broadcast_to(np.asarray(value, dtype=float), (n_joints,))
    if planned_peaks is not None:
        planned_peaks = np.asarray(planned_peaks, dtype=float)
        if planned_peaks.shape != (len(reports), 3, n_joints):
            raise ValueError(f"planned_peaks must have shape (S, 3, n) = ({len(reports)}, 3, "
                             f"{n_joints}), got {planned_peaks.shape}")
        beyond = derivative_failures(planned_peaks, limits, sim.joint_names)
    else:
        beyond = [[] for _ in reports]
    analytic = [None] * len(reports) if planned_peaks is None else list(planned_peaks)
    robot = sim.robot
    thresholds = reports[0].thresholds
    n = len(trajectory.time_ns)
    return {
        "format": CERTIFICATE_FORMAT,
        "version": __version__,
        "source": dict(sources or {}),
        "passed": all(r.passed and not b for r, b in zip(reports, beyond, strict=True)),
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
            "name": name, "passed": r.passed and not b, "failures": [*r.failures, *b],
            "stable": r.stable, "instability": r.instability,
            "tracking": {"ee_rms": _number(r.ee_rms), "ee_max": _number(r.ee_max),
                         "joint_rms": _number(r.joint_rms), "joint_max": _number(r.joint_max)},
            "limits": _joint_limits(r, sim, a, limits),
            "via_points": _via_points(r, phases),
            "contacts": [{"link": c.link, "geom": c.geom, "start": c.start, "end": c.end,
                          "depth": c.depth} for c in r.contacts],
            "limit_violations": [{"joint": v.joint, "kind": v.kind, "time": v.time,
                                  "excess": _number(v.excess)} for v in r.limit_violations],
        } for name, r, b, a in zip(names, reports, beyond, analytic, strict=True)],
        "not_checked": [*sim.notes, *_unchecked(limits, planned_peaks is not None),
                        *NOT_CHECKED],
    }


def _unchecked(limits: dict, analytic: bool) -> list[str]:
    """What was not checked of the accelerations and jerks."""
    out = []
    if not analytic:
        out.append("planned acceleration and jerk peaks: not known for trajectories read "
                   "from a file (no ProMP weights)")
    for name in _GIVEN:
        if name not in limits:
            out.append(f"{name} limits: not enforced (URDF and MJCF describe none; give "
                       f"them with --{name}-limit)")
        elif not np.isfinite(limits[name]).all():
            free = int((~np.isfinite(limits[name])).sum())
            out.append(f"{name} limits: none given for {free} joint(s)")
    return out


def write_certificate(data: dict, path) -> Path:
    """Write a :func:`certificate` to ``path`` as JSON (atomically, strict JSON: no NaN)."""
    from torch_rwpo.runs.files import atomic_write

    text = (json.dumps(data, indent=2, allow_nan=False) + "\n").encode()
    return atomic_write(Path(path), lambda f: f.write(text))
