"""Exact (float64) static transforms and axes for a pytorch-kinematics chain.

pytorch-kinematics (pk) builds every frame's link and joint offset, and every joint axis,
in float32, even for a chain that is later moved to float64: a float64 chain keeps the
description's numbers rounded to float32 (up to ~1e-7 m and rad off). The readers give
pk's frames their offsets again, in float64, from the description itself: the URDF's
``<origin>`` xyz/rpy and ``<axis>`` parsed as Python floats (:func:`urdf_offsets`), an
MJCF's compiled ``MjModel`` (``body_pos``/``body_quat``, ``site_pos``/``site_quat``,
``jnt_axis``: float64 in MuJoCo; :mod:`~torch_rwpo.kinematics.mjcf`), and
:func:`serial_chain` builds the serial chain in float64 from them, so that the fused kernel
and pk's own functions both evaluate the description's numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pytorch_kinematics as pk
import torch
from lxml import etree

__all__ = ["rpy_matrix", "quat_matrix", "homogeneous", "urdf_offsets",
           "serial_chain"]

def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """The URDF rotation of roll, pitch, yaw (fixed axes x, y, z): ``Rz(y) Ry(p) Rx(r)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def quat_matrix(quat: Sequence[float]) -> np.ndarray:
    """The rotation of the quaternion ``(w, x, y, z)`` (normalised first)."""
    w, x, y, z = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def homogeneous(rot: np.ndarray | None = None, pos: Sequence[float] | None = None) -> np.ndarray:
    """The 4x4 transform of a rotation ``(3, 3)`` and a translation ``(3,)``."""
    mat = np.eye(4)
    if rot is not None:
        mat[:3, :3] = rot
    if pos is not None:
        mat[:3, 3] = np.asarray(pos, dtype=np.float64)
    return mat


def _floats(elem, attr: str, default: str) -> list[float]:
    raw = elem.get(attr) if elem is not None else None
    return [float(v) for v in (raw if raw is not None else default).split()]


def _origin(elem) -> np.ndarray:
    origin = elem.find("origin")
    return homogeneous(rpy_matrix(_floats(origin, "rpy", "0 0 0")),
                       _floats(origin, "xyz", "0 0 0"))


def urdf_offsets(document: bytes) -> dict[str, dict[str, np.ndarray]]:
    """The float64 offsets and axes of a kinematic URDF document
    (:func:`~torch_rwpo.kinematics.description.parse_urdf`'s ``document``, validated):
    ``{"link": {name: (4, 4)}, "joint": {name: (4, 4)}, "axis": {name: (3,)}}``."""
    root = etree.fromstring(document, etree.XMLParser(resolve_entities=False,
                                                      no_network=True))
    offsets: dict[str, dict[str, np.ndarray]] = {"link": {}, "joint": {}, "axis": {}}
    for link in root.iter("link"):
        if link.find("origin") is not None:
            offsets["link"][link.get("name")] = _origin(link)
    for joint in root.iter("joint"):
        offsets["joint"][joint.get("name")] = _origin(joint)
        axis = joint.find("axis")
        if axis is not None:
            offsets["axis"][joint.get("name")] = np.array(_floats(axis, "xyz", "1 0 0"))
    return offsets


def _transform(mat: np.ndarray) -> pk.Transform3d:
    return pk.Transform3d(matrix=torch.as_tensor(mat, dtype=torch.float64)[None])


def _exact(mat: np.ndarray | None, offset: pk.Transform3d | None) -> pk.Transform3d | None:
    """``mat`` as a float64 transform; else pk's ``offset`` (an identity, where the
    description has none) in float64."""
    if mat is None:
        return None if offset is None else _transform(offset.get_matrix()[0].double())
    return _transform(mat)


def serial_chain(chain: pk.Chain, end: str, root: str, offsets: Mapping[str, Mapping],
                 links: Mapping[str, str] | None = None) -> pk.SerialChain:
    """pk's serial chain from ``root`` (``""``: the chain's root) to ``end``, in float64,
    with the frames' link and joint offsets and joint axes replaced by ``offsets``.

    Frames are matched by their link's name (``offsets["link"]``) and their joint's name
    (``offsets["joint"]``, ``offsets["axis"]``; an axis, not zero, is normalised in
    float64, whatever its length); a frame
    whose name is missing keeps pk's offset. ``links`` maps frame names to keys of
    ``offsets["link"]`` where they differ.
    """
    links = dict(links or {})
    stack = [chain._root]
    while stack:
        frame = stack.pop()
        stack.extend(frame.children)
        key = links.get(frame.name, frame.link.name)
        joint = frame.joint
        frame.link.offset = _exact(offsets["link"].get(key), frame.link.offset)
        joint.offset = _exact(offsets["joint"].get(joint.name), joint.offset)
        if joint.name in offsets["axis"]:
            axis = np.asarray(offsets["axis"][joint.name], dtype=np.float64)
            axis = axis / np.abs(axis).max()  # no under- or overflow in the norm
            joint.axis = torch.as_tensor(axis / np.linalg.norm(axis), dtype=torch.float64)
        else:
            joint.axis = joint.axis.to(torch.float64)
    return pk.SerialChain(chain, end, root, dtype=torch.float64)
