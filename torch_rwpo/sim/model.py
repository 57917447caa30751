"""The MuJoCo model of a robot in a scene, compiled from the file that :class:`Kinematics` reads.

The robot is any :class:`~torch_rwpo.kinematics.robot.Kinematics` loaded from a file (its
:attr:`~torch_rwpo.kinematics.robot.Kinematics.source`), the built-in iiwa 14 by default;
:mod:`torch_rwpo.sim.robot` builds its MjSpec from the same URDF or MJCF (meshes where
they are there, capsules where not). What MuJoCo needs beyond the description is added
with the MjSpec API:

- **Control**: one ``pid`` actuator per joint of ``q`` with a position and a velocity
  setpoint, ``tau = kp (q_ref + tau_ff / kp - q) + kv (qd_ref - qd)``, plus gravity
  compensation (``gravcomp = 1`` on every link, applied through the actuators:
  ``actuatorgravcomp``). ``tau_ff`` is the reference's inverse dynamics beyond gravity
  (``M(q) qdd + c(q, qd)`` by ``mj_inverse``, :func:`~torch_rwpo.sim.execute.servo_setpoints`),
  the computed-torque feed-forward of an industrial controller.
  The sum is clamped to the description's effort limit of the joint (joint
  ``actfrcrange``; unclamped where it has none). The servos are ideal: the joints'
  damping and friction of the description (URDF ``<dynamics>``, MJCF ``damping`` and
  ``frictionloss``) are left out, as a robot's controller compensates them. The robot's
  other movable joints are *driven* the same way: a mimic joint of the chain follows its
  leader's setpoints (``multiplier * q + offset``), every other joint (a gripper's
  fingers, another branch) is held at the middle of its limits (0 if unlimited), as
  :class:`Kinematics` puts its ``home``.
- **Gains**: a critically damped closed loop with natural frequency :data:`BANDWIDTH_HZ`
  for each joint's own inertia ``M_ii`` at the robot's home configuration
  (:data:`~torch_rwpo.kinematics.robot.IIWA14_HOME` for the iiwa, ``Kinematics.home``
  otherwise): ``kp = M_ii w^2``, ``kv = 2 zeta M_ii w`` (w = 2 pi 10 Hz, zeta = 1). The
  velocity setpoint is the reference's own velocity and the feed-forward supplies the
  torque its accelerations need, so the servos correct only what the model does not
  predict (the driven joints' motion, a setpoint clamped at a limit, the start from rest)
  instead of lagging by about the acceleration / w^2 (on issue 24's gen3-like run a via
  point 0.24 mm from the planned path was 4.0 mm from the executed one without the
  feed-forward, 0.47 mm with it).
- **Options**: :data:`TIMESTEP` = 2 ms, the ``implicitfast`` integrator (the damping is
  integrated implicitly; ``w dt = 0.13``), and MuJoCo's auto-reset disabled, so an unstable
  simulation keeps its NaN or huge values, which :func:`~torch_rwpo.sim.execute` reports,
  instead of silently restarting from the initial state.
- **Collisions**: the robot's geoms collide only with scene geoms: every geom of the scene
  file is an obstacle, robot self-collisions and scene-scene contacts are not computed.
  Where a link has visual geoms beside its collision geoms (a URDF), the collision geoms
  are hidden (group 3). The robot's base is welded to the world, so it never touches the
  table it stands on.
- **Sensors**, read at every step: joint positions and velocities, the position of site
  ``ee`` (on the end link, the point :meth:`Kinematics.position` computes), and a contact
  sensor (the number of robot-scene contacts).

Scenes are MJCF files under ``torch_rwpo/robots/scenes/`` (:data:`SCENES_DIR`), in the robot's
root-link frame; the robot is attached at the world origin with the name prefix
:data:`PREFIX`. The built-in "table" scene is laid out for the iiwa's task; "empty" has
no obstacles.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from torch_rwpo.kinematics import IIWA14_URDF, Kinematics, RobotSource
from torch_rwpo.sim._mujoco import require_mujoco
from torch_rwpo.sim.robot import robot_spec

__all__ = ["BANDWIDTH_HZ", "DAMPING_RATIO", "PREFIX", "SCENES_DIR", "TIMESTEP", "SimModel",
           "load_model", "scene_path"]

#: Built-in scenes: ``torch_rwpo/robots/scenes/<name>.xml`` ("table", "empty").
#:
#: :meta hide-value:
SCENES_DIR = IIWA14_URDF.parent.parent / "scenes"
#: Simulation time step (s).
TIMESTEP = 0.002
#: Natural frequency of each joint's closed position loop (Hz).
BANDWIDTH_HZ = 10.0
#: Damping ratio of each joint's closed position loop.
DAMPING_RATIO = 1.0
#: Name prefix of the robot's bodies, joints, geoms and sites in the compiled model.
PREFIX = "robot/"

_SITE = "ee"
_ROBOT_GEOMS = 1  # contype of the robot's collision geoms, conaffinity of the scene's
_HIDDEN_GROUP = 3


@dataclass(frozen=True, eq=False)
class SimModel:
    """A compiled model with what :func:`~torch_rwpo.sim.execute` needs to read it.

    ``n`` is the number of joints of ``q`` (those of :class:`Kinematics`, mimic joints
    excluded), ``m`` the number of driven joints (mimic joints of the chain, and every
    other movable joint, held).

    Attributes
    ----------
    model : mujoco.MjModel
        The compiled model (do not modify it: models are cached per scene and robot).
    scene : Path
        The scene file.
    robot : RobotSource
        The robot's description file and chain.
    joint_names : tuple of str
        The joints of ``q``, in the order of :class:`Kinematics`.
    lower, upper, velocity_limit, effort_limit : numpy.ndarray
        ``(n,)`` the limits (rad or m, rad/s or m/s, N m or N); ``inf`` where the
        description has none.
    kp, kv : numpy.ndarray
        ``(n,)`` the servo gains.
    qpos_adr : numpy.ndarray
        ``(n,)`` the joints' entries of ``qpos``.
    ctrl_adr : numpy.ndarray
        ``(n,)`` each actuator's first control: its position setpoint, followed by its
        velocity setpoint.
    link_of_body : dict of int to str
        Robot link name of each robot body id.
    driven_joints : tuple of str
        ``(m,)`` the other servoed joints.
    drive, drive_offset : numpy.ndarray
        ``(m, n)`` and ``(m,)``: a driven joint's setpoint is ``drive @ q + drive_offset``.
    drive_qpos_adr, drive_ctrl_adr : numpy.ndarray
        ``(m,)`` their ``qpos`` entries and first controls.
    notes : tuple of str
        What the check cannot do for this robot: links drawn as capsules (no mesh), mesh
        files not found, limits the description lacks (not enforced).
    """

    model: object
    scene: Path
    robot: RobotSource
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    effort_limit: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    qpos_adr: np.ndarray
    ctrl_adr: np.ndarray
    link_of_body: dict[int, str]
    driven_joints: tuple[str, ...]
    drive: np.ndarray
    drive_offset: np.ndarray
    drive_qpos_adr: np.ndarray
    drive_ctrl_adr: np.ndarray
    notes: tuple[str, ...]

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def qpos(self, q: np.ndarray) -> np.ndarray:
        """``(..., nq)`` full MuJoCo positions of ``q`` ``(..., n)``: the driven joints at
        their setpoints, everything else at the model's ``qpos0``."""
        q = np.asarray(q, dtype=float)
        out = np.broadcast_to(self.model.qpos0, (*q.shape[:-1], self.model.nq)).copy()
        out[..., self.qpos_adr] = q
        out[..., self.drive_qpos_adr] = q @ self.drive.T + self.drive_offset
        return out

    def sensor(self, name: str) -> slice:
        """Columns of sensor ``name`` ("ee", "contact") in a row of ``sensordata``."""
        sensor = self.model.sensor(name)
        return slice(int(sensor.adr[0]), int(sensor.adr[0] + sensor.dim[0]))

    def joint_sensors(self, kind: str) -> slice:
        """Columns of the joints' "q" (position) or "qd" (velocity) sensors, in joint order."""
        first, last = (self.sensor(f"{kind}:{n}") for n in (self.joint_names[0],
                                                             self.joint_names[-1]))
        return slice(first.start, last.stop)

    def geom_label(self, geom: int) -> tuple[str | None, str]:
        """``(link, name)`` of a geom: the robot link it belongs to (None for a scene geom)
        and its name (the link's for the unnamed robot geoms)."""
        link = self.link_of_body.get(int(self.model.geom_bodyid[geom]))
        name = self.model.geom(geom).name
        return link, name or link or f"geom {geom}"


def scene_path(scene: str | Path) -> Path:
    """The file of ``scene``: a built-in name ("table", "empty") or a path to an MJCF file.

    Raises
    ------
    FileNotFoundError
        If the file does not exist (the message names ``scene`` and the built-in scenes).
    """
    if not isinstance(scene, (str, Path)):
        raise TypeError(f"scene must be a scene name or a path, got {type(scene).__name__}")
    path = Path(scene)
    if isinstance(scene, str) and path.suffix == "" and len(path.parts) == 1:
        path = SCENES_DIR / f"{scene}.xml"
    if not path.is_file():
        builtin = sorted(p.stem for p in SCENES_DIR.glob("*.xml"))
        raise FileNotFoundError(f"scene {str(scene)!r}: no such file {path} (built-in scenes: "
                                f"{', '.join(builtin)})")
    return path.resolve()


def load_model(scene: str | Path = "table", robot=None) -> SimModel:
    """The robot attached to ``scene``, compiled (cached per scene and robot file and their
    modification times).

    Parameters
    ----------
    scene : str or Path
        A built-in scene name ("table", "empty") or an MJCF file in the robot's root-link
        frame.
    robot : Kinematics or RobotSource, optional
        The robot: a :class:`Kinematics` loaded from a file (``Kinematics.from_file``), or
        its :class:`~torch_rwpo.kinematics.source.RobotSource`; the built-in iiwa 14 by
        default.

    Returns
    -------
    SimModel

    Raises
    ------
    FileNotFoundError
        If ``scene`` is not a built-in name or an existing file, or the robot's file is gone.
    ValueError
        If MuJoCo cannot parse or compile the scene or the robot (the message names the
        file), or a Kinematics was not loaded from a file.
    """
    path = scene_path(scene)
    source, home = _robot(robot)
    try:
        return _load_model(path, path.stat().st_mtime_ns, source,
                           source.path.stat().st_mtime_ns, home)
    except ValueError as err:
        if str(path) in str(err) or str(source.path) in str(err):
            raise
        raise ValueError(f"scene {str(path)!r}: MuJoCo could not load it: "
                         f"{' '.join(str(err).split())}") from err


def _robot(robot) -> tuple[RobotSource, tuple[float, ...] | None]:
    """``(source, home)`` of ``robot``; ``home`` None: that of ``Kinematics.from_file``."""
    if robot is None:
        return _iiwa_source(), None
    if isinstance(robot, RobotSource):
        return robot, None
    if isinstance(robot, Kinematics):
        if robot.source is None:
            raise ValueError("robot: this Kinematics was built from a pytorch-kinematics "
                             "chain, not from a file; the MuJoCo check builds the robot from "
                             "its description file: load it with Kinematics.from_file")
        return robot.source, tuple(float(x) for x in robot.home)
    raise TypeError(f"robot must be a Kinematics, a RobotSource or None (the iiwa 14), got "
                    f"{type(robot).__name__}")


@functools.cache
def _iiwa_source() -> RobotSource:
    return Kinematics.iiwa14().source


@functools.lru_cache(maxsize=8)
def _kinematics(source: RobotSource, mtime_ns: int) -> Kinematics:
    """The float64 :class:`Kinematics` of ``source`` (the iiwa with its own home)."""
    if source == _iiwa_source():
        return Kinematics.iiwa14(dtype=torch.float64)
    from torch_rwpo.kinematics.mjcf import MissingMeshWarning

    with warnings.catch_warnings():  # said once, by the user's load and the check's report
        warnings.simplefilter("ignore", MissingMeshWarning)
        return Kinematics.from_file(source.path, source.end_link, root_link=source.root_link,
                                    dtype=torch.float64)


def reference_kinematics(source: RobotSource) -> Kinematics:
    """The float64 :class:`Kinematics` of ``source``, built once per file version."""
    return _kinematics(source, source.path.stat().st_mtime_ns)


def _add_sensors(mujoco, spec, joint_names: tuple[str, ...]) -> None:
    """Joint positions "q:<joint>" and velocities "qd:<joint>", site "ee", "contact"."""
    joint = mujoco.mjtObj.mjOBJ_JOINT
    for kind, sensor in (("q", mujoco.mjtSensor.mjSENS_JOINTPOS),
                         ("qd", mujoco.mjtSensor.mjSENS_JOINTVEL)):
        for name in joint_names:
            spec.add_sensor(name=f"{kind}:{name}", type=sensor, objtype=joint,
                            objname=PREFIX + name)
    spec.add_sensor(name="ee", type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=PREFIX + _SITE)
    # no matching criterion: every contact, and the robot's are the only ones computed
    contact = spec.add_sensor(name="contact", type=mujoco.mjtSensor.mjSENS_CONTACT)
    contact.intprm = [1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND), 0, 1]  # "found"


def _servo_gains(mujoco, model, qpos: np.ndarray,
                 dof_adr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(kp, kv)``: the closed loop of :data:`BANDWIDTH_HZ` for ``M_ii`` at ``qpos``."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    m_ii = np.diag(inertia)[dof_adr]
    w = 2 * math.pi * BANDWIDTH_HZ
    return m_ii * w * w, 2 * DAMPING_RATIO * m_ii * w


def _reset_pose(mujoco, body) -> None:
    """Put ``body`` at its parent's origin, unrotated (whichever way its file gave its
    orientation)."""
    body.pos = [0.0, 0.0, 0.0]
    body.quat = [1.0, 0.0, 0.0, 0.0]
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT


def _copy_options(source, target) -> None:
    """Every physics option of ``source`` onto ``target`` (an MjSpec's ``option``)."""
    for name in dir(source):
        if name.startswith("_"):
            continue
        value = getattr(source, name)
        if callable(value):
            continue
        try:
            setattr(target, name, value)
        except (AttributeError, TypeError):  # read-only views
            pass


def _prepare_robot(mujoco, robot, effort: dict[str, float]) -> None:
    """Torque limits, gravity compensation, ideal servos (no joint damping or friction),
    collision geoms that collide with the scene only (hidden where the link has visual
    geoms too)."""
    for joint in robot.joints:
        joint.damping = np.zeros_like(joint.damping)  # (MuJoCo 4: a vector)
        joint.frictionloss = np.zeros_like(joint.frictionloss)
        limit = effort.get(joint.name, math.inf)
        if math.isfinite(limit):
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.actfrcrange = [-limit, limit]
        joint.actgravcomp = True
    for body in robot.bodies:
        body.gravcomp = 1.0
        geoms = list(body.geoms)
        has_visual = any(not (g.contype or g.conaffinity) for g in geoms)
        for geom in geoms:
            if geom.contype or geom.conaffinity:  # a collision geom
                geom.contype, geom.conaffinity = _ROBOT_GEOMS, 0
                if has_visual:
                    geom.group = _HIDDEN_GROUP


@functools.lru_cache(maxsize=8)
def _load_model(path: Path, mtime_ns: int, source: RobotSource, robot_mtime_ns: int,
                home: tuple[float, ...] | None) -> SimModel:
    mujoco = require_mujoco()
    kin = _kinematics(source, robot_mtime_ns)
    home = tuple(float(x) for x in kin.home) if home is None else home
    built = robot_spec(mujoco, source)
    robot = built.spec
    _prepare_robot(mujoco, robot, built.effort_limit)
    robot.body(built.end_body).add_site(name=_SITE, pos=list(built.end_pos),
                                        quat=list(built.end_quat))
    joint_names = tuple(kin.joint_names)
    movable = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    subtree = {b.name for b in robot.body(built.base).find_all(mujoco.mjtObj.mjOBJ_BODY)}
    subtree.add(built.base)
    links = [b.name for b in robot.bodies if b.name in subtree]
    driven = tuple(j.name for j in robot.joints if j.type in movable and j.name
                   and j.name not in joint_names and j.parent.name in subtree)

    spec = mujoco.MjSpec.from_file(str(path))
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 0, _ROBOT_GEOMS
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    _copy_options(spec.option, robot.option)  # the scene's physics options govern
    base = robot.body(built.base)
    if source.root_link is not None:  # the scene is in the root link's frame
        _reset_pose(mujoco, base)
    spec.worldbody.add_frame().attach_body(base, PREFIX, "")
    servoed = joint_names + driven
    actuators = [spec.add_actuator(name=name, target=PREFIX + name,
                                   trntype=mujoco.mjtTrn.mjTRN_JOINT) for name in servoed]
    for act in actuators:
        act.set_to_pid(kp=1.0, kv=0.0)  # a placeholder until the inertia is known
    _add_sensors(mujoco, spec, joint_names)
    model = spec.compile()

    jnt = np.array([model.joint(PREFIX + n).id for n in servoed], dtype=int)
    qpos_adr, dof_adr = model.jnt_qposadr[jnt].copy(), model.jnt_dofadr[jnt].copy()
    n = len(joint_names)
    drive, offset = _drive(model, kin, joint_names, driven)
    qpos = model.qpos0.copy()
    qpos[qpos_adr[:n]] = home
    qpos[qpos_adr[n:]] = drive @ np.asarray(home) + offset
    kp, kv = _servo_gains(mujoco, model, qpos, dof_adr)
    for act, p, v in zip(actuators, kp, kv, strict=True):
        act.set_to_pid(kp=float(p), kv=float(v))
    model = spec.compile()

    ctrl_adr = model.actuator_ctrladr[[model.actuator(a).id for a in servoed]].copy()
    notes = [*built.unknown_limits, *built.repairs]
    if built.stand_ins:
        notes.append(f"links drawn as capsules (no usable mesh or geometry): "
                     f"{', '.join(built.stand_ins)}")
    if built.missing_meshes:
        files = list(dict.fromkeys(built.missing_meshes))
        shown = ", ".join(files[:3]) + (f", ... ({len(files)} in all)" if len(files) > 3
                                        else "")
        notes.append(f"mesh files not found or not readable by MuJoCo: {shown}")
    return SimModel(
        model=model, scene=path, robot=source, joint_names=joint_names,
        lower=kin.lower.numpy().copy(), upper=kin.upper.numpy().copy(),
        velocity_limit=np.array([built.velocity_limit[j] for j in joint_names]),
        effort_limit=np.array([built.effort_limit[j] for j in joint_names]),
        kp=kp[:n], kv=kv[:n], qpos_adr=qpos_adr[:n], ctrl_adr=ctrl_adr[:n],
        link_of_body={model.body(PREFIX + link).id: link for link in links},
        driven_joints=driven, drive=drive, drive_offset=offset, drive_qpos_adr=qpos_adr[n:],
        drive_ctrl_adr=ctrl_adr[n:], notes=tuple(notes))


def _drive(model, kin: Kinematics, joint_names: tuple[str, ...],
           driven: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """``(drive (m, n), offset (m,))``: mimic joints follow their leader, others are held
    at the middle of their limits (0 if unlimited)."""
    drive = np.zeros((len(driven), len(joint_names)))
    offset = np.zeros(len(driven))
    for i, name in enumerate(driven):
        rule = kin.mimic.get(name)
        if rule is not None:
            drive[i, joint_names.index(rule.joint)] = rule.multiplier
            offset[i] = rule.offset
            continue
        jid = model.joint(PREFIX + name).id
        lo, hi = model.jnt_range[jid]
        offset[i] = 0.5 * (lo + hi) if model.jnt_limited[jid] else 0.0
    return drive, offset
