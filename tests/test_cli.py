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


def test_user_error_is_one_line_without_traceback(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--iterations", "0"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("torch-rwpo: error: iterations must be >= 1")
    assert "Traceback" not in err


def test_module_entry_point_help():
    proc = subprocess.run([sys.executable, "-m", "torch_rwpo", "--help"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and "demo" in proc.stdout
