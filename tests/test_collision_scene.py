"""Scenes from Python and from MuJoCo scene files: the table's obstacles are the file's
geoms, at MuJoCo's distances; what a scene cannot model is named."""

import numpy as np
import pytest
import torch
from optional_deps import require

from torch_rwpo.collision.scene import SCENES, Obstacle, Scene

mujoco = require("mujoco", "sim")


def test_table_obstacles_have_mujocos_distances():
    scene = Scene.from_mjcf("table", dtype=torch.float64)
    spec = mujoco.MjSpec.from_file(str(SCENES / "table.xml"))
    model = spec.compile()
    named = {model.geom(g).name for g in range(model.ngeom)}
    assert set(scene.names) == named and len(scene) == 30 and scene.unmodelled == ()
    probe = spec.worldbody.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                                    size=[0.04, 0.1, 0])
    assert probe is not None
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    g_probe = model.geom("probe").id
    rng = np.random.default_rng(0)
    centres = rng.uniform([0.3, -0.6, -0.1], [1.0, 0.6, 0.5], (40, 3))
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    a, b = centres - 0.1 * axes, centres + 0.1 * axes
    ours = scene.distances(torch.as_tensor(a)[:, None], torch.as_tensor(b)[:, None],
                           torch.tensor([0.04], dtype=torch.float64))[:, 0]  # (40, O)
    assert ours.shape == (40, 30)
    helper = np.array([1.0, 0, 0])
    for m in range(40):
        x = np.cross(helper, axes[m])
        x /= np.linalg.norm(x)
        data.geom_xpos[g_probe] = centres[m]
        data.geom_xmat[g_probe] = np.stack([x, np.cross(axes[m], x), axes[m]], 1).ravel()
        for o, name in enumerate(scene.names):
            ref = mujoco.mj_geomDistance(model, data, g_probe, model.geom(name).id, 10.0, None)
            if ref > 0 or scene.obstacles[o].kind in ("plane", "sphere", "capsule"):
                assert abs(float(ours[m, o]) - ref) <= 1e-6, (name, m)
            else:  # a capsule in a box: never deeper than MuJoCo's depth
                assert ref - 1e-9 <= float(ours[m, o]) <= 1e-9, (name, m)


def test_scene_from_python_matches_closed_forms():
    scene = Scene([Obstacle("ball", "sphere", (1.0, 0, 0), size=(0.5,)),
                   Obstacle.plane("floor", (0, 0, -1.0), (0, 0, 1)),
                   Obstacle("crate", "box", (0, 2.0, 0), size=(0.5, 0.5, 0.5)),
                   Obstacle.capsule_between("bar", (0, 0, 3.0), (0, 1.0, 3.0), 0.1),
                   Obstacle("can", "cylinder", (0, 0, -5.0), size=(0.3, 0.2))],
                  dtype=torch.float64)
    assert scene.names == ("floor", "crate", "ball", "bar", "can")  # grouped by kind
    origin = torch.zeros(1, 3, dtype=torch.float64)
    d = scene.distances(origin, origin, torch.tensor([0.1], dtype=torch.float64))
    torch.testing.assert_close(d, torch.tensor([[1.0 - 0.1, 1.5 - 0.1, 0.5 - 0.1, 3.0 - 0.2,
                                                 4.8 - 0.1]], dtype=torch.float64))
    d32 = scene.to(torch.float32).distances(origin.float(), origin.float(),
                                            torch.tensor([0.1]))
    assert d32.dtype == torch.float32
    with pytest.raises(ValueError, match="a box needs 3 sizes > 0"):
        Obstacle("x", "box", (0, 0, 0), size=(1.0, 1.0))
    with pytest.raises(ValueError, match="kind must be one of"):
        Obstacle("x", "torus", (0, 0, 0))


def test_bounds_hold_every_obstacle_and_are_the_closed_forms_when_aligned():
    aligned = Scene([Obstacle("ball", "sphere", (1.0, 0, 0), size=(0.5,)),
                     Obstacle.plane("floor", (0, 0, -1.0), (0, 0, 1)),
                     Obstacle("crate", "box", (0, 2.0, 0), size=(0.5, 0.4, 0.3)),
                     Obstacle.capsule_between("bar", (0, 0, 3.0), (0, 1.0, 3.0), 0.1),
                     Obstacle("can", "cylinder", (0, 0, -5.0), size=(0.3, 0.2))],
                    dtype=torch.float64)
    # (3, 4): crate, ball, bar, can (the planes have none)
    want_center = [[0, 1.0, 0, 0], [2.0, 0, 0.5, 0], [0, 0, 3.0, -5.0]]
    want_half = [[0.5, 0.5, 0.1, 0.3], [0.4, 0.5, 0.6, 0.3], [0.3, 0.5, 0.1, 0.2]]
    for dtype in (torch.float64, torch.float32):
        scene = aligned.to(dtype)
        assert scene.bound_center.dtype == scene.bound_half.dtype == dtype
        torch.testing.assert_close(scene.bound_center, torch.tensor(want_center, dtype=dtype))
        torch.testing.assert_close(scene.bound_half, torch.tensor(want_half, dtype=dtype))
    # turned obstacles: every point inside one (its signed distance <= 0) is in its box
    g = torch.Generator().manual_seed(0)
    turn = torch.linalg.qr(torch.randn(4, 3, 3, generator=g, dtype=torch.float64)).Q.tolist()
    scene = Scene([Obstacle("crate", "box", (0.1, 0.2, 0), turn[0], (0.3, 0.1, 0.2)),
                   Obstacle("ball", "sphere", (-0.4, 0, 0.3), turn[1], (0.25,)),
                   Obstacle("bar", "capsule", (0, -0.5, -0.2), turn[2], (0.1, 0.3)),
                   Obstacle("can", "cylinder", (0.5, 0.4, 0.4), turn[3], (0.2, 0.3)),
                   Obstacle.plane("floor", (0, 0, -0.9), (0.1, 0, 1))], dtype=torch.float64)
    x = torch.rand(20_000, 3, generator=g, dtype=torch.float64) * 2 - 1
    solid = torch.arange(1, 5).repeat_interleave(len(x))  # the planes come first
    inside = scene.pair_distances(x.repeat(4, 1), None, torch.zeros(len(solid),
                                                                    dtype=torch.float64),
                                  solid).reshape(4, -1).T <= 0  # (N, 4)
    gap = ((x[:, :, None] - scene.bound_center).abs() - scene.bound_half).amax(1)  # (N, 4)
    assert (inside.sum(0) > 50).all()
    assert (gap[inside] <= 1e-12).all()


def test_geoms_the_scene_cannot_model_are_named(tmp_path):
    path = tmp_path / "scene.xml"
    path.write_text("""<mujoco><worldbody>
      <geom name="egg" type="ellipsoid" size="0.1 0.2 0.3"/>
      <geom name="wall" type="box" size="0.1 1 1" pos="2 0 0"/>
      <geom name="ghost" type="box" size="0.1 0.1 0.1" contype="0" conaffinity="0"/>
      <body name="door"><joint type="hinge"/><geom name="leaf" type="box" size="1 0.1 1"/>
      </body></worldbody></mujoco>""")
    with pytest.warns(UserWarning, match="2 geoms not modelled.*egg, leaf"):
        scene = Scene.from_mjcf(path)
    assert scene.names == ("wall",) and scene.unmodelled == ("egg", "leaf")
    with pytest.raises(FileNotFoundError, match="built-in scenes: empty, table"):
        Scene.from_mjcf("nope")
