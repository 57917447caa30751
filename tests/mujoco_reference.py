"""MuJoCo as the independent reference of the kinematics tests and of
benchmarks/bench_exactness.py: a file's model as MuJoCo compiles it, and the pose of a body
or site by ``mj_kinematics``."""

from pathlib import Path

import numpy as np


def mujoco_model(path: Path):
    """MuJoCo's model of the file without what needs files that are not there (mesh and
    texture assets, the geoms that use or fit to meshes): what MuJoCo's kinematics does
    not depend on."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(path))
    for geom in list(spec.geoms):
        if geom.meshname or geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
    for kind in ("meshes", "textures", "materials"):
        for element in list(getattr(spec, kind)):
            spec.delete(element)
    for geom in spec.geoms:
        geom.material = ""
    return spec.compile()


def mujoco_poses(model, end: str, root: str | None, joints, q: np.ndarray):
    """``(pos (M, 3), quat (M, 4))`` of body or site ``end`` in body ``root``'s frame (the
    world's by default) by ``mj_kinematics`` at ``qpos[joints] = q``, the other joints at
    ``qpos0``; quaternions with w >= 0."""
    import mujoco

    data = mujoco.MjData(model)
    adr = [model.jnt_qposadr[model.joint(j).id] for j in joints]
    out_pos, out_quat = [], []
    for qi in q:
        data.qpos[:] = model.qpos0
        data.qpos[adr] = qi
        mujoco.mj_kinematics(model, data)
        try:
            site = model.site(end).id
            pos, mat = data.site_xpos[site], data.site_xmat[site].reshape(3, 3)
        except KeyError:
            body = model.body(end).id
            pos, mat = data.xpos[body], data.xmat[body].reshape(3, 3)
        if root is not None:
            r = model.body(root).id
            rmat = data.xmat[r].reshape(3, 3)
            pos, mat = rmat.T @ (pos - data.xpos[r]), rmat.T @ mat
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, mat.ravel().copy())
        out_pos.append(pos.copy())
        out_quat.append(quat * (1.0 if quat[0] >= 0 else -1.0))
    return np.array(out_pos), np.array(out_quat)


def geom_distances(xml: str, pairs, distmax: float = 10.0):
    """MuJoCo's signed distances ``mj_geomDistance`` of geom pairs of the model ``xml``:
    ``pairs`` is a sequence of ``((name1, pos1, mat1), (name2, pos2, mat2))`` world poses
    (``mat`` 3x3, columns the geom's axes); every other geom is moved far away. Returns
    ``(len(pairs),)``."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    out = []
    for pair in pairs:
        for g in range(model.ngeom):
            data.geom_xpos[g] = (100.0 + 10.0 * g, 0.0, 0.0)
            data.geom_xmat[g] = np.eye(3).ravel()
        ids = []
        for name, pos, mat in pair:
            g = model.geom(name).id
            data.geom_xpos[g], data.geom_xmat[g] = pos, np.asarray(mat).ravel()
            ids.append(g)
        out.append(mujoco.mj_geomDistance(model, data, ids[0], ids[1], distmax, None))
    return np.array(out)
