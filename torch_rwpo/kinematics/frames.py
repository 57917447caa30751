"""Poses of every link of a serial chain, batched and differentiable, on joint-major input.

:class:`~torch_rwpo.kinematics.robot.Kinematics` returns the end link's pose; collision
checks need every link's. :class:`LinkFrames` reads the same pytorch-kinematics chain
(its float64 offsets and axes, :mod:`~torch_rwpo.kinematics.offsets`, and the mimic
joints of the Kinematics) once, and evaluates the world pose of each frame of the chain,
root to end, fixed frames included, on configurations ``qT`` of shape
``(n_joints, M)`` (the layout of the fused kernels, :mod:`~torch_rwpo.kinematics.fused`):
rotations ``(n_frames, 3, 3, M)`` and positions ``(n_frames, 3, M)``, in the chain root's
frame. Every operation is elementwise over ``M``; there are no data-dependent branches.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import NamedTuple

import pytorch_kinematics as pk
import torch

from torch_rwpo.kinematics.folding import Value, lin, materialize, prod, rotate

__all__ = ["FrameSpec", "LinkFrames"]


class FrameSpec(NamedTuple):
    """One frame: the static transform from its parent (link and joint offsets), and its
    joint's motion (``kind`` ``"fixed"``, ``"revolute"`` or ``"prismatic"``; value
    ``scale * q[index] + shift``, along or about ``axis``)."""

    name: str
    rot: torch.Tensor  # (3, 3) float64
    pos: torch.Tensor  # (3,) float64
    kind: str
    index: int
    scale: float
    shift: float
    axis: torch.Tensor  # (3,) float64, unit
    static: tuple  # (rot, pos) as Python floats
    transposed: tuple  # Rot(x)^T = alpha + beta cos x + gamma sin x, as Python floats


class LinkFrames:
    """World poses of every frame of a serial chain.

    Parameters
    ----------
    chain : pytorch_kinematics.SerialChain
        The chain (``Kinematics.chain``).
    mimic : mapping, optional
        ``{joint: (leader, multiplier, offset)}`` as in
        :class:`~torch_rwpo.kinematics.robot.Kinematics`: mimic joints are not columns of
        ``qT``.

    Attributes
    ----------
    names : tuple of str
        The frames (link names), root to end.
    parents : tuple of int
        Index of each frame's parent frame (-1 for the root).
    n_joints : int
        Rows of ``qT``.
    specs : tuple of FrameSpec
        Each frame's static transform and joint, root to end.
    """

    def __init__(self, chain: pk.SerialChain,
                 mimic: Mapping[str, tuple[str, float, float]] | None = None):
        mimic = dict(mimic or {})
        joints = [n for n in chain.get_joint_parameter_names() if n not in mimic]
        frames = []
        for name in chain.get_frame_names(exclude_fixed=False):
            frame = chain.find_frame(name)
            acc = torch.eye(4, dtype=torch.float64)
            for offset in (frame.link.offset, frame.joint.offset):
                if offset is not None:
                    acc = acc @ offset.get_matrix()[0].to(device="cpu", dtype=torch.float64)
            kind = frame.joint.joint_type
            leader, scale, shift = mimic.get(frame.joint.name, (frame.joint.name, 1.0, 0.0))
            index = joints.index(leader) if kind != "fixed" else -1
            axis = frame.joint.axis.to(device="cpu", dtype=torch.float64).reshape(3)
            # Rodrigues: Rot(x)^T = k k^T + (I - k k^T) cos x - [k]_x sin x, and the rows of
            # -[k]_x are k x e_i
            kk = torch.outer(axis, axis)
            cross = torch.linalg.cross(axis.expand(3, 3), torch.eye(3, dtype=torch.float64))
            transposed = tuple(_floats(m) for m in (kk, torch.eye(3, dtype=torch.float64) - kk,
                                                    cross))
            frames.append(FrameSpec(name, acc[:3, :3], acc[:3, 3], kind, index, float(scale),
                                 float(shift), axis,
                                 (acc[:3, :3].tolist(), acc[:3, 3].tolist()), transposed))
        self.specs = tuple(frames)
        self.names = tuple(f.name for f in frames)
        self.parents = tuple(range(-1, len(frames) - 1))
        self.n_joints = len(joints)

    def _walk(self, qT: torch.Tensor) -> Iterator[tuple[list[list[Value]], list[Value]]]:
        """The rotation (rows) and position of every frame, root to end, as folded values
        (:mod:`~torch_rwpo.kinematics.folding`), computed only where they are used."""
        q = qT.contiguous().unbind(0)
        like = q[0]
        revolute = [f for f in self.specs if f.kind == "revolute"]
        trig = {}
        if revolute:  # one cos and one sin call for all revolute joints (each call has a cost)
            angles = torch.stack([materialize(lin([(f.scale, q[f.index]), (f.shift, 1.0)]),
                                              like) for f in revolute])
            cos, sin = torch.cos(angles), torch.sin(angles)  # indexed: torch.fx traces it
            trig = {id(f): (cos[k], sin[k]) for k, f in enumerate(revolute)}
        rot: list[list[Value]] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        pos: list[Value] = [0.0, 0.0, 0.0]
        for f in self.specs:
            s_rot, s_pos = f.static
            # pos <- pos + rot @ s_pos; rot <- rot @ s_rot (row-wise: row_i @ s_rot)
            pos = [lin([(1.0, pos[i])] + [(s_pos[k], rot[i][k]) for k in range(3)])
                   for i in range(3)]
            rot = [[lin([(s_rot[k][j], row[k]) for k in range(3)]) for j in range(3)]
                   for row in rot]
            if f.kind == "prismatic":
                k = f.axis.tolist()
                x = lin([(f.scale, q[f.index]), (f.shift, 1.0)])
                axis = [lin([(k[j], rot[i][j]) for j in range(3)]) for i in range(3)]
                pos = [lin([(1.0, pos[i]), (1.0, prod(axis[i], x))]) for i in range(3)]
            elif f.kind == "revolute":
                # row i of rot @ Rot(x) is Rot(x)^T @ row i
                rot = [rotate(*f.transposed, lambda f=f: trig[id(f)], row) for row in rot]
            yield rot, pos

    def __call__(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Rotations ``(n_frames, 3, 3, M)`` and positions ``(n_frames, 3, M)`` of every
        frame for configurations ``qT`` ``(n_joints, M)`` (unchecked: the chain's dtype and
        device as given). Column ``j`` of a rotation is the frame's axis ``j``.

        Written with the constant folding of the fused kernels
        (:mod:`~torch_rwpo.kinematics.folding`): the chain's numbers are Python floats, so
        every operation is elementwise over ``M`` and zero terms cost nothing.
        """
        like = qT[0]
        rots, poss = [], []
        for rot, pos in self._walk(qT):
            rots.append(torch.stack([torch.stack([materialize(v, like) for v in row])
                                     for row in rot]))
            poss.append(torch.stack([materialize(v, like) for v in pos]))
        return torch.stack(rots), torch.stack(poss)

    def points(self, qT: torch.Tensor,
               local: Sequence[tuple[int, tuple[float, float, float]]]) -> torch.Tensor:
        """World positions ``(3, n_points, M)`` (coordinate-major) of points fixed in the
        frames, for configurations ``qT`` ``(n_joints, M)`` (unchecked, as ``__call__``).

        ``local`` lists ``(frame index, (x, y, z))``: a point at ``(x, y, z)`` in that
        frame. Only the rotation entries the points use are computed (a point on a frame's
        z axis needs one column), with the constants folded as in ``__call__``. The folding
        runs in Python, which costs more than the tensor operations for small ``M``: trace
        it once with ``torch.fx`` (:meth:`RobotCollision.segments` does) to pay for the
        operations only.
        """
        wanted: dict[int, list[int]] = {}
        for k, (frame, _) in enumerate(local):
            wanted.setdefault(frame, []).append(k)
        values: list[Value] = [0.0] * (3 * len(local))  # coordinate-major
        for frame, (rot, pos) in enumerate(self._walk(qT)):
            for k in wanted.get(frame, ()):
                x = local[k][1]
                for i in range(3):
                    v = lin([(1.0, pos[i])] + [(float(x[j]), rot[i][j]) for j in range(3)])
                    values[i * len(local) + k] = v if isinstance(v, float) else materialize(v)
            if frame >= max(wanted, default=-1):
                break
        # the constants (points that no joint moves) as one tensor, not one per value
        moving = [k for k, v in enumerate(values) if not isinstance(v, float)]
        fixed = [k for k, v in enumerate(values) if isinstance(v, float)]
        parts = [torch.stack([values[k] for k in moving])] if moving else []
        if fixed:
            parts.append(qT.new_tensor([values[k] for k in fixed])[:, None].expand(
                len(fixed), qT.shape[1]))
        flat = torch.cat(parts) if len(parts) > 1 else parts[0]
        if fixed and moving:  # back into the order of values
            order = torch.tensor(moving + fixed).argsort().to(qT.device)
            flat = flat.index_select(0, order)
        return flat.unflatten(0, (3, len(local)))

def _floats(m: torch.Tensor) -> tuple[tuple[float, ...], ...]:
    """A constant 3x3 matrix as Python floats (what the folding folds)."""
    return tuple(tuple(row) for row in m.tolist())
