"""IK conditioning of a joint-space ProMP on end-effector positions."""

import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.kinematics.conditioning import condition_on_positions
from torch_rwpo.tasks.iiwa import IIWA_TASK


def test_condition_on_positions_passes_through_the_targets(iiwa_kin, iiwa_scenario):
    promp = ProMP(7, 21).fit(iiwa_scenario.demos)
    cond, q, phases, error = condition_on_positions(promp, iiwa_kin, IIWA_TASK,
                                                    iiwa_scenario.phases)
    assert q.shape == (3, 7) and float(error.max()) < 1e-4
    assert phases[0] == 0.0 and phases[2] == 1.0 and 0.0 < phases[1] < 1.0
    mean = cond.mean_trajectory(100)
    steps = [round(z * 99) for z in phases]
    # the conditioned mean passes through each IK configuration, so through each target
    torch.testing.assert_close(mean[steps], q, rtol=0, atol=2e-3)
    ee = iiwa_kin.position(mean[steps])
    assert torch.linalg.vector_norm(ee - IIWA_TASK, dim=-1).max() < 5e-3
    with pytest.raises(ValueError, match="phases must have one entry per target"):
        condition_on_positions(promp, iiwa_kin, IIWA_TASK, [0.0])
    with pytest.raises(ValueError, match="promp has 3 DoFs but the robot has 7 joints"):
        condition_on_positions(ProMP(3, 4), iiwa_kin, IIWA_TASK)
