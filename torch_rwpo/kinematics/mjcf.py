"""MJCF descriptions: a MuJoCo model's kinematic tree, read by MuJoCo, built by pk.

The file is read by MuJoCo's own parser (``MjSpec.from_file``: includes, defaults,
``<frame>`` elements, ``angle="degree"`` and the other compiler options, exactly as MuJoCo
reads them). The serial chain from ``root_link`` to ``end_link`` (bodies, or a site for
the end) is checked, then a *kinematic copy* of the model is compiled: without what
kinematics does not need and a file as it ships may lack or that may refer to what is
removed (mesh, height-field, texture and skin files, materials, actuators, sensors,
tendons, equality constraints, contact pairs, keyframes, the joints off the chain), and
with tiny mass bounds so that bodies left without geoms still compile. A primitive geom
that names a mesh to fit its size to it keeps the size the file gives, if any; otherwise
it is left out, with a ``UserWarning`` naming it where the mesh file is absent (as in
MuJoCo Menagerie's files without their assets). Before MuJoCo reads anything, the file and
the files it includes must be regular files (:func:`check_included_files`: a named pipe
would block MuJoCo's reader).
pytorch-kinematics' MJCF chain builder (``pytorch_kinematics.mjcf``) builds the chain from
that compiled model, with MuJoCo's float64 offsets and axes and each joint's ``ref``
folded into its offset, so the chain holds the numbers MuJoCo simulates and ``q`` is
MuJoCo's ``qpos``; joints that MuJoCo
leaves unlimited get no limits (pk would read their unused range, 0 to 0). (pk 0.10's
builder looks MuJoCo's joint types up in a table keyed by MuJoCo's enum members, which
MuJoCo 4's compiled models no longer match; the table is re-keyed by plain integers,
which match both, before the builder runs - pk's own ``build_chain_from_mjcf`` needs it
too.)

What pk's builder cannot represent is refused with a one-line ValueError that names the
file, the line and the element: a chain body with several joints, a ball or free joint
on the chain, a joint off its body's origin (pk would place it at the origin), an
unnamed body on the chain. Joints off the chain are not checked (they are not part of
the kinematics); equality constraints between chain joints are not followed (each
joint is a coordinate of ``q``).
"""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
from lxml import etree

from torch_rwpo._checks import one_line
from torch_rwpo._mujoco import require_mujoco
from torch_rwpo.kinematics.description import Problems, format_names
from torch_rwpo.kinematics.offsets import homogeneous, quat_matrix, serial_chain
from torch_rwpo.kinematics.source import check_regular_file

__all__ = ["MjcfChain", "MissingMeshWarning", "check_included_files", "read_mjcf",
           "build_chain", "asset_present", "mesh_names", "fitted_size", "describe_geom"]

_CHAIN_JOINTS = ("hinge", "slide")  # MuJoCo names; pk's revolute and prismatic
_FILE_GEOMS = ("mesh", "hfield", "sdf")  # geom types that need an asset (file)


class MissingMeshWarning(UserWarning):
    """Geoms fitted to mesh files that are not there were left out of the kinematics (which
    needs no geoms); the MuJoCo check reports the same files itself."""


class MjcfChain(NamedTuple):
    """The checked chain of an MJCF file and the model pk builds it from."""

    model: object  # the compiled kinematic copy (mujoco.MjModel)
    root: str  # the root body ("world" for the file's root)
    end: str  # the end body or site
    unlimited: frozenset[str]  # chain joints without limits


def _line(element) -> str:
    """``"line N: "`` of a spec element (from MuJoCo's ``info``), or ``""``."""
    info = getattr(element, "info", "") or ""
    return f"{info}: " if info.startswith("line ") and info != "line 0" else ""


#: Sizes a primitive geom needs (MuJoCo's ``size``), by type.
_SIZES = {"sphere": 1, "capsule": 2, "cylinder": 2, "ellipsoid": 3, "box": 3}


def asset_present(spec, file: str, assetdir: str = "") -> bool:
    """Whether the asset file ``file`` of ``spec`` (a mesh's, with ``assetdir`` its
    ``meshdir``; a texture's, ``texturedir``) is there as a regular file; an asset
    without a file (a mesh given by its vertices, a built-in texture) is.

    MuJoCo resolves ``file`` against the model file's folder and the asset folder; an
    asset of an ``<include>``-d file already carries the model's folder, so the path as
    it is counts too."""
    if not file:
        return True
    path = Path(file)
    folder = Path(spec.modelfiledir or ".")
    candidates = [path] if path.is_absolute() else [folder / (assetdir or "") / path,
                                                     folder / path, path]
    return any(p.is_file() for p in candidates)


def mesh_names(meshes) -> set[str]:
    """The names geoms refer to ``meshes`` by (a mesh without a name: its file's stem)."""
    return {m.name or Path(m.file).stem for m in meshes}


def fitted_size(mujoco, geom) -> bool:
    """Whether the primitive ``geom`` that names a mesh (to fit its size to it) has the
    sizes of its type without it (``size``, or ``fromto`` and a radius)."""
    kind = mujoco.mjtGeom(geom.type).name.removeprefix("mjGEOM_").lower()
    size = np.asarray(geom.size)
    if kind in ("capsule", "cylinder", "box", "ellipsoid") and not np.isnan(geom.fromto[0]):
        return bool(size[0] > 0)
    return kind in _SIZES and bool(np.all(size[:_SIZES[kind]] > 0))


def describe_geom(geom) -> str:
    """``'name'``, or ``an unnamed geom of body 'b'``, with its line where MuJoCo knows it."""
    what = repr(geom.name) if geom.name else f"an unnamed geom of body {geom.parent.name!r}"
    line = _line(geom).removesuffix(": ")
    return f"{what} ({line})" if line else what


def check_included_files(path, name: str) -> None:
    """Refuse an MJCF file whose ``<include>`` (or ``<model>`` asset) names a file that is
    not regular (a named pipe would block MuJoCo's reader forever), before MuJoCo reads
    any: the includes are followed through the regular files, relative to the main file's
    folder (MuJoCo's rule) and to the including file's. Files that are missing or not
    XML are left to MuJoCo to report."""
    main = Path(path)
    todo, seen = [main], set()
    while todo:
        file = todo.pop()
        if file.resolve() in seen:
            continue
        seen.add(file.resolve())
        try:
            root = etree.parse(str(file), etree.XMLParser(
                resolve_entities=False, no_network=True)).getroot()
        except (etree.LxmlError, ValueError, OSError):
            continue
        for elem in root.iter("include", "model"):
            ref = elem.get("file")
            if not ref:
                continue
            for candidate in dict.fromkeys([main.parent / ref, file.parent / ref]):
                if candidate.exists() or candidate.is_symlink():
                    check_regular_file(candidate, f"<{elem.tag} file={ref!r}> (line "
                                                  f"{elem.sourceline}):", name)
                    todo.append(candidate)


def read_mjcf(path, end_link: str, root_link: str | None, name: str) -> MjcfChain:
    """Read, check and compile the kinematic copy of the MJCF file ``path``."""
    mujoco = require_mujoco("reading an MJCF robot description")
    check_included_files(path, name)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as err:  # MuJoCo's parse errors (ValueError) name the line
        raise ValueError(f"{name}: MuJoCo could not read it as MJCF: {one_line(err)}") from err
    bodies = {b.name: b for b in spec.bodies if b.name}
    sites = {s.name: s for s in spec.sites if s.name}
    world = spec.worldbody.name or "world"
    for arg, value, allowed in (("end_link", end_link, {**bodies, **sites}),
                                ("root_link", root_link, bodies)):
        if value is not None and value not in allowed:
            kinds = "bodies or sites" if arg == "end_link" else "bodies"
            raise ValueError(f"{name}: {arg} {value!r} is not a named body"
                             f"{' or site' if arg == 'end_link' else ''} of the MJCF; "
                             f"available {kinds}: {format_names(list(allowed))}")
    end_body = sites[end_link].parent if end_link in sites and end_link not in bodies \
        else bodies[end_link]
    path_up = [end_body]  # from the end body up to the world body
    while path_up[-1].name != world:
        path_up.append(path_up[-1].parent)
    names_up = [b.name for b in path_up]
    base = world if root_link is None else root_link
    if base not in names_up:
        raise ValueError(f"{name}: no path from root_link {base!r} to end_link {end_link!r}: "
                         f"root_link {base!r} is not on the path from the world body to "
                         f"end_link; bodies on that path: "
                         f"{', '.join(reversed([n or '(unnamed)' for n in names_up]))}")
    chain_bodies = path_up[:names_up.index(base)]  # the bodies whose joints are in the chain
    problems = Problems()
    chain_joints = []
    for body in reversed(chain_bodies):
        where = f"body {body.name!r}" if body.name else "a body"
        if not body.name:
            problems.add(None, f"{_line(body)}a body on the chain to {end_link!r} has no name "
                               f"(pytorch-kinematics names frames by body names): name it")
        joints = list(body.joints)
        if len(joints) > 1:
            problems.add(None, f"{_line(body)}{where} has {len(joints)} joints "
                               f"({', '.join(repr(j.name) for j in joints)}); a chain body "
                               f"needs one joint at most: nest a body per joint")
        for joint in joints:
            kind = mujoco.mjtJoint(joint.type).name.removeprefix("mjJNT_").lower()
            jwhere = f"joint {joint.name!r}" if joint.name else f"the joint of {where}"
            if kind not in _CHAIN_JOINTS:
                problems.add(None, f"{_line(joint)}{jwhere} on the chain is a {kind} joint; "
                                   f"Kinematics supports hinge and slide joints")
            elif not joint.name:
                problems.add(None, f"{_line(joint)}{jwhere} on the chain has no name: name it")
            if np.any(np.asarray(joint.pos) != 0):
                problems.add(None, f"{_line(joint)}{jwhere} sits at pos "
                                   f"{' '.join(f'{x:g}' for x in joint.pos)} off its body's "
                                   f"origin, which pytorch-kinematics' MJCF reader does not "
                                   f"represent: move the body frame onto the joint (body pos) "
                                   f"and give the joint pos=\"0 0 0\"")
            chain_joints.append(joint)
    problems.raise_if_any(name)
    if not chain_joints:
        raise ValueError(f"{name}: the chain from {base!r} to {end_link!r} has no movable "
                         f"joints")
    model = _compile_kinematic_copy(mujoco, spec, {j.name for j in chain_joints}, name)
    unlimited = frozenset(j.name for j in chain_joints
                          if not model.jnt_limited[model.joint(j.name).id])
    return MjcfChain(model, base, end_link, unlimited)


def _user_stacklevel() -> int:
    """The ``stacklevel`` that points a warning issued by the caller at the first frame
    outside ``torch_rwpo`` (the user's call of ``Kinematics.from_file`` or the like)."""
    package = str(Path(__file__).resolve().parents[1])
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_code.co_filename.startswith(package):
        frame, level = frame.f_back, level + 1
    return level


def _compile_kinematic_copy(mujoco, spec, chain_joints: set[str], name: str):
    """``spec`` compiled without assets, physics extras and the joints off the chain."""
    for geom in spec.geoms:
        geom.material = ""
    for site in spec.sites:
        site.material = ""
    absent = mesh_names([m for m in spec.meshes
                               if not asset_present(spec, m.file, spec.meshdir)])
    dropped = []
    for geom in list(spec.geoms):
        if mujoco.mjtGeom(geom.type).name.removeprefix("mjGEOM_").lower() in _FILE_GEOMS:
            spec.delete(geom)
        elif geom.meshname and fitted_size(mujoco, geom):
            geom.meshname = ""  # the size the file gives
        elif geom.meshname:  # a primitive fitted to a mesh that the copy does not load
            if geom.meshname in absent:
                dropped.append(describe_geom(geom))
            spec.delete(geom)
    if dropped:
        warnings.warn(f"{name}: {len(dropped)} geom{'s' * (len(dropped) > 1)} fitted to mesh "
                      f"files that are not there left out of the kinematics (which needs no "
                      f"geoms): {format_names(dropped)}", MissingMeshWarning,
                      stacklevel=_user_stacklevel())
    for kind in ("actuators", "sensors", "tendons", "equalities", "pairs", "excludes", "keys",
                 "meshes", "hfields", "skins", "textures", "materials"):
        for element in list(getattr(spec, kind, ())):
            spec.delete(element)
    for joint in list(spec.joints):
        if joint.name not in chain_joints:
            spec.delete(joint)
    spec.compiler.boundmass = 1e-9
    spec.compiler.boundinertia = 1e-12
    try:
        return spec.compile()
    except Exception as err:
        raise ValueError(f"{name}: MuJoCo could not compile its kinematic tree: "
                         f"{one_line(err)}") from err


def _offsets(model) -> dict[str, dict[str, np.ndarray]]:
    """The float64 offsets of ``model``'s bodies, sites and chain joints for
    :func:`~torch_rwpo.kinematics.offsets.serial_chain`; a joint's ``ref`` (its value in
    the pose the file describes) becomes a joint offset: rotation by ``-ref`` about a
    hinge's axis, translation by ``-ref`` along a slide's, so that ``q`` is MuJoCo's
    ``qpos``."""
    offsets: dict[str, dict[str, np.ndarray]] = {"link": {}, "joint": {}, "axis": {}}
    for i in range(model.nbody):
        offsets["link"][model.body(i).name] = homogeneous(quat_matrix(model.body_quat[i]),
                                                          model.body_pos[i])
    for i in range(model.nsite):
        offsets["link"].setdefault(model.site(i).name, homogeneous(
            quat_matrix(model.site_quat[i]), model.site_pos[i]))
    for j in range(model.njnt):
        name, axis = model.joint(j).name, np.asarray(model.jnt_axis[j], dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
        ref = float(model.qpos0[model.jnt_qposadr[j]])
        offsets["axis"][name] = axis
        if model.jnt_type[j] == 3:  # mjJNT_HINGE: Rodrigues' rotation by -ref
            kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                           [-axis[1], axis[0], 0]])
            rot = np.eye(3) - math.sin(ref) * kx + (1 - math.cos(ref)) * (kx @ kx)
            offsets["joint"][name] = homogeneous(rot)
        else:  # mjJNT_SLIDE (chain joints are hinges or slides)
            offsets["joint"][name] = homogeneous(pos=-ref * axis)
    return offsets


def build_chain(chain: MjcfChain):
    """pytorch-kinematics' serial chain of ``chain`` (float64, CPU), its offsets and
    axes MuJoCo's float64 numbers (:mod:`~torch_rwpo.kinematics.offsets`)."""
    import pytorch_kinematics as pk
    from pytorch_kinematics import mjcf as pk_mjcf

    # pk keys its joint types by MuJoCo's enum members, and looks them up with a compiled
    # model's numpy integers, which MuJoCo 4's enums do not compare equal to: key them by
    # plain integers, which equal both
    types = {int(kind): name for kind, name in pk_mjcf.JOINT_TYPE_MAP.items()}
    pk_mjcf.JOINT_TYPE_MAP.clear()
    pk_mjcf.JOINT_TYPE_MAP.update(types)
    model = chain.model
    world = model.body(0)
    root = pk.Frame(world.name, link=pk.Link(world.name, offset=pk.Transform3d(
        rot=world.quat, pos=world.pos)), joint=pk.Joint())
    pk_mjcf._build_chain_recurse(model, root, world)  # pk's MJCF builder, on our model
    serial = serial_chain(pk.Chain(root), chain.end,
                          "" if chain.root == world.name else chain.root, _offsets(model))
    for frame_name in serial.get_frame_names(exclude_fixed=True):
        joint = serial.find_frame(frame_name).joint
        if joint.name in chain.unlimited:
            joint.limits = None
    return serial
