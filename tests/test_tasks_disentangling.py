"""The disentangling task: variants move the U-shapes as drawn (checked against MuJoCo's
compilation of the written file), the planning scene bounds the full one, the task's
clearance leaves out the self pairs the demonstrations bring within the margin, the
demonstrations collide, and a small variant is planned clear of the scene (torch and
MuJoCo)."""

import importlib.util
from pathlib import Path

import pytest
import torch
from optional_deps import require

from torch_rwpo import Kinematics
from torch_rwpo.collision import Clearance, RobotCollision, Scene
from torch_rwpo.tasks.disentangling import (
    LAYOUT,
    MOVED_BODIES,
    TOOL_LENGTH,
    disentangling_scenario,
    disentangling_variant,
    task_clearance,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

require("mujoco", "sim")  # the table scene is read from its MuJoCo file


@pytest.fixture(scope="module")
def iiwa64():
    kin = Kinematics.iiwa14(dtype=torch.float64)
    return kin, RobotCollision.from_kinematics(kin, generator=torch.Generator().manual_seed(0))


def _positions(scene):
    return {o.name: o.position for o in scene.obstacles}


def test_variants_move_the_u_shapes_as_drawn_and_are_reproducible(tmp_path):
    table = _positions(Scene.from_mjcf("table", dtype=torch.float64))
    variant = disentangling_variant(7, shift=0.03)
    assert variant == disentangling_variant(7, shift=0.03)  # the seed fixes it
    assert variant != disentangling_variant(8, shift=0.03)
    for body, offset, base in zip(MOVED_BODIES, variant.offsets, LAYOUT, strict=True):
        moved = [o - b for o, b in zip(offset, base, strict=True)]
        assert all(abs(x) <= 0.03 for x in moved[:2]) and moved[2] == 0, (body, offset)
        assert max(abs(x) for x in moved) > 1e-4  # moved indeed
    moved = _positions(variant.scene(dtype=torch.float64))
    shift = dict(zip(("u_right", "s_right", "u_left", "s_left"),
                     (variant.offsets[0], variant.offsets[0], variant.offsets[1],
                      variant.offsets[1]), strict=True))
    for name, position in table.items():
        offset = next((v for k, v in shift.items() if name.startswith(k)), (0.0, 0.0, 0.0))
        assert moved[name] == pytest.approx([p + d for p, d in zip(position, offset,
                                                                   strict=True)], abs=1e-12)
    # the file written for the MuJoCo check holds the same scene, as MuJoCo compiles it
    written = Scene.from_mjcf(variant.write_mjcf(tmp_path / "variant.xml"), dtype=torch.float64)
    assert written.names == variant.scene().names
    for name, position in _positions(written).items():
        assert position == pytest.approx(moved[name], abs=1e-12), name
    # shift 0: the layout itself
    assert disentangling_variant(3, shift=0.0).offsets == LAYOUT
    with pytest.raises(ValueError, match="seed"):
        disentangling_variant(-1)


def test_grasp_is_the_tool_length_above_the_s_shapes_hook():
    variant = disentangling_variant(0, shift=0.0)
    # table.xml: u_right at (0.85, -0.35, 0), its S-shape 0.3 up, the hook's top 0.03 above
    # that, capsules of radius 0.006
    x, y, _ = LAYOUT[0]
    expected = torch.tensor([0.85 + x, -0.35 + y, 0.3 + 0.03 + 0.006 + TOOL_LENGTH],
                            dtype=torch.float64)
    torch.testing.assert_close(variant.via_points()[1], expected, rtol=0, atol=1e-12)


def test_planning_scene_bounds_the_full_scene_and_task_clearance_excludes_demo_pairs(iiwa64):
    kin, robot = iiwa64
    variant = disentangling_variant(4)
    g = torch.Generator().manual_seed(0)
    base = kin.home + 0.6 * torch.randn(64, 1, 7, generator=g, dtype=torch.float64)
    q = torch.cat([base, base + 0.02 * torch.randn(64, 1, 7, generator=g,
                                                   dtype=torch.float64)], 1)  # (64, 2, 7)
    planning = variant.planning_scene(dtype=torch.float64)
    task = task_clearance(robot, planning, [kin.home[None]], margin=0.05, weight=3.0)
    # the self pairs left out are those within the margin at the demonstration (home):
    # their capsules' segments' distances less both radii
    a, b = robot.capsules(kin.home[:, None])  # (1, P, 3)
    i, j = robot.pair_index.unbind(1)
    near = robot.self_distances(a, b)[0] < 0.05
    want = sorted((robot.links[p], robot.links[r]) for p, r, c in zip(
        i.tolist(), j.tolist(), near.tolist(), strict=True) if c)
    assert task.excluded == tuple(want) and want
    cost = sum(c(q) for c in task.costs)
    assert (cost > 0).sum() > 5 and (cost == 0).sum() > 5  # both kinds of configurations
    # batched equals the loop
    loop = torch.stack([task.min_distance(x) for x in q])
    torch.testing.assert_close(task.min_distance(q), loop, rtol=0, atol=0)
    # no configuration is clearer of the planning scene than of the full one
    whole = Clearance(robot, planning, ignore=task.excluded)
    full = Clearance(robot, variant.scene(dtype=torch.float64), ignore=task.excluded)
    # (to rounding: an obstacle of both scenes is measured in pair lists of other lengths)
    assert (whole.distances(q).amin((-2, -1)) <= full.distances(q).amin((-2, -1)) + 1e-12).all()
    with pytest.raises(ValueError, match=r"demos\[0\] must be a joint trajectory"):
        task_clearance(robot, planning, [kin.home], margin=0.05, weight=3.0)
    # float64 gradients of the cost
    x = q[:2, :2].clone().requires_grad_()
    assert torch.autograd.gradcheck(lambda t: sum(c(t) for c in task.costs), (x,))


def test_demonstrations_collide_with_the_u_shape_and_float32_agrees():
    kin = Kinematics.iiwa14()
    robot = RobotCollision.from_kinematics(kin, generator=torch.Generator().manual_seed(0))
    variant = disentangling_variant(5)
    scenario = disentangling_scenario(kin, variant)
    assert len(scenario.demos) == 10
    demos = [d.to(kin.dtype) for d in scenario.demos]
    mean = torch.stack([d[torch.linspace(0, len(d) - 1, 30).round().long()] for d in demos]
                       ).mean(0)
    report = Clearance(robot, variant.scene()).report(mean)
    hits = {other for _, other, _, _ in report.colliding}
    assert hits & {"u_right_bar", "s_right_2", "s_right_3"}, report.format()
    # the task's clearance in float32 agrees with float64
    task32 = task_clearance(robot, variant.planning_scene(), demos, margin=0.02, weight=1.0)
    kin64 = Kinematics.iiwa14(dtype=torch.float64)
    robot64 = RobotCollision.from_kinematics(kin64, generator=torch.Generator().manual_seed(0))
    task64 = task_clearance(robot64, variant.planning_scene(dtype=torch.float64),
                             [d.double() for d in demos], margin=0.02, weight=1.0)
    assert task32.excluded == task64.excluded
    torch.testing.assert_close(task32.min_distance(mean).double(),
                               task64.min_distance(mean.double()), rtol=0, atol=2e-5)


@pytest.mark.outcome
def test_example_plans_small_variants_clear_of_the_scene(tmp_path):
    spec = importlib.util.spec_from_file_location("disentangling", EXAMPLES / "disentangling.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    solved = []
    for seed in (0, 1):  # the example's --quick size
        r = example.main(seed=seed, out=tmp_path / str(seed), **example.QUICK)
        solution = r["solution"]
        assert not r["before"].collision_free  # the demonstrations' mean collided
        solved.append(bool(solution.via_distances.max() < 0.01
                           and min(r["after"].clearance) > 0.005 and r["free"] >= 0.8
                           and not r["execution"].contacts))
    assert sum(solved) >= 2, solved
    for name in ("closest_approach.png", "closest_approach_mujoco.png"):
        assert (tmp_path / "1" / name).stat().st_size > 10_000
