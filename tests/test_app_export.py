"""``torch-rwpo export`` and export_result: the result's mean and samples as a timed file, the
same trajectories ``torch-rwpo check`` executes, and ``check --trajectory`` executing a file."""

import json
import math
from pathlib import Path

import pytest
import torch
from optional_deps import require

from torch_rwpo.app.cli import main
from torch_rwpo.app.export import export_result, result_trajectory
from torch_rwpo.export import read_trajectory
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.runs.results import load_result

JOINTS = [f"iiwa_joint_{i}" for i in range(1, 8)]


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """A short iiwa demo run's result file (its distances do not matter here)."""
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out), "--iterations", "2", "--samples", "16"]) == 0
    return out / "result.pt"


def test_export_writes_what_check_executes(result, tmp_path, capsys):
    capsys.readouterr()
    assert main(["export", str(result), "--samples", "1", "--duration", "1",
                 "--out", str(tmp_path / "t.csv")]) == 0
    out = capsys.readouterr().out
    assert "the mean and 1 sample (seed 0)" in out and "100 time stamps over 1 s (99 Hz)" in out
    assert f"torch-rwpo check {result} --trajectory {tmp_path / 't.csv'}" in out
    timed = read_trajectory(tmp_path / "t.csv")
    assert timed.joint_names == tuple(JOINTS) and timed.duration == 1.0
    # the result's own mean and samples (the draws of promp.sample with the seed)
    loaded = load_result(result)
    promp, n_steps = loaded.result.promp, loaded.result.n_steps
    expected = torch.cat([promp.mean_trajectory(n_steps)[None],
                          promp.sample(1, n_steps, generator=torch.Generator().manual_seed(0))])
    assert torch.allclose(timed.positions, expected.double(), rtol=0, atol=1e-6)
    again = result_trajectory(loaded.result, Kinematics.iiwa14(), duration=1.0, samples=1)
    assert torch.equal(timed.positions, again.positions.double())  # bit for bit
    # check executes the file, and the same trajectories from the result: the same reports
    assert main(["check", str(result), "--trajectory", str(tmp_path / "t.csv"),
                 "--report", str(tmp_path / "file.json")]) in (0, 3)
    assert "trajectory 0" in capsys.readouterr().out
    main(["check", str(result), "--samples", "1", "--duration", "1",
          "--report", str(tmp_path / "sampled.json")])
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("file.json", "sampled.json"))
    assert a["source"]["trajectory"] == str(tmp_path / "t.csv") and b["source"]["trajectory"] \
        is None
    for x, y in zip(a["trajectories"], b["trajectories"], strict=True):
        x.pop("name"), y.pop("name")
        # the analytic peaks need the ProMP's weights, which a file does not carry
        for entry in y["limits"]:
            entry["velocity"]["planned_analytic_peak"] = None
            entry["velocity"]["planned_analytic_ratio"] = None
            for order in ("acceleration", "jerk"):
                entry[order]["planned_peak"] = entry[order]["planned_ratio"] = None
        assert x == y
    assert a["timing"] == b["timing"] and a["timing"]["samples"] == 100
    # --rate: the check runs the rate's time stamps, as export writes them
    main(["check", str(result), "--samples", "0", "--duration", "1", "--rate", "20",
          "--report", str(tmp_path / "rate.json")])
    timing = json.loads((tmp_path / "rate.json").read_text())["timing"]
    assert (timing["samples"], timing["rate"], timing["duration"]) == (21, 20.0, 1.0)


def test_export_formats_rates_and_default_name(result, tmp_path):
    require("mcap_ros2", "ros2")
    written, traj = export_result(result, format="mcap", rate=20.0, duration=1.5)
    assert written == result.with_name("trajectory.mcap") and len(traj.time_ns) == 31
    back = read_trajectory(written)
    assert torch.equal(back.positions, traj.positions.double())
    assert back.joint_names == tuple(JOINTS) and back.n_trajectories == 1
    for fmt in ("json", "yaml"):
        path, _ = export_result(result, tmp_path / f"x.{fmt}", duration=1.5, rate=20.0)
        assert torch.equal(read_trajectory(path).positions, traj.positions.double())
    written.unlink()


def test_mistakes_are_one_line_naming_the_option(result, tmp_path, capsys):
    assert main(["export", str(result), "--rate", "7", "--duration", "1.05"]) == 1
    assert "rate: duration * rate must be a whole number" in capsys.readouterr().err
    assert main(["export", str(result), "--out", str(tmp_path / "x.txt")]) == 1
    assert "cannot tell the format of" in capsys.readouterr().err
    assert main(["export", str(result), "--samples", "-1"]) == 1
    assert "samples must be >= 0" in capsys.readouterr().err
    export_result(result, tmp_path / "t.json", duration=1.0)
    assert main(["check", str(result), "--trajectory", str(tmp_path / "t.json"),
                 "--samples", "2"]) == 1
    assert "--samples: the trajectories and their timing come from --trajectory" in \
        capsys.readouterr().err
    joint_space = tmp_path / "joint.pt"
    from torch_rwpo.runs.results import save_result

    save_result(load_result(result).result, joint_space, config={"robot": None})
    assert main(["export", str(joint_space)]) == 1
    assert "is a joint-space result" in capsys.readouterr().err


def _fine_speeds(promp, w, duration, n=20001):
    """``(S, D)`` peak speeds by central differences of positions on a fine grid (the plain
    basis, independent of the derivative code)."""
    from torch_rwpo.basis import gaussian_basis, phase, weights_to_trajectory

    q = weights_to_trajectory(w, gaussian_basis(phase(n, dtype=w.dtype), promp.n_basis,
                                                width=promp.width))
    return ((q[:, 2:] - q[:, :-2]) * (n - 1) / (2 * duration)).abs().amax(-2)


def test_duration_auto_is_the_shortest_within_the_velocity_limits(result, tmp_path, capsys):
    capsys.readouterr()
    assert main(["export", str(result), "--duration", "auto", "--rate", "1000",
                 "--samples", "3", "--out", str(tmp_path / "t.json")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("duration auto: ") and "rounded up to whole steps at 1000 Hz" in out
    binding = out.split("binding joint ")[1].split()[0]
    assert binding in JOINTS
    timed = read_trajectory(tmp_path / "t.json")
    loaded = load_result(result)
    promp = loaded.result.promp
    # the mean and the samples of seed 0, as exported (drawn in the ProMP's dtype)
    w = torch.cat([promp.mean[None], promp.sample_weights(
        3, generator=torch.Generator().manual_seed(0))]).double()
    assert timed.n_trajectories == 4 and round(timed.duration * 1000) == timed.duration * 1000
    limits = Kinematics.iiwa14().velocity_limits.double()
    speeds = _fine_speeds(promp, w, timed.duration)
    assert bool((speeds <= limits * (1 + 1e-6)).all())
    assert bool((timed.velocities.abs().amax(-2) <= limits * (1 + 1e-9)).all())
    # 1% shorter, the binding joint of some trajectory is beyond its limit
    shorter = _fine_speeds(promp, w, 0.99 * timed.duration) / limits
    assert float(shorter.max()) > 1.0
    assert JOINTS[int(shorter.amax(0).argmax())] == binding
    # the Python function chooses the same duration; check runs it too
    written, again = export_result(result, tmp_path / "t.csv", duration="auto", rate=1000.0,
                                   samples=3)
    assert again.duration == timed.duration
    assert main(["check", str(result), "--duration", "auto", "--rate", "50", "--samples", "0",
                 "--report", str(tmp_path / "auto.json")]) in (0, 3)
    out = capsys.readouterr().out
    assert "duration auto: " in out and "limits for the mean is" in out
    mean_only = math.ceil(50 * float(_fine_speeds(promp, w[:1], 1.0).div(limits).max())) / 50
    timing = json.loads((tmp_path / "auto.json").read_text())["timing"]
    assert timing["duration"] == pytest.approx(mean_only, abs=1e-9)
    auto = timing["auto"]  # how it was chosen
    assert auto["joint"] in JOINTS and auto["shortest"] <= timing["duration"] < \
        auto["shortest"] + 1 / 50 and 0.9 < auto["ratio"] <= 1.0


def test_duration_auto_needs_velocity_limits(result, tmp_path, capsys):
    from torch_rwpo.runs.results import save_result

    loaded = load_result(result)
    gen3 = Path(__file__).parent / "data" / "robots" / "gen3_like.xml"  # MJCF: no speeds
    config = dict(loaded.config, robot=str(gen3), robot_source={
        "format": "mjcf", "path": str(gen3.resolve()), "end_link": "pinch", "root_link": None})
    save_result(loaded.result, tmp_path / "gen3.pt", config=config)
    capsys.readouterr()
    assert main(["export", str(tmp_path / "gen3.pt"), "--duration", "auto"]) == 1
    err = capsys.readouterr().err
    assert "gives no velocity limit for any of its joints (joint_1, joint_2" in err
    assert "gen3_like.xml" in err and "give the duration in seconds" in err
    assert not (tmp_path / "trajectory.csv").exists()
    # a size that cannot fit is refused before anything is sampled, naming the option
    assert main(["check", str(result), "--duration", "auto", "--samples", "1000000000"]) == 1
    assert capsys.readouterr().err.startswith("torch-rwpo: error: --samples = 1000000000: ")
    with pytest.raises(SystemExit):  # a usage error: argparse exits with 2
        main(["export", str(result), "--duration", "soon"])
    assert "expected seconds or 'auto', got 'soon'" in capsys.readouterr().err


def _fine_derivatives(promp, w, duration, n=20001):
    """``(S, 3, D)`` peak |velocity|, |acceleration|, |jerk| by finite differences of the
    positions on a fine grid (the plain basis, independent of the derivative code)."""
    from torch_rwpo.basis import gaussian_basis, phase, weights_to_trajectory

    q = weights_to_trajectory(w, gaussian_basis(phase(n, dtype=w.dtype), promp.n_basis,
                                                width=promp.width))
    dt = duration / (n - 1)
    v = (q[:, 2:] - q[:, :-2]) / (2 * dt)
    a = (q[:, 2:] - 2 * q[:, 1:-1] + q[:, :-2]) / dt**2
    j = (q[:, 4:] - 2 * q[:, 3:-1] + 2 * q[:, 1:-3] - q[:, :-4]) / (2 * dt**3)
    return torch.stack([x.abs().amax(-2) for x in (v, a, j)], dim=-2)


def test_check_reports_planned_analytic_peaks_against_given_limits(result, tmp_path, capsys):
    loaded = load_result(result)
    promp = loaded.result.promp
    w = torch.cat([promp.mean[None], promp.sample_weights(
        1, generator=torch.Generator().manual_seed(0))]).double()
    ref = _fine_derivatives(promp, w, 2.0)  # (2, 3, 7)
    # the mean's own accelerations pass by 1%; a jerk limit 1% below its joint 1 peak
    acceleration = ",".join(f"{1.01 * float(a):.12g}" for a in ref[0, 1])
    jerk = 0.99 * float(ref[0, 2, 0])
    capsys.readouterr()
    assert main(["check", str(result), "--samples", "1", "--duration", "2", "--rate", "50",
                 "--acceleration-limit", acceleration, "--jerk-limit", f"{jerk!r}",
                 "--report", str(tmp_path / "c.json")]) == 3
    out = capsys.readouterr().out
    assert "  mean: iiwa_joint_1: planned jerk peak" in out
    data = json.loads((tmp_path / "c.json").read_text())
    mean, sample = data["trajectories"]
    assert not mean["passed"] and not data["passed"]
    assert not any("acceleration" in f for f in mean["failures"])
    beyond = {f.split(":")[0] for f in mean["failures"] if "jerk" in f}
    assert beyond == {JOINTS[j] for j in range(7) if float(ref[0, 2, j]) > jerk}
    for entry, peaks in zip((mean, sample), ref, strict=True):
        for j, limits in enumerate(entry["limits"]):
            v, a, k = limits["velocity"], limits["acceleration"], limits["jerk"]
            assert v["planned_analytic_peak"] == pytest.approx(float(peaks[0, j]), rel=1e-4)
            assert a["planned_peak"] == pytest.approx(float(peaks[1, j]), rel=1e-4)
            assert k["planned_peak"] == pytest.approx(float(peaks[2, j]), rel=1e-3)
            assert k["limit"] == pytest.approx(jerk) and k["planned_ratio"] == pytest.approx(
                k["planned_peak"] / jerk)
            assert a["executed_peak"] > 0 and a["executed_ratio"] == pytest.approx(
                a["executed_peak"] / a["limit"])
            assert v["planned_analytic_ratio"] == pytest.approx(
                v["planned_analytic_peak"] / v["limit"])
    assert not any(line.startswith(("acceleration limits", "jerk limits"))
                   for line in data["not_checked"])
    # an exported file has no ProMP weights: its planned accelerations are not known
    export_result(result, tmp_path / "t.json", duration=2.0, rate=50.0)
    assert main(["check", str(result), "--trajectory", str(tmp_path / "t.json"),
                 "--jerk-limit", "1e-3", "--report", str(tmp_path / "f.json")]) in (0, 3)
    assert "note: acceleration and jerk limits are not checked for trajectories read" in \
        capsys.readouterr().out
    data = json.loads((tmp_path / "f.json").read_text())
    assert data["trajectories"][0]["limits"][0]["jerk"]["planned_peak"] is None
    assert any(line.startswith("planned acceleration and jerk peaks: not known")
               for line in data["not_checked"])
    for bad, message in (("1,2", "must be one value or 7 (one per joint: iiwa_joint_1"),
                         ("fast", "must be a number or a comma list"), ("-1", "must be > 0")):
        assert main(["check", str(result), "--acceleration-limit", bad]) == 1
        assert f"--acceleration-limit {message}" in capsys.readouterr().err
