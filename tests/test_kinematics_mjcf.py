"""MJCF input: Kinematics.from_mjcf against MuJoCo's own kinematics, and its bad input.

The reference is MuJoCo itself on the same file: ``mj_kinematics`` of a configuration puts
each body and site at ``data.xpos`` / ``data.site_xpos``; Kinematics must put the end link
there too (to the float32 rounding of pytorch-kinematics' stored offsets, DESIGN.md).
"""

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from mujoco_reference import mujoco_model, mujoco_poses  # tests/: the independent reference

from torch_rwpo import Kinematics

DATA = Path(__file__).parent / "data" / "robots"
GEN3 = DATA / "gen3_like.xml"

ARM = """<mujoco model="arm">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base" pos="0.1 0.2 0.3" quat="0.9 0.1 0.2 0.3">
      <body name="l1" pos="0 0 0.2" euler="0.1 0.2 0.3">
        <joint name="j1" axis="0.3 0.5 0.8" range="-2 2"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.04"/>
        <body name="l2" pos="0.05 0 0.3" xyaxes="0 1 0 -1 0 0">
          <joint name="j2" type="slide" axis="1 0 0" range="-0.2 0.2"/>
          <geom type="box" size="0.05 0.05 0.1"/>
          <body name="l3" pos="0 0.1 0.2">
            <joint name="j3" axis="0 -1 0"/>
            <geom type="sphere" size="0.05"/>
            <site name="tip" pos="0.1 0 0.05" euler="0 1.5 0"/>
          </body>
        </body>
        <body name="side" pos="0 0.3 0"><joint name="ball" type="ball"/>
          <geom size="0.05"/></body>
      </body>
    </body>
  </worldbody>
</mujoco>"""


def write(tmp_path, text, name="arm.xml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def mujoco_pose(path, body_or_site, q, joints, root=None):
    """MuJoCo's position and quaternion ``(M, 3), (M, 4)`` of ``body_or_site`` for joint
    values ``q`` ``(M, len(joints))``, in the frame of body ``root`` (the world by default)."""
    return mujoco_poses(mujoco_model(path), body_or_site, root, joints, q)


def random_q(kin, n, generator):
    lo, hi = (torch.where(x.isfinite(), x, s * math.pi)
              for x, s in zip(kin.joint_limits, (-1, 1), strict=True))
    return lo + (hi - lo) * torch.rand(n, kin.n_joints, generator=generator,
                                       dtype=torch.float64)


@pytest.mark.parametrize(("end", "root"), [("tip", None), ("l3", None), ("tip", "l1"),
                                           ("l2", "base")])
def test_general_chain_matches_mujoco(tmp_path, generator, end, root):
    """General axes, body quats / euler / xyaxes, a slide joint, a site as the end, a root
    body inside the tree, a ball joint off the chain."""
    path = write(tmp_path, ARM)
    kin = Kinematics.from_mjcf(path, end, root_link=root, dtype=torch.float64)
    chain = ["j1", "j2", "j3"][:3 if end in ("tip", "l3") else 2][1 if root == "l1" else 0:]
    assert kin.joint_names == chain and kin.end_link == end
    q = random_q(kin, 50, generator)
    pos, quat = mujoco_pose(path, end, q.numpy(), chain, root)
    p, qt = kin.pose(q)
    # float64 round-off (measured up to 3.3e-16 m): docs/guarantees.md's 1e-14
    np.testing.assert_allclose(p.numpy(), pos, rtol=0, atol=1e-14)
    np.testing.assert_allclose(qt.numpy(), quat, rtol=0, atol=1e-14)
    np.testing.assert_allclose(kin.position(q).numpy(), pos, rtol=0, atol=1e-14)


def test_limits_unlimited_joints_and_source(tmp_path):
    kin = Kinematics.from_file(write(tmp_path, ARM), "tip", dtype=torch.float64)
    assert kin.lower.tolist() == [-2.0, -0.2, -math.inf]
    assert kin.upper.tolist() == [2.0, 0.2, math.inf]
    assert kin.source.format == "mjcf" and kin.source.end_link == "tip"
    assert kin.source.path == (tmp_path / "arm.xml").resolve()


def test_gen3_like_matches_mujoco_and_pk_backend(generator):
    """The test robot: degrees, default classes, a mesh file that is not there, actuators
    and a keyframe; unlimited joints 1, 3, 5, 7."""
    kin = Kinematics.from_mjcf(GEN3, "pinch", dtype=torch.float64)
    assert kin.n_joints == 7 and kin.root_link == "world"
    assert kin.lower[1].item() == pytest.approx(-math.radians(138))
    assert not kin.lower[[0, 2, 4, 6]].isfinite().any()
    q = random_q(kin, 100, generator)
    pos, _ = mujoco_pose(GEN3, "pinch", q.numpy(), kin.joint_names)
    np.testing.assert_allclose(kin.position(q).numpy(), pos, rtol=0, atol=1e-6)
    ref = Kinematics.from_mjcf(GEN3, "pinch", dtype=torch.float64, backend="pk")
    torch.testing.assert_close(ref.position(q), kin.position(q), rtol=0, atol=1e-12)
    torch.testing.assert_close(ref.jacobian(q), kin.jacobian(q), rtol=0, atol=1e-9)


def rejected(tmp_path, text, *words, end="tip", root=None):
    path = write(tmp_path, text, "bad.xml")
    with pytest.raises(ValueError) as info:
        Kinematics.from_mjcf(path, end, root_link=root)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    return message


def test_unreadable_files(tmp_path):
    message = rejected(tmp_path, ARM[:400], "MuJoCo could not read it as MJCF")
    assert "line number=9" in message.lower()
    rejected(tmp_path, ARM.replace('axis="0.3 0.5 0.8"', 'axis="0 0 1 2"'),
             "MuJoCo could not read it as MJCF", "too much data", "line 6")
    with pytest.raises(FileNotFoundError, match="MJCF file not found"):
        Kinematics.from_mjcf(tmp_path / "none.xml", "tip")


def test_unknown_ends_and_no_path(tmp_path):
    rejected(tmp_path, ARM, "end_link 'flange' is not a named body or site of the MJCF",
             "available bodies or sites: world, base, l1, l2, l3, side, tip", end="flange")
    rejected(tmp_path, ARM, "root_link 'tip' is not a named body", root="tip")
    rejected(tmp_path, ARM, "no path from root_link 'side' to end_link 'tip'",
             "bodies on that path: world, base, l1, l2, l3", root="side")
    rejected(tmp_path, ARM, "the chain from 'l3' to 'tip' has no movable joints", root="l3")


@pytest.mark.parametrize(("old", "new", "words"), [
    ('<joint name="j3" axis="0 -1 0"/>', '<joint name="j3" type="ball"/>',
     ["line 12: joint 'j3' on the chain is a ball joint; Kinematics supports hinge and slide"]),
    ('<joint name="j3" axis="0 -1 0"/>', '<joint name="j3" axis="0 -1 0"/><joint name="j4"/>',
     ["line 11: body 'l3' has 2 joints ('j3', 'j4')", "nest a body per joint"]),
    ('<joint name="j3" axis="0 -1 0"/>', '<joint name="j3" axis="0 -1 0" pos="0 0 0.1"/>',
     ["line 12: joint 'j3' sits at pos 0 0 0.1 off its body's origin",
      "move the body frame onto the joint"]),
    ('<body name="l3" pos="0 0.1 0.2">', '<body pos="0 0.1 0.2">',
     ["line 11: a body on the chain to 'tip' has no name"]),
    ('<joint name="j3" axis="0 -1 0"/>', '<joint axis="0 -1 0"/>',
     ["line 12: the joint of body 'l3' on the chain has no name"]),
])
def test_chains_pk_cannot_represent(tmp_path, old, new, words):
    assert ARM.count(old) == 1
    rejected(tmp_path, ARM.replace(old, new), *words)


def test_off_chain_joints_are_not_checked(tmp_path):
    """A ball joint beside the chain (``side``) and a free joint above its root."""
    text = ARM.replace('<body name="l1" pos="0 0 0.2" euler="0.1 0.2 0.3">',
                       '<body name="l1" pos="0 0 0.2" euler="0.1 0.2 0.3"><freejoint/>')
    rejected(tmp_path, text, "free joint")
    kin = Kinematics.from_mjcf(write(tmp_path, text), "tip", root_link="l1")
    assert kin.joint_names == ["j2", "j3"]


# ------------------------------------------------------------------ files as they ship

MENAGERIE = DATA / "menagerie"


@pytest.mark.parametrize(("path", "end", "bodies"), [
    (MENAGERIE / "agilex_piper" / "piper.xml", "link6",
     ["base_link", "link1", "link2", "link3", "link4", "link5", "link6"]),
    (MENAGERIE / "arx_l5" / "scene.xml", "link8",
     ["base_link", "link1", "link2", "link3", "link4", "link5", "link6"]),
])
def test_primitives_fitted_to_absent_meshes_are_dropped_with_a_warning(path, end, bodies):
    """Menagerie's ``<geom class="collision" mesh="base_link"/>`` (a capsule whose size
    MuJoCo fits to the mesh) without the mesh file: left out, and the warning names them."""
    with pytest.warns(UserWarning, match="fitted to mesh files that are not there") as info:
        kin = Kinematics.from_file(path, end)
    assert kin.n_joints >= 6
    message = str(info[0].message)
    assert message.startswith(f"{path}: ") and "\n" not in message
    for body in bodies:
        assert f"an unnamed geom of body {body!r}" in message
    assert info[0].filename == __file__  # points at the caller
    if path.name == "piper.xml":  # the line of base_link's collision capsule, as MuJoCo says
        line = path.read_text().splitlines().index(
            '      <geom class="collision" mesh="base_link"/>') + 1
        assert f"an unnamed geom of body 'base_link' (line {line})" in message


def test_fitted_primitive_with_a_size_is_kept(tmp_path):
    """A primitive that names an absent mesh but gives its own size keeps it: no warning."""
    text = ARM.replace('<geom type="sphere" size="0.05"/>',
                       '<geom type="sphere" size="0.05" mesh="gone"/>').replace(
        "<worldbody>", '<asset><mesh name="gone" file="gone.stl"/></asset><worldbody>')
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        kin = Kinematics.from_file(write(tmp_path, text), "tip", dtype=torch.float64)
    assert kin.n_joints == 3


def test_fitted_primitive_warning_names_the_geom(tmp_path):
    text = ARM.replace('<geom type="sphere" size="0.05"/>',
                       '<geom name="knob" type="capsule" mesh="gone"/>').replace(
        "<worldbody>", '<asset><mesh name="gone" file="gone.stl"/></asset><worldbody>')
    with pytest.warns(UserWarning, match=r"1 geom fitted to mesh files .*: 'knob' \(line 1"):
        Kinematics.from_mjcf(write(tmp_path, text), "tip")


_LOAD = ("import sys; from torch_rwpo import Kinematics\n"
         "try:\n    Kinematics.from_file(sys.argv[1], 'tip')\n"
         "except ValueError as err:\n    print(err); sys.exit(3)\n")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes here")
@pytest.mark.parametrize("where", ["include", "nested include", "main"])
def test_named_pipes_are_refused_not_read(tmp_path, where):
    """Issue 25: ``<include file="FIFO"/>`` blocked from_file forever (MuJoCo opens the pipe
    and waits for a writer). Run in a subprocess with a timeout, so a regression fails
    instead of hanging the suite."""
    os.mkfifo(tmp_path / "pipe.xml")
    if where == "main":
        main = tmp_path / "pipe.xml"
    else:
        write(tmp_path, "<mujoco><include file='pipe.xml'/></mujoco>", "inner.xml")
        target = "inner.xml" if where == "nested include" else "pipe.xml"
        main = write(tmp_path, ARM.replace("<worldbody>", f"<include file='{target}'/>"
                                                          f"<worldbody>"))
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])}
    try:
        run = subprocess.run([sys.executable, "-c", _LOAD, str(main)], capture_output=True,
                             text=True, timeout=120, env=env)
    except subprocess.TimeoutExpired:
        pytest.fail(f"Kinematics.from_file blocked on a named pipe ({where})")
    assert run.returncode == 3, run.stderr
    assert "is a named pipe (FIFO), not a regular file" in run.stdout
    assert str(tmp_path / "pipe.xml") in run.stdout
    if where != "main":
        assert "<include file='pipe.xml'>" in run.stdout
