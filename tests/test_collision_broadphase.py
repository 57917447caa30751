"""The clearance cost's broad phase: the swept bounds of Clearance keep every pair that
adds to the cost (checked against every pair's exact distances), and the cost with them
equals the cost of every pair's exact distance, gradients included."""

import pytest
import torch

from torch_rwpo import Kinematics
from torch_rwpo.collision import Clearance, Obstacle, RobotCollision, Scene
from torch_rwpo.collision.sweep import swept_pairs


@pytest.fixture(scope="module")
def iiwa():
    kin = Kinematics.iiwa14(dtype=torch.float64)
    robot = RobotCollision.from_kinematics(kin, generator=torch.Generator().manual_seed(0))
    return kin, robot


@pytest.fixture(scope="module")
def table():
    return Scene.from_mjcf("table", dtype=torch.float64)


def _paths(kin, n, T, generator):
    lo, hi = kin.joint_limits
    start = lo + (hi - lo) * torch.rand(n, 1, 7, generator=generator, dtype=torch.float64)
    end = lo + (hi - lo) * torch.rand(n, 1, 7, generator=generator, dtype=torch.float64)
    return start + torch.linspace(0, 1, T, dtype=torch.float64)[:, None] * (end - start)


def _every_pair_cost(clearance, q):
    d, bound = clearance.path_clearance(q)  # exact distances of every pair
    short, between = (clearance.margin - d).clamp_min(0), (clearance.margin - bound).clamp_min(0)
    return clearance.weight * ((short ** 2).sum((-2, -1)) + (between ** 2).sum((-2, -1)))


def _assert_cost_is_every_pairs(clearance, q):
    """The cost of ``q`` (requires grad) equals every pair's, and so do its gradients
    (float64: 1e-12 and 1e-9); returns both costs."""
    cost, want = clearance(q), _every_pair_cost(clearance, q)
    torch.testing.assert_close(cost, want, rtol=1e-12, atol=1e-12)
    grad, = torch.autograd.grad(cost.sum(), q)
    want_grad, = torch.autograd.grad(want.sum(), q)
    torch.testing.assert_close(grad, want_grad, rtol=1e-9, atol=1e-9)
    return cost, want


@pytest.mark.parametrize(("margin", "T", "substeps"), [(0.0, 12, 1), (0.03, 12, 1),
                                                       (0.1, 7, 2), (0.05, 1, 1)])
def test_cost_with_the_broad_phase_equals_every_pairs_cost(iiwa, table, margin, T, substeps):
    kin, robot = iiwa
    clearance = Clearance(robot, table, margin=margin, weight=3.0, substeps=substeps,
                          ignore=[("iiwa_link_7", "u_left_bar")], broad_phase=0)
    q = _paths(kin, 4, T, torch.Generator().manual_seed(T)).requires_grad_(True)
    cost, want = _assert_cost_is_every_pairs(clearance, q)
    assert cost.shape == (4,) and (want > 0).sum() >= 3


def test_broad_phase_cost_without_scene_pairs_and_in_float32(iiwa, table):
    """Also below the size from which the broad phase is used by default."""
    kin, robot = iiwa
    q = _paths(kin, 4, 10, torch.Generator().manual_seed(3))
    ball = Scene([Obstacle("ball", "sphere", (0.4, 0.0, 0.6), size=(0.1,))],
                 dtype=torch.float64)
    for scene in (None, ball, table):
        clearance = Clearance(robot, scene, margin=0.05, broad_phase=0)
        want = _every_pair_cost(clearance, q)
        torch.testing.assert_close(clearance(q), want, rtol=1e-12, atol=1e-12)
        clearance.broad_phase = 2 ** 14
        torch.testing.assert_close(clearance(q), want, rtol=1e-12, atol=1e-12)
    robot32 = RobotCollision.from_kinematics(Kinematics.iiwa14(), self_pairs=robot.self_pairs)
    c32 = Clearance(robot32, Scene.from_mjcf("table"), margin=0.05, broad_phase=0)
    torch.testing.assert_close(c32(q.float()), _every_pair_cost(c32, q.float()),
                               rtol=1e-5, atol=1e-5)


@pytest.fixture(scope="module")
def fat():
    """Obstacles the arm reaches deep into: a capsule thicker than the arm's capsules'
    bounding spheres, a box, a sphere and a tilted plane."""
    return Scene([Obstacle.capsule_between("fat", (0.5, -0.3, 0.5), (0.5, 0.3, 0.5), 0.3),
                  Obstacle("block", "box", (0.0, 0.5, 0.4), size=(0.1, 0.2, 0.3)),
                  Obstacle("ball", "sphere", (-0.4, 0.0, 0.7), size=(0.15,)),
                  Obstacle.plane("slope", (0.0, 0.0, 0.1), (0.2, 0.0, 1.0))],
                 dtype=torch.float64)


@pytest.mark.parametrize(("scene_name", "margin"), [("table", 0.03), ("fat", 0.05),
                                                    ("fat", 0.0)])
def test_swept_pairs_keep_every_pair_that_adds_to_the_cost(iiwa, table, fat, scene_name,
                                                            margin):
    kin, robot = iiwa
    scene = {"table": table, "fat": fat}[scene_name]
    clearance = Clearance(robot, scene, margin=margin, self_collision=False)
    B, T = 6, 10
    q = _paths(kin, B, T, torch.Generator().manual_seed(7))
    # every pair exactly: where its step term or a neighbouring stretch's is not zero
    d, bound = clearance.path_clearance(q)  # (B, T, K), (B, T - 1, K)
    adds = d < margin
    adds[:, 1:] |= bound < margin
    adds[:, :-1] |= bound < margin
    b, t, k = adds.nonzero().unbind(1)
    column = clearance._scene_columns[k]  # capsule * obstacles + obstacle
    want = set(zip((column % len(scene)).tolist(), (column // len(scene)).tolist(),
                   (b * T + t).tolist(), strict=True))
    assert len(want) >= 20
    a, e = robot.segments(q.reshape(-1, 7).T)  # (3, P, B T)
    motion = torch.diff(q, dim=-2).abs() @ robot.reach  # (B, T - 1, P)
    normal = scene.plane_rotation[:, :, 2]
    got = swept_pairs(((a + e) / 2).reshape(3, len(robot.links), B, T),
                      clearance._bound_radius, motion.permute(2, 0, 1), margin,
                      box_center=scene.bound_center, box_half=scene.bound_half,
                      plane_normal=normal, plane_offset=(normal * scene.plane_position).sum(-1),
                      allowed=clearance._allowed)
    key = ((got[0] * len(robot.links) + got[1]) * B * T + got[2]).tolist()
    assert key == sorted(set(key))  # ascending, no repeats
    got = set(zip(*(x.tolist() for x in got), strict=True))
    assert want <= got
    # and far fewer than every pair at every step
    assert len(got) < 0.5 * len(scene) * len(robot.links) * B * T


@pytest.mark.parametrize("margin", [0.0, 0.05])
def test_cost_deep_inside_a_fat_obstacle_equals_every_pairs_cost(iiwa, fat, margin):
    """Capsules deep inside an obstacle: their bounding spheres' distances bound nothing
    there, and the cost still equals every pair's."""
    kin, robot = iiwa
    clearance = Clearance(robot, fat, margin=margin, weight=2.0, broad_phase=0)
    q = _paths(kin, 8, 9, torch.Generator().manual_seed(11)).requires_grad_(True)
    _, want = _assert_cost_is_every_pairs(clearance, q)
    d, _ = clearance.path_clearance(q)
    # deeper than the bounding sphere of any capsule is wide
    assert float(d.detach().min()) < -float(clearance._bound_radius.max())
    assert (want > 0).sum() >= 4


def test_broad_phase_cost_gradcheck_batch_equals_loop(iiwa, fat):
    kin, robot = iiwa
    clearance = Clearance(robot, fat, margin=0.05, broad_phase=0)
    q = _paths(kin, 3, 5, torch.Generator().manual_seed(0))
    cost = clearance(q)
    assert (cost > 0).all()
    loop = torch.stack([clearance(x) for x in q])
    torch.testing.assert_close(cost, loop, rtol=1e-12, atol=1e-12)
    assert torch.autograd.gradcheck(clearance, (q[:2].requires_grad_(True),))
