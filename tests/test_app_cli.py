"""The command line: every subcommand runs."""

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from torch_rwpo.app.cli import main


@pytest.mark.outcome
def test_demo_writes_figures_and_table(tmp_path, capsys):
    # the demo as it ships (100 iterations x 256 samples), whose distances the README's
    # figure caption gives: 1.3 / 0.3 / 1.1 mm (measured 1.27 / 0.28 / 1.14 here and
    # 1.25 / 0.31 / 1.15 under ATEN_CPU_CAPABILITY=default)
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "optimised (mm)" in out and "grasp" in out and "reached" in out
    assert "100 iterations x 256 samples" in out and "within the joint limits: True" in out
    # the optimised distances (third column, mm), each marked reached
    rows = {line.split()[0]: line.split() for line in out.splitlines()
            if line.startswith(("start", "grasp", "place"))}
    assert all(r[-1] == "yes" for r in rows.values()) and len(rows) == 3, rows
    optimised = {name: float(r[2]) for name, r in rows.items()}
    bounds = {"start": 1.6, "grasp": 0.45, "place": 1.5}  # the caption's + 25-50%
    assert all(optimised[n] < bounds[n] for n in bounds), optimised
    # what ran: one thread (the default) and eagerly (the demo's config)
    assert "in the demonstrations'" not in out and "(1 thread, eager)" in out
    for name in ("relevances.png", "trajectories.png", "learning_curves.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    # the last lines list every file written into the folder, one line each
    listed = out.split(f"written to {tmp_path}/:\n")[1].splitlines()
    assert sorted(line.split()[0] for line in listed) == sorted(
        p.name for p in tmp_path.iterdir()) == sorted(
        ["trajectories.png", "relevances.png", "learning_curves.png", "result.pt",
         "checkpoint.pt", "checkpoint.pt.history"])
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
    listed = out.split(f"written to {pictures}/:\n")[1].splitlines()
    assert sorted(line.split()[0] for line in listed) == ["mean.gif", "mean.png",
                                                          "sample_1.png"]
    assert all(p.stat().st_size > 5_000 for p in pictures.iterdir())


def test_check_says_why_a_result_cannot_be_checked(tmp_path, capsys):
    from torch_rwpo import RWPO
    from torch_rwpo.relevance import PCCRelevance
    from torch_rwpo.runs.results import save_result
    from torch_rwpo.tasks.scenarios import cartesian_scenario

    scenario = cartesian_scenario(3)
    opt = RWPO(scenario.promp(), scenario.objectives(), samples=20, n_steps=30,
               relevance=PCCRelevance(samples=100))
    result = opt.run(1)
    save_result(result, tmp_path / "r.pt")
    assert main(["check", str(tmp_path / "r.pt")]) == 1
    assert "was saved without a run configuration, so it names no robot to execute it on" \
        in capsys.readouterr().err
    assert main(["check", str(tmp_path / "missing.pt")]) == 1
    assert "result file not found" in capsys.readouterr().err
    # a robot file that moved away since the run
    source = {"format": "urdf", "path": str(tmp_path / "gone.urdf"), "end_link": "tool",
              "root_link": None}
    save_result(result, tmp_path / "gone.pt", config={"robot": str(tmp_path / "gone.urdf"),
                                                      "robot_source": source,
                                                      "via_points": [[0.0, 0.0, 1.0]]})
    assert main(["check", str(tmp_path / "gone.pt")]) == 1
    assert "its robot's URDF file" in capsys.readouterr().err


def test_user_error_is_one_line_without_traceback(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--iterations", "0"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("torch-rwpo: error: iterations must be >= 1")
    assert "Traceback" not in err
    # a seed torch cannot take gave "RuntimeError: Overflow when unpacking long"
    assert main(["demo", "--out", str(tmp_path), "--seed", str(2**70)]) == 1
    assert "--seed must be an integer in [0, 2**64)" in capsys.readouterr().err


def test_module_entry_point_help():
    proc = subprocess.run([sys.executable, "-m", "torch_rwpo", "--help"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and "demo" in proc.stdout


def test_run_a_joint_space_config_with_demos_from_a_file(tmp_path, capsys):
    import numpy as np

    from torch_rwpo.runs.results import load_result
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
    assert "is a joint-space result (its run had no [robot])" in capsys.readouterr().err


def test_run_checkpoints_and_resumes(tmp_path, capsys):
    from torch_rwpo.runs.checkpoint import load_checkpoint
    from torch_rwpo.runs.results import load_result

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


def test_the_table_marks_an_unreached_via_point(tmp_path, capsys):
    # a via point 4 m beyond the demonstrations: 4 iterations cannot get there; its row says
    # "NO: <why>" where a reached one says "yes" (test_demo_writes_figures_and_table), and
    # the line below the table names it
    config = tmp_path / "far.toml"
    config.write_text('[demos]\nscenario = "cartesian"\n[[via_points]]\n'
                      'target = [0.0, 0.0, 1.0]\n[[via_points]]\ntarget = [3.0, 3.0, 4.0]\n'
                      '[rwpo]\niterations = 4\nsamples = 30\nn_steps = 30\n'
                      'relevance_samples = 200\n')
    assert main(["run", str(config), "--out", str(tmp_path / "out")]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("via point "))
    assert lines[header].split()[-1] == "reached"
    column = lines[header].index("reached")
    far = lines[header + 3]  # after the header, its rule and the first via point
    assert far.startswith("via point 2 ") and float(far.split()[4]) > 1.0, far
    assert far[column:].startswith("NO: "), far
    assert any("'via point 2' ended" in line for line in lines[header + 4:]), lines


def test_run_reports_config_mistakes_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the default output folder, out/<name>, is relative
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


@pytest.mark.parametrize("command", [[], ["demo"], ["run"], ["check"], ["export"]])
def test_help_of_every_subcommand(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--help"])
    assert exit_.value.code == 0
    assert "usage: torch-rwpo" in capsys.readouterr().out


def test_bad_usage_exits_2(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["frobnicate"])
    assert exit_.value.code == 2


@pytest.mark.outcome
def test_demo_on_an_mjcf_robot_and_its_check(tmp_path, capsys):
    """``demo --robot``: the workspace task on the Gen3-like MJCF arm, its result file names
    the robot, and ``check`` executes it on that robot, saying what it cannot do."""
    from torch_rwpo.runs.results import load_result

    robot = Path(__file__).parent / "data" / "robots" / "gen3_like.xml"
    assert main(["demo", "--robot", str(robot), "--end-link", "pinch", "--out", str(tmp_path),
                 "--iterations", "40", "--samples", "128"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines()
            if line.startswith(("start", "middle", "end ")) and "fitted" not in line]
    assert [r[0] for r in rows] == ["start", "middle", "end"], out  # named, not numbered
    assert all(r[-1] == "yes" for r in rows), out
    assert "check it in MuJoCo: torch-rwpo check" in out
    config = load_result(tmp_path / "result.pt").config
    assert config["robot_source"] == {"format": "mjcf", "path": str(robot.resolve()),
                                      "end_link": "pinch", "root_link": None}
    assert config["demos"] == "workspace" and len(config["via_points"]) == 3
    assert config["n_basis"] is None  # 7 x 3 by the thesis' rule, not the iiwa demo's 21
    assert main(["check", str(tmp_path / "result.pt"), "--samples", "1"]) == 0
    out = capsys.readouterr().out
    assert "executed in MuJoCo by gen3_like.xml (7 joints, end link pinch) on the empty scene" \
        in out
    assert "the table scene is laid out for the iiwa's task" in out
    assert "note: no velocity limits in the description (not enforced): joint_1" in out
    assert "note: links drawn as capsules (no usable mesh or geometry): base_link" in out


def test_demo_robot_options_are_checked(tmp_path, capsys):
    robot = Path(__file__).parent / "data" / "robots" / "ur5e_like.urdf"
    assert main(["demo", "--robot", str(robot), "--out", str(tmp_path)]) == 1
    assert "needs --end-link (the link, or MJCF body or site" in capsys.readouterr().err
    assert main(["demo", "--end-link", "tool0", "--out", str(tmp_path)]) == 1
    assert "--end-link and --root-link need --robot" in capsys.readouterr().err
    assert main(["demo", "--robot", str(robot), "--end-link", "flange0",
                 "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "ur5e_like.urdf: end_link 'flange0' is not a link of the URDF" in err
    assert err.count("\n") == 1


def test_check_reports_a_file_that_is_not_a_result_in_one_line(tmp_path, capsys):
    # a text file, a zip that is not a torch file, and a torch file of another kind each
    # gave torch's own multi-line text
    (tmp_path / "notes.txt").write_text("not a result\n")
    import zipfile

    with zipfile.ZipFile(tmp_path / "archive.zip", "w") as z:
        z.writestr("a.txt", "hello")
    torch.save({"weights": torch.zeros(3)}, tmp_path / "model.pt")
    for name, what in (("notes.txt", "torch.load cannot read it"),
                       ("archive.zip", "torch.load cannot read it"),
                       ("model.pt", "format None, expected 'torch_rwpo.result/3'")):
        assert main(["check", str(tmp_path / name)]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, err
        assert f"{tmp_path / name} is not a torch_rwpo result file" in err and what in err


CONFIG = ('[demos]\nscenario = "cartesian"\n[[via_points]]\ntarget = [0.0, 0.0, 1.0]\n'
          '[[via_points]]\ntarget = [1.0, -0.2, 1.1]\n[rwpo]\niterations = 6\nsamples = 30\n'
          'n_steps = 30\nrelevance_samples = 200\n')


def test_resume_after_editing_a_target_or_the_seed_is_refused(tmp_path, capsys):
    # the settings check compared names, sizes and dtype: this resumed the old run and
    # wrote its ProMP with the new config, exit code 0
    from torch_rwpo.runs.results import load_result

    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out), "--iterations", "4"]) == 0
    written = (out / "result.pt").read_bytes()
    config.write_text(CONFIG.replace("[1.0, -0.2, 1.1]", "[1.0, -0.3, 1.1]"))
    capsys.readouterr()
    assert main(["run", str(config), "--out", str(out), "--resume"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "was written by another run: objectives[1] ('via point 2').target: [1.0, " in err
    assert (out / "result.pt").read_bytes() == written  # the old result is untouched
    config.write_text(CONFIG)
    assert main(["run", str(config), "--out", str(out), "--resume", "--seed", "1"]) == 1
    assert "seed: 0 in the checkpoint, 1 here" in capsys.readouterr().err
    assert load_result(out / "result.pt").result.iterations == 4


def test_resume_with_fewer_iterations_is_refused_and_more_continue(tmp_path, capsys):
    from torch_rwpo.runs.results import load_result

    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    part, whole = tmp_path / "part", tmp_path / "whole"
    assert main(["run", str(config), "--out", str(part)]) == 0  # 6 iterations
    capsys.readouterr()
    assert main(["run", str(config), "--out", str(part), "--resume", "--iterations", "4"]) == 1
    assert "holds 6 iterations, more than the 4 asked for" in capsys.readouterr().err
    assert main(["run", str(config), "--out", str(part), "--resume", "--iterations", "9"]) == 0
    assert main(["run", str(config), "--out", str(whole), "--iterations", "9"]) == 0
    a, b = load_result(part / "result.pt"), load_result(whole / "result.pt")
    # the config of a resumed run agrees with its history, and the run with an
    # uninterrupted one
    assert a.result.iterations == a.config["rwpo"]["iterations"] == 9
    assert torch.equal(a.result.promp.mean, b.result.promp.mean)
    assert torch.equal(a.result.history.distance_mean, b.result.history.distance_mean)


def test_an_output_folder_that_cannot_be_written_fails_before_the_run(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text(CONFIG.replace("iterations = 6", "iterations = 100000"))
    (tmp_path / "a_file").write_text("x")
    for out, message in ((tmp_path / "a_file", "is a file, not a folder"),
                         (tmp_path / "a_file" / "sub", "cannot create the output folder")):
        assert main(["run", str(config), "--out", str(out)]) == 1  # at once, not after 1e5
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err and str(out) in err, err


@pytest.mark.parametrize(("signum", "code", "by"), [(2, 130, ""), (15, 143, " by SIGTERM")],
                         ids=["SIGINT", "SIGTERM"])
def test_ctrl_c_saves_the_result_and_says_how_to_resume(tmp_path, signum, code, by):
    """Ctrl-C, and SIGTERM (a scheduler's preemption: issue 25), stop after the iteration,
    save the result and the checkpoint, and say in one line how to continue."""
    import os
    import shlex
    import signal
    import time

    from torch_rwpo.runs.checkpoint import load_checkpoint
    from torch_rwpo.runs.results import load_result

    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    out = tmp_path / "out"
    argv = ["run", str(config), "--out", str(out), "--iterations", "100000",
            "--checkpoint-every", "25"]
    proc = subprocess.Popen([sys.executable, "-m", "torch_rwpo", *argv], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, MPLBACKEND="Agg"))
    deadline = time.monotonic() + 180
    while not (out / "checkpoint.pt").exists() and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    proc.send_signal(signal.Signals(signum))
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    line = stderr.strip().splitlines()[-1]
    done = load_checkpoint(out / "checkpoint.pt").iteration
    assert line.startswith(f"torch-rwpo: interrupted{by} after {done} of 100000 iterations; "
                           f"the result so far is in {out / 'result.pt'}, the checkpoint in "
                           f"{out / 'checkpoint.pt'}"), line
    assert line.endswith("continue with: " + shlex.join(["torch-rwpo", *argv, "--resume"]))
    saved = load_result(out / "result.pt")
    assert 25 <= saved.result.iterations == done < 100000
    # the result so far is an uninterrupted run of as many iterations, and the checkpoint
    # continues it
    again = tmp_path / "again"
    assert main(["run", str(config), "--out", str(again), "--iterations", str(done)]) == 0
    assert torch.equal(load_result(again / "result.pt").result.promp.mean,
                       saved.result.promp.mean)
    assert main(["run", str(config), "--out", str(out), "--iterations", str(done + 3),
                 "--resume"]) == 0
    assert main(["run", str(config), "--out", str(again), "--iterations", str(done + 3),
                 "--overwrite"]) == 0  # a re-run into the same folder, on purpose
    a, b = (load_result(d / "result.pt").result for d in (out, again))
    assert a.iterations == done + 3 and torch.equal(a.promp.mean, b.promp.mean)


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


def test_compile_package_reaches_rwpo_from_the_config_and_the_command_line(
        tmp_path, capsys, monkeypatch):
    import torch_rwpo.app.runner as runner

    received = []

    def spy(*args, compile, **kwargs):  # records the request, runs eagerly (no compiling)
        received.append(compile)
        return runner_rwpo(*args, compile=False, **kwargs)

    runner_rwpo = runner.RWPO
    monkeypatch.setattr(runner, "RWPO", spy)
    text = ('[demos]\nscenario = "cartesian"\n[[via_points]]\ntarget = [0.0, 0.0, 1.0]\n'
            '[rwpo]\niterations = 2\nsamples = 20\nn_steps = 20\nrelevance_samples = 100\n')
    packaged, eager = tmp_path / "p.toml", tmp_path / "e.toml"
    packaged.write_text(text + 'compile = "package"\n')
    eager.write_text(text + "compile = false\n")
    assert main(["run", str(packaged), "--out", str(tmp_path / "a")]) == 0
    assert "(1 thread, AOTInductor packages)" in capsys.readouterr().out
    assert main(["run", str(eager), "--out", str(tmp_path / "b"), "--compile=package"]) == 0
    assert main(["run", str(eager), "--out", str(tmp_path / "c"), "--compile", "package"]) == 0
    capsys.readouterr()
    assert main(["run", str(packaged), "--out", str(tmp_path / "d"), "--no-compile"]) == 0
    assert "(1 thread, eager)" in capsys.readouterr().out
    assert received == ["package", "package", "package", False]


@pytest.mark.parametrize("argv, value", [
    (["--compile"], True), (["--no-compile"], False), (["--compile=package"], "package"),
    (["--compile", "package"], "package"), ([], None)])
def test_compile_flag_values(tmp_path, argv, value):
    from torch_rwpo.app.cli import build_parser

    for command in (["run", "c.toml"], ["demo"]):
        assert build_parser().parse_args(command + argv).compile == value


@pytest.mark.parametrize("argv, message", [
    (["run", "c.toml", "--compile=yes"], "argument --compile: expected nothing (torch.compile)"
     " or 'package' (AOTInductor packages), got 'yes'"),
    (["run", "--compile", "c.toml"], "got 'c.toml' (write --compile after the configuration"),
    (["run", "c.toml", "--no-compile=package"], "argument --no-compile: ignored explicit"),
    (["demo", "--compile", "--no-compile"], "--no-compile: not allowed with argument --compile"),
])
def test_compile_flag_mistakes_name_the_flag(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2 and message in " ".join(capsys.readouterr().err.split())


@pytest.mark.outcome
def test_a_stalled_route_is_run_again_and_the_table_says_so(tmp_path, capsys):
    """bench_quality's "3D far, 5 via" task 10 as a config: v1 and v2 stall at the default
    phase gap (0.125); the run at phase_gap 0 reaches all five, its table is printed and
    saved, and a resume from the first run's checkpoint repeats it."""
    import numpy as np

    from torch_rwpo.runs.results import load_result
    from torch_rwpo.tasks.families import thesis_3d

    task = thesis_3d(10, n_via_points=5, far=True)
    np.savez(tmp_path / "demos.npz", *[d.numpy() for d in task.demos])
    via = "".join(f'[[via_points]]\nname = "v{i + 1}"\ntarget = {o.target.tolist()}\n'
                  for i, o in enumerate(task.objectives))
    (tmp_path / "far.toml").write_text(
        f'seed = 10\n[demos]\npath = "demos.npz"\n[promp]\nn_basis = 15\n{via}'
        f"[rwpo]\niterations = 60\nsamples = 120\nn_steps = 80\n")
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "far.toml"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "'v1', 'v2' stalled in a local optimum at phase_gap 0.125; run again at " \
           "phase_gap 0, which did better" in text
    assert "NO" not in text
    saved = load_result(out / "result.pt").result
    assert bool(saved.report.reached.all())
    assert main(["run", str(tmp_path / "far.toml"), "--out", str(out), "--resume"]) == 0
    assert torch.equal(load_result(out / "result.pt").result.promp.mean, saved.promp.mean)


def test_no_option_help_shows_its_default_twice_or_an_empty_one(capsys):
    # every option of every subcommand: "(default" at most once, and never "(default:
    # None)" (an option whose default is "not given" says what happens in its help)
    import argparse

    from torch_rwpo.app.cli import build_parser

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert set(commands) == {"demo", "run", "check", "fit", "export", "many"}
    for name, sub in [("torch-rwpo", parser), *commands.items()]:
        formatter = sub._get_formatter()
        for action in sub._actions:
            if action.help in (None, argparse.SUPPRESS):
                continue
            text = " ".join(formatter._expand_help(action).split())
            assert text.count("(default") <= 1, (name, action.dest, text)
            assert "(default: None)" not in text, (name, action.dest, text)
    for command in ("demo", "run", "check"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "(default: None)" not in out and "robots) (default" not in out, command
        if command != "check":  # the files a run writes are named in its help
            assert "checkpoint.pt and checkpoint.pt.history" in out, command


def test_run_with_a_scene_reports_its_clearance_and_check_names_unplanned_obstacles(
        tmp_path, capsys):
    """``run --scene FILE``: the clearance table of the mean trajectory; ``check`` executes
    in the run's scene by default, and names the contacts with an obstacle of another scene
    that the run did not plan against."""
    from test_app_runner import IIWA_SCENE, PILLAR_SCENE

    from torch_rwpo.runs.results import load_result

    (tmp_path / "pillar.xml").write_text(PILLAR_SCENE)
    (tmp_path / "more.xml").write_text(PILLAR_SCENE.replace(
        "</worldbody>", '<geom name="collar" type="box" pos="0 0 0.36" size="0.25 0.25 '
        '0.02"/>\n  </worldbody>'))
    config = tmp_path / "c.toml"
    config.write_text(IIWA_SCENE.split("[clearance]")[0].replace('scene = "pillar.xml"\n', ""))
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out), "--scene",
                 str(tmp_path / "pillar.xml")]) == 0
    text = capsys.readouterr().out
    assert ("clearance of the optimised mean trajectory from the pillar.xml scene "
            "(Penalties: margin 20 mm, weight 1):") in text
    table = text.split("weight 1):\n")[1]
    assert table.startswith("link ") and "closest to" in table.splitlines()[0]
    assert "iiwa_link_1-pillar from step 0" in table
    assert "inf: no pair checked for iiwa_link_0 (a link that no joint moves" in table
    saved = load_result(out / "result.pt").config
    assert saved["scene"] == str((tmp_path / "pillar.xml").resolve())
    assert saved["clearance"]["margin"] == 0.02
    # the check: in the run's scene by default (its contacts were planned for)...
    result = str(out / "result.pt")
    assert main(["check", result, "--samples", "0"]) == 3
    text = capsys.readouterr().out
    assert "on the pillar scene," in text and "planned against" not in text
    assert "-pillar" in text and "unplanned" not in text and "not in the planner" not in text
    # ...and in another, whose obstacle the run did not model: named
    assert main(["check", result, "--samples", "0", "--scene",
                 str(tmp_path / "more.xml")]) == 3
    text = capsys.readouterr().out
    assert "on the more scene (planned against the pillar.xml scene)" in text
    assert "collar (unplanned)" in text and "not in the planner's scene: collar" in text
    assert "pillar (unplanned)" not in text


def test_scene_flag_mistakes_are_one_line_naming_the_flag(tmp_path, capsys):
    from test_app_runner import IIWA_SCENE

    config = tmp_path / "c.toml"
    config.write_text(IIWA_SCENE.split("[clearance]")[0].replace('scene = "pillar.xml"\n', ""))
    (tmp_path / "broken.xml").write_text("<mujoco><worldbody><geom type='box'/>")
    joint_space = tmp_path / "j.toml"
    joint_space.write_text('[demos]\nscenario = "cartesian"\n[[via_points]]\n'
                           'target = [0.0, 0.0, 1.0]\n')
    for path, scene, message in [
            (config, "tabel", "--scene: 'tabel' is neither a built-in scene (empty, table) "
             "nor a MuJoCo scene file"),
            (config, str(tmp_path / "broken.xml"), f"--scene: cannot read the scene "
             f"{tmp_path / 'broken.xml'}: XML parse error"),
            (joint_space, "table", "--scene needs a robot ([robot] in")]:
        assert main(["run", str(path), "--out", str(tmp_path / "out"), "--scene",
                     scene]) == 1
        err = capsys.readouterr().err
        assert err.startswith(f"torch-rwpo: error: {message}") and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()  # refused before the run
