"""The check's certificate: limits and peaks, via points planned vs executed, contacts, and
what was not checked, as strict JSON; compared with the reports' own arrays."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from torch_rwpo.export import JointTrajectory, even_times
from torch_rwpo.kinematics import IIWA14_HOME, Kinematics
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.sim import execute, load_model
from torch_rwpo.sim.certificate import CERTIFICATE_FORMAT, certificate, write_certificate

HOME = np.array(IIWA14_HOME)
GEN3 = Path(__file__).parent / "data" / "robots" / "gen3_like.xml"


def test_the_certificate_says_what_the_reports_say(tmp_path, blend, iiwa_kin64):
    # a fast move (joint 4 beyond its velocity limit) and a slow one, through the table
    down = HOME + np.radians([0, 85, 0, -30, 0, 40, 0])
    q = np.stack([blend(HOME, HOME + np.array([0, 0, 0, 1.2, 0, 0, 0]), n=21),
                  blend(HOME, down, n=21)])
    names = [f"iiwa_joint_{i}" for i in range(1, 8)]
    timed = JointTrajectory(torch.from_numpy(q), joint_names=names,
                            time_ns=even_times(1.0, rate=20.0))
    end = iiwa_kin64.position(torch.from_numpy(q[0, -1]))
    vias = [ViaPoint(end, phase=1.0, name="end"), ViaPoint(end + 0.01, name="near")]
    reports = execute(timed, scene="table", via_points=vias)
    sim = load_model("table", None)
    data = certificate(reports, timed, names=["fast", "down"], sim=sim, phases=[1.0, None],
                       sources={"result": "r.pt"})
    path = write_certificate(data, tmp_path / "c.json")
    back = json.loads(path.read_text(), parse_constant=pytest.fail)  # strict: no NaN/Infinity
    assert back == json.loads(json.dumps(data))
    assert back["format"] == CERTIFICATE_FORMAT and back["source"] == {"result": "r.pt"}
    assert back["timing"] == {"duration": 1.0, "samples": 21, "rate": 20.0,
                              "time_ns": [0, 10**9], "simulation_timestep": sim.timestep}
    assert back["robot"]["joints"] == names and back["passed"] is False
    fast, through = back["trajectories"]
    assert through["contacts"] and {c["geom"] for c in through["contacts"]} >= {"table_top"}
    # the peaks are the reports' own: the executed and commanded velocities and positions
    for entry, report in zip(back["trajectories"], reports, strict=True):
        assert entry["passed"] == report.passed and entry["failures"] == list(report.failures)
        for j, limits in enumerate(entry["limits"]):
            v = limits["velocity"]
            assert v["limit"] == float(sim.velocity_limit[j])
            assert v["executed_peak"] == np.abs(report.joint_velocity[:, j]).max()
            assert v["planned_peak"] == np.abs(report.reference_velocity[:, j]).max()
            assert v["executed_ratio"] == pytest.approx(v["executed_peak"] / v["limit"])
            p = limits["position"]
            assert p["executed"] == [report.joint_path[:, j].min(), report.joint_path[:, j].max()]
            half, mid = (p["upper"] - p["lower"]) / 2, (p["upper"] + p["lower"]) / 2
            assert p["planned_ratio"] == pytest.approx(
                np.abs(report.reference[:, j] - mid).max() / half)
        for via, plan, done in zip(entry["via_points"], report.via_planned,
                                   report.via_distances, strict=True):
            assert (via["planned"], via["executed"]) == (plan, done)
            assert via["agree"] == (abs(done - plan) <= 1e-3)
    # the fast move's joint 4: the planned peak of a cosine blend of 1.2 rad over 1 s is
    # 0.6 pi rad/s (closed form), beyond the iiwa 14 URDF's 1.309 rad/s for that joint
    v4 = fast["limits"][3]["velocity"]
    assert v4["planned_peak"] == pytest.approx(0.6 * math.pi, rel=0.02)
    assert v4["limit"] == pytest.approx(1.308997, abs=1e-6) and v4["planned_ratio"] > 1
    assert "iiwa_joint_4" in {v["joint"] for v in fast["limit_violations"]}
    assert [v["name"] for v in fast["via_points"]] == ["end", "near"]
    assert fast["via_points"][0]["phase"] == 1.0 and fast["via_points"][1]["phase"] is None
    assert any("jerk" in line for line in back["not_checked"])


def test_limits_the_description_lacks_are_null_and_not_checked(tmp_path):
    kin = Kinematics.from_file(GEN3, "pinch")
    q = torch.zeros(11, kin.n_joints, dtype=torch.float64) + kin.home.double()
    timed = JointTrajectory(q, joint_names=kin.joint_names, time_ns=even_times(0.5, rate=20))
    reports = execute(timed, scene="empty", robot=kin)
    sim = load_model("empty", kin)
    data = certificate(reports, timed, names=["hold"], sim=sim)
    json.loads(write_certificate(data, tmp_path / "c.json").read_text(),
               parse_constant=pytest.fail)
    velocity = data["trajectories"][0]["limits"][0]["velocity"]
    assert velocity["limit"] is None and velocity["planned_ratio"] is None
    assert any(line.startswith("no velocity limits in the description")
               for line in data["not_checked"]), data["not_checked"]
    assert data["passed"] is True and data["trajectories"][0]["via_points"] == []
    with pytest.raises(ValueError, match="one entry per trajectory"):
        certificate(reports, timed, names=["a", "b"], sim=sim)
    with pytest.raises(ValueError, match=r"planned_peaks must have shape \(S, 3, n\)"):
        certificate(reports, timed, names=["hold"], sim=sim, planned_peaks=np.zeros((1, 7)))
    # a hold: every planned peak 0, within any limit given; the executed ones are reported
    data = certificate(reports, timed, names=["hold"], sim=sim,
                       planned_peaks=np.zeros((1, 3, 7)), acceleration_limit=1.0)
    acceleration = data["trajectories"][0]["limits"][0]["acceleration"]
    assert acceleration["limit"] == 1.0 and acceleration["planned_ratio"] == 0.0
    assert data["passed"] is True and data["trajectories"][0]["limits"][0]["jerk"][
        "limit"] is None
    assert any(line.startswith("jerk limits: not enforced") for line in data["not_checked"])
