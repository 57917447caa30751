"""Run configurations: the documented format parses, every mistake names file, table, key."""

import pytest
import torch
from test_app_runner import IIWA_TASK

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
    package = load_config(write(tmp_path, JOINT_SPACE + 'compile = "package"\n'))
    assert package.rwpo["compile"] == "package"
    assert package.to_dict()["rwpo"]["compile"] == "package"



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
    # TOML reads inf, nan and 1e300: they passed, and failed later without the file
    (('iterations = 3', 'beta = inf'), "[rwpo] beta must be a number > 0, finite and at most "
                                       "1e+09 in magnitude, got inf"),
    (('iterations = 3', 'beta = nan'), "[rwpo] beta must be a number > 0, finite"),
    (('iterations = 3', 'beta = 1e300'), "[rwpo] beta must be a number > 0, finite"),
    (('iterations = 3', 'tol = inf'), "[rwpo] tol must be a number > 0, finite"),
    (('iterations = 3', 'reach_tolerance = inf'),
     "[rwpo] reach_tolerance must be a number > 0, finite"),
    (('name = "line"', 'name = "line"\n[promp]\ncov_floor = 1e300'),
     "[promp] cov_floor must be a number >= 0, finite and at most 1e+09 in magnitude"),
    (('name = "line"', 'name = "line"\n[promp]\ncov_floor = inf'), "[promp] cov_floor must be"),
    (('relevance = "uniform"', 'relevance = "uniform"\n[penalties]\njerk = inf'),
     "[penalties] jerk must be a number >= 0, finite"),
    (('target = [0.0, 0.0, 1.0]', 'target = [0.0, nan, 1.0]'),
     "[[via_points]] #1 target must hold finite numbers of magnitude at most 1e+09"),
    (('target = [0.0, 0.0, 1.0]', 'target = [0.0, 1e300, 1.0]'),
     "[[via_points]] #1 target must hold finite numbers"),
    (('target = [1.0, -0.2, 1.1]', 'target = [1.0, -inf, 1.1]'),
     "[[via_points]] #2 target must hold finite numbers"),
    (('name = "line"', 'name = "line"\nseed = -1'), "seed must be an integer in [0, 2**64)"),
    (('name = "line"', 'name = "line"\nthreads = 0'), "threads must be an integer >= 1"),
    (('name = "line"', 'name = "line"\nthreads = true'), "threads must be an integer"),
    (('iterations = 3', 'compile = 1'),
     "[rwpo] compile must be true, false or 'package', got 1"),
    (('iterations = 3', 'compile = "yes"'),
     "[rwpo] compile must be true, false or 'package', got 'yes'"),
    (('iterations = 3', 'compile = "true"'),
     "[rwpo] compile must be true, false or 'package', got 'true'"),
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


def test_robot_tables_for_urdf_and_mjcf_files(tmp_path):
    """[robot] takes a URDF or an MJCF file; the result config names its source."""
    (tmp_path / "arm.xml").write_text("<mujoco/>")
    text = ('[demos]\nscenario = "workspace"\n[robot]\nmjcf = "arm.xml"\n'
            'end_link = "pinch"\n')
    config = load_config(write(tmp_path, text))
    assert config.mjcf == str(tmp_path / "arm.xml") and config.urdf is None
    assert config.has_robot and config.via_points == () and config.condition == "ik"
    assert config.robot_source.format == "mjcf"
    assert config.to_dict()["robot_source"]["path"] == str((tmp_path / "arm.xml").resolve())
    iiwa = load_config(DEMO_CONFIG).to_dict()["robot_source"]
    assert iiwa["format"] == "urdf" and iiwa["end_link"] == "iiwa_link_ee"
    assert iiwa["path"].endswith("iiwa14.urdf")


@pytest.mark.parametrize(("text", "message"), [
    ('[demos]\nscenario = "workspace"\n[robot]\nurdf = "a.urdf"\nmjcf = "a.xml"\n'
     'end_link = "t"\n', "give exactly one of 'urdf'"),
    ('[demos]\nscenario = "workspace"\n[robot]\nend_link = "t"\n',
     "give exactly one of 'urdf'"),
    ('[demos]\nscenario = "workspace"\n[robot]\nmjcf = "none.xml"\nend_link = "t"\n',
     "\\[robot\\] mjcf: file not found"),
    ('[demos]\nscenario = "workspace"\n[robot]\nmjcf = "a.xml"\n',
     "missing key 'end_link'"),
    ('[demos]\nscenario = "workspace"\n', "scenario = 'workspace' needs a \\[robot\\]"),
    ('[demos]\nscenario = "cartesian"\n', "missing key 'via_points'"),
])
def test_robot_table_mistakes(tmp_path, text, message):
    (tmp_path / "a.xml").write_text("<mujoco/>")
    (tmp_path / "a.urdf").write_text("<robot/>")
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, text))


@pytest.mark.parametrize("edit, message", [
    # beyond any machine (the n_basis = 100,000 needs 360 GB)
    (('name = "line"', 'name = "line"\n[promp]\nn_basis = 1000000'),
     r"\[promp\] n_basis = 1000000: ProMP\(n_dofs=3, n_basis=1000000\)'s covariance of N = "
     r"3000000 weights \(3000000 x 3000000, torch.float32\) would need 36 TB, more than the "
     r".* of memory of this machine"),
    (('iterations = 3', 'iterations = 3\nsamples = 1000000000'),
     r"\[rwpo\] samples = 1000000000: an RWPO iteration .* would need [\d.]+ TB"),
    (('iterations = 3', 'iterations = 3\nn_steps = 10000000000'),
     r"\[rwpo\] n_steps = 10000000000: .* would need"),
    (('relevance = "uniform"', 'relevance_samples = 100000000000'),
     r"\[rwpo\] relevance_samples = 100000000000: .* would need"),
    (('iterations = 3', 'iterations = 10000000000000'),
     r"\[rwpo\] iterations = 10000000000000: the history of the run would need 1.92 PB"),
])
def test_sizes_that_cannot_fit_are_refused_before_allocating(tmp_path, edit, message):
    # they allocated until the machine ran out of memory, with torch's message
    import dataclasses
    import re

    from torch_rwpo.app.runner import run_config

    path = write(tmp_path, JOINT_SPACE.replace(*edit))
    config = dataclasses.replace(load_config(path), out=tmp_path / "out")
    with pytest.raises(ConfigError) as err:
        run_config(config)
    assert re.search(message, str(err.value)), str(err.value)
    assert str(err.value).startswith(f"{path}: ")


DATASET = """
[demos]
path = "{path}"
{options}
[[via_points]]
target = [0.0, 0.0, 1.0]
"""


def test_a_dataset_format_and_its_options(tmp_path):
    (tmp_path / "bags").mkdir()
    config = load_config(write(tmp_path, DATASET.format(
        path="bags", options='format = "rosbag"\nkey = "/arm/joint_states"\n'
                            'joints = ["j1", "j2"]')))
    assert config.demos_path == tmp_path / "bags"
    assert config.demos_format == {"format": "rosbag", "key": "/arm/joint_states",
                                   "joints": ["j1", "j2"]}
    assert config.to_dict()["demos_format"] == config.demos_format
    (tmp_path / "lift.hdf5").write_bytes(b"")
    config = load_config(write(tmp_path, DATASET.format(
        path="lift.hdf5", options='format = "robomimic"\nkey = ["robot0_eef_pos", "actions"]'
                                  '\nfilter_key = "train"')))
    assert config.demos_format["key"] == ["robot0_eef_pos", "actions"]
    assert load_config(write(tmp_path, JOINT_SPACE)).demos_format is None


@pytest.mark.parametrize(("options", "message"), [
    ('format = "hdf5"', r"\[demos\] format must be one of 'robomimic', 'lerobot', 'rosbag', "
                        r"got 'hdf5'"),
    ('key = "x"', r"\[demos\] key needs format"),
    ('format = "lerobot"\nfilter_key = "train"',
     r"\[demos\] filter_key is not an option of format = 'lerobot' \(its options: key, "
     r"episodes\)"),
    ('format = "rosbag"\nkey = ["a", "b"]', r"\[demos\] key must be a name, got \['a', 'b'\]"),
    ('format = "rosbag"\njoints = [1, 2]', r"joints must be a list of joint names"),
    ('format = "lerobot"\nepisodes = [0, -1]', r"episodes must be a list of episode indices"),
])
def test_dataset_option_mistakes_are_named(tmp_path, options, message):
    (tmp_path / "data").mkdir()
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, DATASET.format(path="data", options=options)))


def test_a_missing_dataset_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"\[demos\] path: lerobot dataset not found: .*gone"):
        load_config(write(tmp_path, DATASET.format(path="gone", options='format = "lerobot"')))


IIWA_SCENE = "scene = {scene!r}\n" + IIWA_TASK


def test_the_scene_key_and_the_clearance_defaults(tmp_path):
    from torch_rwpo.app.scene import CLEARANCE_DEFAULTS

    config = load_config(write(tmp_path, IIWA_SCENE.format(scene="table")))
    assert config.scene == "table"
    assert config.clearance == {"margin": 0.02, "weight": 1.0, "substeps": 1,
                                "self_collision": False} == CLEARANCE_DEFAULTS
    # a file, relative to the config's folder, kept as an absolute path (the result's
    # config, which the check reads, names the same file from anywhere)
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "shelf.xml").write_text("<mujoco/>")
    text = IIWA_SCENE.format(scene="scenes/shelf.xml") + (
        "[clearance]\nmargin = 0.05\nweight = 10\nsubsteps = 2\nself_collision = true\n")
    config = load_config(write(tmp_path, text))
    assert config.scene == str((tmp_path / "scenes" / "shelf.xml").resolve())
    assert config.clearance == {"margin": 0.05, "weight": 10.0, "substeps": 2,
                                "self_collision": True}
    assert config.to_dict()["scene"] == config.scene
    assert config.to_dict()["clearance"] == config.clearance
    assert load_config(write(tmp_path, JOINT_SPACE)).scene is None


@pytest.mark.parametrize("text, message", [
    (IIWA_SCENE.format(scene="tabel"), r"c.toml: scene: 'tabel' is neither a built-in scene "
     r"\(empty, table\) nor a MuJoCo scene file \(no such file .*tabel\)"),
    ('scene = "table"\n' + JOINT_SPACE, r"c.toml: scene needs a \[robot\]"),
    (JOINT_SPACE + "[clearance]\nmargin = 0.1\n", r"c.toml: \[clearance\] needs the key "
     r"'scene'"),
    (IIWA_SCENE.format(scene="table") + "[clearance]\nweight = -1\n",
     r"c.toml: \[clearance\] weight must be a number >= 0, got -1"),
    (IIWA_SCENE.format(scene="table") + "[clearance]\nsubsteps = 0.5\n",
     r"c.toml: \[clearance\] substeps must be an integer >= 1, got 0.5"),
    (IIWA_SCENE.format(scene="table") + "[clearance]\nradius = 0.1\n",
     r"c.toml: \[clearance\] unknown key 'radius' \(known keys: margin, weight, substeps, "
     r"self_collision\)"),
    (IIWA_SCENE.format(scene="table").replace("scene = 'table'", "scene = 1"),
     r"c.toml: scene must be a built-in scene name or a MuJoCo scene file, got 1"),
])
def test_scene_mistakes_name_the_key(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, text))
