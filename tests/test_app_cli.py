"""The command line: every subcommand runs."""

import subprocess
import sys

import pytest
import torch

from torch_rwpo.app.cli import main


def test_demo_writes_figures_and_table(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--iterations", "30", "--samples", "96"]) == 0
    out = capsys.readouterr().out
    assert "optimised (mm)" in out and "grasp" in out and "reached" in out
    assert "within the joint limits: True" in out
    # the optimised distances (third column, mm) are all below 10 mm, and marked reached
    rows = [line.split() for line in out.splitlines() if line.startswith(("start", "grasp",
                                                                          "place"))]
    assert len(rows) == 3 and all(float(r[2]) < 10.0 and r[-1] == "yes" for r in rows), rows
    # what ran: one thread (the default) and eagerly (the demo's config)
    assert "in the demonstrations'" not in out and "(1 thread, eager)" in out
    for name in ("relevances.png", "trajectories.png", "learning_curves.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    # the saved result checks in MuJoCo: reaches the via points, touches nothing
    pictures = tmp_path / "pictures"
    assert main(["check", str(tmp_path / "result.pt"), "--samples", "1",
                 "--render", str(pictures)]) == 0
    out = capsys.readouterr().out
    assert "executed in MuJoCo" in out and "mean" in out and "True" in out
    from torch_rwpo.sim import Thresholds

    assert f"passed: {Thresholds().describe()}" in out
    assert sorted(p.name for p in pictures.iterdir()) == ["mean.gif", "mean.png",
                                                          "sample_1.png"]
    assert all(p.stat().st_size > 5_000 for p in pictures.iterdir())


def test_check_rejects_a_result_without_iiwa_config(tmp_path, capsys):
    from torch_rwpo import RWPO
    from torch_rwpo.relevance import PCCRelevance
    from torch_rwpo.results import save_result
    from torch_rwpo.tasks.scenarios import cartesian_scenario

    scenario = cartesian_scenario(3)
    opt = RWPO(scenario.promp(), scenario.objectives(), samples=20, n_steps=30,
               relevance=PCCRelevance(samples=100))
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


def test_run_a_joint_space_config_with_demos_from_a_file(tmp_path, capsys):
    import numpy as np

    from torch_rwpo.results import load_result
    from torch_rwpo.tasks.scenarios import cartesian_scenario

    scenario = cartesian_scenario(3)
    np.savez(tmp_path / "demos.npz", *[d.numpy() for d in scenario.demos])
    via = "".join(f"[[via_points]]\ntarget = {v.tolist()}\n" for v in scenario.via_points)
    (tmp_path / "task.toml").write_text(
        f'[demos]\npath = "demos.npz"\n{via}[rwpo]\niterations = 15\nn_steps = 50\n'
        f'relevance_samples = 1000\n[penalties]\nlength = 0.1\n')
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "task.toml"), "--out", str(out), "--seed", "1"]) == 0
    text = capsys.readouterr().out
    assert ("task: RWPO, via points in the demonstrations' 3-D space, 15 iterations x 120 "
            "samples") in text
    assert "joint" not in text.splitlines()[0]  # a Cartesian run says nothing of joints
    assert "distances, in the demonstrations' units:" in text
    rows = [line.split() for line in text.splitlines()
            if line.startswith("via point ") and "fitted" not in line]
    # fitted -> optimised mean distances (last two columns): every via point got closer
    assert len(rows) == 3 and all(float(r[4]) < float(r[3]) for r in rows), rows
    for name in ("relevances.png", "trajectories.png", "learning_curves.png"):
        assert (out / name).stat().st_size > 10_000
    loaded = load_result(out / "result.pt")
    assert loaded.result.iterations == 15 and loaded.config["seed"] == 1
    assert loaded.config["rwpo"]["n_steps"] == 50 and loaded.config["robot"] is None
    assert loaded.result.promp.n_dofs == 3
    # a joint-space result has no robot to execute
    assert main(["check", str(out / "result.pt")]) == 1
    assert "holds no iiwa result" in capsys.readouterr().err


def test_run_checkpoints_and_resumes(tmp_path, capsys):
    from torch_rwpo.checkpoint import load_checkpoint
    from torch_rwpo.results import load_result

    config = tmp_path / "c.toml"
    config.write_text('[demos]\nscenario = "cartesian"\n[[via_points]]\n'
                      'target = [0.0, 0.0, 1.0]\n[[via_points]]\ntarget = [1.0, -0.2, 1.1]\n'
                      '[rwpo]\niterations = 6\nsamples = 30\nn_steps = 30\n'
                      'relevance_samples = 200\n')
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert main(["run", str(config), "--out", str(whole)]) == 0
    assert main(["run", str(config), "--out", str(part), "--iterations", "4",
                 "--checkpoint-every", "2"]) == 0
    assert load_checkpoint(part / "checkpoint.pt").iteration == 4
    assert main(["run", str(config), "--out", str(part), "--resume"]) == 0
    capsys.readouterr()
    a, b = load_result(whole / "result.pt").result, load_result(part / "result.pt").result
    assert b.iterations == 6 and torch.equal(a.promp.mean, b.promp.mean)
    assert main(["run", str(config), "--out", str(tmp_path / "none"), "--resume"]) == 1
    assert "checkpoint not found" in capsys.readouterr().err


def test_run_reports_config_mistakes_in_one_line(tmp_path, capsys):
    (tmp_path / "bad.toml").write_text('[demos]\nscenario = "cartesian"\n[[via_points]]\n'
                                       'target = [1.0, 2.0]\n')
    assert main(["run", str(tmp_path / "bad.toml")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "via point targets have 2 numbers but the demonstrations" in err
    assert main(["run", str(tmp_path / "absent.toml")]) == 1
    assert "config file not found" in capsys.readouterr().err
    (tmp_path / "typo.toml").write_text('[demos]\nscenario = "cartesian"\n[[via_points]]\n'
                                        'target = [1.0, 2.0, 1.0]\n[rwpo]\nsample = 3\n')
    assert main(["run", str(tmp_path / "typo.toml")]) == 1
    assert "[rwpo] unknown key 'sample'" in capsys.readouterr().err


@pytest.mark.parametrize("command", [[], ["demo"], ["run"], ["check"]])
def test_help_of_every_subcommand(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--help"])
    assert exit_.value.code == 0
    assert "usage: torch-rwpo" in capsys.readouterr().out


def test_bad_usage_exits_2(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["frobnicate"])
    assert exit_.value.code == 2


def _options(parser) -> set[str]:
    return {o for a in parser._actions for o in a.option_strings if o.startswith("--")}


def test_the_docs_list_every_option_of_every_command():
    from pathlib import Path

    from torch_rwpo.app.cli import build_parser

    page = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text()
    usage = page.split("```text")[1].split("```")[0]
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for name, sub in commands.items():
        line = next(ln for ln in usage.split("torch-rwpo ")[1:] if ln.startswith(name))
        for option in _options(sub) - {"--help"}:
            shown = option.replace("--no-", "--") if option.startswith("--no-") else option
            assert shown in line, (name, option)
    for option in ("--checkpoint-every", "--resume", "--compile", "--threads", "--render"):
        assert f"`{option}" in page, option


def test_check_help_describes_passing_and_shows_the_defaults(capsys):
    from torch_rwpo.sim import Thresholds

    with pytest.raises(SystemExit):
        main(["check", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "A trajectory passes when" in out and "Exit code 0" in out
    t = Thresholds()
    assert f"within {1e3 * t.via_distance:g} mm" in out and f"most {1e3 * t.ee_rms:g} mm" in out
    for default in ("(default: 5.0)", "(default: 4)", "(default: 0)"):
        assert default in out


def test_threads_and_compile_options_reach_the_run(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text('threads = 2\n[demos]\nscenario = "cartesian"\n[[via_points]]\n'
                      'target = [0.0, 0.0, 1.0]\n[rwpo]\niterations = 2\nsamples = 20\n'
                      'n_steps = 20\nrelevance_samples = 100\ncompile = false\n')
    before = torch.get_num_threads()
    assert main(["run", str(config), "--out", str(tmp_path / "a")]) == 0
    assert "(2 threads, eager)" in capsys.readouterr().out
    assert torch.get_num_threads() == before  # restored
    assert main(["run", str(config), "--out", str(tmp_path / "b"), "--threads", "1"]) == 0
    assert "(1 thread, eager)" in capsys.readouterr().out
    assert main(["run", str(config), "--out", str(tmp_path / "c"), "--threads", "0"]) == 1
    assert "threads must be an integer >= 1, got 0" in capsys.readouterr().err
    from torch_rwpo.app.cli import _with_options, build_parser
    from torch_rwpo.app.config import load_config

    args = build_parser().parse_args(["run", str(config), "--compile", "--threads", "3"])
    options = _with_options(load_config(config), args)
    assert options.rwpo["compile"] is True and options.threads == 3
    args = build_parser().parse_args(["run", str(config), "--no-compile"])
    assert _with_options(load_config(config), args).rwpo["compile"] is False
