"""Solving the bar-window task: infeasible tasks, kept indices, the evaluation of a mean
trajectory, and the example at reduced size."""

import importlib.util
import math
from pathlib import Path

import pytest
import torch

from torch_rwpo.rotations import quaternion_to_xyz
from torch_rwpo.tasks.bar_window import (
    BarWindowTask,
    Window,
    bar_demos,
    kept_indices,
    one_stage,
    two_stage,
)
from torch_rwpo.tasks.bar_window.evaluation import evaluate_trajectory

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "bar_through_window.py"


def test_infeasible_task_is_reported_without_optimising(monkeypatch):
    import torch_rwpo.tasks.bar_window.solve as solve

    def no_optimiser(*args, **kwargs):
        raise AssertionError("an infeasible task was optimised")

    monkeypatch.setattr(solve, "RWPO", no_optimiser)
    demos = bar_demos(n=3, generator=torch.Generator().manual_seed(0))
    task = BarWindowTask(Window(0.0, 1.0), can_turn=False)
    for method in (two_stage, one_stage):
        out = method(task, demos)
        assert out.status == "infeasible" and not out.success
        assert out.trajectory is None and out.results == {}
        assert "infeasible" in out.feasibility.reason


def test_kept_indices():
    rel = torch.zeros(2, 3 * 4)
    rel[0, 1] = 0.9  # DoF 0, k = 1
    rel[1, 2 * 4 + 3] = 0.6  # DoF 2, k = 3
    rel[1, 4 + 0] = 0.2  # below the threshold
    keep = kept_indices(rel, n_dofs=3, threshold=0.5)
    assert keep.tolist() == [[False, True, False, False], [False, False, False, True]]
    with pytest.raises(ValueError, match="not a multiple"):
        kept_indices(torch.zeros(2, 10), n_dofs=3)


def _polyline(task, *, turned=True, shift=0.0):
    """``(91, 6)``: straight segments through the task's 4 via points (steps 0, 30, 60,
    90), in their orientations (or all in the carried one), moved by ``shift`` in y."""
    pos, quat = task.via_points(dtype=torch.float64)
    if not turned:
        quat = quat[[0, 0, 0, 0]]
    way = torch.cat([pos, quaternion_to_xyz(quat)], -1)
    s = torch.linspace(0, 1, 31, dtype=torch.float64)[:-1, None]
    traj = torch.cat([way[i] + s * (way[i + 1] - way[i]) for i in range(3)] + [way[3:]])
    traj[:, 1] += shift
    return traj


def test_the_evaluation_tells_success_collision_and_a_missed_window():
    task = BarWindowTask(Window(0.0, 1.0))  # the window's centre at the start's height
    roll = math.degrees(task.feasibility().roll)  # the turn the window needs: 83 degrees
    assert roll > 45
    # through the via points, turned between the window's two: a success, every error 0
    out = evaluate_trajectory(_polyline(task), task)
    assert out["status"] == "success" and out["phases"] == (0.0, 1 / 3, 2 / 3, 1.0)
    torch.testing.assert_close(out["position_errors"], torch.zeros(4, dtype=torch.float64))
    assert float(out["orientation_errors_deg"].max()) < 1e-9 and out["window_error_deg"] < 1e-9
    # the same path without the turn: the bar (0.4 m) hits the wall around the window
    # (0.15 m wide), and is the whole roll off at the window's via points and in it
    out = evaluate_trajectory(_polyline(task, turned=False), task)
    assert out["status"] == "collision" and bool(out["check"].hit)
    torch.testing.assert_close(out["orientation_errors_deg"],
                               torch.tensor([0.0, roll, roll, 0.0], dtype=torch.float64))
    assert out["window_error_deg"] == pytest.approx(roll)
    # 0.3 m to the side, through the wall: the window is missed, every via point 0.3 m off
    out = evaluate_trajectory(_polyline(task, shift=0.3), task)
    assert out["status"] == "missed window" and not bool(out["check"].through_window)
    torch.testing.assert_close(out["position_errors"],
                               torch.full((4,), 0.3, dtype=torch.float64))


@pytest.mark.outcome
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
