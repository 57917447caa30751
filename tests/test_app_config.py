"""Run configurations: the documented format parses, every mistake names file, table, key."""

import pytest
import torch

from torch_rwpo.app.config import ConfigError, load_config
from torch_rwpo.app.runner import DEMO_CONFIG

JOINT_SPACE = """
name = "line"
[demos]
scenario = "cartesian"
[[via_points]]
target = [0.0, 0.0, 1.0]
phase = 0.0
[[via_points]]
target = [1.0, -0.2, 1.1]
name = "end"
[rwpo]
iterations = 3
relevance = "uniform"
"""


def write(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_demo_config_parses_with_its_documented_values():
    config = load_config(DEMO_CONFIG)
    assert config.name == "demo" and config.urdf == "iiwa14" and config.condition == "ik"
    assert [v.name for v in config.via_points] == ["start", "grasp", "place"]
    assert [v.phase for v in config.via_points] == [0.0, None, 1.0]
    assert config.rwpo["samples"] == 256 and config.rwpo["beta"] == 4.0
    assert config.penalties == {"length": 0.03, "jerk": 20.0}
    assert str(config.out) == "out/demo"


def test_demo_config_is_the_iiwa_recipe():
    # the demo's config and the recipe of torch_rwpo.tasks.iiwa are two sources of the same
    # numbers: this ties them together
    from torch_rwpo.tasks import iiwa
    from torch_rwpo.tasks.iiwa import IIWA_TASK, IIWA_TASK_PHASES

    config = load_config(DEMO_CONFIG)
    assert config.scenario == "iiwa_table"
    assert config.n_basis == iiwa.IIWA_N_BASIS
    assert config.cov_floor == iiwa.IIWA_COV_FLOOR
    assert config.rwpo["n_steps"] == iiwa.IIWA_N_STEPS
    assert config.rwpo["iterations"] == iiwa.IIWA_ITERATIONS
    assert config.rwpo["samples"] == iiwa.IIWA_SAMPLES
    assert config.penalties == iiwa.IIWA_PENALTIES
    assert torch.equal(torch.tensor([v.target for v in config.via_points]), IIWA_TASK)
    assert tuple(v.phase for v in config.via_points) == IIWA_TASK_PHASES


def test_joint_space_defaults(tmp_path):
    config = load_config(write(tmp_path, JOINT_SPACE))
    assert config.urdf is None and config.condition == "none" and config.cov_floor == 1e-8
    assert config.via_points[0].name == "via point 1" and config.via_points[1].name == "end"
    assert config.via_points[1].phase is None
    assert config.rwpo["iterations"] == 3 and config.rwpo["n_steps"] == 100
    assert config.penalties is None and str(config.out) == "out/line"
    assert config.to_dict()["via_points"] == [[0.0, 0.0, 1.0], [1.0, -0.2, 1.1]]
    # threads: the command line's default (None: torch_rwpo.threads.AUTO); eager
    assert config.threads is None and config.rwpo["compile"] is False


def test_threads_and_compile(tmp_path):
    text = JOINT_SPACE.replace('name = "line"', 'name = "line"\nthreads = 2')
    config = load_config(write(tmp_path, text + "compile = true\n"))
    assert config.threads == 2 and config.rwpo["compile"] is True
    assert config.to_dict()["threads"] == 2



def test_robot_defaults_to_the_joint_space_floor_and_ik(tmp_path):
    from torch_rwpo.kinematics.conditioning import JOINT_COV_FLOOR

    text = JOINT_SPACE.replace("[rwpo]", '[robot]\nurdf = "iiwa14"\n[rwpo]')
    config = load_config(write(tmp_path, text))
    assert config.urdf == "iiwa14" and config.condition == "ik"
    assert config.cov_floor == JOINT_COV_FLOOR == 1e-2

def test_demos_path_is_relative_to_the_config(tmp_path):
    (tmp_path / "d.npy").write_bytes(b"")
    text = JOINT_SPACE.replace('scenario = "cartesian"', 'path = "d.npy"')
    assert load_config(write(tmp_path, text)).demos_path == tmp_path / "d.npy"


@pytest.mark.parametrize("edit, message", [
    (('iterations = 3', 'itrations = 3'), "[rwpo] unknown key 'itrations'"),
    (('iterations = 3', 'iterations = "ten"'), "[rwpo] iterations must be an integer"),
    (('iterations = 3', 'iterations = 0'), "[rwpo] iterations must be an integer >= 1"),
    (('iterations = 3', 'beta = -1.0'), "beta must be a number > 0"),
    (('iterations = 3', 'samples = true'), "samples must be an integer >= 2"),
    (('relevance = "uniform"', 'relevance = "pca"'), "relevance must be one of"),
    (('phase = 0.0', 'phase = 1.5'), "[[via_points]] #1 phase must be a number in [0, 1]"),
    (('target = [0.0, 0.0, 1.0]', 'target = ["a"]'), "target must be a non-empty list"),
    (('target = [0.0, 0.0, 1.0]', 'target = [0.0, 1.0]'), "every target must have the same"),
    (('scenario = "cartesian"', 'scenario = "moon"'), "scenario must be one of"),
    (('scenario = "cartesian"', 'path = "nope.npz"'), "demonstrations file not found"),
    (('scenario = "cartesian"', ''), "give exactly one of 'path'"),
    (('name = "line"', 'name = "line"\n[robot]\nurdf = "nope.urdf"'), "[robot] urdf: file not"),
    (('name = "line"', 'name = "line"\n[robot]\nurdf = "iiwa14"'),
     "#1 target must have 3 numbers"),
    (('relevance = "uniform"', 'condition = "ik"'), "condition = 'ik' needs a [robot]"),
    (('name = "line"', 'name = "line"\nwhat = 1'), "unknown key 'what'"),
    (('name = "line"', 'name = "line"\nthreads = 0'), "threads must be an integer >= 1"),
    (('name = "line"', 'name = "line"\nthreads = true'), "threads must be an integer"),
    (('iterations = 3', 'compile = 1'), "[rwpo] compile must be true or false, got 1"),
])
def test_mistakes_name_the_file_table_and_key(tmp_path, edit, message):
    text = JOINT_SPACE.replace(*edit)
    if "#1 target must have 3" in message:
        text = text.replace("[0.0, 0.0, 1.0]", "[0.0, 0.0]").replace("[1.0, -0.2, 1.1]",
                                                                     "[1.0, -0.2]")
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert message in str(err.value) and str(path) in str(err.value)


def test_missing_tables_and_files(tmp_path):
    with pytest.raises(ConfigError, match="missing key 'via_points'"):
        load_config(write(tmp_path, '[demos]\nscenario = "cartesian"\n'))
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(write(tmp_path, "[demos\n"))
    with pytest.raises(FileNotFoundError, match="config file not found"):
        load_config(tmp_path / "absent.toml")
    text = JOINT_SPACE.replace('name = "line"', 'name = "line"\n[robot]\nurdf = "r.urdf"')
    (tmp_path / "r.urdf").write_text("<robot/>")
    with pytest.raises(ConfigError, match="missing key 'end_link'"):
        load_config(write(tmp_path, text.replace("[0.0, 0.0, 1.0]", "[0.0, 0.0, 1.0]")))
