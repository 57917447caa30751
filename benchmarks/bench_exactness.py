"""How exactly Kinematics reproduces independent references, per robot, backend and dtype.

References: MuJoCo's ``mj_kinematics`` on the MJCF file (``qpos = q``; geoms that need
absent meshes and textures removed, which kinematics does not depend on) and yourdfpy's
float64 evaluation of a URDF. Prints, over 256 random configurations within the limits
(unlimited joints in [-pi, pi]), the largest position error (m), the largest quaternion
component error and the largest deviation of |quaternion| from 1.

    python benchmarks/bench_exactness.py
"""

import math
import sys
import warnings
from pathlib import Path

import mujoco
import numpy as np
import torch

from torch_rwpo import Kinematics

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from mujoco_reference import mujoco_model, mujoco_poses  # noqa: E402 - the tests' reference

DATA = Path(__file__).parents[1] / "tests" / "data" / "robots"
M = DATA / "menagerie"
MJCF = [(M / "agilex_piper" / "piper.xml", "link6", None),
        (M / "agilex_piper" / "scene.xml", "link7", None),
        (M / "arx_l5" / "arx_l5.xml", "link6", None),
        (M / "agility_cassie" / "cassie.xml", "left-foot", "cassie-pelvis"),
        (DATA / "gen3_like.xml", "pinch", None)]
URDF = [(DATA / "panda_like.urdf", "panda_hand_tcp"), (DATA / "ur5e_like.urdf", "tool0"),
        (DATA / "xarm_like" / "xarm_like.urdf", "link_eef"),
        (Path(__file__).parents[1] / "torch_rwpo" / "robots" / "iiwa14" / "iiwa14.urdf",
         "iiwa_link_ee")]


def _quat(mat):
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(mat).ravel())
    return quat if quat[0] >= 0 else -quat


def mujoco_reference(path, end, root, joints, q):
    """``(pos, quat)`` of ``end`` by MuJoCo's ``mj_kinematics``: the tests' reference."""
    return mujoco_poses(mujoco_model(path), end, root, joints, q)


def yourdfpy_reference(path, end, joints, q):
    import yourdfpy

    robot = yourdfpy.URDF.load(str(path), load_meshes=False, load_collision_meshes=False,
                               build_collision_scene_graph=False)
    pos, quat = [], []
    for qi in q:
        robot.update_cfg(dict(zip(joints, qi, strict=True)))
        mat = robot.get_transform(end, robot.base_link)
        pos.append(mat[:3, 3].copy())
        quat.append(_quat(mat[:3, :3]))
    return np.array(pos), np.array(quat)


def random_q(kin, n):
    gen = torch.Generator().manual_seed(0)
    lo, hi = (torch.where(x.isfinite(), x.double(), s * math.pi)
              for x, s in zip(kin.joint_limits, (-1, 1), strict=True))
    return lo + (hi - lo) * torch.rand(n, kin.n_joints, generator=gen, dtype=torch.float64)


def main(n=256):
    print(f"{'robot':40s} {'ref':8s} {'backend':7s} {'dtype':8s} {'pos (m)':>9s} "
          f"{'quat':>9s} {'|q|-1':>9s}")
    cases = [(p, e, r, "mujoco") for p, e, r in MJCF] + [(p, e, None, "yourdfpy")
                                                       for p, e in URDF]
    for path, end, root, ref in cases:
        for backend in ("fused", "pk"):
            for dtype in (torch.float64, torch.float32):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)
                    kin = Kinematics.from_file(path, end, root_link=root, dtype=dtype,
                                               backend=backend)
                q = random_q(kin, n)
                pos, quat = (mujoco_reference(path, end, root, kin.joint_names, q.numpy())
                             if ref == "mujoco"
                             else yourdfpy_reference(path, end, kin.joint_names, q.numpy()))
                p, qt = (x.double().numpy() for x in kin.pose(q.to(dtype)))
                name = f"{path.parent.name}/{path.name}:{end}"[-40:]
                print(f"{name:40s} {ref:8s} {backend:7s} {str(dtype)[6:]:8s} "
                      f"{abs(p - pos).max():9.1e} {abs(qt - quat).max():9.1e} "
                      f"{abs(np.linalg.norm(qt, axis=-1) - 1).max():9.1e}")


if __name__ == "__main__":
    main()
