"""All-link forward kinematics against pytorch-kinematics' and MuJoCo's on the same files;
float32, batch == loop, gradcheck."""

from pathlib import Path

import numpy as np
import pytest
import torch
from mujoco_reference import mujoco_model, mujoco_poses
from optional_deps import require

from torch_rwpo import Kinematics

DATA = Path(__file__).parent / "data" / "robots"


def _random_q(kin, n, generator):
    lower, upper = (torch.where(x.isfinite(), x, s * torch.pi)
                    for x, s in zip(kin.joint_limits, (-1, 1), strict=True))
    return lower + (upper - lower) * torch.rand(n, kin.n_joints, generator=generator,
                                                dtype=kin.dtype)


@pytest.mark.parametrize("file,end", [(None, None), ("panda_like.urdf", "panda_hand_tcp")])
def test_every_frame_equals_pytorch_kinematics(file, end, generator):
    kin = (Kinematics.iiwa14(dtype=torch.float64) if file is None
           else Kinematics.from_file(DATA / file, end, dtype=torch.float64))
    frames = kin.link_frames()
    q = _random_q(kin, 50, generator)
    rot, pos = frames(q.T)
    assert rot.shape == (len(frames.names), 3, 3, 50) and pos.shape == (len(frames.names), 3, 50)
    expected = kin.chain.forward_kinematics(q, end_only=False)
    for i, name in enumerate(frames.names):
        m = expected[name].get_matrix()
        torch.testing.assert_close(pos[i].T, m[:, :3, 3], rtol=0, atol=1e-12)
        torch.testing.assert_close(rot[i].permute(2, 0, 1), m[:, :3, :3], rtol=0, atol=1e-12)
    # the last frame is the end link of Kinematics
    torch.testing.assert_close(pos[-1].T, kin.position(q), rtol=0, atol=1e-12)


def test_every_body_equals_mujoco(generator):
    require("mujoco", "sim")
    path = DATA / "gen3_like.xml"
    kin = Kinematics.from_file(path, "pinch", dtype=torch.float64)
    frames = kin.link_frames()
    q = _random_q(kin, 20, generator)
    rot, pos = frames(q.T)
    model = mujoco_model(path)
    checked = 0
    for i, name in enumerate(frames.names):
        if name == "world":
            continue
        ref_pos, ref_quat = mujoco_poses(model, name, None, kin.joint_names, q.numpy())
        np.testing.assert_allclose(pos[i].T.numpy(), ref_pos, rtol=0, atol=1e-12)
        checked += 1
    assert checked >= kin.n_joints


def test_float32_batch_loop_and_gradcheck(generator):
    kin = Kinematics.iiwa14(dtype=torch.float64)
    frames = kin.link_frames()
    q = _random_q(kin, 6, generator)
    rot, pos = frames(q.T)
    rot32, pos32 = kin.link_frames()(q.T.float())
    assert pos32.dtype == torch.float32
    torch.testing.assert_close(pos32.double(), pos, rtol=0, atol=2e-6)
    for m in range(6):
        r1, p1 = frames(q[m:m + 1].T)
        torch.testing.assert_close(p1[..., 0], pos[..., m], rtol=0, atol=1e-15)
        torch.testing.assert_close(r1[..., 0], rot[..., m], rtol=0, atol=1e-15)
    qT = q[:3].T.clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x: frames(x)[1], (qT,))
    assert torch.autograd.gradcheck(lambda x: frames(x)[0], (qT,))


def test_prismatic_and_fixed_joints_equal_pytorch_kinematics(tmp_path, generator):
    path = tmp_path / "slider.urdf"
    path.write_text("""<robot name="slider">
      <link name="base"/><link name="carriage"/><link name="arm"/><link name="tool"/>
      <joint name="slide" type="prismatic"><parent link="base"/><child link="carriage"/>
        <origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><axis xyz="0 0.6 0.8"/>
        <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
      <joint name="turn" type="revolute"><parent link="carriage"/><child link="arm"/>
        <origin xyz="0 0.3 0" rpy="0 0.2 0.1"/><axis xyz="1 0 0"/>
        <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
      <joint name="mount" type="fixed"><parent link="arm"/><child link="tool"/>
        <origin xyz="0 0 0.25" rpy="0.1 0.2 0.3"/></joint></robot>""")
    kin = Kinematics.from_file(path, "tool", dtype=torch.float64)
    frames = kin.link_frames()
    q = _random_q(kin, 20, generator)
    rot, pos = frames(q.T)
    expected = kin.chain.forward_kinematics(q, end_only=False)
    for i, name in enumerate(frames.names):
        m = expected[name].get_matrix()
        torch.testing.assert_close(pos[i].T, m[:, :3, 3], rtol=0, atol=1e-12)
        torch.testing.assert_close(rot[i].permute(2, 0, 1), m[:, :3, :3], rtol=0, atol=1e-12)
