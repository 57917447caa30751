"""Running a configuration: the built-in scenarios and the robot they need."""

import pytest

from torch_rwpo.app.config import ConfigError, load_config
from torch_rwpo.app.runner import run_config

IIWA_TABLE = """
[demos]
scenario = "iiwa_table"
[[via_points]]
target = {target}
phase = 1.0
[rwpo]
iterations = 2
samples = 8
n_steps = 20
relevance = "uniform"
"""


def test_iiwa_table_without_a_robot_runs_in_the_iiwas_joint_space(tmp_path):
    path = tmp_path / "joints.toml"
    path.write_text(IIWA_TABLE.format(target=[0.1] * 7))
    outcome = run_config(load_config(path))
    assert outcome.kinematics is None
    assert {d.shape[-1] for d in outcome.demos} == {7}
    assert outcome.result.promp.n_dofs == 7


def test_iiwa_table_refuses_a_robot_without_7_joints_naming_the_keys(tmp_path, generic_urdf):
    # the generic chain from its root to "tool" has 3 joints: no iiwa 14 is built instead
    path = tmp_path / "three.toml"
    path.write_text(IIWA_TABLE.format(target=[0.1, 0.0, 0.3]).replace(
        "[[via_points]]", f'[robot]\nurdf = "{generic_urdf}"\nend_link = "tool"\n'
                          f"[[via_points]]"))
    with pytest.raises(ConfigError, match=r"three.toml: \[demos\] scenario = 'iiwa_table' "
                                          r"demonstrates the 7 joints of the iiwa 14, but "
                                          r"\[robot\] urdf = '.*generic.urdf' has 3 joints"):
        run_config(load_config(path))
