"""The robot's MjSpec, built from the description file that :class:`Kinematics` reads.

One source of truth for the kinematics: MuJoCo compiles the same file (a
:class:`~torch_rwpo.kinematics.source.RobotSource`), URDF or MJCF. What a description as
it ships may hold that MuJoCo cannot load, or that the check replaces, is handled here:

- **URDF**: the validated document (:mod:`~torch_rwpo.kinematics.description`) with its
  ``<link>``, ``<joint>`` and ``<material>`` elements only (no ``<transmission>``,
  ``<gazebo>``, ``<ros2_control>``), compiled with ``fusestatic="false"`` (every link stays
  a body, so the end link has one) and ``discardvisual="false"`` (visual geoms are kept for
  rendering). Mesh files are resolved: ``package://PKG/...`` against the folders above the
  file (one named PKG, or holding PKG) and ``ROS_PACKAGE_PATH``, ``file://`` and absolute
  paths as they are, relative paths against the file's folder. A mesh that is not found,
  or in a format MuJoCo cannot read (it reads OBJ, binary STL and MSH; not COLLADA ``.dae``
  or ASCII STL), is left out. Mimic joints become MuJoCo joint equalities.
- **MJCF**: the file as MuJoCo reads it, without its actuators, sensors and keyframes
  (the check adds its own servos and sensors); meshes and textures whose file is missing
  are left out (materials lose the missing textures), and so are the geoms that need a
  missing mesh: mesh geoms, and primitives that fit their size to it (Menagerie's
  ``<geom class="collision" mesh="link1"/>``) unless they give their own size, which they
  then keep. Files that are not regular (named pipes) are refused before MuJoCo reads them.
- **Stand-ins**: a link whose every geometry needs a mesh that is left out gets grey
  capsules from its origin to each child joint (a sphere where there is none), visible
  and colliding, so the robot can be seen and its contacts found (links without any
  geometry in the description, such as flange or tool frames, stay without).
  :attr:`RobotSpec.stand_ins` names those links.
- **Limits**: position limits as MuJoCo compiles them; velocity and effort limits from the
  URDF ``<limit>`` (from MJCF: the joint's ``actfrcrange`` or its actuator's force range;
  MJCF has no velocity limits). A limit that is missing (or 0) is infinite:
  :attr:`RobotSpec.unknown_limits` says which, and the check cannot enforce them.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from torch_rwpo._checks import one_line
from torch_rwpo.kinematics.description import child_elements, parse_urdf
from torch_rwpo.kinematics.mjcf import asset_present, check_included_files, fitted_size, mesh_names
from torch_rwpo.kinematics.source import RobotSource

__all__ = ["RobotSpec", "robot_spec"]

#: Radius of the stand-in capsules (m).
STAND_IN_RADIUS = 0.035
_STAND_IN_RGBA = (0.6, 0.6, 0.62, 1.0)
_MESH_SUFFIXES = (".obj", ".stl", ".msh")
_PHYSICAL = ("link", "joint", "material")


@dataclass(frozen=True, eq=False)
class RobotSpec:
    """A robot's MjSpec and what the check needs to know about it.

    Attributes
    ----------
    spec : mujoco.MjSpec
        The robot, not yet attached to a scene.
    base : str
        The body to attach to the scene: the chain's root link, or the topmost body above
        the chain.
    end_body : str
        The body of the end link (an MJCF site's body).
    end_pos, end_quat : tuple of float
        The end link's frame in ``end_body`` (the identity unless the end is an MJCF site).
    velocity_limit, effort_limit : dict of str to float
        Per movable joint; ``inf`` where the description has none.
    unknown_limits : tuple of str
        Notes on the limits the description lacks: ``"no velocity limits in the
        description (not enforced): joint_1, ..."``.
    stand_ins : tuple of str
        Links drawn as capsules (no usable geometry).
    missing_meshes : tuple of str
        Mesh files that were not found or cannot be read by MuJoCo.
    repairs : tuple of str
        What MuJoCo needed changed to compile the description (masses, inertias).
    """

    spec: object
    base: str
    end_body: str
    end_pos: tuple[float, float, float]
    end_quat: tuple[float, float, float, float]
    velocity_limit: dict[str, float]
    effort_limit: dict[str, float]
    unknown_limits: tuple[str, ...]
    stand_ins: tuple[str, ...]
    missing_meshes: tuple[str, ...]
    repairs: tuple[str, ...]


def robot_spec(mujoco, source: RobotSource) -> RobotSpec:
    """The MjSpec of ``source``'s robot (see the module docstring).

    Raises
    ------
    ValueError
        If the description cannot be read or MuJoCo cannot compile it (the message names
        the file).
    """
    build = _urdf_spec if source.format == "urdf" else _mjcf_spec
    name = str(source.path)
    try:
        spec, limits, missing, bare = build(mujoco, source)
    except ValueError as err:
        if name in str(err):
            raise
        raise ValueError(f"{name}: MuJoCo could not load the robot: {one_line(err)}") from err
    model, repairs = _compile(mujoco, spec, name)
    stand_ins = _add_stand_ins(mujoco, spec, model, bare)
    end_body, end_pos, end_quat = _end_frame(model, source.end_link)
    base = source.root_link or _top_body(spec, end_body)
    velocity, effort = ({j: v[i] for j, v in limits.items()} for i in (0, 1))
    unknown = tuple(f"no {kind} limits in the description (not enforced): "
                    f"{', '.join(joints)}" for kind, joints in
                    (("velocity", [j for j, v in velocity.items() if math.isinf(v)]),
                     ("effort", [j for j, v in effort.items() if math.isinf(v)])) if joints)
    return RobotSpec(spec, base, end_body, end_pos, end_quat, velocity, effort, unknown,
                     stand_ins, tuple(missing), repairs)


# ------------------------------------------------------------------------------ URDF


def _urdf_spec(mujoco, source: RobotSource):
    urdf = parse_urdf(source.path.read_bytes(), str(source.path))
    doc = etree.Element("robot", name=urdf.tree.get("name") or "robot")
    # MuJoCo's URDF extension: keep static links and visual geoms, keep the mesh paths
    etree.SubElement(doc, "mujoco").append(etree.Element(
        "compiler", discardvisual="false", fusestatic="false", strippath="false"))
    missing, bare = [], []
    limits = {}
    for elem in child_elements(urdf.tree):
        if elem.tag not in _PHYSICAL:
            continue
        elem = copy.deepcopy(elem)
        if elem.tag == "link":
            parts = len(_geometry(elem))
            missing += _resolve_meshes(elem, source.path.parent)
            if parts and not _geometry(elem):
                bare.append(elem.get("name"))
        elif elem.tag == "joint" and elem.get("type") != "fixed":
            limit = child_elements(elem, "limit")
            values = [float(limit[0].get(a, "0")) if limit else 0.0
                      for a in ("velocity", "effort")]
            limits[elem.get("name")] = tuple(v if v > 0 else math.inf for v in values)
        doc.append(elem)
    spec = mujoco.MjSpec.from_string(etree.tostring(doc, encoding="unicode"))
    return spec, limits, missing, bare


def _geometry(link) -> list:
    return [e for e in child_elements(link) if e.tag in ("visual", "collision")]


def _resolve_meshes(link, folder: Path) -> list[str]:
    """Point the link's ``<mesh>`` filenames at files MuJoCo can read, or drop the
    ``<visual>`` / ``<collision>`` that needs a missing one; returns the missing files."""
    missing = []
    for part in child_elements(link):
        if part.tag not in ("visual", "collision"):
            continue
        for mesh in part.iter("mesh"):
            filename = mesh.get("filename", "")
            path = _mesh_file(filename, folder)
            if path is None:
                missing.append(filename)
                link.remove(part)
            else:
                mesh.set("filename", str(path))
    return missing


def _mesh_file(filename: str, folder: Path) -> Path | None:
    """The readable mesh file that ``filename`` (URDF syntax) names, or None."""
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        roots = [folder, *folder.parents]
        roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)
                  if p]
        candidates = [root / rest if root.name == package else root / package / rest
                      for root in roots]
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://"):])]
    else:
        candidates = [folder / filename]
    return next((p.resolve() for p in candidates if _readable_mesh(p)), None)


def _readable_mesh(path: Path) -> bool:
    """An existing OBJ, MSH or binary STL file (MuJoCo reads no ASCII STL, no COLLADA)."""
    if not path.is_file() or path.suffix.lower() not in _MESH_SUFFIXES:
        return False
    if path.suffix.lower() != ".stl":
        return True
    with path.open("rb") as f:
        header = f.read(84)
    if len(header) < 84:
        return False
    faces = int.from_bytes(header[80:84], "little")
    return path.stat().st_size == 84 + 50 * faces  # a binary STL's exact size


# ------------------------------------------------------------------------------ MJCF


def _mjcf_spec(mujoco, source: RobotSource):
    check_included_files(source.path, str(source.path))
    spec = mujoco.MjSpec.from_file(str(source.path))
    actuator_effort = {}  # joint -> the force range of the file's actuator on it
    for act in spec.actuators:
        if (act.trntype == mujoco.mjtTrn.mjTRN_JOINT
                and act.forcelimited == mujoco.mjtLimited.mjLIMITED_TRUE):
            actuator_effort[act.target] = max(abs(v) for v in act.forcerange) * abs(act.gear[0])
    for kind in ("actuators", "sensors", "keys"):
        for element in list(getattr(spec, kind)):
            spec.delete(element)
    missing = []
    absent = []
    for mesh in list(spec.meshes):
        if not asset_present(spec, mesh.file, spec.meshdir):
            missing.append(mesh.file)
            absent.append(mesh)
    absent_names = mesh_names(absent)
    for mesh in absent:
        spec.delete(mesh)
    bare = {}  # the bodies that lost geoms, in the file's order
    for geom in list(spec.geoms):
        if geom.meshname not in absent_names:
            continue
        if geom.type != mujoco.mjtGeom.mjGEOM_MESH and fitted_size(mujoco, geom):
            geom.meshname = ""  # a primitive fitted to the mesh: the size the file gives
        else:  # a mesh, or a primitive fitted to one, without the file
            bare[geom.parent.name] = None
            spec.delete(geom)
    bare = [b for b in bare if not list(spec.body(b).geoms)]
    textures = [t for t in spec.textures if not asset_present(spec, t.file, spec.texturedir)]
    gone = {t.name for t in textures}
    missing += [t.file for t in textures]
    for texture in textures:
        spec.delete(texture)
    for material in spec.materials:  # untextured where the texture file is missing
        material.textures = [t if t not in gone else "" for t in material.textures]
    limits = {}
    for joint in spec.joints:
        if joint.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            continue
        effort = (max(abs(v) for v in joint.actfrcrange)
                  if joint.actfrclimited == mujoco.mjtLimited.mjLIMITED_TRUE
                  else actuator_effort.get(joint.name, 0.0))
        limits[joint.name] = (math.inf, effort if effort > 0 else math.inf)
    return spec, limits, missing, bare


# ------------------------------------------------------------------------------ both


#: MuJoCo's remedies for what descriptions as they ship often have wrong: the words of
#: its error, the compiler settings that fix it, and what the check then reports.
_REPAIRS = (
    ("mass and inertia", {"boundmass": 1e-3, "boundinertia": 1e-6},
     "moving links without mass were given 1 g"),
    ("balanceinertia", {"balanceinertia": True},
     "inertias that violate the triangle inequality were balanced"),
)


def _compile(mujoco, spec, name: str):
    """``(model, repairs)``: ``spec`` compiled, with the :data:`_REPAIRS` that MuJoCo
    asked for applied."""
    repairs = []
    while True:
        try:
            return spec.compile(), tuple(repairs)
        except ValueError as err:
            fix = next((r for r in _REPAIRS if r[0] in str(err) and r[2] not in repairs),
                       None)
            if fix is None:
                raise ValueError(f"{name}: MuJoCo could not compile the robot: "
                                 f"{one_line(err)}") from err
        for key, value in fix[1].items():
            setattr(spec.compiler, key, value)
        repairs.append(fix[2])


def _add_stand_ins(mujoco, spec, model, names) -> tuple[str, ...]:
    """Capsules along the links ``names``; ``model`` is ``spec`` compiled (child positions
    as MuJoCo resolves them)."""
    names = [n for n in names if n]
    for body in (spec.body(n) for n in names):
        ends = [model.body_pos[model.body(child.name).id].copy() for child in body.bodies]
        ends = [e for e in ends if np.linalg.norm(e) > 1e-3]
        for end in ends:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, *end],
                          size=[STAND_IN_RADIUS, 0, 0], rgba=_STAND_IN_RGBA, density=100.0)
        if not ends:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[STAND_IN_RADIUS, 0, 0],
                          rgba=_STAND_IN_RGBA, density=100.0)
    return tuple(names)


def _end_frame(model, end_link: str):
    """``(body, pos, quat)`` of the end link: a body, or an MJCF site on its body."""
    try:
        model.body(end_link)
    except KeyError:
        site = model.site(end_link)
        return (model.body(int(site.bodyid[0])).name, tuple(map(float, site.pos)),
                tuple(map(float, site.quat)))
    return end_link, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)


def _top_body(spec, body_name: str) -> str:
    """The child of the world body that holds ``body_name``."""
    body = spec.body(body_name)
    while body.parent != spec.worldbody:
        body = body.parent
    return body.name
