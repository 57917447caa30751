"""Rendering executions: frames, PNG and GIF."""

import numpy as np
from PIL import Image

from torch_rwpo.kinematics import IIWA14_HOME
from torch_rwpo.sim import (
    execute,
    render_frames,
    save_gif,
    save_png,
)

HOME = np.array(IIWA14_HOME)


def test_rendering_writes_png_and_gif(tmp_path, blend):
    report = execute(blend(HOME, HOME + 0.3, n=20), duration=1.0,
                     via_points=[[0.6, 0.0, 0.6]])
    frames = render_frames(report, [0.0, 1.0], width=64, height=48)
    assert frames.shape == (2, 48, 64, 3) and frames.dtype == np.uint8
    assert frames.std() > 0 and np.abs(frames[0].astype(int) - frames[1]).sum() > 0
    png = save_png(report, tmp_path / "frame.png", width=96, height=72)
    gif = save_gif(report, tmp_path / "run.gif", n_frames=4, width=64, height=48)
    assert png.stat().st_size > 0 and gif.stat().st_size > 0
    assert Image.open(png).size == (96, 72)
    with Image.open(gif) as im:
        assert im.n_frames == 4


def test_rendering_another_robot_with_meshes_and_capsules(tmp_path):
    """The xArm-like arm: OBJ meshes for its first links, capsules for the rest."""
    from pathlib import Path

    import torch

    from torch_rwpo import Kinematics

    kin = Kinematics.from_file(Path(__file__).parent / "data" / "robots" / "xarm_like" /
                               "xarm_like.urdf", "link_eef", dtype=torch.float64)
    home = kin.home.numpy()
    report = execute(np.stack([home, home + 0.4]), duration=1.0, scene="empty", robot=kin)
    assert report.robot == kin.source and report.notes
    frames = render_frames(report, [0.0, 1.0], width=64, height=48)
    assert frames.shape == (2, 48, 64, 3) and frames.std() > 0
    assert np.abs(frames[0].astype(int) - frames[1]).sum() > 0  # the arm moved


def test_renders_on_the_empty_scene_show_a_sky_and_a_floor_framed_on_the_robot():
    """The Gen3-like arm on the empty scene: no black background, a floor under the robot
    (drawn, not an obstacle: no contacts), the whole robot inside the camera's view."""
    from pathlib import Path

    import torch

    from torch_rwpo import Kinematics
    from torch_rwpo.sim.model import load_model
    from torch_rwpo.sim.render import _FRAMING, _framing

    kin = Kinematics.from_file(Path(__file__).parent / "data" / "robots" / "gen3_like.xml",
                               "pinch", dtype=torch.float64)
    home = kin.home.numpy()
    report = execute(np.stack([home, home + 0.3]), duration=0.5, scene="empty", robot=kin)
    assert not report.contacts
    frames = render_frames(report, [0.0, 0.5], width=160, height=120)
    black = (frames.max(-1) < 20).mean()
    assert black < 0.01, black  # the old empty scene was black around the robot
    assert frames[:, :10].mean() > 150  # the sky at the top
    import mujoco

    sim = load_model(report.scene, report.robot)
    data = mujoco.MjData(sim.model)
    lookat, extent, floor = _framing(mujoco, sim, data, report, [0, len(report.time) - 1])
    assert floor is not None  # the empty scene has no plane of its own
    bodies = np.array(sorted(sim.link_of_body))
    for k in (0, len(report.time) - 1):
        data.qpos[:] = sim.qpos(report.joint_path[k])
        mujoco.mj_kinematics(sim.model, data)
        far = np.linalg.norm(data.xpos[bodies] - lookat, axis=-1).max()
        # inside the sphere a 45 degree view holds at the camera's distance
        assert far <= _FRAMING * extent * np.sin(np.radians(22.5)), (far, extent)
        assert data.xpos[bodies][:, 2].min() >= floor[0][2]  # the floor is under the robot
