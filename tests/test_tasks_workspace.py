"""The workspace task of any robot: reachable, separated via points, demos within limits."""

from pathlib import Path

import pytest
import torch

from torch_rwpo import Kinematics
from torch_rwpo.tasks.workspace import workspace_scenario

ROBOTS = Path(__file__).parent / "data" / "robots"


@pytest.fixture(scope="module")
def ur5e():
    return Kinematics.from_file(ROBOTS / "ur5e_like.urdf", "tool0", compile_mode="never")


def test_via_points_are_reachable_separated_and_near_the_demos(ur5e):
    scenario = workspace_scenario(ur5e, n_via_points=4, seed=3)
    via = scenario.via_points
    assert via.shape == (4, 3) and scenario.phases == (0.0, None, None, 1.0)
    assert len(scenario.demos) == 10 and all(d.shape[1] == 6 for d in scenario.demos)
    lower, upper = ur5e.joint_limits
    assert all(((d >= lower) & (d <= upper)).all() for d in scenario.demos)
    apart = torch.cdist(via, via) + 10 * torch.eye(4)
    assert float(apart.min()) >= 0.15 and bool((via[:, 2] >= 0.05).all())
    # 2 to 10 cm (plus the demos' noise) from where the mean demonstration passes
    mean = torch.stack([d[torch.linspace(0, len(d) - 1, 50).long()]
                        for d in scenario.demos]).mean(0)
    gap, nearest = torch.cdist(via, ur5e.position(mean)).min(1)
    assert bool((gap > 0.005).all() & (gap < 0.2).all()), gap
    # and reachable: IK from the nearest mean configuration, as IK conditioning starts
    assert float(ur5e.inverse(via, mean[nearest]).error.max()) < 1e-5
    # the map is the robot's FK
    assert scenario.map == ur5e.position


def test_the_seed_decides(ur5e):
    a, b = workspace_scenario(ur5e, seed=1), workspace_scenario(ur5e, seed=1)
    c = workspace_scenario(ur5e, seed=2)
    assert torch.equal(a.via_points, b.via_points) and torch.equal(a.demos[3], b.demos[3])
    assert not torch.equal(a.via_points, c.via_points)


def test_bad_arguments_and_a_robot_too_small(tmp_path, ur5e):
    with pytest.raises(ValueError, match="n_via_points must be >= 2"):
        workspace_scenario(ur5e, n_via_points=1)
    with pytest.raises(ValueError, match="spread must be in \\(0, 1\\]"):
        workspace_scenario(ur5e, spread=1.5)
    with pytest.raises(TypeError, match="kinematics must be a Kinematics"):
        workspace_scenario(object())
    tiny = tmp_path / "tiny.urdf"
    tiny.write_text("""<robot name="tiny"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 1 0"/>
        <origin xyz="0.05 0 0.1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      </robot>""")
    with pytest.raises(ValueError, match="no task found in the workspace of the robot "
                       "\\(2 joints, end link 'c'\\) in 2000 draws"):
        workspace_scenario(Kinematics.from_file(tiny, "c", compile_mode="never"))
