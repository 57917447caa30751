"""Execute joint trajectories on a simulated robot and check what happened.

:func:`execute` resamples each trajectory at the model's time step, tracks it with the
joint servos of :mod:`torch_rwpo.sim.model` (all trajectories at once, with
``mujoco.rollout`` on a pool of threads) and reports, per trajectory, the executed joint
and end-effector paths, tracking errors, distances to via points, contacts with the
scene, limit violations and instabilities.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Sequence

import numpy as np
import torch

from torch_rwpo._checks import as_tensor, check_finite, check_int, check_positive
from torch_rwpo._memory import check_memory, format_bytes
from torch_rwpo.export import JointTrajectory
from torch_rwpo.objectives import ViaPoint, at_phase
from torch_rwpo.sim._mujoco import require_mujoco
from torch_rwpo.sim.model import PREFIX, SimModel, load_model, reference_kinematics
from torch_rwpo.sim.report import (
    PLAN_AGREEMENT,
    Contact,
    ExecutionReport,
    LimitViolation,
    Thresholds,
)
from torch_rwpo.sim.resample import resample

__all__ = ["DIVERGENCE_FACTOR", "execute"]

#: A joint faster than this multiple of its velocity limit means the simulation has left
#: anything the robot can do (a servo chasing a reference that jumps, or a numerical
#: instability): the trajectory is reported as unstable.
DIVERGENCE_FACTOR = 10.0


def execute(trajectories, *, duration: float | None = None, scene="table", robot=None,
            via_points=None, thresholds: Thresholds | None = None, threads: int | None = None,
            planned_obstacles=None):
    """Track joint trajectories in MuJoCo and report what the robot did.

    Each trajectory's T samples lie evenly over ``duration`` seconds. The reference is
    resampled at the model's time step (:func:`~torch_rwpo.sim.resample.resample`:
    positions and velocities of a cubic Hermite interpolant), and the servos get its
    position and velocity as setpoints, clamped to the joint position and velocity limits
    as the robot's controller would clamp them. The robot starts at rest at the (clamped)
    first sample. All trajectories are simulated in one ``mujoco.rollout`` call.

    A trajectory is **unstable** if MuJoCo stopped its rollout as diverging (``rollout``
    then repeats the last state: the simulation time stops increasing), or it produced
    NaN/Inf, values beyond ``mujoco.mjMAXVAL``, or a joint faster than
    :data:`DIVERGENCE_FACTOR` times its velocity limit. Such a trajectory is simulated once
    more on its own to collect MuJoCo's warnings (``rollout`` clears them between
    trajectories) for the report. Its paths are kept as the rollout returned them, and its
    contacts are searched only before the instability.

    The reports' distances and errors are measured on MuJoCo's executed end-effector
    path; the reference's end-effector path comes from :meth:`Kinematics.position`
    (float64) on the interpolated reference.

    Parameters
    ----------
    trajectories : torch.Tensor or array_like or JointTrajectory
        ``(T, n)`` or ``(S, T, n)`` joint positions (rad, m for prismatic joints) of the
        robot's n joints, S >= 1, T >= 2, finite; or a
        :class:`~torch_rwpo.export.JointTrajectory` (e.g. read back from an exported file)
        of the robot's joints by name, in any order, its time stamps evenly spaced from 0:
        its positions are executed over its duration.
    duration : float
        Seconds from the first sample to the last (> 0); for a JointTrajectory, None (its
        own) or its duration.
    scene : str or Path
        "table" (:file:`torch_rwpo/robots/scenes/table.xml`, laid out for the iiwa's task),
        "empty", or an MJCF scene file in the robot's root-link frame.
    robot : Kinematics or RobotSource, optional
        The robot (:func:`~torch_rwpo.sim.model.load_model`): a :class:`Kinematics` loaded
        from a URDF or MJCF file, or its source; the built-in iiwa 14 by default.
    via_points : array_like or sequence of ViaPoint, optional
        ``(M, 3)`` end-effector positions (m, robot base frame), whose distance is the
        minimum over the executed path, or :class:`~torch_rwpo.objectives.via_point.ViaPoint`\\ s
        with 3D targets (e.g. ``scenario.objectives()``): one with a phase is measured at
        that phase of the executed path.
    thresholds : Thresholds, optional
        Pass/fail criteria; :class:`~torch_rwpo.sim.report.Thresholds` defaults.
    threads : int, optional
        Threads of the rollout; all available CPUs by default.
    planned_obstacles : Scene or sequence of str, optional
        The obstacles the planner kept clear of (a
        :class:`~torch_rwpo.collision.scene.Scene`, or their geom names): a contact with
        any other geom of ``scene`` is named as unplanned in the report
        (:attr:`~torch_rwpo.sim.report.ExecutionReport.unplanned_contacts`, the failure
        message and the table).

    Returns
    -------
    ExecutionReport or list of ExecutionReport
        One report for a ``(T, n)`` input, a list of S for ``(S, T, n)`` and for a
        JointTrajectory.

    Raises
    ------
    ValueError
        For trajectories of the wrong shape or with NaN/Inf, a ``duration`` that is not
        a positive number, or via points that are not 3D; the message names the argument.
    FileNotFoundError
        If ``scene`` is not a file.
    ImportError
        If MuJoCo (the extra ``sim``) is not installed.
    """
    mujoco = require_mujoco()
    sim = load_model(scene, robot)
    if isinstance(trajectories, JointTrajectory):
        trajectories, duration = _timed_positions(trajectories, duration, sim.joint_names)
    elif duration is None:
        raise TypeError("duration is required: the seconds of the trajectories")
    traj, single = _as_trajectories(trajectories, sim.joint_names)
    duration = check_positive(duration, "duration")
    vias = _as_via_points(via_points)
    if thresholds is None:
        thresholds = Thresholds()
    elif not isinstance(thresholds, Thresholds):
        raise TypeError(f"thresholds must be a Thresholds, got {type(thresholds).__name__}")
    threads = _available_cpus() if threads is None else check_int(threads, "threads",
                                                                 minimum=1)
    _check_sizes(mujoco, sim, len(traj), duration, threads)
    planned = _as_planned(planned_obstacles)

    q_ref, qd_ref = resample(traj, duration, sim.timestep)  # (S, N, n) each
    states, control = initial_states(mujoco, sim, q_ref), servo_setpoints(sim, q_ref, qd_ref)
    datas = [mujoco.MjData(sim.model) for _ in range(threads)]
    with mujoco.rollout.Rollout(nthread=threads if threads > 1 else 0) as pool:
        sim_state, sensordata = pool.rollout(sim.model, datas, states, control)
    with torch.no_grad():
        ee_ref = reference_kinematics(sim.robot).position(torch.from_numpy(q_ref)).numpy()
    time = np.arange(q_ref.shape[1]) * sim.timestep
    # the simulation time after each step: the first entry of a full-physics state
    reports = [_report(mujoco, sim, time, q_ref[i], qd_ref[i], ee_ref[i], sim_state[i, :, 0],
                       sensordata[i], states[i], control[i], vias, thresholds, planned)
               for i in range(len(traj))]
    return reports[0] if single else reports


def _check_sizes(mujoco, sim, n_trajectories: int, duration: float, threads: int) -> None:
    """Refuse, before allocating, a duration or a thread count whose buffers cannot fit:
    per trajectory and MuJoCo step the reference, controls, states and sensor data; per
    thread an ``MjData`` with its arena."""
    steps = max(1, round(duration / sim.timestep)) + 1
    state = mujoco.mj_stateSize(sim.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    per_step = 8 * (2 * sim.n_joints + 3 + sim.model.nu + state + sim.model.nsensordata)
    one = 2 * steps * per_step  # a trajectory's buffers
    check_memory(one, "duration", f"duration = {duration:g} s: 1 trajectories of {steps:,} "
                 f"MuJoCo steps of {sim.timestep:g} s")
    # one fits: then it is the number of trajectories that does not
    check_memory(n_trajectories * one, "traj",
                 f"traj of {n_trajectories:,} trajectories: {n_trajectories:,} trajectories "
                 f"of {steps:,} MuJoCo steps of {sim.timestep:g} s (duration = {duration:g} s)")
    check_memory(threads * sim.model.narena, "threads",
                 f"threads = {threads:,}: one MjData of {format_bytes(sim.model.narena)} per "
                 f"thread")


def _available_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _timed_positions(trajectory: JointTrajectory, duration: float | None,
                     joint_names: Sequence[str]) -> tuple[torch.Tensor, float]:
    """``(S, T, n)`` positions of a JointTrajectory in the robot's joint order, and its
    duration; a ValueError for other joints, uneven time stamps or another duration."""
    names = trajectory.joint_names
    missing = [n for n in joint_names if n not in names]
    if missing or len(names) != len(joint_names):
        raise ValueError(f"trajectories: the trajectory's joints ({', '.join(names)}) must be "
                         f"the robot's {len(joint_names)} joints ({', '.join(joint_names)})"
                         + (f"; it lacks {', '.join(missing)}" if missing else ""))
    if not trajectory.evenly_spaced():
        raise ValueError("trajectories: the trajectory's time stamps must lie evenly from 0 "
                         "to its duration (the check resamples evenly spaced samples)")
    if duration is not None and check_positive(duration, "duration") != trajectory.duration:
        raise ValueError(f"duration: the trajectory lasts {trajectory.duration:g} s, got "
                         f"duration = {duration:g}; leave it out")
    order = [names.index(n) for n in joint_names]
    return trajectory.positions[..., order], trajectory.duration


def _as_trajectories(trajectories, joint_names: Sequence[str]) -> tuple[np.ndarray, bool]:
    """``(S, T, n_joints)`` float64 array and whether the input was a single trajectory."""
    x = as_tensor(trajectories, "trajectories", dtype=torch.float64, device="cpu")
    n_joints = len(joint_names)
    if (x.ndim not in (2, 3) or x.shape[-1] != n_joints or x.shape[-2] < 2
            or (x.ndim == 3 and x.shape[0] < 1)):
        shown = ", ".join(joint_names[:3]) + (", ..." if n_joints > 3 else "")
        raise ValueError(f"trajectories must have shape (T, {n_joints}) or (S, T, {n_joints})"
                         f" with S >= 1 trajectories of T >= 2 samples of the robot's "
                         f"{n_joints} joints ({shown}), got {tuple(x.shape)}")
    check_finite(x, "trajectories")
    x = x.detach().numpy()
    return (x[None], True) if x.ndim == 2 else (x, False)


def _as_via_points(via_points) -> list[ViaPoint]:
    """``via_points`` as ViaPoints with 3D targets: given, or one per row of an ``(M, 3)``."""
    if via_points is None:
        return []
    if isinstance(via_points, ViaPoint):
        via_points = [via_points]
    if isinstance(via_points, (list, tuple)) and via_points and all(
            isinstance(v, ViaPoint) for v in via_points):
        vias = list(via_points)
    else:
        x = as_tensor(via_points, "via_points", dtype=torch.float64, device="cpu")
        if x.ndim != 2 or x.shape[-1] != 3:
            raise ValueError(f"via_points must have shape (M, 3) (end-effector positions), "
                             f"got {tuple(x.shape)}")
        check_finite(x, "via_points")
        vias = [ViaPoint(v, name=f"via point {i + 1}") for i, v in enumerate(x)]
    for v in vias:
        if v.target.shape != (3,):
            raise ValueError(f"via_points: {v.name} must have a 3D end-effector target, got "
                             f"shape {tuple(v.target.shape)}")
    return vias


def initial_states(mujoco, sim: SimModel, q_ref: np.ndarray) -> np.ndarray:
    """``(S, nstate)`` full physics states: at rest at the clamped first reference sample."""
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    data = mujoco.MjData(sim.model)
    states = np.empty((len(q_ref), mujoco.mj_stateSize(sim.model, kind)))
    for state, q in zip(states, np.clip(q_ref[:, 0], sim.lower, sim.upper), strict=True):
        data.qpos[:] = sim.qpos(q)
        mujoco.mj_getState(sim.model, data, state, kind)
    return states


def servo_setpoints(sim: SimModel, q_ref: np.ndarray, qd_ref: np.ndarray) -> np.ndarray:
    """``(S, N, nu)`` servo setpoints, clamped to the joint position and velocity limits;
    the driven joints' follow from them. The position setpoints carry the reference's
    inverse-dynamics feed-forward (:func:`_feedforward`) as ``tau / kp``."""
    control = np.zeros((*q_ref.shape[:2], sim.model.nu))
    q = np.clip(q_ref + _feedforward(sim, q_ref, qd_ref) / sim.kp, sim.lower, sim.upper)
    qd = np.clip(qd_ref, -sim.velocity_limit, sim.velocity_limit)
    control[..., sim.ctrl_adr] = q
    control[..., sim.ctrl_adr + 1] = qd
    control[..., sim.drive_ctrl_adr] = q @ sim.drive.T + sim.drive_offset
    control[..., sim.drive_ctrl_adr + 1] = qd @ sim.drive.T
    return control


def _feedforward(sim: SimModel, q_ref: np.ndarray, qd_ref: np.ndarray) -> np.ndarray:
    """``(S, N, n)`` the joint torques beyond gravity that the reference needs: the
    inverse dynamics ``M(q) qdd + c(q, qd)`` (MuJoCo's ``mj_inverse`` without constraints,
    so a reference through an obstacle is not pushed into it; gravity taken out: the
    actuators compensate it) of each reference sample, the accelerations from the
    velocities' finite differences. Added to the servos' position setpoints as
    ``tau / kp``, so the servos only correct what the model does not predict."""
    mujoco = require_mujoco("executing trajectories in MuJoCo")
    model = copy.copy(sim.model)  # the reference's own dynamics: no contacts, no limits
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    data = mujoco.MjData(model)
    dof = model.jnt_dofadr[[model.joint(PREFIX + n).id for n in sim.joint_names]]
    qdd = (np.gradient(qd_ref, sim.timestep, axis=-2) if q_ref.shape[-2] > 1
           else np.zeros_like(qd_ref))
    out = np.zeros_like(q_ref)
    for s, (qs, qds, qdds) in enumerate(zip(q_ref, qd_ref, qdd, strict=True)):
        for k, (q, qd, a) in enumerate(zip(qs, qds, qdds, strict=True)):
            data.qpos[:] = sim.qpos(q)
            data.qvel[:] = 0.0
            data.qacc[:] = 0.0
            mujoco.mj_inverse(model, data)
            gravity = data.qfrc_inverse[dof].copy()
            data.qvel[dof] = qd
            data.qacc[dof] = a
            mujoco.mj_inverse(model, data)
            out[s, k] = data.qfrc_inverse[dof] - gravity
    return out


def _as_planned(planned) -> tuple[str, ...] | None:
    """The names of ``planned_obstacles`` (a Scene's ``names``, or names), or None."""
    if planned is None:
        return None
    names = getattr(planned, "names", planned)
    if isinstance(names, (str, bytes)) or not isinstance(names, Sequence) or not all(
            isinstance(n, str) for n in names):
        raise TypeError(f"planned_obstacles must be a Scene or a sequence of geom names, got "
                        f"{type(planned).__name__}")
    return tuple(names)


def _report(mujoco, sim: SimModel, time: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray,
            ee_ref: np.ndarray,
            sim_time: np.ndarray, sensordata: np.ndarray, state: np.ndarray,
            control: np.ndarray, vias: Sequence[ViaPoint],
            thresholds: Thresholds, planned: tuple[str, ...] | None = None) -> ExecutionReport:
    """The report of one trajectory from its ``(N, nsensordata)`` sensor readings."""
    q, qd = sensordata[:, sim.joint_sensors("q")], sensordata[:, sim.joint_sensors("qd")]
    ee = sensordata[:, sim.sensor("ee")]
    found = sensordata[:, sim.sensor("contact").start]

    instability, end = _instability(mujoco, sim, time, sim_time, sensordata, qd, state,
                                    control)
    joint_err = np.linalg.norm(q - q_ref, axis=-1)
    ee_err = np.linalg.norm(ee - ee_ref, axis=-1)
    via_distances = _via_distances(vias, ee)
    via_planned = _via_distances(vias, ee_ref)
    explanations = _explanations(vias, via_distances, via_planned, ee, ee_ref, ee_err, time)
    contacts = _contacts(mujoco, sim, time[:end], q[:end], found[:end])
    violations = _limit_violations(sim, time, q_ref, q, qd)
    joint_rms, ee_rms = (float(np.sqrt(np.mean(e * e))) for e in (joint_err, ee_err))

    failures = []
    if instability:
        failures.append(f"unstable: {instability}")
    for v, d in zip(vias, via_distances, strict=True):
        if not d <= thresholds.via_distance:  # NaN fails too
            failures.append(f"{v.name}: {1e3 * d:.1f} mm from the path > "
                            f"{1e3 * thresholds.via_distance:g} mm")
    if not ee_rms <= thresholds.ee_rms:
        failures.append(f"end-effector tracking rms {1e3 * ee_rms:.2f} mm > "
                        f"{1e3 * thresholds.ee_rms:g} mm")
    if contacts and not thresholds.allow_contacts:
        pairs = ", ".join(dict.fromkeys(f"{c.link}-{c.geom}" for c in contacts))
        unplanned = [] if planned is None else list(dict.fromkeys(
            c.geom for c in contacts if c.geom not in planned))
        failures.append(f"contacts: {pairs}" + (f" (not in the planner's scene: "
                                                f"{', '.join(unplanned)})" if unplanned else ""))
    if violations and not thresholds.allow_limit_violations:
        failures.append("limit violations: " + ", ".join(f"{v.joint} {v.kind}"
                                                         for v in violations))
    return ExecutionReport(
        scene=sim.scene, time=time, reference=q_ref, reference_velocity=qd_ref,
        joint_path=q, joint_velocity=qd,
        ee_reference=ee_ref, ee_path=ee, joint_rms=joint_rms, joint_max=float(joint_err.max()),
        ee_rms=ee_rms, ee_max=float(ee_err.max()), via_names=tuple(v.name for v in vias),
        via_points=np.array([v.target.tolist() for v in vias]).reshape(-1, 3),
        via_distances=via_distances, via_planned=via_planned, contacts=contacts,
        limit_violations=violations, stable=not instability, instability=instability,
        thresholds=thresholds, failures=tuple(failures), robot=sim.robot, notes=sim.notes,
        explanations=explanations, planned_obstacles=planned)


def _via_distances(vias: Sequence[ViaPoint], path: np.ndarray) -> np.ndarray:
    """``(M,)`` distances of an end-effector path ``(N, 3)`` to the via points: at a via
    point's phase, or the minimum over the path."""
    x = torch.from_numpy(path)
    return np.array([float(v.distance(x if v.phase is None else at_phase(x, v.phase)))
                     for v in vias])


def _explanations(vias: Sequence[ViaPoint], executed: np.ndarray, planned: np.ndarray,
                  ee: np.ndarray, ee_ref: np.ndarray, ee_err: np.ndarray,
                  time: np.ndarray) -> tuple[str, ...]:
    """Why executed and planned via point distances differ by more than PLAN_AGREEMENT:
    the tracking error where the executed path passes the via point, and the commanded
    speed there."""
    out = []
    speed = np.linalg.norm(np.gradient(ee_ref, time, axis=0), axis=-1)  # (N,) m/s
    for v, done, plan in zip(vias, executed, planned, strict=True):
        if not abs(done - plan) > PLAN_AGREEMENT:
            continue
        target = v.target.detach().cpu().numpy()
        i = (int(np.linalg.norm(ee - target, axis=-1).argmin()) if v.phase is None
             else round(v.phase * (len(time) - 1)))
        out.append(f"{v.name}: {1e3 * done:.1f} mm from the executed path, {1e3 * plan:.1f} "
                   f"mm from the planned one: the end effector lagged {1e3 * ee_err[i]:.1f} mm "
                   f"behind the command there, which moved at {speed[i]:.2f} m/s; a longer "
                   f"--duration (slower motion) tracks it closer")
    return tuple(out)


def _instability(mujoco, sim: SimModel, time: np.ndarray, sim_time: np.ndarray,
                 sensordata: np.ndarray, qd: np.ndarray, state: np.ndarray,
                 control: np.ndarray) -> tuple[str, int]:
    """Why the simulation is unstable ("" if it is not) and its first unstable step.

    ``sim_time`` ``(N,)`` is the time after each step: ``mujoco.rollout`` stops a rollout
    that diverges (a MuJoCo warning) and repeats its last state for the remaining steps, so
    a time that does not increase marks the divergence.
    """
    with np.errstate(invalid="ignore"):
        criteria = {
            "MuJoCo stopped the diverging simulation": ~(np.diff(sim_time, prepend=0.0) > 0),
            "NaN/Inf": ~np.isfinite(sensordata).all(-1),
            f"values beyond {mujoco.mjMAXVAL:g}": (np.abs(sensordata) >= mujoco.mjMAXVAL).any(-1),
            "fast": (np.abs(qd) > DIVERGENCE_FACTOR * sim.velocity_limit).any(-1),
        }
    bad = np.logical_or.reduce(list(criteria.values()))
    if not bad.any():
        return "", len(time)
    k = int(np.argmax(bad))
    reason = next(name for name, hit in criteria.items() if hit[k])
    if reason == "fast":
        j = int(np.argmax(np.abs(qd[k]) / sim.velocity_limit))
        reason = (f"{sim.joint_names[j]} at {abs(qd[k, j]):.3g} rad/s, more than "
                  f"{DIVERGENCE_FACTOR:g}x its velocity limit")
    # rollout resets each trajectory's MuJoCo warnings: run this one alone to read them
    data = mujoco.MjData(sim.model)
    mujoco.rollout.rollout(sim.model, data, state[None], control[None])
    warnings = [f"{w.name.removeprefix('mjWARN_')} x{data.warning[int(w)].number}"
                for w in mujoco.mjtWarning.__members__.values()
                if w != mujoco.mjtWarning.mjNWARNING and data.warning[int(w)].number]
    message = f"{reason} at t = {time[k]:.3f} s"
    return message + (f"; MuJoCo warnings: {', '.join(warnings)}" if warnings else ""), k


def _contacts(mujoco, sim: SimModel, time: np.ndarray, q: np.ndarray,
              found: np.ndarray) -> tuple[Contact, ...]:
    """Contact intervals per (link, geom) pair, from the steps where the sensor found any.

    The sensor counts contacts; which geoms touch is found by running MuJoCo's collision
    detection again on the executed configuration of those steps.
    """
    steps = np.flatnonzero(found > 0)
    data = mujoco.MjData(sim.model)
    hits: dict[tuple[str, str], list[tuple[int, float]]] = {}
    for k in steps:
        data.qpos[:] = sim.qpos(q[k])
        mujoco.mj_kinematics(sim.model, data)
        mujoco.mj_collision(sim.model, data)
        for (g1, g2), dist in zip(data.contact.geom[:data.ncon], data.contact.dist[:data.ncon],
                                  strict=True):
            (link1, name1), (link2, name2) = sim.geom_label(g1), sim.geom_label(g2)
            pair = (link1, name2) if link1 is not None else (link2, name1)
            hits.setdefault(pair, []).append((int(k), max(0.0, -float(dist))))
    contacts = []
    for (link, geom), events in hits.items():
        start = prev = events[0][0]
        depth = 0.0
        for k, d in events:  # steps in order; several contacts of a pair share a step
            if k > prev + 1:
                contacts.append(Contact(link, geom, float(time[start]), float(time[prev]), depth))
                start, depth = k, 0.0
            prev, depth = k, max(depth, d)
        contacts.append(Contact(link, geom, float(time[start]), float(time[prev]), depth))
    return tuple(sorted(contacts, key=lambda c: (c.start, c.link, c.geom)))


def _limit_violations(sim: SimModel, time: np.ndarray, q_ref: np.ndarray, q: np.ndarray,
                      qd: np.ndarray) -> tuple[LimitViolation, ...]:
    """Per joint and kind (position, velocity, reference), the first time and largest excess."""
    violations = []
    limits = (("position", q, sim.lower, sim.upper),
              ("velocity", qd, -sim.velocity_limit, sim.velocity_limit),
              ("reference", q_ref, sim.lower, sim.upper))
    for kind, x, lower, upper in limits:
        with np.errstate(invalid="ignore"):
            excess = np.maximum(x - upper, lower - x)  # (N, n), NaN where x is
            beyond = excess > 0
        for j in np.flatnonzero(beyond.any(0)):
            violations.append(LimitViolation(sim.joint_names[j], kind,
                                             float(time[np.argmax(beyond[:, j])]),
                                             float(np.nanmax(excess[:, j]))))
    return tuple(violations)
