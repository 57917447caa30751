"""MuJoCo check of the bar through the window (:mod:`torch_rwpo.tasks.bar_window`).

The wall is built as 4 static boxes around the window and the bar as a capsule (a cylinder
and two end spheres, see :func:`bar_window_xml`) on a free body (MJCF, compiled by
``mujoco.MjModel.from_xml_string``). Each pose is written into ``qpos`` (position, then the
quaternion ``(w, x, y, z)``), :func:`mujoco.mj_forward` runs the kinematics and the
collision detection, and the contacts of the bar with the wall are read from
``data.contact``. A free body rather than a mocap body: MuJoCo does not collide a mocap
body (welded to the world) with the world's static geoms. Nothing is simulated: the poses
are set, not integrated.

MuJoCo reports a contact where the geoms' signed distance is below their margin (0 here):
on penetration. The torch check counts touching (distance exactly 0) as a hit too, so the
two agree wherever the clearance is not within rounding of 0.

MuJoCo is imported only when a function here runs (the optional extra ``sim``).
"""

from __future__ import annotations

import numpy as np
import torch

from torch_rwpo.rotations import quaternion_from_xyz
from torch_rwpo.sim._mujoco import require_mujoco
from torch_rwpo.tasks.bar_window.collision import WALL_NAMES, densify, wall_scene
from torch_rwpo.tasks.bar_window.geometry import Bar, Wall, Window
from torch_rwpo.tasks.bar_window.task import BarWindowTask

__all__ = ["bar_window_xml", "bar_window_model", "mujoco_contacts", "mujoco_clearance",
           "mujoco_check_trajectories"]

_BAR_NAMES = ("bar", "bar_end0", "bar_end1")


def bar_window_xml(wall: Wall, window: Window, bar: Bar) -> str:
    """MJCF of the wall (the 4 boxes of
    :func:`~torch_rwpo.tasks.bar_window.collision.wall_scene`) and the bar on a free body,
    its axis along the body's y (:data:`~torch_rwpo.tasks.bar_window.geometry.BAR_AXIS`).

    The bar is the capsule of the torch check built as a cylinder (``bar``) and a sphere at
    each end (``bar_end0``, ``bar_end1``): the same set of points. Not a MuJoCo capsule:
    MuJoCo's capsule-box collider (4.0) misses a capsule whose axis passes through a box
    thinner than the capsule is long (a bar stuck through the wall reports no contact and
    a positive distance); cylinder-box goes through the general convex collider and
    sphere-box is exact."""
    boxes = [f'    <geom name="{o.name}" type="box" pos="{_numbers(o.position)}" '
             f'size="{_numbers(o.size)}" rgba="0.7 0.7 0.75 1"/>'
             for o in wall_scene(wall, window, dtype=torch.float64).obstacles]
    h = bar.length / 2
    r = f"{bar.radius:.12g}"
    return f"""<mujoco model="bar_window">
  <option gravity="0 0 0"/>
  <worldbody>
{chr(10).join(boxes)}
    <body name="bar" pos="0 0 0">
      <freejoint name="bar"/>
      <geom name="bar" type="cylinder" size="{r}" fromto="0 {-h:.12g} 0 0 {h:.12g} 0"
            rgba="0.8 0.3 0.2 1"/>
      <geom name="bar_end0" type="sphere" size="{r}" pos="0 {-h:.12g} 0" rgba="0.8 0.3 0.2 1"/>
      <geom name="bar_end1" type="sphere" size="{r}" pos="0 {h:.12g} 0" rgba="0.8 0.3 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
"""


def _numbers(values) -> str:
    return " ".join(f"{v:.12g}" for v in values)


def bar_window_model(wall: Wall, window: Window, bar: Bar):
    """The compiled ``mujoco.MjModel`` of :func:`bar_window_xml`."""
    mujoco = require_mujoco()
    return mujoco.MjModel.from_xml_string(bar_window_xml(wall, window, bar))


def _poses(positions, quaternions) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    p = torch.as_tensor(positions).detach().cpu().double()
    q = torch.as_tensor(quaternions).detach().cpu().double()
    if p.shape[-1:] != (3,) or q.shape[-1:] != (4,) or p.shape[:-1] != q.shape[:-1]:
        raise ValueError(f"positions (..., 3) and quaternions (..., 4) must share the batch "
                         f"shape, got {tuple(p.shape)} and {tuple(q.shape)}")
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    return p.reshape(-1, 3).numpy(), q.reshape(-1, 4).numpy(), tuple(p.shape[:-1])


def mujoco_contacts(positions, quaternions, wall: Wall, window: Window,
                    bar: Bar) -> torch.Tensor:
    """Number of bar-wall contacts MuJoCo finds at each pose: ``(...)`` int64.

    Parameters
    ----------
    positions : torch.Tensor
        ``(..., 3)`` bar centres.
    quaternions : torch.Tensor
        ``(..., 4)`` orientations ``(w, x, y, z)`` (normalised here).
    """
    mujoco = require_mujoco()
    model = bar_window_model(wall, window, bar)
    data = mujoco.MjData(model)
    bar_geoms = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in _BAR_NAMES}
    p, q, shape = _poses(positions, quaternions)
    counts = np.zeros(len(p), dtype=np.int64)
    for i in range(len(p)):
        data.qpos[:3] = p[i]
        data.qpos[3:7] = q[i]
        mujoco.mj_forward(model, data)
        n = 0
        for c in data.contact[:data.ncon]:
            if (c.geom1 in bar_geoms or c.geom2 in bar_geoms) and c.dist < 0:
                n += 1
        counts[i] = n
    return torch.from_numpy(counts).reshape(shape)


def mujoco_clearance(positions, quaternions, wall: Wall, window: Window, bar: Bar, *,
                     distmax: float = 1.0) -> torch.Tensor:
    """MuJoCo's signed distance of the bar to the nearest wall box at each pose
    (``mj_geomDistance``, capped at ``distmax``): ``(...)`` float64; <= 0 on contact."""
    mujoco = require_mujoco()
    model = bar_window_model(wall, window, bar)
    data = mujoco.MjData(model)
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in WALL_NAMES]
    bars = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in _BAR_NAMES]
    p, q, shape = _poses(positions, quaternions)
    out = np.empty(len(p))
    for i in range(len(p)):
        data.qpos[:3] = p[i]
        data.qpos[3:7] = q[i]
        mujoco.mj_kinematics(model, data)
        out[i] = min(mujoco.mj_geomDistance(model, data, b, g, distmax, None)
                     for b in bars for g in ids)
    return torch.from_numpy(out).reshape(shape)


def mujoco_check_trajectories(traj: torch.Tensor, task: BarWindowTask, *,
                              substeps: int = 4) -> torch.Tensor:
    """Whether MuJoCo finds a bar-wall contact along bar trajectories ``(..., T, 6)``
    (position, quaternion xyz), at the same densified poses as
    :func:`~torch_rwpo.tasks.bar_window.collision.check_bar_trajectories`: bool ``(...)``."""
    if traj.ndim < 2 or traj.shape[-1] != 6:
        raise ValueError(f"traj must have shape (..., T, 6), got {tuple(traj.shape)}")
    dense = densify(traj.detach(), substeps)
    counts = mujoco_contacts(dense[..., :3], quaternion_from_xyz(dense[..., 3:]), task.wall,
                             task.window, task.bar)
    return (counts > 0).any(-1)
