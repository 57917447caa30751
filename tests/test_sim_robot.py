"""The robot's MjSpec from its description: meshes, stand-ins, limits, repairs."""

import math
import struct
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from torch_rwpo import Kinematics
from torch_rwpo.kinematics import RobotSource
from torch_rwpo.sim import PREFIX, execute, load_model
from torch_rwpo.sim.robot import robot_spec

DATA = Path(__file__).parent / "data" / "robots"
XARM = DATA / "xarm_like" / "xarm_like.urdf"

ARM = """<robot name="arm">
  <link name="base">{base}</link>
  <link name="upper">
    <visual><geometry><mesh filename="{mesh}"/></geometry></visual>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="{izz}" ixy="0" ixz="0"
      iyz="0"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="{effort}" velocity="{velocity}"/>
  </joint>
  <joint name="j2" type="fixed"><parent link="upper"/><child link="tool"/>
    <origin xyz="0.4 0 0"/></joint>
</robot>"""


def arm(tmp_path, *, base="", mesh="nothing.stl", izz="0.01", effort="10", velocity="2"):
    path = tmp_path / "arm.urdf"
    path.write_text(ARM.format(base=base, mesh=mesh, izz=izz, effort=effort,
                               velocity=velocity))
    return RobotSource("urdf", path, "tool")


def binary_stl(path):
    """A tetrahedron as a binary STL."""
    v = [(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    path.write_bytes(b"\0" * 80 + struct.pack("<I", len(faces)) + b"".join(
        struct.pack("<12fH", 0, 0, 0, *v[a], *v[b], *v[c], 0) for a, b, c in faces))
    return path


@pytest.mark.parametrize(("name", "usable"), [
    ("mesh.obj", True), ("mesh.stl", True), ("ascii.stl", False), ("mesh.dae", False),
    ("absent.obj", False)])
def test_meshes_are_used_when_mujoco_can_read_them(tmp_path, name, usable):
    (tmp_path / "mesh.obj").write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\n"
                                       "f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    binary_stl(tmp_path / "mesh.stl")
    (tmp_path / "ascii.stl").write_text("solid a\nendsolid a\n")
    (tmp_path / "mesh.dae").write_text("<COLLADA/>")
    built = robot_spec(mujoco, arm(tmp_path, mesh=name))
    model = built.spec.compile()
    assert (model.nmesh == 1) == usable
    assert built.missing_meshes == (() if usable else (name,))
    # the link with its mesh left out gets a capsule to its child, the bare tool nothing
    assert built.stand_ins == (() if usable else ("upper",))
    if not usable:
        geom = model.geom(model.body_geomadr[model.body("upper").id])
        assert geom.type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE
        np.testing.assert_allclose(geom.size[:2], [0.035, 0.2])  # 0.4 m long
        np.testing.assert_allclose(geom.pos, [0.2, 0.0, 0.0], atol=1e-12)
    assert model.body_geomnum[model.body("tool").id] == 0


def test_package_paths_are_resolved_from_the_folders_above(tmp_path, monkeypatch):
    package = tmp_path / "share" / "my_robot"
    (package / "meshes").mkdir(parents=True)
    (package / "urdf").mkdir()
    binary_stl(package / "meshes" / "upper.stl")
    src = arm(tmp_path, mesh="package://my_robot/meshes/upper.stl")
    moved = package / "urdf" / "arm.urdf"
    src.path.rename(moved)
    built = robot_spec(mujoco, RobotSource("urdf", moved, "tool"))
    assert built.missing_meshes == () and built.spec.compile().nmesh == 1
    # a package found through ROS_PACKAGE_PATH, from a file elsewhere
    elsewhere = tmp_path / "elsewhere.urdf"
    elsewhere.write_text(moved.read_text())
    assert robot_spec(mujoco, RobotSource("urdf", elsewhere, "tool")).missing_meshes == (
        "package://my_robot/meshes/upper.stl",)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "share"))
    assert robot_spec(mujoco, RobotSource("urdf", elsewhere, "tool")).missing_meshes == ()


def test_limits_notes_and_repairs(tmp_path):
    built = robot_spec(mujoco, arm(tmp_path, effort="0", velocity="0", izz="0.05"))
    assert built.velocity_limit == {"j1": math.inf} and built.effort_limit == {"j1": math.inf}
    assert built.unknown_limits == ("no velocity limits in the description (not enforced): j1",
                                    "no effort limits in the description (not enforced): j1")
    assert built.repairs == ("inertias that violate the triangle inequality were balanced",)
    sim = load_model("empty", arm(tmp_path, effort="0", velocity="0", izz="0.05"))
    assert not sim.model.jnt_actfrclimited[sim.model.joint(PREFIX + "j1").id]
    assert built.unknown_limits[0] in sim.notes
    assert "links drawn as capsules (no usable mesh or geometry): upper" in sim.notes


def test_test_robots_report_what_the_check_cannot_do():
    sim = load_model("empty", Kinematics.from_file(XARM, "link_eef"))
    assert sim.notes == (
        "links drawn as capsules (no usable mesh or geometry): link4, link5, link6",
        "mesh files not found or not readable by MuJoCo: meshes/link4.stl, "
        "package://xarm_like/meshes/link5.stl, meshes/link6.stl")
    assert sim.model.nmesh == 4  # base, link1, link2 (by package://) and link3
    gen3 = load_model("empty", Kinematics.from_file(DATA / "gen3_like.xml", "pinch"))
    assert gen3.notes[0].startswith("no velocity limits in the description (not enforced): "
                                    "joint_1, joint_2")
    assert "mesh files not found or not readable by MuJoCo: assets/base_link.stl" in gen3.notes
    # the file's own actuators and keyframe are replaced by the check's servos
    assert gen3.model.nkey == 0
    names = {gen3.model.actuator(i).name for i in range(len(gen3.model.actuator_trntype))}
    assert names == {f"joint_{i}" for i in range(1, 8)}


def test_panda_fingers_are_held_and_a_mimic_joint_follows(tmp_path, blend):
    panda = Kinematics.from_file(DATA / "panda_like.urdf", "panda_hand_tcp")
    sim = load_model("empty", panda)
    assert sim.driven_joints == ("panda_finger_joint1", "panda_finger_joint2")
    np.testing.assert_allclose(sim.drive_offset, [0.02, 0.02])  # the middle of 0 .. 0.04
    assert not sim.drive.any()
    # the iiwa with joint 3 a mimic of joint 2: MuJoCo drives joint 3 by the rule
    from torch_rwpo.kinematics import IIWA14_URDF

    text = IIWA14_URDF.read_text().replace(
        '<axis xyz="0 0 1"/>\n    <limit lower="-2.9670597" upper="2.9670597" effort="176"',
        '<axis xyz="0 0 1"/><mimic joint="iiwa_joint_2" multiplier="-0.5" offset="0.2"/>\n'
        '    <limit lower="-2.9670597" upper="2.9670597" effort="176"', 1)
    (tmp_path / "mimic.urdf").write_text(text)
    kin = Kinematics.from_file(tmp_path / "mimic.urdf", "iiwa_link_ee", dtype=torch.float64)
    sim = load_model("empty", kin)
    assert sim.driven_joints == ("iiwa_joint_3",)
    np.testing.assert_allclose(sim.drive, [[0, -0.5, 0, 0, 0, 0]])
    np.testing.assert_allclose(sim.drive_offset, [0.2])
    home = kin.home.numpy()
    report = execute(blend(home, home + 0.3), duration=2.0, scene="empty", robot=kin)
    assert report.passed and report.ee_rms < 1e-3, report.failures
    np.testing.assert_allclose(report.ee_path, kin.position(
        torch.from_numpy(report.joint_path)).numpy(), atol=1e-5)


def test_a_kinematics_without_a_file_is_refused(iiwa_kin64):
    kin = Kinematics(iiwa_kin64.chain)
    with pytest.raises(ValueError, match="built from a pytorch-kinematics chain, not from a "
                       "file.*Kinematics.from_file"):
        load_model("empty", kin)
    with pytest.raises(TypeError, match="robot must be a Kinematics, a RobotSource or None"):
        load_model("empty", "iiwa14")


@pytest.mark.parametrize(("file", "end", "root"), [
    ("gen3_like.xml", "pinch", None), ("gen3_like.xml", "pinch", "shoulder_link"),
    ("panda_like.urdf", "panda_hand_tcp", "panda_link2"),
    ("ur5e_like.urdf", "tool0", "base_link_inertia"),
    # MuJoCo Menagerie's files as they ship (meshes and textures absent; capsules fitted to
    # meshes; <include>; joints with ref under a free joint)
    ("menagerie/agilex_piper/piper.xml", "link6", None),
    ("menagerie/arx_l5/scene.xml", "link6", None),
    ("menagerie/agility_cassie/scene.xml", "left-foot", "cassie-pelvis")])
def test_the_scene_is_in_the_root_links_frame(file, end, root, generator):
    """MuJoCo's end-effector site is where Kinematics puts the end link, in the frame of
    the chain's root link (the robot is attached with its root link at the world origin)."""
    with warnings.catch_warnings():  # geoms fitted to absent meshes: test_kinematics_mjcf
        warnings.simplefilter("ignore", UserWarning)
        kin = Kinematics.from_file(DATA / file, end, root_link=root, dtype=torch.float64)
    sim = load_model("empty", kin)
    lower, upper = (torch.where(x.isfinite(), x, s * torch.pi)
                    for x, s in zip(kin.joint_limits, (-1, 1), strict=True))
    q = lower + (upper - lower) * torch.rand(20, kin.n_joints, generator=generator,
                                             dtype=torch.float64)
    data = mujoco.MjData(sim.model)
    site = sim.model.site(PREFIX + "ee").id
    ee = []
    for qi in q.numpy():
        data.qpos[:] = sim.qpos(qi)
        mujoco.mj_kinematics(sim.model, data)
        ee.append(data.site_xpos[site].copy())
    np.testing.assert_allclose(np.array(ee), kin.position(q).numpy(), rtol=0, atol=1e-9)


@pytest.mark.parametrize(("file", "end", "stand_ins", "missing"), [
    ("agilex_piper/scene.xml", "link6",
     {"base_link", "link1", "link2", "link3", "link4", "link5", "link6"}, 82),
    ("arx_l5/arx_l5.xml", "link6", {"base_link", "link1", "link2", "link4", "link5", "link6"},
     10),
    ("agility_cassie/cassie.xml", "left-foot", None, 26)])  # 25 meshes and a texture
def test_menagerie_files_as_they_ship(file, end, stand_ins, missing):
    """Capsules fitted to absent meshes are left out (the links become stand-ins), missing
    textures too; the model compiles."""
    path = DATA / "menagerie" / file
    root = "cassie-pelvis" if "cassie" in file else None
    built = robot_spec(mujoco, RobotSource("mjcf", path, end, root))
    assert len(built.missing_meshes) == missing
    assert built.spec.compile().nbody > 7
    if stand_ins is not None:
        assert set(built.stand_ins) == stand_ins
    else:
        assert "cassie-texture.png" in " ".join(built.missing_meshes)
