"""Running a configuration: the built-in scenarios and the robot they need."""

import dataclasses
from pathlib import Path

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
    outcome = run_config(dataclasses.replace(load_config(path), out=tmp_path / "out"))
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
        run_config(dataclasses.replace(load_config(path), out=tmp_path / "out"))


GEN3_ROUTE = """
name = "gen3"
seed = 0
[demos]
scenario = "workspace"
[robot]
mjcf = "{robot}"
end_link = "pinch"
[[via_points]]
name = "a"
target = [0.35, -0.20, 1.00]
phase = 0.0
[[via_points]]
name = "b"
target = [0.10, -0.45, 0.85]
[[via_points]]
name = "c"
target = [-0.30, -0.25, 1.00]
phase = 1.0
"""


@pytest.mark.outcome
def test_a_via_point_without_a_phase_between_phased_ones_is_reached(tmp_path):
    """Issue 24's gen3 config: b without a phase, whose closest point on the demonstrations
    is next to a's (phase 0). Before the route it stopped 387.5 / 238.5 mm from a and b,
    and worse with more iterations; now all three are reached, at the config's defaults."""
    path = tmp_path / "gen3.toml"
    path.write_text(GEN3_ROUTE.format(robot=Path(__file__).parent / "data" / "robots"
                                      / "gen3_like.xml"))
    config = dataclasses.replace(load_config(path), out=tmp_path / "out")
    report = run_config(config).result.report
    assert bool(report.reached.all()), report.distance
    assert float(report.distance.max()) < 0.25 * float(report.tolerance.min())


def test_a_run_from_a_robomimic_file(tmp_path):
    """[demos] format = "robomimic": the demos' end-effector positions fitted and optimised
    through a via point, as from a file of arrays."""
    from optional_deps import require

    require("h5py", "hdf5")
    from test_data_robomimic import write_robomimic

    write_robomimic(tmp_path / "lift.hdf5", lengths=(30, 25, 41, 33))
    (tmp_path / "r.toml").write_text(
        '[demos]\npath = "lift.hdf5"\nformat = "robomimic"\nkey = "robot0_eef_pos"\n'
        '[[via_points]]\ntarget = [0.0, 0.0, 0.0]\nphase = 0.5\n'
        '[rwpo]\niterations = 2\nsamples = 8\nn_steps = 20\nrelevance = "uniform"\n')
    outcome = run_config(dataclasses.replace(load_config(tmp_path / "r.toml"),
                                             out=tmp_path / "out"))
    assert [d.shape for d in outcome.demos] == [(30, 3), (25, 3), (41, 3), (33, 3)]
    assert outcome.result.promp.n_dofs == 3


#: A scene whose box stands around the iiwa's links 1 and 2 in every configuration
#: (joint 1 turns about the z axis through it, joint 2's axis lies in it), and a ball far
#: away.
PILLAR_SCENE = """<mujoco model="pillar">
  <worldbody>
    <geom name="pillar" type="box" pos="0 0 0.36" size="0.2 0.2 0.05"/>
    <geom name="ball" type="sphere" pos="2 2 2" size="0.05"/>
  </worldbody>
</mujoco>
"""

#: The iiwa at its table task through one via point (a config's tables, no scene).
IIWA_TASK = """
[demos]
scenario = "iiwa_table"
[robot]
urdf = "iiwa14"
[[via_points]]
target = [0.65, 0.0, 0.15]
phase = 0.5
"""

IIWA_SCENE = 'scene = "pillar.xml"\n' + IIWA_TASK + """[rwpo]
iterations = 1
samples = 4
n_steps = 8
relevance = "uniform"
condition = "none"
[clearance]
weight = {weight}
"""


def test_the_scene_adds_its_clearance_to_every_update_and_reports_it(tmp_path):
    """The run's costs are its distances plus the clearance of the pillar its links stand
    in (and nothing with weight 0); the report names the pillar as what collides."""
    (tmp_path / "pillar.xml").write_text(PILLAR_SCENE)
    runs = {}
    for weight in (0, 1):
        path = tmp_path / f"w{weight}.toml"
        path.write_text(IIWA_SCENE.format(weight=weight))
        runs[weight] = run_config(dataclasses.replace(load_config(path),
                                                      out=tmp_path / f"out{weight}"))
    for weight, outcome in runs.items():
        h = outcome.result.history
        extra = h.cost_mean - h.distance_mean
        # >= 2 links inside the 50 mm half-height box, 8 steps: > 2 * 8 * 0.07^2 m^2
        assert (extra == 0).all() if weight == 0 else (extra > 0.07).all(), (weight, extra)
        report = outcome.clearance
        hits = {(a, b) for a, b, _, _ in report.colliding}
        assert {("iiwa_link_1", "pillar"), ("iiwa_link_2", "pillar")} <= hits, hits
        assert "ball" not in {b for _, b in hits} and not report.collision_free
        assert "iiwa_link_7" in report.links and "colliding: iiwa_link_1-pillar" in (
            report.format())
