"""The ball-on-the-path task: its demonstrations start and end at the via points, their
mean sweeps the wrist (its frame's origin, by FK) into the ball, the same task in float32
and float64, bad input."""

import pytest
import torch

from torch_rwpo.tasks.ball import BALL_GOAL_OFFSET, ball_on_the_path


@pytest.fixture(scope="module")
def task64(iiwa_kin64):
    return ball_on_the_path(iiwa_kin64, n_steps=9)


def test_demonstrations_run_from_start_to_goal_and_their_mean_hits_the_ball(task64,
                                                                              iiwa_kin64):
    t = task64
    goal = t.start + torch.tensor(BALL_GOAL_OFFSET, dtype=torch.float64)
    assert float((t.goal - goal).abs().max()) < 1e-15
    assert float((t.demos[:, 0] - t.start).abs().max()) < 1e-12
    assert float((t.demos[:, -1] - goal).abs().max()) < 1e-12
    assert [float(v(t.demos[0])) for v in t.via_points] == pytest.approx([0, 0], abs=1e-12)
    # the wrist (origin of iiwa_link_7) of the demonstrations' mean at mid-path, by the
    # sphere's closed-form distance: inside the 5 cm ball
    frames = iiwa_kin64.link_frames()
    mid = t.demos.mean(0)[4]
    wrist = frames(mid[:, None])[1][frames.names.index("iiwa_link_7"), :, 0]
    centre = torch.tensor(t.scene.obstacles[0].position, dtype=torch.float64)
    assert float((wrist - centre).norm()) < 0.05
    report = t.clearance.report(t.promp.mean_trajectory(9))
    assert not report.collision_free
    assert {pair[1] for pair in report.colliding} == {"ball"}


def test_float32_task_is_the_float64_task(task64, iiwa_kin):
    t32 = ball_on_the_path(iiwa_kin, n_steps=9)
    assert t32.demos.dtype == t32.promp.mean.dtype == torch.float32
    assert t32.clearance.robot.a.dtype == torch.float32
    assert float((t32.demos.double() - task64.demos).abs().max()) < 1e-6
    centre32, centre64 = (torch.tensor(t.scene.obstacles[0].position) for t in (t32, task64))
    assert float((centre32 - centre64).abs().max()) < 1e-6


def test_bad_input_names_the_argument(task64, iiwa_kin64):
    kin = iiwa_kin64
    with pytest.raises(ValueError, match="n_steps"):
        ball_on_the_path(kin, task64.clearance.robot, n_steps=1)
    with pytest.raises(ValueError, match="radius"):
        ball_on_the_path(kin, task64.clearance.robot, radius=0.0)
