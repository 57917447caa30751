"""The command line: every subcommand runs."""

import subprocess
import sys

from torch_rwpo.cli import main


def test_demo_writes_figures_and_table(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--iterations", "20", "--samples", "96"]) == 0
    out = capsys.readouterr().out
    assert "optimised: mean distance mm" in out and "grasp" in out
    assert "within the joint limits: True" in out
    # the optimised distances (last column, mm) are all below 10 mm
    rows = [line.split() for line in out.splitlines() if line.startswith(("start", "grasp",
                                                                          "place"))]
    assert len(rows) == 3 and all(float(r[-1]) < 10.0 for r in rows), rows
    for name in ("relevances.png", "end_effector_paths.png", "learning_curves.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    # the saved result checks in MuJoCo: reaches the via points, touches nothing
    assert main(["check", str(tmp_path / "result.pt"), "--samples", "1"]) == 0
    out = capsys.readouterr().out
    assert "executed in MuJoCo" in out and "mean" in out and "True" in out


def test_check_rejects_a_result_without_iiwa_config(tmp_path, capsys):
    from torch_rwpo import RWPO
    from torch_rwpo.results import save_result
    from torch_rwpo.scenarios import cartesian_scenario

    scenario = cartesian_scenario(3)
    opt = RWPO(scenario.promp(), scenario.objectives(), samples=20, n_steps=30,
               relevance_samples=100)
    save_result(opt.run(1), tmp_path / "r.pt")
    assert main(["check", str(tmp_path / "r.pt")]) == 1
    assert "holds no iiwa result" in capsys.readouterr().err
    assert main(["check", str(tmp_path / "missing.pt")]) == 1
    assert "result file not found" in capsys.readouterr().err


def test_user_error_is_one_line_without_traceback(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--iterations", "0"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("torch-rwpo: error: iterations must be >= 1")
    assert "Traceback" not in err


def test_module_entry_point_help():
    proc = subprocess.run([sys.executable, "-m", "torch_rwpo", "--help"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and "demo" in proc.stdout
