"""Exact float64 kinematics: the description's own numbers, not pytorch-kinematics' float32.

References, both independent of torch_rwpo: MuJoCo's ``mj_kinematics`` on the MJCF file
(``xpos``/``xquat``, with ``qpos`` = ``q``) and yourdfpy's float64 evaluation of the URDF
(``URDF.get_transform``). In float64 the end pose agrees to 1e-14 (m and quaternion
components; measured up to 8.9e-16) for both backends (the fused kernel and pytorch-kinematics'
functions on the float64 chain), and the quaternions are unit to ~1e-15. MJCF joints with
``ref`` take MuJoCo's ``qpos`` (the pose as written is ``q = ref``); ``springref`` does not
move anything.
"""

import math
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
from mujoco_reference import mujoco_model, mujoco_poses  # tests/: the independent references
from urdf_reference import yourdfpy_poses

from torch_rwpo import Kinematics
from torch_rwpo.kinematics.offsets import quat_matrix, rpy_matrix

DATA = Path(__file__).parent / "data" / "robots"
MENAGERIE = DATA / "menagerie"
BACKENDS = ["fused", "pk"]

#: (file, end, root): the Menagerie robots as shipped (meshes absent), and the Gen3-like arm
MJCF_ROBOTS = [
    (MENAGERIE / "agilex_piper" / "piper.xml", "link6", None),
    (MENAGERIE / "agilex_piper" / "scene.xml", "link7", None),  # <include>, finger slide
    (MENAGERIE / "arx_l5" / "arx_l5.xml", "link6", None),
    (MENAGERIE / "arx_l5" / "scene.xml", "link8", "link2"),  # <include>, a root body
    (MENAGERIE / "agility_cassie" / "cassie.xml", "left-foot", "cassie-pelvis"),  # ref, degree
    (MENAGERIE / "agility_cassie" / "scene.xml", "right-foot", "cassie-pelvis"),
    (DATA / "gen3_like.xml", "pinch", None),  # a site as the end
]

URDF_ROBOTS = [
    (DATA / "panda_like.urdf", "panda_hand_tcp", None),
    (DATA / "ur5e_like.urdf", "tool0", None),
    (DATA / "xarm_like" / "xarm_like.urdf", "link_eef", None),
    (Path(__file__).parents[1] / "torch_rwpo" / "robots" / "iiwa14" / "iiwa14.urdf",
     "iiwa_link_ee", None),
]




def random_q(kin, n, generator):
    lo, hi = (torch.where(x.isfinite(), x, s * math.pi)
              for x, s in zip(kin.joint_limits, (-1, 1), strict=True))
    return lo + (hi - lo) * torch.rand(n, kin.n_joints, generator=generator,
                                       dtype=torch.float64)


def load(path, end, root, **kwargs):
    with warnings.catch_warnings():  # the warning of geoms fitted to absent meshes:
        warnings.simplefilter("ignore", UserWarning)  # test_kinematics_mjcf.py
        return Kinematics.from_file(path, end, root_link=root, **kwargs)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("path", "end", "root"), MJCF_ROBOTS,
                         ids=[f"{p.parent.name}/{p.name}:{e}" for p, e, _ in MJCF_ROBOTS])
def test_mjcf_matches_mujoco_in_float64(generator, path, end, root, backend):
    kin = load(path, end, root, dtype=torch.float64, backend=backend)
    q = random_q(kin, 64, generator)
    pos, quat = mujoco_poses(mujoco_model(path), end, root, kin.joint_names, q.numpy())
    p, qt = kin.pose(q)
    np.testing.assert_allclose(p.numpy(), pos, rtol=0, atol=1e-14)
    np.testing.assert_allclose(qt.numpy(), quat, rtol=0, atol=1e-14)
    np.testing.assert_allclose(qt.norm(dim=-1).numpy(), 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(kin.position(q).numpy(), pos, rtol=0, atol=1e-14)


@pytest.mark.parametrize(("path", "end", "root"), MJCF_ROBOTS[::2],
                         ids=[f"{p.parent.name}/{p.name}:{e}" for p, e, _ in MJCF_ROBOTS[::2]])
def test_mjcf_matches_mujoco_in_float32(generator, path, end, root):
    kin = load(path, end, root)
    q = random_q(kin, 64, generator)
    pos, quat = mujoco_poses(mujoco_model(path), end, root, kin.joint_names, q.numpy())
    p, qt = kin.pose(q.float())
    assert p.dtype == torch.float32
    # float32: a few ulps of ~1 m and of 1 per joint
    np.testing.assert_allclose(p.numpy(), pos, rtol=0, atol=2e-6)
    np.testing.assert_allclose(qt.numpy(), quat, rtol=0, atol=2e-6)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("path", "end", "root"), URDF_ROBOTS,
                         ids=[p.name for p, _, _ in URDF_ROBOTS])
def test_urdf_matches_yourdfpy_in_float64(generator, path, end, root, backend):
    kin = Kinematics.from_file(path, end, root_link=root, dtype=torch.float64,
                               backend=backend)
    q = random_q(kin, 32, generator)
    pos, quat = yourdfpy_poses(path, end, kin.joint_names, q.numpy(), root)
    p, qt = kin.pose(q)
    np.testing.assert_allclose(p.numpy(), pos, rtol=0, atol=1e-14)
    np.testing.assert_allclose(qt.numpy(), quat, rtol=0, atol=1e-14)
    np.testing.assert_allclose(qt.norm(dim=-1).numpy(), 1.0, rtol=0, atol=1e-14)


REF = """<mujoco model="ref">
  <compiler angle="degree"/>
  <worldbody>
    <body name="base" pos="0.1 0 0.2" euler="10 20 30">
      <frame pos="0 0 0.1" euler="0 0 45">
        <body name="l1" pos="0 0 0.2">
          <joint name="j1" axis="0 1 1" ref="30" springref="-20" range="-90 120"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
          <body name="l2" pos="0.3 0 0" xyaxes="0 1 0 -1 0 0">
            <joint name="j2" type="slide" axis="1 0 0" ref="0.05" springref="0.1"
                   range="-0.2 0.2"/>
            <geom type="box" size="0.05 0.05 0.1"/>
            <body name="l3" pos="0 0.1 0.2">
              <joint name="j3" axis="1 0 0" ref="-60"/>
              <geom type="sphere" size="0.05"/>
              <site name="tip" pos="0.1 0 0.05" euler="0 90 0"/>
            </body>
          </body>
        </body>
      </frame>
    </body>
  </worldbody>
</mujoco>"""


@pytest.mark.parametrize("backend", BACKENDS)
def test_ref_is_mujocos_qpos(tmp_path, generator, backend):
    """q is MuJoCo's qpos: at q = ref the chain is in the pose the file writes (0.26 m off
    before the fix for this file's ref="0.5"-like values)."""
    path = tmp_path / "ref.xml"
    path.write_text(REF)
    kin = Kinematics.from_file(path, "tip", dtype=torch.float64, backend=backend)
    model = mujoco_model(path)
    np.testing.assert_allclose(model.qpos0, [math.radians(30), 0.05, math.radians(-60)])
    q = torch.cat([random_q(kin, 32, generator),
                   torch.as_tensor(model.qpos0)[None], torch.zeros(1, 3, dtype=torch.float64)])
    pos, quat = mujoco_poses(model, "tip", None, kin.joint_names, q.numpy())
    p, qt = kin.pose(q)
    np.testing.assert_allclose(p.numpy(), pos, rtol=0, atol=1e-14)
    np.testing.assert_allclose(qt.numpy(), quat, rtol=0, atol=1e-14)
    # springref moves nothing: the same file without it gives the same poses
    plain = tmp_path / "plain.xml"
    plain.write_text(REF.replace(' springref="-20"', "").replace(' springref="0.1"', ""))
    other = Kinematics.from_file(plain, "tip", dtype=torch.float64, backend=backend)
    torch.testing.assert_close(other.pose(q), kin.pose(q), rtol=0, atol=1e-15)
    pos_plain, _ = mujoco_poses(mujoco_model(plain), "tip", None, kin.joint_names, q.numpy())
    np.testing.assert_allclose(pos_plain, pos, rtol=0, atol=1e-15)


def test_ref_jacobian_and_limits(tmp_path, generator):
    """The Jacobian at ref-shifted q is the derivative of the position; the limits are
    MuJoCo's ranges (in qpos)."""
    path = tmp_path / "ref.xml"
    path.write_text(REF)
    kin = Kinematics.from_file(path, "tip", dtype=torch.float64)
    assert kin.lower.tolist() == pytest.approx([math.radians(-90), -0.2, -math.inf])
    q = random_q(kin, 8, generator).requires_grad_()
    auto = torch.autograd.functional.jacobian(lambda x: kin.position(x).sum(0), q)
    torch.testing.assert_close(kin.jacobian(q.detach()), auto.permute(1, 0, 2))


def test_tiny_urdf_axis_is_normalised_in_float64(tmp_path):
    """An axis of length 1e-30 (a unit axis, scaled) is the unit axis, as URDF says: it
    is normalised in float64, where pk's float32 normalisation gave NaN."""
    iiwa = URDF_ROBOTS[-1][0].read_text()
    path = tmp_path / "tiny.urdf"
    path.write_text(iiwa.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1e-30"/>', 1))
    tiny = Kinematics.from_urdf(path, "iiwa_link_ee", dtype=torch.float64)
    ref = Kinematics.iiwa14(dtype=torch.float64)
    q = torch.linspace(-1, 1, 7, dtype=torch.float64)
    torch.testing.assert_close(tiny.pose(q), ref.pose(q), rtol=0, atol=1e-15)


def test_offset_helpers_against_mujoco():
    """rpy and quaternion matrices against MuJoCo's own conversions."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        quat = rng.normal(size=4)
        expected = np.zeros(9)
        mujoco.mju_quat2Mat(expected, quat / np.linalg.norm(quat))
        np.testing.assert_allclose(quat_matrix(quat).ravel(), expected, atol=1e-15)
        rpy = rng.uniform(-3, 3, size=3)
        q_rpy = np.zeros(4)
        # URDF's rpy: about fixed x, then y, then z; MuJoCo's "XYZ" Euler is intrinsic
        # z-y'-x'' reversed: the same rotation as intrinsic "zyx" of (y, p, r)
        mujoco.mju_euler2Quat(q_rpy, rpy[::-1].copy(), "zyx")
        mujoco.mju_quat2Mat(expected, q_rpy)
        np.testing.assert_allclose(rpy_matrix(rpy).ravel(), expected, atol=1e-15)
