"""yourdfpy as the independent reference of the URDF kinematics tests: its own parser and
its own float64 evaluation (``URDF.get_transform``) of the same file, nothing of
torch_rwpo or pytorch-kinematics."""

import io
from pathlib import Path

import numpy as np
from optional_deps import require


def yourdfpy_poses(path: Path, end: str, joints, q: np.ndarray, root: str | None = None):
    """``(pos (M, 3), quat (M, 4))``: yourdfpy's float64 pose of link ``end`` in link
    ``root``'s frame (the URDF's base link by default) with ``joints`` at each row of ``q``
    ``(M, len(joints))``, the other joints at 0; quaternions (w, x, y, z) with w >= 0."""
    yourdfpy = require("yourdfpy", "dev")
    rotation = require("scipy.spatial.transform", "dev").Rotation

    # without the links' visual and collision elements, which the kinematics do not read
    # and whose primitives yourdfpy would mesh (0.1 s per file)
    etree = require("lxml.etree", "dev")
    tree = etree.parse(str(path))
    for geom in tree.xpath("/robot/link/visual | /robot/link/collision"):
        geom.getparent().remove(geom)
    robot = yourdfpy.URDF.load(io.BytesIO(etree.tostring(tree)), load_meshes=False,
                               load_collision_meshes=False, build_collision_scene_graph=False)
    base = robot.base_link if root is None else root
    out_pos, out_quat = [], []
    for qi in np.atleast_2d(q):
        robot.update_cfg(dict(zip(joints, qi, strict=True)))
        mat = robot.get_transform(end, base)
        x, y, z, w = rotation.from_matrix(mat[:3, :3]).as_quat()
        quat = np.array([w, x, y, z])
        out_pos.append(mat[:3, 3].copy())
        out_quat.append(quat * (1.0 if w >= 0 else -1.0))
    return np.array(out_pos), np.array(out_quat)
