"""The MuJoCo model of the iiwa in a scene, compiled from the URDF that :class:`Kinematics` reads.

One source of truth for the kinematics: MuJoCo compiles ``torch_rwpo/robots/iiwa14/iiwa14.urdf``
(:data:`~torch_rwpo.kinematics.robot.IIWA14_URDF`) with ``fusestatic="false"`` (every link stays a
body, ``iiwa_link_ee`` included, so the end-effector site sits on the flange frame itself)
and ``discardvisual="false"`` (the coloured visual geoms are kept for rendering). What
MuJoCo needs beyond the URDF is added with the MjSpec API:

- **Control**: one ``pid`` actuator per joint with a position and a velocity setpoint,
  ``tau = kp (q_ref - q) + kv (qd_ref - qd)``, plus gravity compensation (``gravcomp = 1``
  on every link, applied through the actuators: ``actuatorgravcomp``). The sum is clamped
  to the URDF's effort limit of the joint (joint ``actuatorfrcrange``).
- **Gains**: a critically damped closed loop with natural frequency :data:`BANDWIDTH_HZ`
  for each joint's own inertia ``M_ii`` at :data:`~torch_rwpo.kinematics.robot.IIWA14_HOME`:
  ``kp = M_ii w^2``, ``kv = 2 zeta M_ii w`` (w = 2 pi 10 Hz, zeta = 1). The velocity setpoint
  is the reference's own velocity, so a smooth reference is followed with an error of about
  its acceleration / w^2 rather than the lag ``kv qd / kp`` of a position-only servo.
- **Options**: :data:`TIMESTEP` = 2 ms, the ``implicitfast`` integrator (the damping is
  integrated implicitly; ``w dt = 0.13``), and MuJoCo's auto-reset disabled, so an unstable
  simulation keeps its NaN or huge values, which :func:`~torch_rwpo.sim.execute` reports,
  instead of silently restarting from the initial state.
- **Collisions**: the robot's collision geoms are hidden (group 3) and collide only with
  scene geoms: every geom of the scene file is an obstacle, robot self-collisions and
  scene-scene contacts are not computed. The base link is welded to the world, like the
  table it stands on, so the two never make contact.
- **Sensors**, read at every step: joint positions and velocities, the position of site
  ``ee`` (on ``iiwa_link_ee``, the point :meth:`Kinematics.position` computes), and a
  contact sensor (the number of robot-scene contacts).

Scenes are MJCF files under ``torch_rwpo/robots/scenes/`` (:data:`SCENES_DIR`), in the robot base
frame; the robot is attached at the world origin with the name prefix ``iiwa/``.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torch_rwpo.kinematics import IIWA14_HOME, IIWA14_URDF
from torch_rwpo.sim._mujoco import require_mujoco

__all__ = ["BANDWIDTH_HZ", "DAMPING_RATIO", "SCENES_DIR", "TIMESTEP", "SimModel", "load_model",
           "scene_path"]

#: Built-in scenes: ``torch_rwpo/robots/scenes/<name>.xml`` ("table", "empty").
SCENES_DIR = IIWA14_URDF.parent.parent / "scenes"
#: Simulation time step (s).
TIMESTEP = 0.002
#: Natural frequency of each joint's closed position loop (Hz).
BANDWIDTH_HZ = 10.0
#: Damping ratio of each joint's closed position loop.
DAMPING_RATIO = 1.0

_PREFIX = "iiwa/"
_END_LINK = "iiwa_link_ee"
_SITE = "ee"
_ROBOT_GEOMS = 1  # contype of the robot's collision geoms, conaffinity of the scene's
_HIDDEN_GROUP = 3


@dataclass(frozen=True, eq=False)
class SimModel:
    """A compiled model with what :func:`~torch_rwpo.sim.execute` needs to read it.

    Attributes
    ----------
    model : mujoco.MjModel
        The compiled model (do not modify it: models are cached per scene file).
    scene : Path
        The scene file.
    joint_names : tuple of str
        The URDF's movable joints, in the order of ``q`` (that of :class:`Kinematics`).
    lower, upper, velocity_limit, effort_limit : numpy.ndarray
        ``(7,)`` the URDF's limits (rad, rad/s, N m).
    kp, kv : numpy.ndarray
        ``(7,)`` the servo gains (N m/rad, N m s/rad).
    qpos_adr : numpy.ndarray
        ``(7,)`` the joints' entries of ``qpos``.
    ctrl_adr : numpy.ndarray
        ``(7,)`` each actuator's first control: its position setpoint, followed by its
        velocity setpoint.
    link_of_body : dict of int to str
        Robot link name of each robot body id.
    """

    model: object
    scene: Path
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

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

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


def load_model(scene: str | Path = "table") -> SimModel:
    """The iiwa attached to ``scene``, compiled (cached per file and modification time).

    Parameters
    ----------
    scene : str or Path
        A built-in scene name ("table", "empty") or an MJCF file in the robot base frame.

    Returns
    -------
    SimModel

    Raises
    ------
    FileNotFoundError
        If ``scene`` is not a built-in name or an existing file.
    ValueError
        If MuJoCo cannot parse or compile the scene (the message names the file).
    """
    path = scene_path(scene)
    try:
        return _load_model(path, path.stat().st_mtime_ns)
    except ValueError as err:
        if str(path) in str(err):
            raise
        raise ValueError(f"scene {str(path)!r}: MuJoCo could not load it: "
                         f"{' '.join(str(err).split())}") from err


def _urdf_limits(root: ET.Element) -> dict[str, tuple[float, float]]:
    """``{joint: (velocity limit, effort limit)}`` of the URDF's movable joints."""
    limits = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") != "fixed" and limit is not None:
            limits[joint.get("name")] = (float(limit.get("velocity")), float(limit.get("effort")))
    return limits


def _robot_spec(mujoco, root: ET.Element, limits: dict[str, tuple[float, float]]):
    """The URDF ``root`` as an MjSpec: torque limits, gravity compensation, hidden collision
    geoms that collide with the scene only, and the end-effector site."""
    # MuJoCo's URDF extension element: keep static links and visual geoms
    extension = ET.Element("mujoco")
    ET.SubElement(extension, "compiler", discardvisual="false", fusestatic="false")
    root.insert(0, extension)
    robot = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    for joint in robot.joints:
        effort = limits[joint.name][1]
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = [-effort, effort]
        joint.actgravcomp = True
    for body in robot.bodies:
        body.gravcomp = 1.0
    for geom in robot.geoms:
        if geom.contype or geom.conaffinity:  # a collision geom (visual ones have neither)
            geom.group, geom.contype, geom.conaffinity = _HIDDEN_GROUP, _ROBOT_GEOMS, 0
    robot.body(_END_LINK).add_site(name=_SITE)
    return robot


def _add_sensors(mujoco, spec, joint_names: tuple[str, ...]) -> None:
    """Joint positions "q:<joint>" and velocities "qd:<joint>", site "ee", "contact"."""
    joint = mujoco.mjtObj.mjOBJ_JOINT
    for kind, sensor in (("q", mujoco.mjtSensor.mjSENS_JOINTPOS),
                         ("qd", mujoco.mjtSensor.mjSENS_JOINTVEL)):
        for name in joint_names:
            spec.add_sensor(name=f"{kind}:{name}", type=sensor, objtype=joint,
                            objname=_PREFIX + name)
    spec.add_sensor(name="ee", type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=_PREFIX + _SITE)
    # no matching criterion: every contact, and the robot's are the only ones computed
    contact = spec.add_sensor(name="contact", type=mujoco.mjtSensor.mjSENS_CONTACT)
    contact.intprm = [1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND), 0, 1]  # "found"


def _servo_gains(mujoco, model, qpos_adr: np.ndarray,
                 dof_adr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(kp, kv)``: the closed loop of :data:`BANDWIDTH_HZ` for ``M_ii`` at home."""
    data = mujoco.MjData(model)
    data.qpos[qpos_adr] = IIWA14_HOME
    mujoco.mj_forward(model, data)
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    m_ii = np.diag(inertia)[dof_adr]
    w = 2 * math.pi * BANDWIDTH_HZ
    return m_ii * w * w, 2 * DAMPING_RATIO * m_ii * w


@functools.lru_cache(maxsize=8)
def _load_model(path: Path, mtime_ns: int) -> SimModel:
    mujoco = require_mujoco()
    root = ET.parse(IIWA14_URDF).getroot()
    limits = _urdf_limits(root)
    robot = _robot_spec(mujoco, root, limits)
    joint_names = tuple(j.name for j in robot.joints)
    links = [b.name for b in robot.bodies if b.name != "world"]

    spec = mujoco.MjSpec.from_file(str(path))
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 0, _ROBOT_GEOMS
    spec.worldbody.add_frame().attach_body(robot.body(links[0]), _PREFIX, "")
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    actuators = [spec.add_actuator(name=name, target=_PREFIX + name,
                                   trntype=mujoco.mjtTrn.mjTRN_JOINT) for name in joint_names]
    for act in actuators:
        act.set_to_pid(kp=1.0, kv=0.0)  # a placeholder until the inertia is known
    _add_sensors(mujoco, spec, joint_names)
    model = spec.compile()
    jnt = [model.joint(_PREFIX + n).id for n in joint_names]
    qpos_adr, dof_adr = model.jnt_qposadr[jnt].copy(), model.jnt_dofadr[jnt].copy()
    kp, kv = _servo_gains(mujoco, model, qpos_adr, dof_adr)
    for act, p, v in zip(actuators, kp, kv, strict=True):
        act.set_to_pid(kp=float(p), kv=float(v))
    model = spec.compile()

    velocity, effort = (np.array([limits[n][i] for n in joint_names]) for i in (0, 1))
    return SimModel(model=model, scene=path, joint_names=joint_names,
                    lower=model.jnt_range[jnt, 0].copy(), upper=model.jnt_range[jnt, 1].copy(),
                    velocity_limit=velocity, effort_limit=effort, kp=kp, kv=kv,
                    qpos_adr=qpos_adr,
                    ctrl_adr=model.actuator_ctrladr[[model.actuator(n).id
                                                     for n in joint_names]].copy(),
                    link_of_body={model.body(_PREFIX + link).id: link for link in links})
