"""The obstacles the robot must keep clear of: a scene of planes, boxes, spheres, capsules
and cylinders, from Python or from a MuJoCo scene file.

:meth:`Scene.from_mjcf` reads the same files the MuJoCo check simulates
(:func:`torch_rwpo.sim.model.scene_path`: ``"table"``, ``"empty"`` or a path), so what the
planner avoids is what MuJoCo checks: every colliding geom fixed to the world becomes an
obstacle, in the robot's root-link frame (the frame scene files are written in). A geom
the scene cannot model (an ellipsoid, a mesh, a height field, or a geom on a moving body)
is listed in :attr:`Scene.unmodelled` and warned about, and the MuJoCo check names the
contacts with it (:attr:`torch_rwpo.sim.report.ExecutionReport.unplanned_contacts`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from torch_rwpo.collision import distances as D

__all__ = ["KINDS", "Obstacle", "Scene", "SCENES"]

#: The obstacle kinds, in the order :class:`Scene` keeps them.
KINDS = ("plane", "box", "sphere", "capsule", "cylinder")

#: The folder of the built-in scene files (those of the MuJoCo check),
#: ``torch_rwpo/robots/scenes/``.
#:
#: :meta hide-value:
SCENES = Path(__file__).resolve().parents[1] / "robots" / "scenes"

_IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass(frozen=True)
class Obstacle:
    """One obstacle: a primitive at a pose.

    Attributes
    ----------
    name : str
    kind : {"plane", "box", "sphere", "capsule", "cylinder"}
    position : tuple of float
        Its centre (a point of a plane), m.
    rotation : tuple of tuple of float
        3x3, columns its axes (a plane's normal, a capsule's and a cylinder's axis: the
        third).
    size : tuple of float
        ``plane``: (); ``box``: half-extents (3); ``sphere``: radius (1); ``capsule``,
        ``cylinder``: radius and half-length (2).
    """

    name: str
    kind: str
    position: tuple[float, float, float]
    rotation: tuple[tuple[float, ...], ...] = _IDENTITY
    size: tuple[float, ...] = ()

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"obstacle {self.name!r}: kind must be one of {list(KINDS)}, got "
                             f"{self.kind!r}")
        n = {"plane": 0, "box": 3, "sphere": 1, "capsule": 2, "cylinder": 2}[self.kind]
        size = tuple(float(x) for x in self.size)
        if len(size) != n or not all(math.isfinite(x) and x > 0 for x in size):
            raise ValueError(f"obstacle {self.name!r}: a {self.kind} needs {n} sizes > 0, got "
                             f"{self.size}")
        position = tuple(float(x) for x in self.position)
        rot = torch.tensor(self.rotation, dtype=torch.float64)
        if len(position) != 3 or rot.shape != (3, 3):
            raise ValueError(f"obstacle {self.name!r}: position must be 3 numbers and "
                             f"rotation 3x3, got {len(position)} and {tuple(rot.shape)}")
        if not torch.allclose(rot.T @ rot, torch.eye(3, dtype=torch.float64), atol=1e-6):
            raise ValueError(f"obstacle {self.name!r}: rotation must be orthonormal")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "rotation", tuple(tuple(r) for r in rot.tolist()))

    @classmethod
    def plane(cls, name: str, point: Sequence[float], normal: Sequence[float]) -> Obstacle:
        """The half space below the plane through ``point`` with unit ``normal``."""
        n = torch.tensor(normal, dtype=torch.float64)
        n = n / n.norm()
        helper = torch.tensor([1.0, 0, 0] if abs(float(n[0])) < 0.9 else [0, 1.0, 0],
                              dtype=torch.float64)
        x = torch.linalg.cross(helper, n)
        x = x / x.norm()
        rot = torch.stack([x, torch.linalg.cross(n, x), n], 1)
        return cls(name, "plane", tuple(point), tuple(map(tuple, rot.tolist())))

    @classmethod
    def capsule_between(cls, name: str, start: Sequence[float], end: Sequence[float],
                        radius: float) -> Obstacle:
        """The capsule of ``radius`` around the segment ``start``-``end``."""
        s, e = (torch.tensor(x, dtype=torch.float64) for x in (start, end))
        axis = e - s
        half = float(axis.norm()) / 2
        plane = cls.plane(name, (0, 0, 0), axis.tolist())
        return cls(name, "capsule", tuple(((s + e) / 2).tolist()), plane.rotation,
                   (radius, half))


class Scene(nn.Module):
    """Obstacles, as tensors per kind, and their signed distances to robot capsules.

    Parameters
    ----------
    obstacles : sequence of Obstacle
        Kept in the order of :data:`KINDS` (then as given): :attr:`names` is that order.
    unmodelled : sequence of str
        Names of geoms of the source file that the scene does not model.
    dtype, device
        Of the buffers (``.to()`` moves them).

    Attributes
    ----------
    names : tuple of str
        ``(O,)`` the obstacles, in the order of the last dim of :meth:`distances`.
    unmodelled : tuple of str
    bound_center, bound_half : torch.Tensor
        ``(3, O - planes)`` buffers, coordinate-major: the centres and half-extents of the
        axis-aligned boxes around the obstacles that are not planes, in the order of
        :attr:`names` (the planes come first there).
    """

    def __init__(self, obstacles: Sequence[Obstacle], *, unmodelled: Sequence[str] = (),
                 dtype: torch.dtype = torch.float32, device=None):
        super().__init__()
        groups = {k: [o for o in obstacles if o.kind == k] for k in KINDS}
        self.obstacles = tuple(o for k in KINDS for o in groups[k])
        self.names = tuple(o.name for o in self.obstacles)
        self.unmodelled = tuple(unmodelled)
        self._counts = tuple(len(groups[k]) for k in KINDS)
        kw = {"dtype": dtype, "device": device}
        for k in KINDS:
            g = groups[k]
            self.register_buffer(f"{k}_position", torch.tensor(
                [o.position for o in g], **kw).reshape(len(g), 3))
            self.register_buffer(f"{k}_rotation", torch.tensor(
                [o.rotation for o in g], **kw).reshape(len(g), 3, 3))
            width = {"plane": 0, "box": 3, "sphere": 1, "capsule": 2, "cylinder": 2}[k]
            self.register_buffer(f"{k}_size", torch.tensor(
                [o.size for o in g], **kw).reshape(len(g), width))
        # the capsules' segments' end points, coordinate-major (6, capsules): 3 + 3
        axis = self.capsule_rotation[:, :, 2] * self.capsule_size[:, 1:]
        self.register_buffer("_capsule_ends", torch.cat(
            [self.capsule_position - axis, self.capsule_position + axis], 1).T.contiguous())
        solids = [_bounds(o) for o in self.obstacles[self._counts[0]:]]  # not the planes
        lo, hi = (torch.tensor([x[k] for x in solids], dtype=torch.float64).reshape(-1, 3).T
                  for k in (0, 1))  # (3, O - planes) each
        self.register_buffer("bound_center", ((lo + hi) / 2).to(**kw).contiguous())
        self.register_buffer("bound_half", ((hi - lo) / 2).to(**kw).contiguous())

    def __len__(self) -> int:
        return len(self.obstacles)

    @classmethod
    def from_mjcf(cls, scene: str | Path, *, dtype: torch.dtype = torch.float32,
                  device=None) -> Scene:
        """The obstacles of a MuJoCo scene file (needs MuJoCo, the extra ``sim``).

        Parameters
        ----------
        scene : str or Path
            A built-in scene (``"table"``, ``"empty"``: :data:`SCENES`) or an MJCF file.
            Every geom fixed to the world (on a body without joints, or the world body)
            with ``contype`` or ``conaffinity`` not 0 is an obstacle named as in the file
            (``geom<index>`` if it has no name), at its pose after ``mj_kinematics``.

        Returns
        -------
        Scene
            With :attr:`unmodelled` the geoms it leaves out, also warned about.
        """
        import mujoco

        path = Path(scene)
        if isinstance(scene, str) and path.suffix == "" and len(path.parts) == 1:
            path = SCENES / f"{scene}.xml"
        if not path.is_file():
            builtin = sorted(p.stem for p in SCENES.glob("*.xml"))
            raise FileNotFoundError(f"scene {str(scene)!r}: no such file {path} (built-in "
                                    f"scenes: {', '.join(builtin)})")
        model = mujoco.MjModel.from_xml_path(str(path))
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        kinds = {int(mujoco.mjtGeom.mjGEOM_PLANE): "plane", int(mujoco.mjtGeom.mjGEOM_BOX): "box",
                 int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
                 int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
                 int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder"}
        obstacles, unmodelled = [], []
        for g in range(model.ngeom):
            if not (model.geom_contype[g] or model.geom_conaffinity[g]):
                continue
            name = model.geom(g).name or f"geom{g}"
            kind = kinds.get(int(model.geom_type[g]))
            if kind is None or model.body_weldid[model.geom_bodyid[g]] != 0:
                unmodelled.append(name)
                continue
            size = model.geom_size[g]
            size = {"plane": (), "box": tuple(size), "sphere": (size[0],)}.get(
                kind, (size[0], size[1]))
            rot = data.geom_xmat[g].reshape(3, 3)
            obstacles.append(Obstacle(name, kind, tuple(data.geom_xpos[g]),
                                      tuple(map(tuple, rot)), size))
        if unmodelled:
            warnings.warn(f"{path.name}: {len(unmodelled)} geoms not modelled by the planner's "
                          f"scene (not a plane, box, sphere, capsule or cylinder fixed to the "
                          f"world): {', '.join(unmodelled)}", stacklevel=2)
        return cls(obstacles, unmodelled=unmodelled, dtype=dtype, device=device)

    def _kind_distances(self, kind: str, a: torch.Tensor, b: torch.Tensor, r: torch.Tensor,
                        which) -> torch.Tensor:
        """Signed distances of capsules ``a``-``b`` ``(..., 3)``, radius ``r`` ``(...)``, to
        the obstacles ``which`` (a slice or an index tensor) of ``kind``, broadcast; ``b``
        None: of spheres at ``a`` (the signed distance function at ``a``, less ``r``)."""
        pos = getattr(self, f"{kind}_position")[which]
        rot = getattr(self, f"{kind}_rotation")[which]
        size = getattr(self, f"{kind}_size")[which]
        point = b is None
        if kind == "plane":
            n = rot[..., :, 2]
            return D.capsule_plane(a, a if point else b, r, n, (n * pos).sum(-1))
        if kind == "box":
            if point:
                return D.box_sdf(D.to_local(a, pos, rot), size) - r
            return D.capsule_box(a, b, r, pos, rot, size)
        if kind == "sphere":
            return D.capsule_sphere(a, a if point else b, r, pos, size[..., 0])
        if kind == "capsule":
            axis = rot[..., :, 2] * size[..., 1:]
            return D.capsule_capsule(a, a if point else b, r, pos - axis, pos + axis,
                                     size[..., 0])
        if point:
            return D.cylinder_sdf(D.to_local(a, pos, rot), size[..., 0], size[..., 1]) - r
        return D.capsule_cylinder(a, b, r, pos, rot, size[..., 0], size[..., 1])

    def distances(self, a: torch.Tensor, b: torch.Tensor, radius: torch.Tensor) -> torch.Tensor:
        """Signed distances ``(..., P, O)`` of capsules ``a``-``b`` ``(..., P, 3)`` with
        ``radius`` ``(P,)`` to every obstacle, in the order of :attr:`names`."""
        a, b, r = a[..., :, None, :], b[..., :, None, :], radius[:, None]
        parts = [self._kind_distances(k, a, b, r, slice(None))
                 for k, n in zip(KINDS, self._counts, strict=True) if n]
        if not parts:
            return a.new_zeros(a.shape[:-2] + (0,))
        return torch.cat(parts, -1)

    def pair_distances(self, a: torch.Tensor, b: torch.Tensor | None, radius: torch.Tensor,
                       obstacle: torch.Tensor) -> torch.Tensor:
        """Signed distances ``(n,)`` of capsules ``a``-``b`` ``(n, 3)`` with ``radius``
        ``(n,)`` (``b`` None: spheres at ``a``), each to one obstacle: ``obstacle``
        ``(n,)``, indices into :attr:`names` in ascending order (the pairs a broad phase
        kept, grouped by obstacle kind).

        The split into kinds reads ``obstacle``'s values (a device synchronisation on
        CUDA), so it is for eager code; under ``torch.compile`` use :meth:`distances`.
        """
        first = [sum(self._counts[:k]) for k in range(len(KINDS))]
        starts = torch.tensor(first, device=obstacle.device)
        bounds = torch.searchsorted(obstacle, starts).tolist() + [len(obstacle)]
        parts = []
        for k, kind in enumerate(KINDS):
            lo, hi = bounds[k], bounds[k + 1]
            if hi > lo and kind == "capsule":  # coordinate-major, in few operations
                which = obstacle[lo:hi] - first[k]
                ends = self._capsule_ends.index_select(1, which)  # (6, n)
                x = a[lo:hi].T
                parts.append(D.capsule_pairs(x, x if b is None else b[lo:hi].T,
                                             radius[lo:hi], ends[:3], ends[3:],
                                             self.capsule_size[:, 0].index_select(0, which)))
            elif hi > lo:
                parts.append(self._kind_distances(kind, a[lo:hi],
                                                  None if b is None else b[lo:hi],
                                                  radius[lo:hi],
                                                  obstacle[lo:hi] - first[k]))
        return torch.cat(parts) if parts else a.new_zeros(0)


def _bounds(obstacle: Obstacle) -> tuple[list[float], list[float]]:
    """The corners of the axis-aligned box around a (non-plane) obstacle."""
    rot = torch.tensor(obstacle.rotation, dtype=torch.float64).abs()
    size = torch.tensor(obstacle.size, dtype=torch.float64)
    if obstacle.kind == "sphere":
        half = size.expand(3)
    elif obstacle.kind == "capsule":  # the segment's box, and the radius about it
        half = rot[:, 2] * size[1] + size[0]
    elif obstacle.kind == "cylinder":  # the box around the box about it
        half = rot @ torch.stack([size[0], size[0], size[1]])
    else:
        half = rot @ size
    centre = torch.tensor(obstacle.position, dtype=torch.float64)
    return (centre - half).tolist(), (centre + half).tolist()
