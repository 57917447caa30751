"""Executing trajectories in MuJoCo: tracking, contacts, instability, bad input, the example."""

import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from torch_rwpo.kinematics import IIWA14_HOME, Kinematics
from torch_rwpo.sim import (
    DIVERGENCE_FACTOR,
    Thresholds,
    execute,
    format_reports,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
HOME = np.array(IIWA14_HOME)


def test_slow_smooth_trajectory_is_tracked_and_passes(iiwa_kin64, blend):
    target = HOME + np.array([0.6, 0.3, -0.4, 0.4, 0.5, -0.4, 0.8])
    traj = blend(HOME, target)
    ends = iiwa_kin64.position(torch.from_numpy(traj[[0, -1]]))
    report = execute(torch.from_numpy(traj), duration=4.0, scene="table", via_points=ends)
    assert report.passed, report.failures
    assert report.stable and not report.contacts and not report.limit_violations
    assert report.joint_max < 2e-3 and report.ee_rms < 5e-4
    assert (report.via_distances < 2e-3).all()
    assert report.time[-1] == pytest.approx(4.0) and report.joint_path.shape == (2001, 7)
    # MuJoCo's end effector follows its joints as Kinematics says, and the reference's
    # end-effector path is Kinematics on the reference
    np.testing.assert_allclose(report.ee_path, iiwa_kin64.position(
        torch.from_numpy(report.joint_path)).numpy(), atol=1e-6)
    np.testing.assert_allclose(report.ee_reference, iiwa_kin64.position(
        torch.from_numpy(report.reference)).numpy(), atol=1e-12)
    # a stricter criterion fails the same execution, and says why
    strict = execute(traj, duration=4.0, thresholds=Thresholds(ee_rms=1e-6))
    assert not strict.passed and "tracking rms" in strict.failures[0]


def test_batch_equals_loop_and_threads_agree(blend):
    trajs = np.stack([blend(HOME, HOME + d) for d in (0.3, -0.3, 0.5)])
    batch = execute(trajs, duration=1.0, threads=2)
    single = execute(trajs, duration=1.0, threads=1)
    assert len(batch) == 3
    for i, traj in enumerate(trajs):
        alone = execute(traj, duration=1.0)
        np.testing.assert_array_equal(batch[i].joint_path, alone.joint_path)
        np.testing.assert_array_equal(single[i].ee_path, batch[i].ee_path)


def test_trajectory_through_the_table_reports_the_contact(blend):
    down = HOME + np.radians([0, 85, 0, -30, 0, 40, 0])  # the flange ends below the table top
    report = execute(blend(HOME, down), duration=3.0, scene="table")
    assert not report.passed and report.stable
    assert ("iiwa_link_7", "table_top") in {(c.link, c.geom) for c in report.contacts}
    c = report.contacts[0]
    assert 0.5 < c.start <= c.end <= 3.0 and c.depth > 0
    assert any(f.startswith("contacts: ") and "table_top" in f for f in report.failures)
    assert "table_top" in format_reports(report)
    # allowed contacts do not fail it
    allowed = execute(blend(HOME, down), duration=3.0,
                      thresholds=Thresholds(allow_contacts=True, ee_rms=1.0))
    assert allowed.passed and allowed.contacts == report.contacts
    # the empty scene has nothing to touch
    assert not execute(blend(HOME, down), duration=3.0, scene="empty").contacts


def test_trajectory_into_a_u_shape_reports_its_geoms(blend):
    kin = Kinematics.iiwa14(dtype=torch.float64)
    # the right U-shape stands at (0.85, -0.35); reach through its bar and the S hanging there
    q_bar = kin.inverse(torch.tensor([0.85, -0.35, 0.30], dtype=torch.float64)).q.numpy()
    report = execute(blend(HOME, q_bar), duration=3.0)
    geoms = {c.geom for c in report.contacts}
    assert geoms and all(g.startswith(("u_right", "s_right")) for g in geoms), geoms
    assert not report.passed


def test_bad_input_raises_errors_that_name_the_argument(tmp_path, blend):
    ok = blend(HOME, HOME + 0.1, n=10)
    with pytest.raises(ValueError, match="trajectories"):
        execute(ok[:, :6], duration=1.0)
    with pytest.raises(ValueError, match="trajectories"):
        execute(ok[:1], duration=1.0)
    with pytest.raises(ValueError, match="trajectories"):
        execute(np.zeros((2, 3, 10, 7)), duration=1.0)
    bad = ok.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="trajectories must be finite"):
        execute(bad, duration=1.0)
    for duration in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="duration"):
            execute(ok, duration=duration)
    with pytest.raises(FileNotFoundError, match="scene 'kitchen'.*built-in scenes: empty, "
                                                "table"):
        execute(ok, duration=1.0, scene="kitchen")
    with pytest.raises(FileNotFoundError, match="scene"):
        execute(ok, duration=1.0, scene=tmp_path / "missing.xml")
    with pytest.raises(ValueError, match="via_points"):
        execute(ok, duration=1.0, via_points=np.zeros((2, 7)))
    with pytest.raises(ValueError, match="threads"):
        execute(ok, duration=1.0, threads=0)
    with pytest.raises(ValueError, match="ee_rms"):
        Thresholds(ee_rms=-1.0)


def test_a_reference_beyond_a_joint_limit_is_an_executed_violation(blend):
    # joint 7 driven 0.1 rad past its 175 deg limit: MuJoCo's limit constraint stops it,
    # the servo presses it in by a few mrad (measured 5.3), and the report says both
    upper = np.deg2rad(175.0)
    target = HOME.copy()
    target[6] = upper + 0.1
    report = execute(blend(HOME, target), duration=3.0, scene="empty")
    assert report.stable and not report.passed
    violations = {v.kind: v for v in report.limit_violations}
    assert set(violations) == {"position", "reference"}
    assert all(v.joint == "iiwa_joint_7" for v in violations.values())
    executed = float(report.joint_path[:, 6].max()) - upper
    assert violations["position"].excess == pytest.approx(executed, abs=1e-6)
    assert 0 < executed < 0.01  # a few mrad (docs/guarantees.md): held at the limit
    assert violations["reference"].excess == pytest.approx(0.1, abs=1e-6)
    assert "limit violations: iiwa_joint_7 position, iiwa_joint_7 reference" in report.failures
    assert "position 7; reference 7" in format_reports(report)


def test_absurd_reference_jumps_are_reported_as_unstable():
    jumps = np.random.default_rng(0).uniform(-300.0, 300.0, size=(20, 7))
    report = execute(jumps, duration=0.5, scene="empty")
    assert not report.stable and not report.passed
    assert f"more than {DIVERGENCE_FACTOR:g}x its velocity limit" in report.instability
    assert report.failures[0].startswith("unstable: ")
    assert {v.kind for v in report.limit_violations} >= {"reference", "velocity"}
    assert "False" in format_reports(report).splitlines()[2]


def test_diverging_simulation_is_reported_with_mujoco_warnings(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT
    # a world whose gravity no torque-limited arm can hold: MuJoCo diverges at once
    scene = tmp_path / "heavy.xml"
    scene.write_text('<mujoco><option gravity="0 0 -1e200"/><worldbody/></mujoco>')
    hold = np.tile(HOME, (10, 1))
    reports = execute(np.stack([hold, hold]), duration=1.0, scene=scene)
    for report in reports:
        assert not report.stable and not report.passed
        assert "diverging" in report.instability and "BADQACC" in report.instability
    assert execute(hold, duration=1.0, scene="empty").stable


def test_missing_mujoco_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r"pip install 'torch-rwpo\[sim\]'"):
        execute(np.zeros((10, 7)), duration=1.0)


@pytest.mark.outcome
def test_iiwa_example_optimised_trajectory_executes_cleanly(tmp_path):
    # the real pipeline (IK conditioning + RWPO) at the example's quick size
    spec = importlib.util.spec_from_file_location("iiwa_mujoco_check",
                                                  EXAMPLES / "iiwa_mujoco_check.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    reports = example.main(iterations=30, samples=96, n_executed_samples=1, gif_frames=5,
                           out=tmp_path)
    mean = reports[0]
    assert mean.via_names == ("start", "grasp", "place")
    assert (mean.via_distances < 0.015).all(), mean.via_distances
    assert mean.ee_rms < 0.005 and not mean.contacts and mean.stable and mean.passed
    assert (tmp_path / "grasp.png").stat().st_size > 10_000
    assert (tmp_path / "execution.gif").stat().st_size > 10_000


def test_plan_and_execution_disagreements_are_explained():
    """A via point met by the commanded path but missed by the executed one (a lag along
    the path): the explanation gives both distances, the lag and the commanded speed."""
    from torch_rwpo.objectives import ViaPoint
    from torch_rwpo.sim.execute import _explanations, _via_distances

    time = np.linspace(0.0, 2.0, 201)
    ee_ref = np.stack([0.5 * time, np.zeros_like(time), np.zeros_like(time)], -1)  # 0.5 m/s
    ee = ee_ref + np.array([0.0, 0.004, 0.0])  # 4 mm beside the command all along
    vias = [ViaPoint(torch.tensor([0.5, 0.0, 0.0], dtype=torch.float64), name="b"),
            ViaPoint(torch.tensor([0.25, 0.0, 0.0], dtype=torch.float64), phase=0.25,
                     name="a")]
    executed, planned = _via_distances(vias, ee), _via_distances(vias, ee_ref)
    np.testing.assert_allclose(planned, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(executed, [0.004, 0.004], rtol=1e-9)
    lines = _explanations(vias, executed, planned, ee, ee_ref,
                          np.linalg.norm(ee - ee_ref, axis=-1), time)
    assert lines == tuple(f"{n}: 4.0 mm from the executed path, 0.0 mm from the planned one: "
                          f"the end effector lagged 4.0 mm behind the command there, which "
                          f"moved at 0.50 m/s; a longer --duration (slower motion) tracks it "
                          f"closer" for n in ("b", "a"))
    # within the agreement: nothing to explain
    assert _explanations(vias, planned + 5e-4, planned, ee, ee_ref, 0 * time, time) == ()


def test_the_feedforward_is_the_reference_inverse_dynamics(iiwa_kin64):
    """At rest (qd = 0) the feed-forward beyond gravity is M(q) qdd: MuJoCo's mass matrix
    (mj_fullM), an independent path from the mj_inverse that computes it."""
    import mujoco

    from torch_rwpo.sim.execute import _feedforward
    from torch_rwpo.sim.model import PREFIX, load_model

    sim = load_model("empty", iiwa_kin64)
    g = np.random.default_rng(0)
    q = HOME + 0.3 * g.standard_normal((1, 3, 7))
    # velocities whose finite differences are the accelerations wanted, zero at sample 1
    qdd = g.standard_normal((1, 3, 7))
    qd = np.stack([-qdd[0, 1] * sim.timestep, 0 * qdd[0, 1], qdd[0, 1] * sim.timestep])[None]
    tau = _feedforward(sim, q, qd)
    data = mujoco.MjData(sim.model)
    data.qpos[:] = sim.qpos(q[0, 1])
    mujoco.mj_forward(sim.model, data)
    inertia = np.zeros((sim.model.nv, sim.model.nv))
    mujoco.mj_fullM(sim.model, data, inertia)
    dof = sim.model.jnt_dofadr[[sim.model.joint(PREFIX + n).id for n in sim.joint_names]]
    np.testing.assert_allclose(tau[0, 1], inertia[np.ix_(dof, dof)] @ qdd[0, 1], rtol=1e-9,
                               atol=1e-9)


@pytest.mark.outcome
def test_plan_and_execution_agree_within_a_millimetre_on_the_gen3_route(tmp_path):
    """Issue 24's gen3 config, optimised, then executed at the check's 5 s: every via
    point's executed distance within 1 mm of its planned one (4.0 vs 0.2 mm before the
    feed-forward), and nothing to explain."""
    from torch_rwpo.app.config import load_config
    from torch_rwpo.app.runner import run_config
    from torch_rwpo.objectives import ViaPoint

    sys.path.insert(0, str(Path(__file__).parent))
    from test_app_runner import GEN3_ROUTE

    path = tmp_path / "gen3.toml"
    robot = Path(__file__).parent / "data" / "robots" / "gen3_like.xml"
    path.write_text(GEN3_ROUTE.format(robot=robot))
    outcome = run_config(dataclasses.replace(load_config(path), out=tmp_path / "out"))
    r = outcome.result
    via = [ViaPoint(t, phase=z, name=n) for t, z, n in
           zip(r.targets, r.phases, r.objective_names, strict=True)]
    report = execute(r.promp.mean_trajectory(r.n_steps), duration=5.0, scene="empty",
                     robot=outcome.kinematics, via_points=via)
    assert np.abs(report.via_distances - report.via_planned).max() < 1e-3, (
        report.via_distances, report.via_planned)
    assert report.explanations == () and report.passed, report.failures


def test_a_joint_trajectory_executes_as_its_positions_whatever_its_joint_order(blend):
    """An exported JointTrajectory runs over its own duration, its joints matched by name:
    the same execution as its positions in the robot's order."""
    from torch_rwpo.export import JointTrajectory, even_times

    traj = blend(HOME, HOME + 0.3, n=26)  # (26, 7) over 1 s
    names = [f"iiwa_joint_{i}" for i in range(1, 8)]
    order = [6, 2, 0, 5, 1, 4, 3]
    timed = JointTrajectory(torch.from_numpy(traj[:, order]), joint_names=[names[i] for i in order],
                            time_ns=even_times(1.0, n_intervals=25))
    (done,), plain = execute(timed, scene="empty"), execute(traj, duration=1.0, scene="empty")
    np.testing.assert_array_equal(done.joint_path, plain.joint_path)
    np.testing.assert_array_equal(done.reference, plain.reference)
    assert done.duration == 1.0
    with pytest.raises(ValueError, match="duration: the trajectory lasts 1 s"):
        execute(timed, duration=2.0, scene="empty")
    other = JointTrajectory(torch.from_numpy(traj), joint_names=[*names[:6], "gripper"],
                            time_ns=even_times(1.0, n_intervals=25))
    with pytest.raises(ValueError, match="trajectories: the trajectory's joints.*lacks "
                       "iiwa_joint_7"):
        execute(other, scene="empty")
    uneven = JointTrajectory(torch.from_numpy(traj[:3]), joint_names=names,
                             time_ns=[0, 100_000_000, 300_000_000])
    with pytest.raises(ValueError, match="time stamps must lie evenly"):
        execute(uneven, scene="empty")
    with pytest.raises(TypeError, match="duration is required"):
        execute(traj, scene="empty")


def test_contacts_with_obstacles_the_planner_did_not_model_are_named(blend):
    from torch_rwpo.collision.scene import Obstacle, Scene

    down = HOME + np.radians([0, 85, 0, -30, 0, 40, 0])  # the flange ends below the table top
    full = Scene.from_mjcf("table")
    report = execute(blend(HOME, down), duration=3.0, planned_obstacles=full)
    assert report.contacts and report.unplanned_contacts == ()
    assert "unplanned" not in format_reports(report)
    # a planner's scene without the table top: the check names it
    partial = Scene([o for o in full.obstacles if o.name != "table_top"]
                    + [Obstacle("extra", "sphere", (5.0, 0, 0), size=(0.1,))])
    report = execute(blend(HOME, down), duration=3.0, planned_obstacles=partial)
    assert {c.geom for c in report.unplanned_contacts} == {"table_top"}
    assert any("not in the planner's scene: table_top" in f for f in report.failures)
    assert "table_top (unplanned)" in format_reports(report)
    assert report.planned_obstacles == partial.names
    with pytest.raises(TypeError, match="planned_obstacles must be a Scene"):
        execute(blend(HOME, down), duration=3.0, planned_obstacles=3)
