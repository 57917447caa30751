"""Quaternion helpers and 6D via points, against closed forms and pytorch-kinematics."""

import math

import pytest
import pytorch_kinematics.transforms as pkt
import torch

from torch_rwpo import RWPO, ProMP
from torch_rwpo.objectives.orientation import OrientationViaPoint, PoseViaPoint
from torch_rwpo.rotations import (
    QUATERNION_TOL,
    canonical_quaternion,
    chordal_distance,
    geodesic_angle,
    normalize_quaternion,
    quaternion_conjugate,
    quaternion_from_axis_angle,
    quaternion_from_xyz,
    quaternion_multiply,
    quaternion_to_matrix,
    quaternion_to_xyz,
    rotate_vector,
    rotation_distance,
)

F64 = torch.float64


def random_quaternions(n, generator, dtype=F64):
    q = torch.randn(n, 4, dtype=dtype, generator=generator)
    return q / q.norm(dim=-1, keepdim=True)


def random_axes(n, generator):
    a = torch.randn(n, 3, dtype=F64, generator=generator)
    return a / a.norm(dim=-1, keepdim=True)


# ---------------------------------------------------------------- normalisation and encoding
def test_normalize_within_tolerance_and_raise_beyond():
    q = torch.tensor([0.707, 0.707, 0.0, 0.0], dtype=F64)  # norm 0.99985: rounded input
    out = normalize_quaternion(q)
    torch.testing.assert_close(out.norm(), torch.tensor(1.0, dtype=F64))
    torch.testing.assert_close(out, q / q.norm())
    with pytest.raises(ValueError, match=r"off by 0\.1 > tol"):
        normalize_quaternion(torch.tensor([1.1, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="off by"):
        normalize_quaternion(torch.zeros(4))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 4\)"):
        normalize_quaternion(torch.ones(3))
    with pytest.raises(ValueError, match="finite"):
        normalize_quaternion(torch.tensor([float("nan"), 0.0, 0.0, 0.0]))
    # a looser tolerance accepts it
    assert normalize_quaternion(torch.tensor([1.1, 0.0, 0.0, 0.0]), tol=0.2)[0] == 1.0
    assert QUATERNION_TOL == 1e-3


def test_xyz_round_trip_with_sign_convention(generator):
    q = random_quaternions(500, generator)
    xyz = quaternion_to_xyz(q)
    back = quaternion_from_xyz(xyz)
    assert bool((back[:, 0] >= 0).all())
    torch.testing.assert_close(back, canonical_quaternion(q))
    # q and -q give the same encoding
    torch.testing.assert_close(quaternion_to_xyz(-q), xyz)
    # closed form: w = sqrt(1 - |xyz|^2)
    v = torch.tensor([0.1, -0.2, 0.3], dtype=F64)
    torch.testing.assert_close(quaternion_from_xyz(v)[0], torch.tensor(math.sqrt(0.86), dtype=F64))


def test_xyz_outside_the_unit_ball():
    v = torch.tensor([0.0, 1.2, 1.6])  # |v| = 2: a sampled trajectory step
    torch.testing.assert_close(quaternion_from_xyz(v), torch.tensor([0.0, 0.0, 0.6, 0.8]))
    with pytest.raises(ValueError, match=r"\|xyz\| <= 1"):
        quaternion_from_xyz(v, check=True)
    # within the tolerance: accepted
    q = quaternion_from_xyz(torch.tensor([1.0 + 0.5 * QUATERNION_TOL, 0.0, 0.0]), check=True)
    torch.testing.assert_close(q, torch.tensor([0.0, 1.0, 0.0, 0.0]))


# ---------------------------------------------------------------- rotations vs references
def test_matrix_product_and_rotation_against_pytorch_kinematics(generator):
    q1, q2 = random_quaternions(200, generator), random_quaternions(200, generator)
    torch.testing.assert_close(quaternion_to_matrix(q1), pkt.quaternion_to_matrix(q1))
    torch.testing.assert_close(quaternion_multiply(q1, q2), pkt.quaternion_raw_multiply(q1, q2))
    v = torch.randn(200, 3, dtype=F64, generator=generator)
    expected = (pkt.quaternion_to_matrix(q1) @ v[..., None])[..., 0]
    torch.testing.assert_close(rotate_vector(q1, v), expected)
    # broadcasting one vector against many rotations
    torch.testing.assert_close(rotate_vector(q1, v[0]), (pkt.quaternion_to_matrix(q1) @ v[0]))
    # conjugate is the inverse
    ident = quaternion_multiply(q1, quaternion_conjugate(q1))
    torch.testing.assert_close(ident, torch.tensor([1.0, 0, 0, 0], dtype=F64).expand(200, 4))


def test_axis_angle_closed_form():
    q = quaternion_from_axis_angle(torch.tensor([0.0, 0.0, 2.0], dtype=F64), math.pi / 2)
    s = math.sqrt(0.5)
    torch.testing.assert_close(q, torch.tensor([s, 0.0, 0.0, s], dtype=F64))
    with pytest.raises(ValueError, match="non-zero"):
        quaternion_from_axis_angle(torch.zeros(3), 1.0)


def test_geodesic_angle_of_known_rotations(generator):
    angles = torch.linspace(0.0, math.pi, 41, dtype=F64)
    axes = random_axes(41, generator)
    q = quaternion_from_axis_angle(axes, angles)
    ident = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=F64)
    torch.testing.assert_close(geodesic_angle(ident, q), angles, atol=1e-12, rtol=0)
    # sign invariance: q ~ -q, on either side
    torch.testing.assert_close(geodesic_angle(ident, -q), angles, atol=1e-12, rtol=0)
    torch.testing.assert_close(geodesic_angle(-q, ident), angles, atol=1e-12, rtol=0)
    # two rotations about the same axis differ by the difference of their angles
    a, b = torch.tensor(0.3, dtype=F64), torch.tensor(2.9, dtype=F64)
    qa, qb = quaternion_from_axis_angle(axes[0], a), quaternion_from_axis_angle(axes[0], b)
    torch.testing.assert_close(geodesic_angle(qa, qb), b - a)
    # beyond pi the shorter way round: 0.3 and -2.9 are 3.2 apart, i.e. 2 pi - 3.2
    qc = quaternion_from_axis_angle(axes[0], -b)
    torch.testing.assert_close(geodesic_angle(qa, qc), 2 * math.pi - (a + b))
    # tiny angles keep their digits (where 2 acos|<q1, q2>| would not)
    tiny = quaternion_from_axis_angle(axes[1], torch.tensor(1e-9, dtype=F64))
    torch.testing.assert_close(geodesic_angle(ident, tiny), torch.tensor(1e-9, dtype=F64))


def test_geodesic_angle_against_rotation_matrices(generator):
    q1, q2 = random_quaternions(300, generator), random_quaternions(300, generator)
    r1, r2 = pkt.quaternion_to_matrix(q1), pkt.quaternion_to_matrix(q2)
    cos = ((r1.mT @ r2).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    expected = torch.arccos(cos.clamp(-1, 1))
    ok = (expected > 1e-3) & (expected < math.pi - 1e-3)  # arccos is ill-conditioned there
    torch.testing.assert_close(geodesic_angle(q1, q2)[ok], expected[ok], atol=1e-9, rtol=0)
    # float32 agrees with float64 to float32 precision
    torch.testing.assert_close(geodesic_angle(q1.float(), q2.float()),
                               geodesic_angle(q1, q2).float(), atol=2e-6, rtol=0)


def test_chordal_and_xyz_metrics(generator):
    q1, q2 = random_quaternions(100, generator), random_quaternions(100, generator)
    angle = geodesic_angle(q1, q2)
    torch.testing.assert_close(chordal_distance(q1, q2), 2 * torch.sin(angle / 4))
    torch.testing.assert_close(chordal_distance(q1, -q2), chordal_distance(q1, q2))
    torch.testing.assert_close(rotation_distance(q1, q2, "xyz"),
                               (quaternion_to_xyz(q1) - quaternion_to_xyz(q2)).norm(dim=-1))
    with pytest.raises(ValueError, match="metric must be one of"):
        rotation_distance(q1, q2, "euler")


def test_gradcheck(generator):
    q1 = random_quaternions(5, generator).requires_grad_()
    q2 = random_quaternions(5, generator).requires_grad_()
    assert torch.autograd.gradcheck(geodesic_angle, (q1, q2))
    xyz = (0.5 * random_quaternions(5, generator)[:, 1:]).requires_grad_()  # |xyz| < 1
    assert torch.autograd.gradcheck(quaternion_from_xyz, (xyz,))
    assert torch.autograd.gradcheck(quaternion_to_matrix, (q1,))
    # the gradient of the angle is finite (zero) where the rotations coincide
    q = random_quaternions(1, generator)[0].requires_grad_()
    geodesic_angle(q, q.detach()).backward()
    assert bool(torch.isfinite(q.grad).all())


# ---------------------------------------------------------------- via points
def roll_trajectory(angles, dtype=F64):
    """A 6D trajectory ``(T, 6)`` at the origin, rolled about x by ``angles`` (T,)."""
    q = quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0], dtype=dtype),
                                   torch.as_tensor(angles, dtype=dtype))
    return torch.cat([torch.zeros(len(angles), 3, dtype=dtype), quaternion_to_xyz(q)], -1)


def test_orientation_via_point_phase_min_and_interval():
    angles = torch.linspace(0.0, 1.0, 11, dtype=F64)  # roll 0 .. 1 rad over T = 11
    traj = roll_trajectory(angles)
    target = quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0], dtype=F64), 0.5)
    at = OrientationViaPoint(target, phase=0.0)
    torch.testing.assert_close(at(traj), torch.tensor(0.5, dtype=F64))
    # the minimum over the trajectory: the step rolled by 0.5 exactly
    assert float(OrientationViaPoint(target)(traj)) < 1e-12
    # held over [0.6, 0.9]: the largest error, at 0.9 (interpolated xyz, ~0.4 rad)
    held = OrientationViaPoint(target, phase=(0.6, 0.9))
    torch.testing.assert_close(held(traj), torch.tensor(0.4, dtype=F64), atol=2e-3, rtol=0)
    # the target's sign does not matter
    torch.testing.assert_close(OrientationViaPoint(-target, phase=0.0)(traj), at(traj))
    with pytest.raises(ValueError, match="lo < hi"):
        OrientationViaPoint(target, phase=(0.5, 0.5))
    with pytest.raises(ValueError, match=r"phase must lie in \[0, 1\]"):
        OrientationViaPoint(target, phase=1.5)


def test_orientation_via_point_batched_and_dofs():
    targets = quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0], dtype=F64),
                                         torch.tensor([0.0, 1.0], dtype=F64))  # (B=2, 4)
    traj = roll_trajectory(torch.zeros(5, dtype=F64)).expand(3, 2, 5, 6)  # (S, B, T, D)
    d = OrientationViaPoint(targets, phase=1.0)(traj)
    assert d.shape == (3, 2)
    torch.testing.assert_close(d[0], torch.tensor([0.0, 1.0], dtype=F64))
    # orientation in other DoFs
    moved = traj[..., [3, 4, 5, 0, 1, 2]]
    torch.testing.assert_close(OrientationViaPoint(targets, phase=1.0, dofs=(0, 1, 2))(moved),
                               d)
    with pytest.raises(ValueError, match="has D = 6 DoFs but its orientation DoFs"):
        OrientationViaPoint(targets, dofs=(5, 6, 7))(traj)
    with pytest.raises(ValueError, match="3 distinct DoF indices"):
        OrientationViaPoint(targets, dofs=(3, 3, 4))
    with pytest.raises(ValueError, match="unit quaternions"):
        OrientationViaPoint(torch.tensor([2.0, 0.0, 0.0, 0.0]))


def test_pose_via_point_weighting():
    traj = roll_trajectory(torch.zeros(5, dtype=F64))
    traj[:, 0] = torch.linspace(0, 1, 5, dtype=F64)  # x from 0 to 1
    q = quaternion_from_axis_angle(torch.tensor([0.0, 0.0, 1.0], dtype=F64), 0.3)
    vp = PoseViaPoint(torch.tensor([1.0, 0.4, 0.0], dtype=F64), q, phase=1.0,
                      orientation_weight=0.2)
    torch.testing.assert_close(vp(traj), torch.tensor(0.4 + 0.2 * 0.3, dtype=F64))
    dp, dq = vp.errors(traj)
    torch.testing.assert_close(dp, torch.tensor(0.4, dtype=F64))
    torch.testing.assert_close(dq, torch.tensor(0.3, dtype=F64))
    assert vp.target.shape == (7,) and vp.name.startswith("pose")
    # without a phase: the minimum of the combined cost (at x = 1 here)
    free = PoseViaPoint(torch.tensor([1.0, 0.4, 0.0], dtype=F64), q, orientation_weight=0.2)
    torch.testing.assert_close(free(traj), vp(traj))
    with pytest.raises(ValueError, match="must not overlap"):
        PoseViaPoint(torch.zeros(3), q, orientation_dofs=(2, 3, 4))
    with pytest.raises(ValueError, match="share the batch shape"):
        PoseViaPoint(torch.zeros(2, 3), q)
    with pytest.raises(ValueError, match="orientation_weight"):
        PoseViaPoint(torch.zeros(3), q, orientation_weight=-1.0)


def test_pose_via_point_gradcheck(generator):
    q = random_quaternions(1, generator)[0]
    vp = PoseViaPoint(torch.tensor([0.1, 0.2, 0.3], dtype=F64), q, phase=0.5)
    traj = torch.cat([torch.randn(6, 3, dtype=F64, generator=generator),
                      0.3 * random_quaternions(6, generator)[:, 1:]], -1).requires_grad_()
    assert torch.autograd.gradcheck(vp, (traj,))


def test_orientation_via_point_drives_rwpo(generator):
    """Used as an RWPO objective, it turns a 6D ProMP to the target orientation."""
    t = torch.linspace(0, 1, 40, dtype=torch.float32)[:, None]
    demos = [torch.cat([t, 0 * t, 0 * t, 0.1 * i * t, 0 * t, 0 * t], -1) for i in range(6)]
    promp = ProMP(6, 6, cov_floor=1e-3).fit(demos)
    target = quaternion_from_axis_angle(torch.tensor([1.0, 0.0, 0.0]), 1.0)  # qx = 0.479
    vp = OrientationViaPoint(target, phase=1.0, name="turned")
    before = float(vp(promp.mean_trajectory(50)))
    result = RWPO(promp, [vp], samples=60, beta=20.0, n_steps=50, relevance_samples=500,
                  generator=generator).run(30)
    after = float(vp(result.promp.mean_trajectory(50)))
    assert result.objective_names == ["turned"]
    assert before > 0.3 and after < 0.05 * before, (before, after)
