"""The robot's collision model from its own description file: capsules in the links' frames.

:meth:`RobotCollision.from_kinematics` reads the collision geometry of every link of a
:class:`~torch_rwpo.kinematics.robot.Kinematics` chain from the file the chain came from
(``Kinematics.source``): a URDF's ``<collision>`` elements, an MJCF file's colliding geoms
(``contype`` or ``conaffinity`` not 0). Every primitive becomes a capsule (a segment and a
radius, :mod:`~torch_rwpo.collision.distances`) in its link's frame:

- a sphere, a capsule: exactly;
- a cylinder (radius r, half-length h): the capsule on its axis with half-length h and
  radius r, which contains it and adds the round caps, r beyond each flat end at the axis;
- a box (half-extents, sorted h1 >= h2 >= h3): the capsule along its longest axis with
  half-length h1 and radius ``sqrt(h2^2 + h3^2)``, which contains it (it reaches
  ``sqrt(h2^2 + h3^2) - h3`` beyond the box's thinnest side, and as far beyond its ends);
- a mesh whose file is there (OBJ or STL, read with NumPy; in MJCF as MuJoCo loads it): the
  capsule along the vertices' principal axis with the smallest radius that contains every
  vertex and the shortest segment for it (so it contains the mesh's convex hull); a sphere
  about the vertices' bounding box's centre where that is smaller. On the test robots'
  meshes the capsules hold 1.2 to 1.75 times their convex hulls' volume (docs/robots.md);
- a mesh whose file is not there: left out, with a
  :class:`~torch_rwpo.kinematics.mjcf.MissingMeshWarning` naming it.

Self-collision: :func:`self_collision_pairs` keeps the link pairs that can collide, as
MoveIt's setup assistant writes an SRDF: it drops adjacent links (a joint between them,
fixed joints merged), pairs that collide in every sampled configuration (always), and pairs
that collide in none (never). ``self_pairs=`` overrides the computed list.
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from torch_rwpo.collision.distances import capsule_capsule
from torch_rwpo.kinematics.frames import LinkFrames
from torch_rwpo.kinematics.mjcf import MissingMeshWarning

__all__ = ["Primitive", "RobotCollision", "bounding_capsule", "read_collision_geometry",
           "self_collision_pairs"]


@dataclass(frozen=True)
class Primitive:
    """One collision capsule of a link, in the link's frame.

    Attributes
    ----------
    link : str
        The link (frame) it moves with.
    a, b : tuple of float
        The end points of its segment (equal for a sphere), m.
    radius : float
        m.
    source : str
        What it bounds, e.g. ``"cylinder r=0.1 h=0.079"``, ``"mesh link1.obj"``.
    """

    link: str
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float
    source: str


def bounding_capsule(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``(a, b, radius)``: a capsule that contains every point of ``vertices`` ``(V, 3)``.

    Its axis is the points' principal axis through their mean; its radius the largest
    distance of a point from that axis; its segment the shortest one along the axis that
    keeps every point within the radius. A sphere about the centre of the points' bounding
    box is returned instead where its radius is smaller.
    """
    v = np.asarray(vertices, dtype=np.float64)
    centre = v.mean(0)
    _, _, vt = np.linalg.svd(v - centre, full_matrices=False)
    axis = vt[0]
    t = (v - centre) @ axis
    rho = np.linalg.norm((v - centre) - t[:, None] * axis, axis=1)
    radius = float(rho.max())
    slack = np.sqrt(np.maximum(radius ** 2 - rho ** 2, 0.0))
    t0, t1 = float((t + slack).min()), float((t - slack).max())
    if t0 > t1:
        t0 = t1 = (t0 + t1) / 2
        radius = float(np.linalg.norm(v - (centre + t0 * axis), axis=1).max())
    mid = (v.min(0) + v.max(0)) / 2
    sphere = float(np.linalg.norm(v - mid, axis=1).max())
    if sphere < radius:
        return mid, mid, sphere
    return centre + t0 * axis, centre + t1 * axis, radius


def _read_mesh(path: Path) -> np.ndarray:
    """The vertices ``(V, 3)`` of an OBJ or STL (ASCII or binary) file."""
    data = path.read_bytes()
    if path.suffix.lower() == ".obj":
        rows = [line.split()[1:4] for line in data.decode(errors="replace").splitlines()
                if line.startswith("v ")]
        return np.array(rows, dtype=np.float64)
    if path.suffix.lower() == ".stl":
        if data[:5] == b"solid" and b"facet" in data[:1024]:
            rows = [line.split()[1:4] for line in data.decode(errors="replace").splitlines()
                    if line.strip().startswith("vertex")]
            return np.array(rows, dtype=np.float64)
        n = int.from_bytes(data[80:84], "little")
        tris = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                   ("attr", "<u2")]), count=n, offset=84)
        return tris["v"].reshape(-1, 3).astype(np.float64)
    raise ValueError(f"{path}: only OBJ and STL meshes are read, got {path.suffix!r}")


def _rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _numbers(text: str | None, n: int, default: float = 0.0) -> list[float]:
    return [float(x) for x in text.split()] if text else [default] * n


def _mesh_path(filename: str, base: Path) -> Path:
    """A mesh ``filename`` of a URDF in folder ``base``: relative to it, or
    ``package://pkg/rest`` as ``rest`` below the first folder up from it named ``pkg``, or
    else below ``base``."""
    if filename.startswith("package://"):
        pkg, _, rest = filename.removeprefix("package://").partition("/")
        for folder in (base, *base.parents):
            if folder.name == pkg:
                return folder / rest
        return base / rest
    return base / filename.removeprefix("file://")


def _capsule(link: str, rot: np.ndarray, pos: np.ndarray, kind: str, size: Sequence[float],
             source: str) -> Primitive:
    """The capsule bounding a primitive of ``kind`` (``sphere``: radius; ``capsule`` and
    ``cylinder``: radius, half-length along local z; ``box``: half-extents) at ``rot``,
    ``pos`` in the link frame."""
    if kind == "sphere":
        half, radius, axis = 0.0, size[0], np.zeros(3)
    elif kind in ("capsule", "cylinder"):
        half, radius, axis = size[1], size[0], rot[:, 2]
    else:  # box
        order = np.argsort(size)[::-1]
        half, radius = size[order[0]], math.hypot(size[order[1]], size[order[2]])
        axis = rot[:, order[0]]
    a, b = pos - half * axis, pos + half * axis
    return Primitive(link, tuple(a.tolist()), tuple(b.tolist()), float(radius), source)


def _from_urdf(path: Path, links: Sequence[str]) -> tuple[list[Primitive], list[str]]:
    root = ET.parse(path).getroot()
    prims, missing = [], []
    for link in root.iter("link"):
        name = link.get("name")
        if name not in links:
            continue
        for k, col in enumerate(link.findall("collision")):
            origin = col.find("origin")
            xyz = np.array(_numbers(None if origin is None else origin.get("xyz"), 3))
            rot = _rpy_matrix(_numbers(None if origin is None else origin.get("rpy"), 3))
            geom = col.find("geometry")
            shape = None if geom is None or not len(geom) else geom[0]
            if shape is None:
                continue
            tag = shape.tag
            label = f"{name} collision {k}: {tag}"
            if tag == "sphere":
                prims.append(_capsule(name, rot, xyz, "sphere", [float(shape.get("radius"))],
                                      label))
            elif tag in ("cylinder", "capsule"):
                prims.append(_capsule(name, rot, xyz, tag, [float(shape.get("radius")),
                                                            float(shape.get("length")) / 2],
                                      label))
            elif tag == "box":
                prims.append(_capsule(name, rot, xyz, "box",
                                      [x / 2 for x in _numbers(shape.get("size"), 3)], label))
            elif tag == "mesh":
                file = _mesh_path(shape.get("filename", ""), path.parent)
                if not file.is_file():
                    missing.append(f"{label} {shape.get('filename')}")
                    continue
                scale = np.array(_numbers(shape.get("scale"), 3, 1.0))
                v = _read_mesh(file) * scale @ rot.T + xyz
                a, b, r = bounding_capsule(v)
                prims.append(Primitive(name, tuple(a.tolist()), tuple(b.tolist()), r,
                                       f"{label} {file.name}"))
    return prims, missing


def _from_mjcf(path: Path, links: Sequence[str]) -> tuple[list[Primitive], list[str]]:
    import mujoco

    from torch_rwpo.kinematics.mjcf import asset_present

    spec = mujoco.MjSpec.from_file(str(path))
    absent = {m.name for m in spec.meshes if not asset_present(spec, m.file, spec.meshdir)}
    missing = []
    for geom in list(spec.geoms):
        if geom.meshname in absent:
            missing.append(f"{geom.name or 'geom'} mesh {geom.meshname}")
            spec.delete(geom)
    for mesh in [m for m in spec.meshes if m.name in absent]:
        spec.delete(mesh)
    model = mujoco.compile(spec) if hasattr(mujoco, "compile") else spec.compile()
    kinds = {mujoco.mjtGeom.mjGEOM_SPHERE: "sphere", mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
             mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder", mujoco.mjtGeom.mjGEOM_BOX: "box"}
    prims = []
    for g in range(model.ngeom):
        body = model.body(model.geom_bodyid[g]).name
        if body not in links or not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        rot, pos = rot.reshape(3, 3), model.geom_pos[g].copy()
        label = f"{body} geom {model.geom(g).name or g}"
        kind = kinds.get(int(model.geom_type[g]))
        if kind is not None:
            size = model.geom_size[g]
            prims.append(_capsule(body, rot, pos, kind, list(size if kind == "box"
                                                            else size[:2]), f"{label}: {kind}"))
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            m = model.geom_dataid[g]
            start, n = model.mesh_vertadr[m], model.mesh_vertnum[m]
            a, b, r = bounding_capsule(model.mesh_vert[start:start + n] @ rot.T + pos)
            prims.append(Primitive(body, tuple(a.tolist()), tuple(b.tolist()), r,
                                   f"{label}: mesh"))
        else:
            missing.append(f"{label} (type {int(model.geom_type[g])}, not bounded)")
    return prims, missing


def read_collision_geometry(path: str | Path, links: Sequence[str], *,
                            format: str) -> list[Primitive]:
    """The collision capsules of ``links`` of a URDF (``format="urdf"``) or MJCF
    (``"mjcf"``, needs MuJoCo) file, each in its link's frame; a
    :class:`~torch_rwpo.kinematics.mjcf.MissingMeshWarning` names the meshes left out."""
    path = Path(path)
    prims, missing = (_from_urdf if format == "urdf" else _from_mjcf)(path, links)
    if missing:
        warnings.warn(f"{path.name}: {len(missing)} collision geometr"
                      f"{'ies' if len(missing) > 1 else 'y'} left out of the collision model "
                      f"(mesh files not there): {'; '.join(missing)}", MissingMeshWarning,
                      stacklevel=3)
    return prims


class RobotCollision(nn.Module):
    """Collision capsules of a robot's links, posed by all-link forward kinematics.

    Build it with :meth:`from_kinematics`. :meth:`capsules` gives the capsules' end points
    in the chain root's frame for joint-major configurations, :meth:`self_distances` the
    signed distances of the self-collision pairs.

    Parameters
    ----------
    frames : LinkFrames
        The chain's all-link forward kinematics.
    primitives : sequence of Primitive
        The capsules; their links must be frames of ``frames``.
    self_pairs : sequence of (str, str)
        Link pairs checked against each other.
    dtype, device
        Of the buffers.

    Attributes
    ----------
    primitives : tuple of Primitive
    link_index : torch.Tensor
        ``(P,)`` frame index of each primitive.
    a, b : torch.Tensor
        ``(P, 3)`` segment end points in the links' frames.
    radius : torch.Tensor
        ``(P,)``.
    pair_index : torch.Tensor
        ``(Q, 2)`` primitive index pairs of the self-collision pairs.
    reach : torch.Tensor
        ``(n_joints, P)``: a bound on the distance of every point of a primitive's segment
        from each joint's origin (0 for the joints after its link; 1 for a prismatic joint
        before it): how far the segment can move per radian (m) of that joint.
    """

    def __init__(self, frames: LinkFrames, primitives: Sequence[Primitive],
                 self_pairs: Sequence[tuple[str, str]] = (), *,
                 dtype: torch.dtype = torch.float32, device=None):
        super().__init__()
        self.frames = frames
        self.primitives = tuple(primitives)
        if not self.primitives:
            raise ValueError("the robot has no collision geometry on its chain")
        unknown = sorted({p.link for p in self.primitives} - set(frames.names))
        if unknown:
            raise ValueError(f"primitives of links not on the chain: {unknown} (chain: "
                             f"{', '.join(frames.names)})")
        index = [frames.names.index(p.link) for p in self.primitives]
        for pair in self_pairs:
            if len(pair) != 2 or not set(pair) <= set(frames.names):
                raise ValueError(f"self_pairs: {tuple(pair)} is not a pair of chain links "
                                 f"(chain: {', '.join(frames.names)})")
        self.self_pairs = tuple(tuple(sorted(p, key=frames.names.index)) for p in self_pairs)
        pairs = [(i, j) for i in range(len(index)) for j in range(i + 1, len(index))
                 if tuple(sorted((self.primitives[i].link, self.primitives[j].link),
                                 key=frames.names.index)) in self.self_pairs]
        kw = {"dtype": dtype, "device": device}
        self.register_buffer("link_index", torch.tensor(index, device=device))
        self.register_buffer("a", torch.tensor([p.a for p in self.primitives], **kw))
        self.register_buffer("b", torch.tensor([p.b for p in self.primitives], **kw))
        self.register_buffer("radius", torch.tensor([p.radius for p in self.primitives], **kw))
        self.register_buffer("pair_index", torch.tensor(pairs, dtype=torch.long,
                                                        device=device).reshape(-1, 2))
        self.register_buffer("reach", torch.tensor(_reach(frames, self.primitives), **kw))
        local_ends = ([(k, p.a) for k, p in zip(index, self.primitives, strict=True)]
                      + [(k, p.b) for k, p in zip(index, self.primitives, strict=True)])
        # the folding traced once, as FK's kernels are (in a dict: not a submodule)
        self._kernels = {"segments": torch.fx.symbolic_trace(
            lambda qT: frames.points(qT, local_ends))}

    @classmethod
    def from_kinematics(cls, kin, *, self_pairs: Sequence[tuple[str, str]] | None = None,
                        samples: int = 2000, generator: torch.Generator | None = None,
                        ) -> RobotCollision:
        """The collision model of ``kin``'s chain from its description file.

        Parameters
        ----------
        kin : Kinematics
            Loaded from a file (``kin.source``; :meth:`Kinematics.iiwa14` is).
        self_pairs : sequence of (str, str), optional
            Link pairs checked for self-collision; computed by
            :func:`self_collision_pairs` from ``samples`` random configurations by default.
        samples : int
            Configurations sampled for the self-collision pairs.
        generator : torch.Generator, optional
            Of those samples.

        Returns
        -------
        RobotCollision
            In ``kin``'s dtype and device.
        """
        if kin.source is None:
            raise ValueError("kin has no description file (kin.source is None): build the "
                             "Kinematics with from_file, from_urdf, from_mjcf or iiwa14")
        frames = kin.link_frames()
        prims = read_collision_geometry(kin.source.path, frames.names, format=kin.source.format)
        model = cls(frames, prims, (), dtype=kin.dtype, device=kin.lower.device)
        if self_pairs is None:
            self_pairs = self_collision_pairs(model, kin.lower, kin.upper, samples=samples,
                                              generator=generator)
        return cls(frames, prims, self_pairs, dtype=kin.dtype, device=kin.lower.device)

    @property
    def links(self) -> tuple[str, ...]:
        """The link of each primitive, ``(P,)``."""
        return tuple(p.link for p in self.primitives)

    def capsules(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World end points ``(M, P, 3)`` and ``(M, P, 3)`` of every capsule for
        configurations ``qT`` ``(n_joints, M)``."""
        a, b = self.segments(qT)
        return a.permute(2, 1, 0), b.permute(2, 1, 0)

    def segments(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World end points ``(3, P, M)`` and ``(3, P, M)`` of every capsule for
        configurations ``qT`` ``(n_joints, M)``, coordinate-major (the layout of FK): the
        points are folded into all-link FK (:meth:`LinkFrames.points`), traced once with
        ``torch.fx`` into straight-line code."""
        ends = self._kernels["segments"](qT)
        return ends[:, :len(self.primitives)], ends[:, len(self.primitives):]

    def self_distances(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Signed distances ``(..., Q)`` of the self-collision pairs of capsules with end
        points ``a``, ``b`` ``(..., P, 3)``."""
        i, j = self.pair_index[:, 0], self.pair_index[:, 1]
        r = self.radius.to(a)
        return capsule_capsule(a[..., i, :], b[..., i, :], r[i], a[..., j, :], b[..., j, :],
                               r[j])


def _reach(frames: LinkFrames, prims: Sequence[Primitive]) -> list[list[float]]:
    """``(n_joints, P)``: for a revolute joint before a primitive's link, the length of
    the chain of static offsets from the joint's origin to the link plus the farthest end
    point of the segment (a bound on their distance in every configuration); 1 for a
    prismatic joint; 0 after it."""
    reach = [[0.0] * len(prims) for _ in range(frames.n_joints)]
    lengths = [float(f.pos.norm()) for f in frames.specs]
    for p, prim in enumerate(prims):
        link = frames.names.index(prim.link)
        extent = max(math.hypot(*prim.a), math.hypot(*prim.b))
        for k in range(link + 1):
            f = frames.specs[k]
            if f.kind == "fixed":
                continue
            bound = 1.0 if f.kind == "prismatic" else sum(lengths[k + 1:link + 1]) + extent
            reach[f.index][p] = max(reach[f.index][p], abs(f.scale) * bound)
    return reach


def self_collision_pairs(model: RobotCollision, lower: torch.Tensor, upper: torch.Tensor, *,
                         samples: int = 2000, generator: torch.Generator | None = None,
                         ) -> list[tuple[str, str]]:
    """The link pairs worth checking for self-collision, as MoveIt's SRDF setup finds them.

    All pairs of links with collision geometry, less: adjacent links (one joint between
    them, fixed joints merged into their parent), pairs that collide in every one of
    ``samples`` configurations drawn uniformly within ``lower``, ``upper``
    ``(n_joints,)`` (unlimited joints within +-pi), and pairs that collide in none of
    them. As with MoveIt, a pair that collides in a sliver of the configurations no
    sample hit is dropped: sample more for more certainty.

    Returns
    -------
    list of (str, str)
        Link pairs in chain order.
    """
    names = model.frames.names
    movable = [f.kind != "fixed" for f in model.frames.specs]
    # the body each frame belongs to: fixed frames merge into their parent
    body = []
    for k in range(len(names)):
        body.append(k if (k == 0 or movable[k]) else body[k - 1])
    links = sorted({names.index(p.link) for p in model.primitives})
    candidates = [(i, j) for i in links for j in links if i < j
                  and body[i] != body[j] and body[j] != _next_body(body, body[i])]
    if not candidates:
        return []
    lo = torch.where(lower.isfinite(), lower, -math.pi)
    hi = torch.where(upper.isfinite(), upper, math.pi)
    u = torch.rand(samples, len(lo), generator=generator, dtype=lo.dtype)  # on the CPU
    u = u.to(lo.device)
    q = lo + (hi - lo) * u
    with torch.no_grad():
        a, b = model.capsules(q.T)  # (M, P, 3)
        link_of = [names.index(p.link) for p in model.primitives]
        result = []
        for i, j in candidates:
            pi = [p for p, k in enumerate(link_of) if k == i]
            pj = [p for p, k in enumerate(link_of) if k == j]
            ii = torch.tensor([x for x in pi for _ in pj], device=a.device)
            jj = torch.tensor([y for _ in pi for y in pj], device=a.device)
            d = capsule_capsule(a[:, ii], b[:, ii], model.radius[ii], a[:, jj], b[:, jj],
                                model.radius[jj])
            hit = (d < 0).any(-1)
            if hit.any() and not hit.all():
                result.append((names[i], names[j]))
    return result


def _next_body(body: Sequence[int], b: int) -> int:
    """The body after body ``b`` along the chain (-1 at the end)."""
    later = [x for x in body if x > b]
    return min(later) if later else -1
