"""Quaternion helpers, against closed forms and pytorch-kinematics."""

import math

import pytest
import pytorch_kinematics.transforms as pkt
import torch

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


def test_xyz_round_trip_with_sign_convention(generator, random_quaternions):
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
def test_matrix_product_and_rotation_against_scipy(generator, random_quaternions):
    # several helpers call pytorch-kinematics' transforms: scipy is the independent
    # reference (its quaternions are scalar-last)
    from scipy.spatial.transform import Rotation as rotation
    q1, q2 = random_quaternions(200, generator), random_quaternions(200, generator)
    r1, r2 = (rotation.from_quat(q[:, [1, 2, 3, 0]].numpy()) for q in (q1, q2))
    torch.testing.assert_close(quaternion_to_matrix(q1), torch.from_numpy(r1.as_matrix()))
    product = torch.from_numpy((r1 * r2).as_quat()[:, [3, 0, 1, 2]])  # rotate by r2, then r1
    ours = quaternion_multiply(q1, q2)
    torch.testing.assert_close(canonical_quaternion(ours), canonical_quaternion(product))
    # the product keeps its sign: no flip to w >= 0
    flipped = (ours[:, 0] < 0).nonzero()
    assert len(flipped) > 0 and bool((ours[flipped, 0] < 0).all())
    v = torch.randn(200, 3, dtype=F64, generator=generator)
    torch.testing.assert_close(rotate_vector(q1, v), torch.from_numpy(r1.apply(v.numpy())))
    # broadcasting one vector against many rotations
    torch.testing.assert_close(rotate_vector(q1, v[0]), torch.from_numpy(r1.apply(v[0].numpy())))
    # conjugate is the inverse
    ident = quaternion_multiply(q1, quaternion_conjugate(q1))
    torch.testing.assert_close(ident, torch.tensor([1.0, 0, 0, 0], dtype=F64).expand(200, 4))
    torch.testing.assert_close(torch.from_numpy(r1.inv().as_matrix()),
                               quaternion_to_matrix(quaternion_conjugate(q1)))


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


def test_geodesic_angle_against_rotation_matrices(generator, random_quaternions):
    q1, q2 = random_quaternions(300, generator), random_quaternions(300, generator)
    r1, r2 = pkt.quaternion_to_matrix(q1), pkt.quaternion_to_matrix(q2)
    cos = ((r1.mT @ r2).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    expected = torch.arccos(cos.clamp(-1, 1))
    ok = (expected > 1e-3) & (expected < math.pi - 1e-3)  # arccos is ill-conditioned there
    torch.testing.assert_close(geodesic_angle(q1, q2)[ok], expected[ok], atol=1e-9, rtol=0)
    # float32 agrees with float64 to float32 precision
    torch.testing.assert_close(geodesic_angle(q1.float(), q2.float()),
                               geodesic_angle(q1, q2).float(), atol=2e-6, rtol=0)


def test_chordal_and_xyz_metrics(generator, random_quaternions):
    q1, q2 = random_quaternions(100, generator), random_quaternions(100, generator)
    angle = geodesic_angle(q1, q2)
    torch.testing.assert_close(chordal_distance(q1, q2), 2 * torch.sin(angle / 4))
    torch.testing.assert_close(chordal_distance(q1, -q2), chordal_distance(q1, q2))
    torch.testing.assert_close(rotation_distance(q1, q2, "xyz"),
                               (quaternion_to_xyz(q1) - quaternion_to_xyz(q2)).norm(dim=-1))
    with pytest.raises(ValueError, match="metric must be one of"):
        rotation_distance(q1, q2, "euler")


def test_gradcheck(generator, random_quaternions):
    q1 = random_quaternions(5, generator).requires_grad_()
    q2 = random_quaternions(5, generator).requires_grad_()
    assert torch.autograd.gradcheck(geodesic_angle, (q1, q2))
    xyz = (0.5 * random_quaternions(5, generator)[:, 1:]).requires_grad_()  # |xyz| < 1
    assert torch.autograd.gradcheck(quaternion_from_xyz, (xyz,))
    assert torch.autograd.gradcheck(quaternion_to_matrix, (q1,))
    assert torch.autograd.gradcheck(quaternion_multiply, (q1, q2))
    v = torch.randn(5, 3, dtype=F64, generator=generator, requires_grad=True)
    assert torch.autograd.gradcheck(rotate_vector, (q1, v))
    # where the rotations coincide (the angle's kink, like |x| at 0) the gradient is finite,
    # not NaN: a subgradient, 0 where the relative rotation's vector part is exactly 0, else
    # (round-off leaves it ~1e-18) the gradient of 2 |v| in its direction, of norm 2 and
    # tangent to the unit sphere (the angle does not depend on the quaternion's length)
    q = random_quaternions(1, generator)[0].requires_grad_()
    geodesic_angle(q, q.detach()).backward()
    norm = float(q.grad.norm())
    assert norm == 0 or abs(norm - 2) < 1e-9, q.grad
    assert abs(float(q.grad @ q.detach())) < 1e-12, q.grad


# ---------------------------------------------------------------- via points


