"""The clearance cost: its bound between steps holds (checked on densely interpolated
paths), no tunnelling through a thin bar between two steps, gradients, the report, and
the cost inside RWPO through Penalties(costs=[...])."""

import pytest
import torch

from torch_rwpo import Kinematics
from torch_rwpo.collision import Obstacle, RobotCollision, Scene
from torch_rwpo.collision.objective import Clearance, densify
from torch_rwpo.tasks.ball import ball_on_the_path


@pytest.fixture(scope="module")
def iiwa():
    kin = Kinematics.iiwa14(dtype=torch.float64)
    robot = RobotCollision.from_kinematics(kin, generator=torch.Generator().manual_seed(0))
    return kin, robot


def _scene():
    return Scene([Obstacle("ball", "sphere", (0.5, 0.2, 0.6), size=(0.08,)),
                  Obstacle("crate", "box", (0.55, -0.3, 0.15), size=(0.1, 0.08, 0.15)),
                  Obstacle("can", "cylinder", (0.4, 0.45, 0.2), size=(0.06, 0.2)),
                  Obstacle.capsule_between("bar", (0.6, -0.2, 0.4), (0.6, 0.2, 0.4), 0.012),
                  Obstacle.plane("table", (0, 0, 0), (0, 0, 1))], dtype=torch.float64)


def _paths(kin, n, T, generator):
    start = kin.home + 0.8 * torch.randn(n, 1, 7, generator=generator, dtype=torch.float64)
    end = kin.home + 0.8 * torch.randn(n, 1, 7, generator=generator, dtype=torch.float64)
    s = torch.linspace(0, 1, T, dtype=torch.float64)[:, None]
    return start + s * (end - start)  # (n, T, 7)


def test_bound_between_steps_holds_on_dense_paths(iiwa):
    kin, robot = iiwa
    n, T, k = 6, 4, 20
    coarse = Clearance(robot, _scene())
    dense = Clearance(robot, _scene(), substeps=k)
    q = _paths(kin, n, T, torch.Generator().manual_seed(0))
    d, bound = coarse.path_clearance(q)  # (n, T, K), (n, T - 1, K)
    fine, tight = dense.path_clearance(q)  # (n, (T - 1) * k + 1, K), ...
    between = torch.stack([fine[:, k * t:k * t + k + 1].amin(1) for t in range(T - 1)], 1)
    assert (bound <= between + 1e-12).all()  # a lower bound of the clearance on the path
    torch.testing.assert_close(fine[:, ::k], d, rtol=0, atol=1e-12)
    # and not a vacuous one: within the motion it allows (bound = (d_t + d_t+1 - motion) / 2)
    assert ((between - bound) <= d[:, :-1] + d[:, 1:] - 2 * bound + 1e-12).all()
    # substeps tighten it
    tight = tight.reshape(n, T - 1, k, -1).amin(2)
    assert (tight >= bound - 1e-12).all() and (tight > bound + 1e-3).any()


def test_no_tunnelling_through_a_thin_bar_between_two_steps(iiwa):
    kin, robot = iiwa
    bar = Scene([Obstacle.capsule_between("bar", (0.0, -0.3, 1.15), (0.0, 0.3, 1.15), 0.006)],
                dtype=torch.float64)
    clearance = Clearance(robot, bar, margin=0.0, self_collision=False)
    # the arm upright, its wrist swinging about joint 2 through the bar between two steps
    q = torch.zeros(2, 7, dtype=torch.float64)
    q[0, 1], q[1, 1] = -0.35, 0.35
    d, bound = clearance.path_clearance(q)
    assert (d > 0.01).all()  # both steps are clear of the bar
    dense = Clearance(robot, bar, margin=0.0, self_collision=False, substeps=100)
    assert dense.distances(densify(q, 100)).min() < 0  # the straight path hits it
    assert bound.min() < 0 and clearance(q) > 0  # the cost sees it
    report = clearance.report(q)
    assert report.collision_free and min(report.path_clearance) < 0


def test_gradcheck_batch_loop_and_float32(iiwa):
    kin, robot = iiwa
    clearance = Clearance(robot, _scene(), margin=0.3)
    q = _paths(kin, 3, 4, torch.Generator().manual_seed(1))
    cost = clearance(q)
    assert cost.shape == (3,) and (cost > 0).all()
    loop = torch.stack([clearance(q[i]) for i in range(3)])
    torch.testing.assert_close(cost, loop, rtol=1e-12, atol=0)
    robot32 = RobotCollision.from_kinematics(Kinematics.iiwa14(), self_pairs=robot.self_pairs)
    c32 = Clearance(robot32, _scene().to(torch.float32), margin=0.3)(q)
    assert c32.dtype == torch.float32
    torch.testing.assert_close(c32.double(), cost, rtol=1e-4, atol=1e-6)
    x = q[:1, :3].clone().requires_grad_(True)
    assert torch.autograd.gradcheck(clearance, (x,))


def test_report_names_the_closest_obstacle_and_the_colliding_pairs(iiwa):
    kin, robot = iiwa
    clearance = Clearance(robot, Scene.from_mjcf("table", dtype=torch.float64))
    q = kin.home.expand(20, 7).clone()
    q[:, 1] = torch.linspace(0.5, 1.6, 20)  # leaning forward into the table
    report = clearance.report(q)
    assert report.links[0] == "iiwa_link_0" and len(report.links) == 8
    d = clearance.distances(q)
    for link, c in zip(report.links, report.clearance, strict=True):
        cols = [k for k, pair in enumerate(clearance.pairs) if link in pair]
        assert c == pytest.approx(float(d[:, cols].min()))
    hits = {(a, b) for a, b, _, _ in report.colliding}
    assert ("iiwa_link_7", "table_top") in hits and not report.collision_free
    assert all(b != "table_top" for a, b in hits if a == "iiwa_link_0")  # the base stands on it
    text = report.format()
    assert "iiwa_link_7-table_top from step" in text and "clearance (mm)" in text
    with pytest.raises(ValueError, match=r"traj must have shape \(..., T, n_joints\)"):
        clearance(torch.zeros(5, 6, dtype=torch.float64))
    with pytest.raises(ValueError, match="ignore"):
        Clearance(robot, _scene(), ignore=[("iiwa_link_7", "nope")])
    free = Clearance(robot, Scene.from_mjcf("table", dtype=torch.float64),
                     ignore=[("iiwa_link_7", "table_top")])
    assert ("iiwa_link_7", "table_top") not in free.pairs


@pytest.mark.outcome
def test_rwpo_with_clearance_moves_the_mean_clear_of_a_ball(iiwa):
    from torch_rwpo import RWPO
    from torch_rwpo.objectives import Penalties

    kin, robot = iiwa
    T = 12
    task = ball_on_the_path(kin, robot, n_steps=T)
    clearance, promp, vias = task.clearance, task.promp, task.via_points
    before = clearance.report(promp.mean_trajectory(T))
    assert not before.collision_free and min(before.clearance) < -0.02
    cleared = 0
    for seed in range(3):
        opt = RWPO(promp, vias, penalties=Penalties(costs=[clearance]), n_steps=T, samples=30,
                   generator=torch.Generator().manual_seed(seed))
        with pytest.warns(UserWarning):  # the joint-space via points end ~1-3e-2 rad short
            mean = opt.run(10).promp.mean_trajectory(T)
        report = clearance.report(mean)
        # clear of the ball all along the path (measured on 10 seeds: 38 to 46 mm, via
        # points within 0.04 rad)
        cleared += (min(report.path_clearance) > 0.01
                    and max(float(v(mean)) for v in vias) < 0.05)
    assert cleared == 3


@pytest.mark.outcome
def test_refine_mean_with_clearance_reaches_the_margin_and_the_via_points(iiwa):
    from torch_rwpo.objectives import Penalties
    from torch_rwpo.refine import refine_mean

    kin, robot = iiwa
    T = 12
    task = ball_on_the_path(kin, robot, n_steps=T)
    clearance, promp, vias = task.clearance, task.promp, task.via_points
    assert min(clearance.report(promp.mean_trajectory(T)).path_clearance) < -0.05
    refined = refine_mean(promp, vias, n_steps=T, penalties=Penalties(costs=[clearance]))
    mean = refined.promp.mean_trajectory(T)
    # measured: 30.0 mm (the margin, where the penalty ends), via points within 1e-10 rad
    assert min(clearance.report(mean).path_clearance) > 0.025
    assert max(float(v(mean)) for v in vias) < 1e-4
