"""Task space: IK conditioning of a joint-space ProMP, and the iiwa example."""

import importlib.util
from pathlib import Path

import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.kinematics.conditioning import condition_on_positions
from torch_rwpo.tasks.iiwa import IIWA_TASK, iiwa_table_scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def kin():
    return Kinematics.iiwa14()


@pytest.fixture(scope="module")
def scenario(kin):
    return iiwa_table_scenario(kin)


def test_iiwa_scenario_demos_stay_in_limits_and_near_the_task(kin, scenario):
    lower, upper = kin.joint_limits
    assert len(scenario.demos) == 10
    for demo in scenario.demos:
        assert demo.shape[1] == 7 and ((demo >= lower) & (demo <= upper)).all()
        ee = kin.position(demo)
        # each demonstration passes within 25 cm of the grasp (they miss it by ~8 cm on average)
        assert torch.linalg.vector_norm(ee - IIWA_TASK[1], dim=-1).min() < 0.25
    assert scenario.phases == (0.0, None, 1.0)


def test_condition_on_positions_passes_through_the_targets(kin, scenario):
    promp = ProMP(7, 21).fit(scenario.demos)
    cond, q, phases, error = condition_on_positions(promp, kin, IIWA_TASK, scenario.phases)
    assert q.shape == (3, 7) and float(error.max()) < 1e-4
    assert phases[0] == 0.0 and phases[2] == 1.0 and 0.0 < phases[1] < 1.0
    mean = cond.mean_trajectory(100)
    steps = [round(z * 99) for z in phases]
    # the conditioned mean passes through each IK configuration, so through each target
    torch.testing.assert_close(mean[steps], q, rtol=0, atol=2e-3)
    ee = kin.position(mean[steps])
    assert torch.linalg.vector_norm(ee - IIWA_TASK, dim=-1).max() < 5e-3
    with pytest.raises(ValueError, match="phases must have one entry per target"):
        condition_on_positions(promp, kin, IIWA_TASK, [0.0])
    with pytest.raises(ValueError, match="promp has 3 DoFs but the robot has 7 joints"):
        condition_on_positions(ProMP(3, 4), kin, IIWA_TASK)


def test_iiwa_example_reaches_every_task_space_via_point(tmp_path):
    spec = importlib.util.spec_from_file_location("iiwa_via_points",
                                                  EXAMPLES / "iiwa_via_points.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    report = module.main(iterations=50, samples=128, out=tmp_path)
    default = report["IK conditioning + RWPO"]
    assert (default["distances"] < 0.01).all(), default["distances"]
    assert default["within_limits"]
    for method in ("RWPO, task space", "two sub-tasks (cut demos)"):
        assert report[method]["within_limits"]
        assert torch.isfinite(report[method]["distances"]).all()
    assert (tmp_path / "end_effector_paths.png").stat().st_size > 10_000
