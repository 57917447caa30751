"""The MuJoCo check of the bar agrees with the torch collision check."""

import torch

from torch_rwpo.tasks.bar_window import (
    bar_clearance,
)
from torch_rwpo.tasks.bar_window.mujoco import (
    bar_window_xml,
    mujoco_check_trajectories,
    mujoco_clearance,
    mujoco_contacts,
)

F64 = torch.float64
IDENTITY = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=F64)


def test_mujoco_agrees_on_random_poses(bar_task, generator, straight_bar, random_bar_poses):
    n = 300
    p, q = random_bar_poses(n, (0.3, 0.5, 0.8), generator)
    ours = bar_clearance(p, q, bar_task.wall, bar_task.window, bar_task.bar)
    contacts = mujoco_contacts(p, q, bar_task.wall, bar_task.window, bar_task.bar)
    hit = ours <= 0
    assert 0.2 * n < int(hit.sum()) < 0.9 * n  # both kinds of pose are tested
    decided = ours.abs() > 1e-6
    assert torch.equal((contacts > 0)[decided], hit[decided])
    # and MuJoCo's own distance where the bar is free
    theirs = mujoco_clearance(p, q, bar_task.wall, bar_task.window, bar_task.bar)
    torch.testing.assert_close(theirs[~hit], ours[~hit], atol=1e-6, rtol=0)
    # the hand-made trajectories too
    trajs = torch.stack([straight_bar(bar_task, bar_task.turned), straight_bar(bar_task, IDENTITY),
                         straight_bar(bar_task, bar_task.turned, y=-0.5)])
    assert mujoco_check_trajectories(trajs, bar_task).tolist() == [False, True, True]
    assert 'type="cylinder"' in bar_window_xml(bar_task.wall, bar_task.window, bar_task.bar)
