"""Signed distances of robot capsules/spheres and scene primitives against MuJoCo's
``mj_geomDistance`` on random poses of every pair; float32, batch == loop, gradcheck."""

import numpy as np
import pytest
import torch
from mujoco_reference import geom_distances
from optional_deps import require

from torch_rwpo.collision import distances as D

require("mujoco", "sim")

# robot primitives: a sphere (radius 0.1) and a capsule (radius 0.07, half-length 0.2);
# scene primitives: a plane, a box, a sphere, a capsule and a cylinder
SIZES = {"rsphere": (0.1,), "rcapsule": (0.07, 0.2), "plane": (0, 0, 1),
         "box": (0.3, 0.2, 0.1), "sphere": (0.15,), "capsule": (0.05, 0.25),
         "cylinder": (0.12, 0.2)}
XML = "<mujoco><worldbody>" + "".join(
    f'<geom name="{n}" type="{n.removeprefix("r")}" size="{" ".join(map(str, s))}"/>'
    for n, s in SIZES.items()) + "</worldbody></mujoco>"
ROBOT = ("rsphere", "rcapsule")
SCENE = ("plane", "box", "sphere", "capsule", "cylinder")
# pairs whose penetration depth is exact (MuJoCo's); capsule-box and capsule-cylinder give
# the depth of the segment's deepest point instead, never deeper than MuJoCo's
EXACT_DEPTH = {("rsphere", s) for s in SCENE} | {("rcapsule", s)
                                                 for s in ("plane", "sphere", "capsule")}


def _rotations(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _poses(robot, scene, n=150, seed=0):
    rng = np.random.default_rng(seed)
    p1, p2 = rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(-0.3, 0.3, (n, 3))
    return p1, _rotations(rng, n), p2, _rotations(rng, n)


def _ours(robot, scene, p1, r1, p2, r2):
    """Our signed distances ``(n,)`` on the poses as tensors of their dtype."""
    axis1, axis2 = r1[..., :, 2], r2[..., :, 2]
    size1, size2 = SIZES[robot], SIZES[scene]
    half = size1[1] if robot == "rcapsule" else 0.0
    a, b, ra = p1 - half * axis1, p1 + half * axis1, torch.full_like(p1[..., 0], size1[0])
    s = p2.new_tensor(size2)
    if scene == "plane":
        return D.capsule_plane(a, b, ra, axis2, (axis2 * p2).sum(-1))
    if scene == "box":
        return D.capsule_box(a, b, ra, p2, r2, s.expand_as(p2))
    if scene == "sphere":
        return D.capsule_sphere(a, b, ra, p2, s[0].expand_as(ra))
    if scene == "capsule":
        return D.capsule_capsule(a, b, ra, p2 - s[1] * axis2, p2 + s[1] * axis2,
                                 s[0].expand_as(ra))
    return D.capsule_cylinder(a, b, ra, p2, r2, s[0].expand_as(ra), s[1].expand_as(ra))


@pytest.mark.parametrize("scene", SCENE)
@pytest.mark.parametrize("robot", ROBOT)
def test_signed_distance_equals_mujoco(robot, scene):
    poses = _poses(robot, scene)
    ref = geom_distances(XML, [((robot, p1, r1), (scene, p2, r2))
                               for p1, r1, p2, r2 in zip(*poses, strict=True)])
    ours = _ours(robot, scene, *(torch.as_tensor(x) for x in poses)).numpy()
    apart = ref > 0
    assert apart.sum() > 20 and (~apart).sum() > 5  # both cases are drawn
    np.testing.assert_allclose(ours[apart], ref[apart], rtol=0, atol=1e-6)
    if (robot, scene) in EXACT_DEPTH:
        np.testing.assert_allclose(ours[~apart], ref[~apart], rtol=0, atol=1e-6)
    else:  # overlapping: negative, and not deeper than the least separating translation
        # (MuJoCo's cylinder depth is iterative, to its ccd_tolerance 1e-6)
        assert (ours[~apart] <= 1e-9).all() and (ours[~apart] >= ref[~apart] - 2e-6).all()
    ours32 = _ours(robot, scene, *(torch.as_tensor(x, dtype=torch.float32) for x in poses))
    assert ours32.dtype == torch.float32
    np.testing.assert_allclose(ours32.numpy(), ours, rtol=0, atol=2e-5)


@pytest.mark.parametrize("scene", SCENE)
def test_batch_equals_loop_and_leading_dims(scene):
    poses = [torch.as_tensor(x) for x in _poses("rcapsule", scene, n=12, seed=1)]
    batch = _ours("rcapsule", scene, *poses)
    loop = torch.stack([_ours("rcapsule", scene, *(x[i] for x in poses)) for i in range(12)])
    torch.testing.assert_close(batch, loop, rtol=0, atol=1e-12)
    grid = _ours("rcapsule", scene, *(x.reshape(3, 4, *x.shape[1:]) for x in poses))
    assert grid.shape == (3, 4)
    torch.testing.assert_close(grid.reshape(12), batch, rtol=0, atol=0)


@pytest.mark.parametrize("scene", SCENE)
@pytest.mark.parametrize("robot", ROBOT)
def test_gradcheck_where_apart(robot, scene):
    p1, r1, p2, r2 = (torch.as_tensor(x) for x in _poses(robot, scene, n=40, seed=2))
    keep = (_ours(robot, scene, p1, r1, p2, r2) > 0.02).nonzero()[:4, 0]
    assert len(keep) == 4
    p1, r1, p2, r2 = (x[keep] for x in (p1, r1, p2, r2))
    p1.requires_grad_(True)
    p2.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x, y: _ours(robot, scene, x, r1, y, r2), (p1, p2))


def _pairs_distance(a, b, c, d):
    """:func:`D.capsule_pairs` of radius 0 on points ``(n, 3)``."""
    zero = a.new_zeros(len(a))
    return D.capsule_pairs(a.T, b.T, zero, c.T, d.T, zero)


@pytest.mark.parametrize("distance", [D.segment_segment, _pairs_distance])
def test_degenerate_segments_have_finite_gradients(distance):
    # a point against a point, a parallel pair and crossing segments (distance 0)
    a = torch.tensor([[0.0, 0, 0], [0, 0, 0], [-1, 0, 0]], dtype=torch.float64,
                     requires_grad=True)
    b = torch.tensor([[0.0, 0, 0], [1, 0, 0], [1, 0, 0]], dtype=torch.float64)
    c = torch.tensor([[0.0, 0, 1], [0.5, 0.3, 0], [0, -1, 0]], dtype=torch.float64)
    d = torch.tensor([[0.0, 0, 1], [2.5, 0.3, 0], [0, 1, 0]], dtype=torch.float64)
    dist = distance(a, b, c, d)
    torch.testing.assert_close(dist, torch.tensor([1.0, 0.3, 0.0], dtype=torch.float64))
    dist.sum().backward()
    assert torch.isfinite(a.grad).all()


def _pairs(robot, p1, r1, p2, r2):
    """:func:`D.capsule_pairs` (coordinate-major pairs) of the robot primitive and the
    scene's capsule on the poses."""
    half1 = SIZES[robot][1] if robot == "rcapsule" else 0.0
    radius, half2 = SIZES["capsule"]
    axis1, axis2 = r1[..., :, 2], r2[..., :, 2]
    ra = torch.full_like(p1[..., 0], SIZES[robot][0])
    return D.capsule_pairs((p1 - half1 * axis1).T, (p1 + half1 * axis1).T, ra,
                           (p2 - half2 * axis2).T, (p2 + half2 * axis2).T,
                           torch.full_like(ra, radius))


@pytest.mark.parametrize("robot", ROBOT)
def test_capsule_pairs_equal_mujoco_in_float64_and_float32_with_gradients(robot):
    """The coordinate-major kernel of the broad phase's pairs, apart and overlapping."""
    poses = _poses(robot, "capsule", seed=3)
    ref = geom_distances(XML, [((robot, p1, r1), ("capsule", p2, r2))
                               for p1, r1, p2, r2 in zip(*poses, strict=True)])
    p1, r1, p2, r2 = (torch.as_tensor(x) for x in poses)
    ours = _pairs(robot, p1, r1, p2, r2)
    assert ours.shape == (len(ref),) and (ref > 0).sum() > 20 and (ref <= 0).sum() > 5
    np.testing.assert_allclose(ours.numpy(), ref, rtol=0, atol=1e-6)
    ours32 = _pairs(robot, *(x.float() for x in (p1, r1, p2, r2)))
    assert ours32.dtype == torch.float32
    np.testing.assert_allclose(ours32.numpy(), ours.numpy(), rtol=0, atol=2e-5)
    # one pair at a time (batch == loop)
    loop = torch.cat([_pairs(robot, p1[i:i + 1], r1[i:i + 1], p2[i:i + 1], r2[i:i + 1])
                      for i in range(10)])
    torch.testing.assert_close(loop, ours[:10], rtol=0, atol=1e-12)
    keep = (ours > 0.02).nonzero()[:4, 0]
    x, y = p1[keep].requires_grad_(True), p2[keep].requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x, y: _pairs(robot, x, r1[keep], y, r2[keep]),
                                    (x, y))

