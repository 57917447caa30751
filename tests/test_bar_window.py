"""The bar through the window: geometry, feasibility, collision checks (torch vs MuJoCo),
bad input, and the example at reduced size."""

import importlib.util
import math
import time
from pathlib import Path

import pytest
import torch

from torch_rwpo.rotations import quaternion_from_axis_angle, quaternion_to_xyz
from torch_rwpo.tasks.bar_window import (
    Bar,
    BarWindowTask,
    Wall,
    Window,
    WindowPassage,
    bar_clearance,
    bar_demos,
    bar_segment,
    check_bar_trajectories,
    densify,
    feasibility,
    kept_indices,
    one_stage,
    random_windows,
    two_stage,
    wall_boxes,
)
from torch_rwpo.tasks.bar_window.mujoco import (
    bar_window_xml,
    mujoco_check_trajectories,
    mujoco_clearance,
    mujoco_contacts,
)

F64 = torch.float64
X = torch.tensor([1.0, 0.0, 0.0], dtype=F64)
Z = torch.tensor([0.0, 0.0, 1.0], dtype=F64)
IDENTITY = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=F64)
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "bar_through_window.py"


@pytest.fixture
def task():
    return BarWindowTask(Window(0.1, 1.1))


def clearance(task, position, quaternion):
    return float(bar_clearance(torch.tensor(position, dtype=F64)[None], quaternion[None],
                               task.wall, task.window, task.bar))


# ---------------------------------------------------------------- feasibility
def test_feasibility_closed_form():
    window, bar = Window(0.0, 1.0, 0.15, 0.5), Bar(0.4, 0.03)
    f = feasibility(window, bar)
    # the best roll balances both side clearances: L (sin - cos) = h - w
    assert f.feasible and f.reason == "feasible"
    assert math.isclose(0.4 * (math.sin(f.roll) - math.cos(f.roll)), 0.35, rel_tol=1e-12)
    side_y = (0.15 - 0.03 - 0.4 * math.cos(f.roll)) / 2
    side_z = (0.5 - 0.03 - 0.4 * math.sin(f.roll)) / 2
    assert math.isclose(side_y, side_z, rel_tol=1e-12) and math.isclose(f.margin, side_y)
    # carried level (no turning) the 0.4 m bar cannot pass a 0.15 m wide window
    stiff = feasibility(window, bar, can_turn=False)
    assert not stiff.feasible and stiff.roll == 0.0
    assert stiff.reason.startswith("infeasible") and "without turning" in stiff.reason
    assert math.isclose(stiff.margin, (0.15 - 0.03 - 0.4) / 2)
    # a short bar passes without turning; a bar thicker than the window never does
    assert feasibility(window, Bar(0.1, 0.03), can_turn=False).feasible
    assert not feasibility(window, Bar(0.4, 0.2)).feasible
    # too long even on the diagonal of a square window
    assert feasibility(Window(0, 1, 0.4, 0.4), Bar(0.5, 0.02)).feasible
    assert not feasibility(Window(0, 1, 0.4, 0.4), Bar(0.56, 0.02)).feasible


def test_infeasible_task_is_reported_without_optimising():
    demos = bar_demos(n=3, generator=torch.Generator().manual_seed(0))
    task = BarWindowTask(Window(0.0, 1.0), can_turn=False)
    for method in (two_stage, one_stage):
        tic = time.perf_counter()
        out = method(task, demos)
        assert time.perf_counter() - tic < 0.5
        assert out.status == "infeasible" and not out.success
        assert out.trajectory is None and out.results == {}
        assert "infeasible" in out.feasibility.reason


# ---------------------------------------------------------------- bad input
def test_window_outside_the_wall_and_other_bad_tasks():
    with pytest.raises(ValueError, match="outside the wall"):
        BarWindowTask(Window(0.75, 1.0))  # y up to 0.825 > 0.8
    with pytest.raises(ValueError, match="outside the wall"):
        BarWindowTask(Window(0.0, 1.7))
    with pytest.raises(ValueError, match="outside the wall"):
        wall_boxes(Wall(), Window(0.0, 0.3))
    with pytest.raises(ValueError, match="approach must exceed"):
        BarWindowTask(Window(0.0, 1.0), approach=0.03)
    with pytest.raises(ValueError, match="start must lie before the wall"):
        BarWindowTask(Window(0.0, 1.0), start=(0.6, 0.0, 1.0))
    with pytest.raises(ValueError, match="window width"):
        Window(0.0, 1.0, width=0.0)
    with pytest.raises(ValueError, match="bar length"):
        Bar(length=-1.0)
    with pytest.raises(ValueError, match="y_range"):
        Wall(y_range=(1.0, -1.0))
    with pytest.raises(ValueError, match=r"\(T_i, 6\)"):
        two_stage(BarWindowTask(Window(0.0, 1.0)), [torch.zeros(10, 3)] * 2)
    with pytest.raises(ValueError, match=r"\(\.\.\., T, 6\)"):
        check_bar_trajectories(torch.zeros(10, 3), BarWindowTask(Window(0.0, 1.0)))


# ---------------------------------------------------------------- torch collision check
def test_hand_made_poses(task):
    turned = task.turned
    f = task.feasibility()
    # through the window's centre, turned: the clearance is the feasibility margin
    assert math.isclose(clearance(task, (0.5, 0.1, 1.1), turned), f.margin, rel_tol=1e-9)
    # level (not turned) in the window: it hits the sides, the axis inside the wall
    assert math.isclose(clearance(task, (0.5, 0.1, 1.1), IDENTITY), -task.bar.radius)
    # turned the wrong way round (45 degrees off): hits
    wrong = quaternion_from_axis_angle(X, f.roll - math.pi / 4)
    assert clearance(task, (0.5, 0.1, 1.1), wrong) < 0
    # across the wall outside the window: hits
    assert clearance(task, (0.5, -0.4, 1.1), turned) <= 0
    # pointing through the window ("spear"): half the window's width minus the radius
    spear = quaternion_from_axis_angle(Z, math.pi / 2)
    assert math.isclose(clearance(task, (0.5, 0.1, 1.1), spear), 0.075 - 0.015, rel_tol=1e-9)
    # parallel to the wall, 0.2 m in front of it: closed form
    assert math.isclose(clearance(task, (0.3, -0.4, 1.0), IDENTITY), 0.2 - 0.02 - 0.015,
                        rel_tol=1e-9)
    # quaternion sign does not matter
    assert clearance(task, (0.45, 0.05, 1.0), -turned) == clearance(task, (0.45, 0.05, 1.0),
                                                                     turned)


def random_poses(n, spans, generator):
    """``n`` bar positions uniform in a box of ``spans`` (m) around (0.5, 0.1, 1.1), the
    window's neighbourhood, and uniformly random unit quaternions."""
    p = torch.stack([c + s * (torch.rand(n, generator=generator, dtype=F64) - 0.5)
                     for c, s in zip((0.5, 0.1, 1.1), spans, strict=True)], -1)
    q = torch.randn(n, 4, generator=generator, dtype=F64)
    return p, q / q.norm(dim=-1, keepdim=True)


def test_segment_distance_against_dense_sampling(task, generator):
    p, q = random_poses(400, (0.5, 0.6, 0.8), generator)
    got = bar_clearance(p, q, task.wall, task.window, task.bar)
    a, b = bar_segment(p, q, task.bar)
    t = torch.linspace(0, 1, 4001, dtype=F64)[:, None, None]
    pts = a + t * (b - a)  # (4001, n, 3)
    lo, hi = wall_boxes(task.wall, task.window, dtype=F64)
    gap = torch.maximum(lo - pts[..., None, :], pts[..., None, :] - hi).clamp_min(0)
    ref = gap.norm(dim=-1).amin(-1).amin(0) - task.bar.radius
    # the sampled minimum is an upper bound (golden section: within 0.618^40 of the
    # segment), within L/4000 of the true one
    assert bool((got <= ref + 1e-8).all())
    torch.testing.assert_close(got, ref, atol=task.bar.length / 4000, rtol=0)


def test_batched_equals_loop_and_dtypes(task, generator):
    p = 0.5 + 0.2 * torch.randn(4, 5, 3, dtype=F64, generator=generator)
    q = torch.randn(4, 5, 4, dtype=F64, generator=generator)
    q = q / q.norm(dim=-1, keepdim=True)
    batched = bar_clearance(p, q, task.wall, task.window, task.bar)
    assert batched.shape == (4, 5)
    loop = torch.stack([bar_clearance(p[i], q[i], task.wall, task.window, task.bar)
                        for i in range(4)])
    torch.testing.assert_close(batched, loop)
    f32 = bar_clearance(p.float(), q.float(), task.wall, task.window, task.bar)
    assert f32.dtype == torch.float32
    torch.testing.assert_close(f32, batched.float(), atol=1e-5, rtol=0)


def straight(task, quaternion, *, y=None, z=None, n_steps=61):
    """A straight 6D trajectory from x = 0 to 1 at constant orientation: ``(T, 6)``."""
    x = torch.linspace(0.0, 1.0, n_steps, dtype=F64)
    yy = torch.full_like(x, task.window.y if y is None else y)
    zz = torch.full_like(x, task.window.z if z is None else z)
    xyz = quaternion_to_xyz(quaternion).expand(n_steps, 3)
    return torch.cat([torch.stack([x, yy, zz], -1), xyz], -1)


def test_trajectory_check(task):
    through = straight(task, task.turned)
    level = straight(task, IDENTITY)
    outside = straight(task, task.turned, y=-0.5)
    check = check_bar_trajectories(torch.stack([through, level, outside]), task)
    assert check.success.tolist() == [True, False, False]
    assert check.hit.tolist() == [False, True, True]
    assert check.through_window.tolist() == [True, True, False]
    assert check.first_hit[0] == -1 and check.first_hit[1] > 0
    assert math.isclose(float(check.clearance[0]), task.feasibility().margin, rel_tol=1e-6)
    # densify keeps the steps and adds interpolated ones
    dense = densify(through, 4)
    assert dense.shape == (4 * 60 + 1, 6)
    torch.testing.assert_close(dense[::4], through)


def test_window_passage_closed_form(task):
    passage = WindowPassage(task)
    assert float(passage(straight(task, task.turned))) < 1e-12
    # 3 cm off the window's axis along the whole zone: 0.03
    off = straight(task, task.turned, z=task.window.z + 0.03)
    assert math.isclose(float(passage(off)), 0.03, rel_tol=1e-9)
    assert passage(torch.stack([off, off])).shape == (2,)


# ---------------------------------------------------------------- against MuJoCo
def test_mujoco_agrees_on_random_poses(task, generator):
    n = 300
    p, q = random_poses(n, (0.3, 0.5, 0.8), generator)
    ours = bar_clearance(p, q, task.wall, task.window, task.bar)
    contacts = mujoco_contacts(p, q, task.wall, task.window, task.bar)
    hit = ours <= 0
    assert 0.2 * n < int(hit.sum()) < 0.9 * n  # both kinds of pose are tested
    decided = ours.abs() > 1e-6
    assert torch.equal((contacts > 0)[decided], hit[decided])
    # and MuJoCo's own distance where the bar is free
    theirs = mujoco_clearance(p, q, task.wall, task.window, task.bar)
    torch.testing.assert_close(theirs[~hit], ours[~hit], atol=1e-6, rtol=0)
    # the hand-made trajectories too
    trajs = torch.stack([straight(task, task.turned), straight(task, IDENTITY),
                         straight(task, task.turned, y=-0.5)])
    assert mujoco_check_trajectories(trajs, task).tolist() == [False, True, True]
    assert 'type="cylinder"' in bar_window_xml(task.wall, task.window, task.bar)


# ---------------------------------------------------------------- demos, relevances
def test_demos_explore_the_window_range():
    g = torch.Generator().manual_seed(3)
    demos = bar_demos(n=12, generator=g)
    assert len(demos) == 12 and all(d.shape[-1] == 6 and 90 <= d.shape[0] <= 110
                                    for d in demos)
    assert all(float(d[:, 3:].norm(dim=-1).max()) < 1.0 for d in demos)
    crossing = torch.stack([d[(d[:, 0] - 0.5).abs().argmin(), 1:3] for d in demos])
    assert float(crossing[:, 0].std()) > 0.1 and float(crossing[:, 1].std()) > 0.1
    again = bar_demos(n=12, generator=torch.Generator().manual_seed(3))
    assert all(torch.equal(a, b) for a, b in zip(demos, again, strict=True))
    windows = random_windows(5, generator=g)
    assert len(windows) == 5 and all(abs(w.y) <= 0.3 for w in windows)


def test_kept_indices():
    rel = torch.zeros(2, 3 * 4)
    rel[0, 1] = 0.9  # DoF 0, k = 1
    rel[1, 2 * 4 + 3] = 0.6  # DoF 2, k = 3
    rel[1, 4 + 0] = 0.2  # below the threshold
    keep = kept_indices(rel, n_dofs=3, threshold=0.5)
    assert keep.tolist() == [[False, True, False, False], [False, False, False, True]]
    with pytest.raises(ValueError, match="not a multiple"):
        kept_indices(torch.zeros(2, 10), n_dofs=3)


# ---------------------------------------------------------------- the example, reduced
def test_example_two_stage_passes_one_stage_does_not(tmp_path):
    spec = importlib.util.spec_from_file_location("bar_through_window", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.main(quick=True, out=tmp_path)
    two, one = out["two-stage"], out["one-stage 6D"]
    assert out["n_windows"] == 2
    assert two["success_rate"] == 1.0, two["statuses"]
    assert max(two["window_error_deg"]) < 5.0
    assert min(two["clearance"]) > 0
    assert two["criterion_rate"] == 1.0
    assert one["success_rate"] < two["success_rate"], one["statuses"]
    assert one["criterion_rate"] < two["criterion_rate"]
    assert out["mujoco_agrees"] is True
    assert out["infeasible"] == "infeasible"
    for name in ("scene.png", "relevances_position.png", "relevances_orientation.png",
                 "relevances_one_stage.png", "orientation.png", "clearance.png"):
        assert (tmp_path / name).stat().st_size > 10_000, name
