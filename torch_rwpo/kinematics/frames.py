"""Poses of every link of a serial chain, batched and differentiable, on joint-major input.

:class:`~torch_rwpo.kinematics.robot.Kinematics` returns the end link's pose; collision
checks need every link's. :class:`LinkFrames` reads the same pytorch-kinematics chain
(its float64 offsets and axes, :mod:`~torch_rwpo.kinematics.offsets`, and the mimic
joints of the Kinematics) once, and evaluates the world pose of each frame of the chain,
root to end, fixed frames included, on configurations ``qT`` of shape
``(n_joints, M)`` (the layout of the fused kernels, :mod:`~torch_rwpo.kinematics.fused`):
rotations ``(n_frames, 3, 3, M)`` and positions ``(n_frames, 3, M)``, in the chain root's
frame. It is plain tensor code, elementwise over ``M``, with no data-dependent branches.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import pytorch_kinematics as pk
import torch

__all__ = ["LinkFrames"]


class _Frame(NamedTuple):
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
            frames.append(_Frame(name, acc[:3, :3], acc[:3, 3], kind, index, float(scale),
                                 float(shift), axis))
        self._frames = tuple(frames)
        self.names = tuple(f.name for f in frames)
        self.parents = tuple(range(-1, len(frames) - 1))
        self.n_joints = len(joints)

    def __call__(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Rotations ``(n_frames, 3, 3, M)`` and positions ``(n_frames, 3, M)`` of every
        frame for configurations ``qT`` ``(n_joints, M)`` (unchecked: the chain's dtype and
        device as given). Column ``j`` of a rotation is the frame's axis ``j``."""
        like = qT[0]
        rot = torch.eye(3, dtype=qT.dtype, device=qT.device)[:, :, None].expand(3, 3, like.numel())
        pos = torch.zeros(3, like.numel(), dtype=qT.dtype, device=qT.device)
        rots, poss = [], []
        for f in self._frames:
            s_rot, s_pos = f.rot.to(qT), f.pos.to(qT)
            pos = pos + torch.einsum("ijm,j->im", rot, s_pos)
            rot = torch.einsum("ijm,jk->ikm", rot, s_rot)
            if f.kind != "fixed":
                x = f.scale * qT[f.index] + f.shift  # (M,)
                k = f.axis.to(qT)
                if f.kind == "prismatic":
                    pos = pos + torch.einsum("ijm,j->im", rot, k) * x
                else:
                    rot = torch.einsum("ijm,jkm->ikm", rot, _rotation(k, x))
            rots.append(rot)
            poss.append(pos)
        return torch.stack(rots), torch.stack(poss)


def _rotation(k: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rotations ``(3, 3, M)`` by ``angle`` ``(M,)`` about the unit axis ``k`` ``(3,)``
    (Rodrigues: ``k k^T + (I - k k^T) cos + [k]_x sin``)."""
    kk = torch.outer(k, k)
    cross = torch.zeros(3, 3, dtype=k.dtype, device=k.device)
    cross[0, 1], cross[0, 2], cross[1, 2] = -k[2], k[1], -k[0]
    cross = cross - cross.T
    eye = torch.eye(3, dtype=k.dtype, device=k.device)
    c, s = torch.cos(angle), torch.sin(angle)
    return kk[:, :, None] + (eye - kk)[:, :, None] * c + cross[:, :, None] * s
