"""Solving the bar-window task: infeasible tasks, kept indices, and the example at
reduced size."""

import importlib.util
from pathlib import Path

import pytest
import torch

from torch_rwpo.tasks.bar_window import (
    BarWindowTask,
    Window,
    bar_demos,
    kept_indices,
    one_stage,
    two_stage,
)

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
