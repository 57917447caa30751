"""What an execution check found: per-trajectory reports, thresholds and a table."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torch_rwpo._checks import check_bool, check_positive
from torch_rwpo.kinematics.source import RobotSource
from torch_rwpo.tables import format_table

__all__ = ["Contact", "ExecutionReport", "LimitViolation", "PLAN_AGREEMENT", "Thresholds",
           "format_reports"]

#: Executed and planned via point distances that differ by more than this (m) are explained
#: (:attr:`ExecutionReport.explanations`).
PLAN_AGREEMENT = 1e-3


@dataclass(frozen=True)
class Thresholds:
    """Pass/fail criteria of an executed trajectory.

    A trajectory passes if every via point is within ``via_distance`` of the executed
    end-effector path, the end-effector tracking error has an rms of at most ``ee_rms``,
    it touches nothing (unless ``allow_contacts``), stays within the joint position and
    velocity limits (unless ``allow_limit_violations``), and the simulation is stable
    (always required).

    Parameters
    ----------
    via_distance : float
        Largest distance (m) of the executed path to a via point.
    ee_rms : float
        Largest rms end-effector tracking error (m).
    allow_contacts, allow_limit_violations : bool
        Whether contacts with scene objects, and limit violations, are tolerated.
    """

    via_distance: float = 0.015
    ee_rms: float = 0.005
    allow_contacts: bool = False
    allow_limit_violations: bool = False

    def __post_init__(self):
        check_positive(self.via_distance, "via_distance")
        check_positive(self.ee_rms, "ee_rms")
        check_bool(self.allow_contacts, "allow_contacts")
        check_bool(self.allow_limit_violations, "allow_limit_violations")

    def describe(self) -> str:
        """What passing means, in one sentence (distances in mm).

        Examples
        --------
        >>> Thresholds().describe()  # doctest: +NORMALIZE_WHITESPACE
        'every via point within 15 mm of the executed end-effector path, end-effector
        tracking rms <= 5 mm, no contacts with the scene, within the joint position and
        velocity limits, and a stable simulation'
        """
        contacts = "contacts allowed" if self.allow_contacts else "no contacts with the scene"
        limits = ("limit violations allowed" if self.allow_limit_violations
                  else "within the joint position and velocity limits")
        return (f"every via point within {1e3 * self.via_distance:g} mm of the executed "
                f"end-effector path, end-effector tracking rms <= {1e3 * self.ee_rms:g} mm, "
                f"{contacts}, {limits}, and a stable simulation")


@dataclass(frozen=True)
class Contact:
    """A contact between a robot link and a scene geom, over a time interval.

    Attributes
    ----------
    link : str
        The robot link (URDF name).
    geom : str
        The scene geom (its name in the scene file).
    start, end : float
        First and last time step (s) with the contact.
    depth : float
        Deepest penetration (m) over the interval.
    """

    link: str
    geom: str
    start: float
    end: float
    depth: float


@dataclass(frozen=True)
class LimitViolation:
    """A joint beyond one of its limits.

    Attributes
    ----------
    joint : str
        The joint (URDF name).
    kind : {"position", "velocity", "reference"}
        The executed position or velocity was beyond the URDF limit, or the reference
        itself was outside the position limits (its setpoints are clamped to them).
    time : float
        First time (s) beyond the limit.
    excess : float
        Largest excess beyond the limit (rad or rad/s).
    """

    joint: str
    kind: str
    time: float
    excess: float


@dataclass(frozen=True, eq=False)
class ExecutionReport:
    """One trajectory executed in MuJoCo: its paths, errors, contacts and verdict.

    Paths are numpy float64 arrays sampled at every simulation step, ``N = n + 1`` samples
    from 0 to the duration. Tracking errors compare the executed path with the reference
    (the requested trajectory, interpolated at the steps): joint errors are Euclidean
    norms over the joints (rad), end-effector errors distances (m), rms over the steps.

    Attributes
    ----------
    scene : Path
        The scene file.
    time : numpy.ndarray
        ``(N,)`` seconds.
    reference, joint_path, joint_velocity : numpy.ndarray
        ``(N, n)`` reference and executed joint positions (rad), executed velocities
        (rad/s), of the robot's n joints.
    ee_reference, ee_path : numpy.ndarray
        ``(N, 3)`` end-effector positions (m, robot base frame) of the reference
        (:meth:`Kinematics.position`) and executed (MuJoCo's site on the end link).
    joint_rms, joint_max, ee_rms, ee_max : float
        Tracking errors.
    via_names : tuple of str
        Via point names.
    via_points : numpy.ndarray
        ``(M, 3)`` via point positions.
    via_distances : numpy.ndarray
        ``(M,)`` distance (m) of the executed end-effector path to each via point: at its
        phase if it has one, else the minimum over the path.
    via_planned : numpy.ndarray
        ``(M,)`` the same distance of the commanded (planned) end-effector path.
    contacts : tuple of Contact
        Contacts with scene objects, in order of time.
    limit_violations : tuple of LimitViolation
        Per joint and kind, the first time and largest excess.
    stable : bool
        False if MuJoCo stopped the simulation as diverging, or it produced NaN/Inf, values
        MuJoCo deems huge, or joint speeds above 10 times their limits (see
        :func:`~torch_rwpo.sim.execute`).
    instability : str
        Why it is unstable ("" if stable), with the MuJoCo warnings of the trajectory.
    thresholds : Thresholds
        The criteria of ``failures``.
    failures : tuple of str
        Every criterion the trajectory failed; empty if it passed.
    robot : RobotSource or None
        The robot that executed it (its description file and chain).
    notes : tuple of str
        What the check could not do for this robot (:attr:`SimModel.notes`).
    explanations : tuple of str
        Per via point whose executed and planned distances differ by more than
        :data:`PLAN_AGREEMENT`: both distances, how far the end effector lagged behind the
        command where it passed the via point, and how fast the command moved there.
    reference_velocity : numpy.ndarray or None
        ``(N, n)`` the reference's velocities (rad/s): the derivative of its interpolant
        (:func:`~torch_rwpo.sim.resample.resample`), the servos' velocity setpoints before
        clamping.
    """

    scene: Path
    time: np.ndarray
    reference: np.ndarray
    joint_path: np.ndarray
    joint_velocity: np.ndarray
    ee_reference: np.ndarray
    ee_path: np.ndarray
    joint_rms: float
    joint_max: float
    ee_rms: float
    ee_max: float
    via_names: tuple[str, ...]
    via_points: np.ndarray
    via_distances: np.ndarray
    via_planned: np.ndarray
    contacts: tuple[Contact, ...]
    limit_violations: tuple[LimitViolation, ...]
    stable: bool
    instability: str
    thresholds: Thresholds
    failures: tuple[str, ...]
    robot: RobotSource | None = None
    notes: tuple[str, ...] = ()
    explanations: tuple[str, ...] = ()
    reference_velocity: np.ndarray | None = None
    planned_obstacles: tuple[str, ...] | None = None

    @property
    def unplanned_contacts(self) -> tuple[Contact, ...]:
        """The contacts with geoms the planner's scene did not model (none if
        :attr:`planned_obstacles` is None)."""
        if self.planned_obstacles is None:
            return ()
        return tuple(c for c in self.contacts if c.geom not in self.planned_obstacles)

    @property
    def passed(self) -> bool:
        """True if no criterion failed."""
        return not self.failures

    @property
    def duration(self) -> float:
        return float(self.time[-1])


def _contacts_cell(contacts: Sequence[Contact], unplanned: Sequence[Contact] = ()) -> str:
    if not contacts:
        return "none"
    pairs = dict.fromkeys(f"{c.link}-{c.geom}" + (" (unplanned)" if c in unplanned else "")
                          for c in contacts)
    return f"{len(contacts)}: " + ", ".join(pairs)


def _limits_cell(violations: Sequence[LimitViolation]) -> str:
    """E.g. "velocity 2,4; reference 2": the violated limits, joints by their number."""
    if not violations:
        return "none"
    joints: dict[str, list[str]] = {}
    for v in violations:
        joints.setdefault(v.kind, []).append(v.joint.rsplit("_", 1)[-1])
    return "; ".join(f"{kind} {','.join(names)}" for kind, names in joints.items())


def format_reports(reports: ExecutionReport | Sequence[ExecutionReport],
                   names: Sequence[str] | None = None) -> str:
    """The reports as a table: one row per trajectory, distances and errors in mm.

    Parameters
    ----------
    reports : ExecutionReport or sequence of ExecutionReport
        Reports with the same via points.
    names : sequence of str, optional
        Row labels; "trajectory i" by default.

    Returns
    -------
    str
    """
    if isinstance(reports, ExecutionReport):
        reports = [reports]
    if isinstance(reports, (str, bytes)) or not isinstance(reports, Sequence):
        raise TypeError(f"reports must be an ExecutionReport or a sequence of them, got "
                        f"{type(reports).__name__}")
    for i, r in enumerate(reports):
        if not isinstance(r, ExecutionReport):
            raise TypeError(f"reports[{i}] must be an ExecutionReport, got {type(r).__name__}")
    names = list(names) if names is not None else [f"trajectory {i}"
                                                   for i in range(len(reports))]
    if len(names) != len(reports):
        raise ValueError(f"names must have one entry per report ({len(reports)}), got "
                         f"{len(names)}")
    via = reports[0].via_names if reports else ()
    if any(r.via_names != via for r in reports):
        raise ValueError("reports must have the same via points to share a table")
    headers = ["trajectory", "passed", *[f"{v} (mm)" for v in via], "EE rms (mm)",
               "EE max (mm)", "joint max (rad)", "contacts", "limit violations", "stable"]
    rows = [[name, r.passed, *(1e3 * r.via_distances).tolist(), 1e3 * r.ee_rms,
             1e3 * r.ee_max, r.joint_max, _contacts_cell(r.contacts, r.unplanned_contacts),
             _limits_cell(r.limit_violations), r.stable]
            for name, r in zip(names, reports, strict=True)]
    return format_table(headers, rows)
