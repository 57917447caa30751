"""The iiwa table task: its demonstrations, and the example that runs its recipe."""

import importlib.util
from pathlib import Path

import pytest
import torch

from torch_rwpo.tasks.iiwa import IIWA_TASK

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_iiwa_scenario_demos_stay_in_limits_and_near_the_task(iiwa_kin, iiwa_scenario):
    lower, upper = iiwa_kin.joint_limits
    assert len(iiwa_scenario.demos) == 10
    for demo in iiwa_scenario.demos:
        assert demo.shape[1] == 7 and ((demo >= lower) & (demo <= upper)).all()
        ee = iiwa_kin.position(demo)
        # each demonstration passes within 25 cm of the grasp (they miss it by ~8 cm on average)
        assert torch.linalg.vector_norm(ee - IIWA_TASK[1], dim=-1).min() < 0.25
    assert iiwa_scenario.phases == (0.0, None, 1.0)


@pytest.mark.outcome
def test_iiwa_example_reaches_every_task_space_via_point(tmp_path):
    spec = importlib.util.spec_from_file_location("iiwa_via_points",
                                                  EXAMPLES / "iiwa_via_points.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    report = module.main(iterations=50, samples=128, out=tmp_path)
    # every method within 1 cm of every via point and within the joint limits (measured,
    # mm, on both SIMD paths: IK conditioning + RWPO 3.4 / 1.8 / 3.6, task-space RWPO
    # 1.7 / 0.8 / 0.03, two sub-tasks 1.1 / 2.0 / 0.2)
    for method in ("IK conditioning + RWPO", "RWPO, task space", "two sub-tasks (cut demos)"):
        distances = report[method]["distances"]
        assert distances.numel() == 3 and (distances < 0.01).all(), (method, distances)
        assert report[method]["within_limits"], method
    assert (tmp_path / "end_effector_paths.png").stat().st_size > 10_000


def test_recipe_passes_compile_to_rwpo(iiwa_kin, iiwa_scenario, compile_calls):
    from torch_rwpo.tasks.iiwa import iiwa_ik_rwpo

    iiwa_ik_rwpo(iiwa_kin, iiwa_scenario, iterations=2, samples=8)
    assert compile_calls == []
    iiwa_ik_rwpo(iiwa_kin, iiwa_scenario, iterations=2, samples=8, compile=True)
    assert {"_step_distances", "_iteration"} <= {fn.__name__ for fn in compile_calls}
