"""The batched collision check of the bar: hand-made poses, dense sampling, batching,
trajectories."""

import math

import torch

from torch_rwpo.rotations import quaternion_from_axis_angle
from torch_rwpo.tasks.bar_window import (
    bar_clearance,
    bar_segment,
    check_bar_trajectories,
    densify,
    wall_boxes,
)

F64 = torch.float64
X = torch.tensor([1.0, 0.0, 0.0], dtype=F64)
Z = torch.tensor([0.0, 0.0, 1.0], dtype=F64)
IDENTITY = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=F64)


def clearance(task, position, quaternion):
    return float(bar_clearance(torch.tensor(position, dtype=F64)[None], quaternion[None],
                               task.wall, task.window, task.bar))


def test_hand_made_poses(bar_task):
    turned = bar_task.turned
    f = bar_task.feasibility()
    # through the window's centre, turned: the clearance is the feasibility margin
    assert math.isclose(clearance(bar_task, (0.5, 0.1, 1.1), turned), f.margin, rel_tol=1e-9)
    # level (not turned) in the window: it hits the sides, the axis through the wall's
    # middle: its deepest point is half the wall's thickness inside, plus the radius
    assert math.isclose(clearance(bar_task, (0.5, 0.1, 1.1), IDENTITY),
                        -bar_task.wall.thickness / 2 - bar_task.bar.radius, rel_tol=1e-9)
    # turned the wrong way round (45 degrees off): hits
    wrong = quaternion_from_axis_angle(X, f.roll - math.pi / 4)
    assert clearance(bar_task, (0.5, 0.1, 1.1), wrong) < 0
    # across the wall outside the window: hits
    assert clearance(bar_task, (0.5, -0.4, 1.1), turned) <= 0
    # pointing through the window ("spear"): half the window's width minus the radius
    spear = quaternion_from_axis_angle(Z, math.pi / 2)
    assert math.isclose(clearance(bar_task, (0.5, 0.1, 1.1), spear), 0.075 - 0.015, rel_tol=1e-9)
    # parallel to the wall, 0.2 m in front of it: closed form
    assert math.isclose(clearance(bar_task, (0.3, -0.4, 1.0), IDENTITY), 0.2 - 0.02 - 0.015,
                        rel_tol=1e-9)
    # quaternion sign does not matter
    assert clearance(bar_task, (0.45, 0.05, 1.0), -turned) == clearance(bar_task, (0.45, 0.05, 1.0),
                                                                     turned)


def test_segment_distance_against_dense_sampling(bar_task, generator, random_bar_poses):
    p, q = random_bar_poses(400, (0.5, 0.6, 0.8), generator)
    got = bar_clearance(p, q, bar_task.wall, bar_task.window, bar_task.bar)
    a, b = bar_segment(p, q, bar_task.bar)
    t = torch.linspace(0, 1, 4001, dtype=F64)[:, None, None]
    pts = a + t * (b - a)  # (4001, n, 3)
    lo, hi = wall_boxes(bar_task.wall, bar_task.window, dtype=F64)
    # each box's signed distance: outside, the length of the gap to it; inside, minus the
    # depth below its nearest face
    gap = torch.maximum(lo - pts[..., None, :], pts[..., None, :] - hi)  # (4001, n, 4, 3)
    signed = torch.where((gap <= 0).all(-1), gap.amax(-1), gap.clamp_min(0).norm(dim=-1))
    ref = signed.amin(-1).amin(0) - bar_task.bar.radius
    assert 0.1 * len(ref) < int((ref < -bar_task.bar.radius).sum())  # axes inside the wall
    # the sampled minimum is an upper bound, within L/4000 of the exact one
    assert bool((got <= ref + 1e-8).all())
    torch.testing.assert_close(got, ref, atol=bar_task.bar.length / 4000, rtol=0)


def test_batched_equals_loop_and_dtypes(bar_task, generator):
    p = 0.5 + 0.2 * torch.randn(4, 5, 3, dtype=F64, generator=generator)
    q = torch.randn(4, 5, 4, dtype=F64, generator=generator)
    q = q / q.norm(dim=-1, keepdim=True)
    batched = bar_clearance(p, q, bar_task.wall, bar_task.window, bar_task.bar)
    assert batched.shape == (4, 5)
    loop = torch.stack([bar_clearance(p[i], q[i], bar_task.wall, bar_task.window, bar_task.bar)
                        for i in range(4)])
    torch.testing.assert_close(batched, loop)
    f32 = bar_clearance(p.float(), q.float(), bar_task.wall, bar_task.window, bar_task.bar)
    assert f32.dtype == torch.float32
    torch.testing.assert_close(f32, batched.float(), atol=1e-5, rtol=0)


def test_trajectory_check(bar_task, straight_bar):
    through = straight_bar(bar_task, bar_task.turned)
    level = straight_bar(bar_task, IDENTITY)
    outside = straight_bar(bar_task, bar_task.turned, y=-0.5)
    check = check_bar_trajectories(torch.stack([through, level, outside]), bar_task)
    assert check.success.tolist() == [True, False, False]
    assert check.hit.tolist() == [False, True, True]
    assert check.through_window.tolist() == [True, True, False]
    assert check.first_hit[0] == -1 and check.first_hit[1] > 0
    assert math.isclose(float(check.clearance[0]), bar_task.feasibility().margin, rel_tol=1e-6)
    # densify keeps the steps and adds interpolated ones
    dense = densify(through, 4)
    assert dense.shape == (4 * 60 + 1, 6)
    torch.testing.assert_close(dense[::4], through)




def test_clearance_gradients_in_float64(bar_task, generator, random_bar_poses):
    """The clearance is differentiable in the pose where the bar is free (in contact its
    depth has creases, where the boxes' faces meet): gradcheck."""
    p, q = random_bar_poses(200, (0.5, 0.6, 0.8), generator)
    free = bar_clearance(p, q, bar_task.wall, bar_task.window, bar_task.bar) > 0.005
    p, q = p[free][:6].requires_grad_(True), q[free][:6].requires_grad_(True)
    assert len(p) == 6
    assert torch.autograd.gradcheck(
        lambda p, q: bar_clearance(p, q, bar_task.wall, bar_task.window, bar_task.bar),
        (p, q), atol=1e-6)
