"""The ``torch-rwpo`` command line.

``torch-rwpo demo`` runs the built-in iiwa task end to end on defaults - synthetic 7-DoF
demonstrations, 3D via points, IK conditioning + RWPO
(:data:`~torch_rwpo.app.runner.DEMO_CONFIG`) - prints a table and writes its figures and a
result file (:mod:`torch_rwpo.runs.results`) into an output folder; ``torch-rwpo demo --robot
FILE --end-link LINK`` runs the same recipe on any robot, with demonstrations and via
points inside its workspace (:func:`~torch_rwpo.tasks.workspace.workspace_scenario`);
``torch-rwpo run CONFIG.toml`` does the same for a user scenario
(:mod:`torch_rwpo.app.config`); ``torch-rwpo check RESULT`` executes a saved result of a
robot in MuJoCo (or, with ``--trajectory FILE``, an exported file), prints the report and
with ``--report PATH`` writes it as JSON (:mod:`torch_rwpo.sim.certificate`);
``torch-rwpo export RESULT`` writes its mean and samples as a timed joint trajectory
(:mod:`torch_rwpo.app.export`): CSV, JSON, ROS 2 YAML or MCAP.
``torch-rwpo many TASKS`` solves a task set (:mod:`torch_rwpo.app.many.command`).
Exit codes: 0 success, 1 a user error (one line, no traceback; also a checkpoint, result
or figure that cannot be written: the line says where the last good checkpoint is), 2 bad
usage, 3 a checked trajectory failed, 130 Ctrl-C and 143 SIGTERM (the result so far and a
checkpoint are saved, and one line says how to continue with ``--resume``).

``run`` refuses to start afresh where ``OUT/checkpoint.pt`` exists: ``--resume`` continues
that run, ``--overwrite`` replaces it. ``demo`` replaces what a previous demo left in its
folder (a re-run is the point of a demo) unless ``--resume`` is given.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import warnings
from pathlib import Path

from torch_rwpo._version import __version__

# torch, matplotlib, pytorch-kinematics and MuJoCo are imported by the commands that need
# them, not here: `torch-rwpo --help` answers without loading them (docs/performance.md)

def _figures(outcome, n_steps: int, via_points, out: Path, *, unit: str,
             scale: float) -> list:
    """Write the run's figures into ``out``: trajectories, relevances and learning curves;
    returns ``(path, description)`` of each."""
    from torch_rwpo.runs.files import atomic_write

    figures = run_figures(outcome, n_steps, via_points, unit=unit, scale=scale)
    for name, (fig, _) in figures.items():  # atomically, never through a link planted there
        atomic_write(out / name, lambda f, fig=fig: fig.savefig(f, format="png"), fsync=False)
    return [(out / name, what) for name, (_, what) in figures.items()]


def run_figures(outcome, n_steps: int, via_points, *, unit: str, scale: float) -> dict:
    """The figures of a run (:class:`~torch_rwpo.app.runner.RunOutcome`) by file name, each
    with what it shows: ``{"trajectories.png": (Figure, description), ...}``; ``unit``
    and ``scale``: the distances' display unit and factor (``"mm"``, 1000 with a robot)."""
    import torch

    from torch_rwpo.plotting import (
        plot_learning_curves,
        plot_mean_std,
        plot_relevances,
        plot_robot_paths,
        plot_trajectories_3d,
    )

    result, kin = outcome.result, outcome.kinematics
    samples = result.promp.sample(8, n_steps, generator=torch.Generator().manual_seed(0))
    names = result.objective_names
    if kin is not None:
        paths = plot_robot_paths(kin, samples, demos=outcome.demos, via_points=via_points,
                                 title="Optimised end-effector paths", unit="m",
                                 via_names=names)
        dof_names = kin.joint_names
    elif samples.shape[-1] == 3:
        paths = plot_trajectories_3d(samples, demos=outcome.demos, via_points=via_points,
                                     title="Optimised trajectories", via_names=names)
        dof_names = ["x", "y", "z"]
    else:
        paths = plot_mean_std(result.promp, n_steps, demos=outcome.demos,
                              via_points=via_points, phases=result.phases,
                              via_names=names, title="Optimised ProMP (joint space)")
        dof_names = None
    figures = {"trajectories.png": (paths, "the optimised trajectories, the demonstrations "
                                    "and the via points"),
               "relevances.png": (plot_relevances(result.relevances,
                                                  n_dofs=result.promp.n_dofs,
                                                  names=names, dof_names=dof_names,
                                                  phases=result.phases),
                                  "each via point's relevance of every weight"),
               "learning_curves.png": (plot_learning_curves(result, unit=unit, scale=scale),
                                       "distance to each via point per iteration")}
    return figures


def _reached_cell(report, i: int) -> str:
    """The table's verdict on objective ``i`` of an unbatched run."""
    if bool(report.reached[i]):
        return "yes"
    return f"NO: {report.state(i)}"


def _resume_command(command: str | None, config) -> str:
    """The command line that continues this run: ``command`` with ``--resume`` (and
    without ``--overwrite``)."""
    words = shlex.split(command) if command else [
        "torch-rwpo", "run", str(config.source), "--out", str(config.out)]
    words = [w for w in words if w != "--overwrite"]
    return shlex.join(words if "--resume" in words else [*words, "--resume"])


def _save_partial(result, config) -> str:
    """Write the result so far to ``OUT/result.pt``; the words that say where it is, or why
    it could not be written."""
    from torch_rwpo.runs.results import save_result

    try:
        path = save_result(result, config.out / "result.pt", config=config.to_dict())
    except (OSError, ValueError) as err:  # a full disk, a read-only folder
        return f"the result so far could not be written ({_reason(err)})"
    return f"the result so far is in {path}"


def _reason(err: Exception) -> str:
    return (err.strerror if isinstance(err, OSError) and err.strerror else None) or str(err)


def run(config, *, checkpoint_every: int | None = None, resume: bool = False,
        overwrite: bool = False, command: str | None = None) -> int:
    """Run a configuration: print a table, write figures and ``result.pt`` to its folder.

    On Ctrl-C or SIGTERM, the result so far goes to ``result.pt`` (the checkpoint is
    written by RWPO) and one line on stderr says how to continue (``command`` with
    ``--resume``); the exit code is 130 (SIGINT) or 143 (SIGTERM), as for any program that
    the signal stopped. Where a checkpoint, the result or a figure cannot be written (a
    full disk, a file-size limit, a read-only folder), one line says so and where the last
    good checkpoint is, and the exit code is 1.
    """
    import torch

    from torch_rwpo.app.runner import run_config
    from torch_rwpo.diagnostics import REPORT_SAMPLES, UnreachedWarning, unreached_message
    from torch_rwpo.runs.checkpoint import CheckpointWriteError
    from torch_rwpo.runs.interrupt import RunInterrupted, exit_code
    from torch_rwpo.runs.results import save_result
    from torch_rwpo.tables import format_table

    again = _resume_command(command, config)
    with warnings.catch_warnings():  # the table below says it, with the same suggestions
        warnings.simplefilter("ignore", UnreachedWarning)
        try:
            outcome = run_config(config, progress=True, checkpoint_every=checkpoint_every,
                                 resume=resume, overwrite=overwrite)
        except RunInterrupted as stop:
            by = "" if stop.signal.name == "SIGINT" else f" by {stop.signal.name}"
            print(f"torch-rwpo: interrupted{by} after {stop.result.iterations} of "
                  f"{stop.iterations} iterations; {_save_partial(stop.result, config)}, the "
                  f"checkpoint in {stop.checkpoint}; continue with: {again}", file=sys.stderr)
            return exit_code(stop.signal)
        except CheckpointWriteError as err:
            last = ("no checkpoint was written" if err.checkpoint is None else
                    f"the last good checkpoint is {err.checkpoint} ({err.saved} iterations): "
                    f"make room and continue with: {again}")
            print(f"torch-rwpo: error: cannot write the checkpoint {err.path} after "
                  f"{err.result.iterations} of {err.iterations} iterations ({err.strerror}); "
                  f"{last}; {_save_partial(err.result, config)}", file=sys.stderr)
            return 1
    result, kin = outcome.result, outcome.kinematics
    config = outcome.config or config  # with the workspace scenario's via points
    n_steps = config.rwpo["n_steps"]
    method = "IK conditioning + RWPO" if config.condition == "ik" else "RWPO"
    space = ("end-effector via points" if kin is not None
             else f"via points in the demonstrations' {outcome.demos[0].shape[-1]}-D space")
    threads = "thread" if outcome.threads == 1 else "threads"
    line = (f"{config.name}: {method}, {space}, {result.iterations} iterations x "
            f"{config.rwpo['samples']} samples in {result.seconds:.2f} s "
            f"({outcome.threads} {threads}, {_COMPILED[config.rwpo['compile']]})")
    if kin is not None:
        mean = result.promp.mean_trajectory(n_steps)
        lower, upper = kin.joint_limits
        line += (f"; mean trajectory within the joint limits: "
                 f"{bool(((mean >= lower) & (mean <= upper)).all())}")
    print(line)
    unit, scale = (" (mm)", 1e3) if kin is not None else ("", 1.0)
    if outcome.first is not None:
        stalled = [n for n, st in zip(result.objective_names,
                                      outcome.first.report.stalled.reshape(
                                          len(result.objective_names), -1).any(1).tolist(),
                                      strict=True) if st]
        first_gap, gap = outcome.phase_gaps
        print(f"{', '.join(repr(n) for n in stalled)} stalled in a local optimum at "
              f"phase_gap {first_gap:.3g}; run again at phase_gap {gap:.3g}, which did "
              f"better: the table is that run's")
    report = result.report
    rows = [[v.name, float(b) * scale, float(a) * scale, float(t) * scale,
             _reached_cell(report, i)] for i, (v, b, a, t) in
            enumerate(zip(config.via_points, outcome.before, outcome.after, report.tolerance,
                          strict=True))]
    print(format_table(["via point", f"fitted ProMP{unit}", f"optimised{unit}",
                        f"tolerance{unit}", "reached"], rows))
    units = "" if kin is not None else ", in the demonstrations' units"
    print(f"distances{units}: the mean over {REPORT_SAMPLES:,} trajectories sampled from each "
          f"ProMP; tolerance: {config.rwpo['reach_tolerance']:.0%} of the task's scale (the "
          f"extent of the initial mean path)")
    message = unreached_message(report, result.objective_names, result.units)
    if message is not None:
        print(message)
    if outcome.clearance is not None:
        own = " and the robot's own links" if config.clearance["self_collision"] else ""
        print(f"clearance of the optimised mean trajectory from the {_scene_name(config.scene)} "
              f"scene{own} (Penalties: margin "
              f"{1e3 * config.clearance['margin']:g} mm, weight "
              f"{config.clearance['weight']:g}):")
        print(outcome.clearance.format())
        unchecked = [n for n, c in zip(outcome.clearance.links, outcome.clearance.clearance,
                                       strict=True) if c == float("inf")]
        if unchecked:
            print(f"inf: no pair checked for {', '.join(unchecked)} (a link that no joint "
                  f"moves is never checked against the scene; self pairs are "
                  f"{'on' if config.clearance['self_collision'] else 'off'})")
    via_points = torch.tensor([v.target for v in config.via_points])
    try:
        figures = _figures(outcome, n_steps, via_points, config.out,
                           unit="mm" if kin else "", scale=scale)
        path = save_result(result, config.out / "result.pt", config=config.to_dict())
    except (OSError, ValueError) as err:  # a full disk, a read-only folder
        print(f"torch-rwpo: error: cannot write the figures and the result to {config.out} "
              f"({_reason(err)}); the finished run is in the checkpoint "
              f"{config.out / 'checkpoint.pt'}: make room and write them with: {again}",
              file=sys.stderr)
        return 1
    hint = f"; check it in MuJoCo: torch-rwpo check {path}" if config.has_robot else ""
    checkpoint = config.out / "checkpoint.pt"
    written = [*figures, (path, "the optimised ProMP, its history and report" + hint),
               (checkpoint, "the optimiser's state at the end, to continue with --resume"),
               (checkpoint.with_name(checkpoint.name + ".history"),
                "the checkpoint's per-iteration history")]
    _print_written(config.out, [(p, what) for p, what in written if p.exists()])
    return 0


def _scene_name(scene: str) -> str:
    """A scene as the output names it: a built-in scene's name, a file's name."""
    return Path(scene).name if Path(scene).suffix else scene


def _print_written(folder: Path, files) -> None:
    """The last lines of a command: every file it wrote into ``folder``, one line each
    with what it holds; ``files``: ``(path, description)`` pairs."""
    print(f"written to {folder}/:")
    width = max(len(p.name) for p, _ in files)
    for p, what in files:
        print(f"  {p.name.ljust(width)}  {what}")


def _with_options(config, args):
    """``config`` with the command line's --out, --seed, --iterations, --samples,
    --compile, --threads and --scene."""
    if args.seed is not None and not 0 <= args.seed < 2**64:
        raise ValueError(f"--seed must be an integer in [0, 2**64), got {args.seed}")
    rwpo = dict(config.rwpo)
    for key in ("iterations", "samples", "compile"):
        if getattr(args, key) is not None:
            rwpo[key] = getattr(args, key)
    if args.scene is not None:
        config = _with_scene(config, args.scene)
    return dataclasses.replace(config, rwpo=rwpo,
                               out=config.out if args.out is None else args.out,
                               seed=config.seed if args.seed is None else args.seed,
                               threads=config.threads if args.threads is None
                               else args.threads)


def _with_scene(config, scene: str):
    """``config`` with the scene of ``--scene`` (resolved against the current directory,
    read once here so that a file MuJoCo cannot read is refused before the run), the
    config's ``[clearance]`` or its defaults."""
    from torch_rwpo.app.scene import CLEARANCE_DEFAULTS, load_scene, resolve_scene

    if not config.has_robot:
        raise ValueError(f"--scene needs a robot ([robot] in {config.source}, or --robot): "
                         f"the clearance is that of the robot's collision geometry")
    scene = resolve_scene(scene, Path.cwd(), what="--scene")
    load_scene(scene, what="--scene")
    return dataclasses.replace(config, scene=scene,
                               clearance=config.clearance or dict(CLEARANCE_DEFAULTS))


def _with_robot(config, args):
    """The demo ``config`` on the robot of --robot/--end-link/--root-link: the workspace
    scenario's demonstrations and via points, ``n_basis`` by the thesis' rule."""
    if args.robot is None:
        if args.end_link is not None or args.root_link is not None:
            raise ValueError("--end-link and --root-link need --robot (a URDF or MJCF file)")
        return config
    from torch_rwpo.kinematics import description_format

    if args.end_link is None:
        raise ValueError(f"--robot {args.robot} needs --end-link (the link, or MJCF body or "
                         f"site, whose position the via points give)")
    path = str(Path(args.robot).resolve())
    fmt = description_format(path)
    return dataclasses.replace(
        config, urdf=path if fmt == "urdf" else None, mjcf=path if fmt == "mjcf" else None,
        end_link=args.end_link, root_link=args.root_link, scenario="workspace",
        demos_path=None, via_points=(), n_basis=None)


def check(path: Path, *, duration: float | str | None = None, samples: int | None = None,
          seed: int = 0, rate: float | None = None, scene: str | None = None,
          render: Path | None = None, trajectory: Path | None = None,
          report: Path | None = None, acceleration_limit: str | None = None,
          jerk_limit: str | None = None) -> int:
    """Execute a saved result in MuJoCo, on the robot it was made with: its mean and a few
    samples (:func:`~torch_rwpo.app.export.result_trajectory`, the trajectories
    ``torch-rwpo export`` writes with the same options), or the exported ``trajectory``
    file. Exit code 0 when every trajectory passes, 3 when one fails; with ``render``,
    write a PNG of each execution and a GIF of the mean's into that folder; with
    ``report``, write the certificate (:mod:`torch_rwpo.sim.certificate`) there as JSON.
    ``acceleration_limit`` and ``jerk_limit`` (one value, or a comma list of one per joint)
    fail a trajectory whose planned peak (of the continuous ProMP trajectory) is beyond
    them."""
    from torch_rwpo._memory import TooLarge
    from torch_rwpo.app.export import DEFAULT_DURATION, planned_peaks, result_robot
    from torch_rwpo.export import read_trajectory
    from torch_rwpo.kinematics import IIWA14_URDF
    from torch_rwpo.objectives import ViaPoint
    from torch_rwpo.runs.files import check_destination
    from torch_rwpo.runs.results import load_result
    from torch_rwpo.sim import execute, format_reports, load_model, save_gif, save_png
    from torch_rwpo.sim.certificate import (
        certificate,
        derivative_failures,
        write_certificate,
    )
    from torch_rwpo.sim.report import PLAN_AGREEMENT

    if report is not None:
        check_destination(report, "report")
    loaded = load_result(path)
    config, result = loaded.config, loaded.result
    kin = result_robot(config, path)
    limits = {"acceleration": _per_joint(acceleration_limit, "--acceleration-limit", kin),
              "jerk": _per_joint(jerk_limit, "--jerk-limit", kin)}
    iiwa = kin.source.path == IIWA14_URDF
    note = ""
    planned_scene = (config or {}).get("scene")  # the scene the run kept clear of
    if scene is None and planned_scene is not None:
        scene = planned_scene
    elif scene is None:
        scene = "table" if iiwa else "empty"
        if not iiwa:
            note = (" (the table scene is laid out for the iiwa's task; other robots are "
                    "checked without obstacles unless --scene names one)")
    planned = None
    if planned_scene is not None:  # contacts with what it did not model are named
        from torch_rwpo.app.scene import load_scene

        planned = load_scene(planned_scene, what=f"{path}: the run's scene")
        if str(scene) != planned_scene:
            note += f" (planned against the {_scene_name(planned_scene)} scene)"
    if trajectory is not None:
        given = [o for o, v in (("--duration", duration), ("--samples", samples),
                                ("--rate", rate)) if v is not None]
        if given:
            raise ValueError(f"{', '.join(given)}: the trajectories and their timing come "
                             f"from --trajectory {trajectory}; leave {', '.join(given)} out")
        timed = read_trajectory(trajectory)
        if result.promp.n_dofs != len(timed.joint_names):
            raise ValueError(f"{trajectory}: {len(timed.joint_names)} joints, but {path}'s "
                             f"robot has {kin.n_joints}")
        names = [f"trajectory {i}" for i in range(timed.n_trajectories)]
        peaks = chosen = None
    else:
        samples = 4 if samples is None else samples
        chosen, timed = _timed(result, kin, duration=DEFAULT_DURATION if duration is None
                               else duration, rate=rate, samples=samples, seed=seed,
                               path=path)
        names = ["mean"] + [f"sample {i + 1}" for i in range(samples)]
        peaks = planned_peaks(result, duration=timed.duration, samples=samples,
                              seed=seed).double().numpy()
    duration = timed.duration
    beyond = ([[] for _ in names] if peaks is None
              else derivative_failures(peaks, limits, kin.joint_names))
    via = [ViaPoint(t, phase=z, name=n) for t, z, n in
           zip(result.targets, result.phases, result.objective_names, strict=True)
           if t is not None]
    try:
        reports = execute(timed, scene=scene, robot=kin, via_points=via,
                          planned_obstacles=planned)
    except TooLarge as err:
        if err.argument != "traj" or trajectory is not None:
            raise
        raise TooLarge(f"--samples = {samples}: {err}", "--samples") from None
    print(f"{path}: executed in MuJoCo by {kin.source.path.name} ({kin.n_joints} joints, end "
          f"link {kin.source.end_link}) on the {Path(reports[0].scene).stem} scene{note}, "
          f"{duration:g} s per trajectory")
    print(format_reports(reports, names))
    print(f"passed: {reports[0].thresholds.describe()}")
    for name, r, b in zip(names, reports, beyond, strict=True):
        for failure in [*r.failures, *b]:
            print(f"  {name}: {failure}")
    if peaks is None and any(v is not None for v in limits.values()):
        print("note: acceleration and jerk limits are not checked for trajectories read from "
              "a file (their planned peaks need the ProMP)")
    for line in reports[0].explanations:  # the mean's; the samples' are counted
        print(f"plan vs execution, {names[0]}: {line}")
    alike = sum(bool(r.explanations) for r in reports[1:])
    if alike:
        print(f"plan vs execution: {alike} of the {len(reports) - 1} others differ from their "
              f"plan by more than {1e3 * PLAN_AGREEMENT:g} mm too")
    for line in reports[0].notes:
        print(f"note: {line}")
    if render is not None:
        render.mkdir(parents=True, exist_ok=True)
        written = [save_png(r, render / f"{n.replace(' ', '_')}.png", width=640, height=480)
                   for n, r in zip(names, reports, strict=True)]
        written.append(save_gif(reports[0], render / "mean.gif", n_frames=40, width=400,
                                height=300))
        print("renders: the robot at the end; red spheres: the via points and their pass "
              "radius; grey: the planned end-effector path, blue: the executed one")
        what = [f"{n}, executed" for n in names] + [f"{names[0]}, executed, animated"]
        _print_written(render, list(zip(written, what, strict=True)))
    if report is not None:
        sources = {"result": str(path), "trajectory": None if trajectory is None
                   else str(trajectory)}
        data = certificate(reports, timed, names=names, sim=load_model(scene, kin),
                           phases=[v.phase for v in via], sources=sources,
                           planned_peaks=peaks, acceleration_limit=limits["acceleration"],
                           jerk_limit=limits["jerk"])
        if chosen is not None:  # --duration auto: how it was chosen
            data["timing"]["auto"] = {"shortest": chosen.shortest, "joint": chosen.joint,
                                      "ratio": chosen.ratio, "limit": chosen.limit}
        print(f"report: {write_certificate(data, report)} (JSON: the limits and their peaks, "
              f"via points planned and executed, contacts, what was not checked)")
    return 0 if all(r.passed and not b for r, b in zip(reports, beyond, strict=True)) else 3


def _per_joint(text: str | None, option: str, kin) -> list[float] | None:
    """``--acceleration-limit``/``--jerk-limit``: one value > 0 for every joint or a comma
    list of one per joint (``inf`` for none); None when not given."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{option} must be a number or a comma list of numbers, got "
                         f"{text!r}") from None
    if len(values) == 1:
        values = values * kin.n_joints
    if len(values) != kin.n_joints:
        raise ValueError(f"{option} must be one value or {kin.n_joints} (one per joint: "
                         f"{', '.join(kin.joint_names)}), got {len(values)}")
    if not all(v > 0 for v in values):  # NaN too
        raise ValueError(f"{option} must be > 0 (inf for no limit), got {text}")
    return values


def _timed(result, kin, *, duration: float | str, rate: float | None, samples: int,
           seed: int, path: Path):
    """``(AutoDuration or None, JointTrajectory)``: the trajectories ``export`` writes and
    ``check`` runs; for ``--duration auto``, the duration chosen, also printed with its
    binding joint."""
    from torch_rwpo.app.export import AUTO, auto_duration, result_trajectory

    chosen = None
    if duration == AUTO:
        chosen = auto_duration(result, kin, rate=rate, samples=samples, seed=seed,
                               argument="--samples", path=path)
        print(chosen.describe(rate))
        duration = chosen.duration
    return chosen, result_trajectory(result, kin, duration=duration, rate=rate,
                                     samples=samples, seed=seed, argument="--samples",
                                     path=path)


def export(path: Path, *, out: Path | None, fmt: str | None, duration: float | str,
           rate: float | None, samples: int, seed: int) -> int:
    """Write a saved result's mean (and samples) as a timed joint trajectory file and say
    what it holds."""
    from torch_rwpo.app.export import export_destination, result_robot
    from torch_rwpo.export import write_trajectory
    from torch_rwpo.runs.results import load_result

    out, fmt = export_destination(path, out, fmt)
    loaded = load_result(path)
    _, traj = _timed(loaded.result, result_robot(loaded.config, path), duration=duration,
                  rate=rate, samples=samples, seed=seed, path=path)
    written = write_trajectory(traj, out, format=fmt)
    n = len(traj.time_ns)
    what = "the mean" + (f" and {samples} sample{'s' if samples > 1 else ''}" if samples else "")
    extra = ("" if samples == 0 else f" (seed {seed})")
    print(f"{written}: {what}{extra} of {path}, {n} time stamps over {traj.duration:g} s "
          f"({(n - 1) / traj.duration:g} Hz), positions of {len(traj.joint_names)} joints "
          f"({', '.join(traj.joint_names)}); execute it in MuJoCo with: torch-rwpo check "
          f"{path} --trajectory {written}")
    return 0


def _duration(text: str) -> float | str:
    """``--duration``: seconds, or ``auto``."""
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds or 'auto', got {text!r}") from None


#: How the run line names [rwpo] compile's values.
_COMPILED = {False: "eager", True: "compiled", "package": "AOTInductor packages"}


def _compile_mode(text: str) -> str:
    """``--compile``'s value: ``package`` (``--compile`` alone is True)."""
    if text == "package":
        return text
    raise argparse.ArgumentTypeError(
        f"expected nothing (torch.compile) or 'package' (AOTInductor packages), got {text!r}"
        " (write --compile after the configuration file, or --compile=package)")


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows an option's default once: not where its help already says "(default",
    nor for defaults that say nothing (None: "not given", False of a flag)."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if "(default" in text or default is None or default is False \
                or default == argparse.SUPPRESS:
            return text
        return super()._get_help_string(action)


def _add_run_options(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument("--out", type=Path, default=None, help=f"output folder ({default_out})")
    p.add_argument("--iterations", type=int, default=None, help="override [rwpo] iterations")
    p.add_argument("--samples", type=int, default=None,
                   help="override [rwpo] samples (per objective update)")
    p.add_argument("--seed", type=int, default=None, help="override the seed")
    compile = p.add_mutually_exclusive_group()
    compile.add_argument("--compile", nargs="?", const=True, default=None, type=_compile_mode,
                         metavar="package",
                         help="torch.compile the RWPO iteration (override [rwpo] compile; "
                         "default: the config's, off in the demo): seconds of compilation on "
                         "the first run, cached on disk, then faster iterations; "
                         "--compile=package: AOTInductor packages instead, which a later "
                         "process loads without compiling (docs/performance.md)")
    compile.add_argument("--no-compile", dest="compile", action="store_const", const=False,
                         help="run the RWPO iteration eagerly (override [rwpo] compile)")
    p.add_argument("--scene", default=None, metavar="NAME|FILE",
                   help="keep the whole arm clear of a scene's obstacles: 'table', 'empty' "
                   "(no obstacles) or a MuJoCo scene file (override the config's scene; "
                   "its [clearance] or the defaults: margin 0.02 m, weight 1, no self pairs); "
                   "`torch-rwpo check` then executes the result in that scene")
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="torch's CPU threads for the run (override the config's threads; "
                   "default 1, the fastest for RWPO's small tensors, docs/devices.md)")
    p.add_argument("--checkpoint-every", type=int, default=None, metavar="K",
                   help="checkpoint the optimisation into OUT/checkpoint.pt every K iterations "
                   "(it is always written at the end and on Ctrl-C)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--resume", action="store_true",
                       help="continue a run from OUT/checkpoint.pt: the same config and "
                       "options, and --iterations at least what it holds (more continues it)")
    group.add_argument("--overwrite", action="store_true",
                       help="start afresh where OUT/checkpoint.pt exists, replacing it "
                       "(without it, `run` refuses to; `demo` always replaces its own)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="torch-rwpo", formatter_class=_HelpFormatter,
                                     description="ProMPs and Relevance "
                                     "Weighted Policy Optimization.")
    parser.add_argument("--version", action="version", version=f"torch-rwpo {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    written = ("It writes trajectories.png, relevances.png, learning_curves.png, result.pt, "
               "checkpoint.pt and checkpoint.pt.history into the output folder and lists "
               "them at the end.")
    p = sub.add_parser("demo", formatter_class=_HelpFormatter,
                       help="optimise the built-in iiwa task (or one on your robot) and save "
                       "its figures",
                       description="The iiwa table task (torch_rwpo/app/configs/demo.toml): "
                       "IK conditioning + RWPO through 3 end-effector via points. With "
                       "--robot, the same recipe on that robot, with demonstrations and via "
                       "points inside its workspace. " + written)
    _add_run_options(p, "default: out/demo")
    p.add_argument("--robot", type=Path, default=None, metavar="FILE",
                   help="a URDF or MJCF file (told apart by its root element)")
    p.add_argument("--end-link", default=None, metavar="NAME",
                   help="with --robot: the link (MJCF: body or site) the via points are for")
    p.add_argument("--root-link", default=None, metavar="NAME",
                   help="with --robot: the base of the chain (default: the file's root)")
    p = sub.add_parser("run", formatter_class=_HelpFormatter,
                       help="optimise the scenario of a TOML configuration file",
                       description="Run a user scenario: demonstrations, optional robot, "
                       "via points and hyperparameters in a TOML file (format: "
                       "torch_rwpo.app.config; template: torch_rwpo/app/configs/demo.toml). "
                       + written)
    p.add_argument("config", type=Path, help="the TOML configuration file")
    _add_run_options(p, "default: the config's out, or out/<name>")
    p = sub.add_parser("fit", help="judge ProMPs of several sizes on the demonstrations of "
                       "a TOML configuration file",
                       description="Leave-one-out: each demonstration of the configuration's "
                       "[demos] is held out in turn and scored under the ProMP fitted to the "
                       "others (held-out log-likelihood and RMS error), for each K and with "
                       "the phases t / (T - 1) and aligned by dynamic time warping "
                       "(torch_rwpo.fitting). Prints the table and the best K, and writes "
                       "fit.png to the output folder.")
    p.add_argument("config", type=Path, help="the TOML configuration file")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: the config's out, or out/<name>)")
    p.add_argument("--ks", type=int, nargs="+", default=None, metavar="K",
                   help="the numbers of basis functions per DoF to try (default: 4 6 8 10 "
                   "15 20 30)")
    p = sub.add_parser(
        "check", help="execute a saved result in MuJoCo, on its robot, and report it",
        formatter_class=_HelpFormatter,
        description="Execute a result in MuJoCo on the robot it was made with (in the scene "
        "its run kept clear of, else the table scene for the built-in iiwa14 and an empty "
        "one for other robots, unless --scene names one): its mean trajectory and SAMPLES "
        "trajectories sampled from the optimised ProMP, each tracked by the robot's "
        "position servos for DURATION seconds, and print one row per trajectory. A "
        "trajectory passes when the executed end effector comes "
        "within 15 mm of every via point, tracks the planned path with an rms error of at "
        "most 5 mm, touches nothing, stays within the joint position and velocity limits "
        "and the simulation stays stable (torch_rwpo.sim.Thresholds). The trajectories are "
        "those `torch-rwpo export` writes with the same options; --trajectory executes an "
        "exported file instead, --report writes the result as JSON. Exit code 0 when "
        "every trajectory passes, 3 when one fails.")
    p.add_argument("result", type=Path, help="a result file written by `torch-rwpo demo` "
                   "or `torch-rwpo run` with a [robot]")
    p.add_argument("--duration", type=_duration, default=None, metavar="S",
                   help="seconds per trajectory, or 'auto': the shortest within the robot "
                   "file's joint velocity limits for these trajectories, rounded up to "
                   "whole steps at --rate (default: 5.0)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="time stamps per second (default: the result's own n_steps over "
                   "the duration); duration * rate must be a whole number")
    p.add_argument("--samples", type=int, default=None,
                   help="sampled trajectories besides the mean (default: 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampled trajectories")
    p.add_argument("--trajectory", type=Path, default=None, metavar="FILE",
                   help="execute this file written by `torch-rwpo export` (CSV, JSON, YAML "
                   "or MCAP) instead of sampling: its trajectories at its time stamps")
    p.add_argument("--report", type=Path, default=None, metavar="PATH",
                   help="also write a JSON report (docs/cli.md): the limits checked and "
                   "their peaks, via point distances planned and executed, contacts, and "
                   "what could not be checked for the robot")
    p.add_argument("--acceleration-limit", default=None, metavar="A",
                   help="joint acceleration limit in rad/s^2: one value, or a comma list of "
                   "one per joint; a trajectory whose planned peak is beyond it fails")
    p.add_argument("--jerk-limit", default=None, metavar="J",
                   help="joint jerk limit in rad/s^3, as --acceleration-limit")
    p.add_argument("--scene", default=None, help="'table', 'empty' or an MJCF scene file "
                   "(default: the scene of the result's run if it had one, else table for the "
                   "iiwa, empty for other robots); contacts with obstacles the run's scene did "
                   "not model are named")
    p.add_argument("--render", type=Path, default=None, metavar="DIR",
                   help="also write a PNG of each execution and a GIF of the mean's to DIR")
    p = sub.add_parser(
        "export", help="write a saved result's mean (and samples) as a timed joint trajectory",
        formatter_class=_HelpFormatter,
        description="Write the mean trajectory of a result (and SAMPLES sampled ones) at "
        "DURATION seconds and RATE time stamps per second, with the joint names of the "
        "robot it was made with, as CSV, JSON, a ROS 2 trajectory_msgs/JointTrajectory in "
        "YAML (the layout of `ros2 topic echo`) or MCAP (pip install 'torch-rwpo[ros2]'). "
        "`torch-rwpo check` with the same options executes the same trajectories, and "
        "`check --trajectory FILE` executes the file.")
    p.add_argument("result", type=Path, help="a result file written by `torch-rwpo demo` "
                   "or `torch-rwpo run` with a [robot]")
    p.add_argument("--format", choices=["csv", "json", "yaml", "mcap"], default=None,
                   help="the file format (default: --out's suffix, else csv)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="time stamps per second (default: the result's own n_steps over "
                   "the duration); duration * rate must be a whole number")
    p.add_argument("--duration", type=_duration, default=5.0, metavar="S",
                   help="seconds from the first time stamp to the last, or 'auto': the "
                   "shortest within the robot file's joint velocity limits for the mean "
                   "and samples written, rounded up to whole steps at --rate")
    p.add_argument("--samples", type=int, default=0, metavar="N",
                   help="sampled trajectories after the mean")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampled trajectories")
    p.add_argument("--out", type=Path, default=None, metavar="PATH",
                   help="the file to write (default: trajectory.<format> next to the result)")
    p = sub.add_parser(
        "many", formatter_class=_HelpFormatter,
        help="solve a task set (JSON Lines or Parquet) as batched RWPO runs",
        description="Solve every task of a task set (torch_rwpo.app.many.taskset: robot, "
        "demonstrations, via points, settings and a seed per task), grouped into batches of "
        "compatible tasks, each batch one batched RWPO run. Each batch's results go to one "
        "shard file in the output folder; a rerun skips the tasks done. Prints a progress "
        "bar over the tasks and a summary table. Each task's result is the same whatever "
        "batch or worker solved it.")
    p.add_argument("tasks", type=Path, help="the task set: a .jsonl or .parquet file")
    p.add_argument("--out", type=Path, default=None,
                   help="folder of the result shards (default: out/<task file name>)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="worker processes (1: in this process); with --ray local, the CPUs "
                   "of the local cluster, with --dask local its worker processes")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="run the batches on the Ray cluster at ADDRESS ('auto', "
                   "'ray://host:10001'), or 'local' to start one (extra ray)")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the batches on the Dask cluster whose scheduler is at ADDRESS "
                   "('tcp://host:8786'), or 'local' to start one (extra dask)")
    p.add_argument("--batch-size", type=int, default=32, metavar="B",
                   help="tasks per batched RWPO run")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (2 for usage errors, as argparse does, 130 when
    Ctrl-C stopped it, 143 when SIGTERM did)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    try:
        if args.command == "check":
            return check(args.result, duration=args.duration, samples=args.samples,
                         seed=args.seed, rate=args.rate, scene=args.scene, render=args.render,
                         trajectory=args.trajectory, report=args.report,
                         acceleration_limit=args.acceleration_limit,
                         jerk_limit=args.jerk_limit)
        if args.command == "export":
            return export(args.result, out=args.out, fmt=args.format, duration=args.duration,
                          rate=args.rate, samples=args.samples, seed=args.seed)
        if args.command == "many":
            from torch_rwpo.app.many.command import run_many

            if args.workers < 1 or args.batch_size < 1:
                raise ValueError(f"--workers and --batch-size must be >= 1, got "
                                 f"{args.workers} and {args.batch_size}")
            return run_many(args.tasks, out=args.out, workers=args.workers, ray=args.ray,
                            dask=args.dask, batch_size=args.batch_size)
        from torch_rwpo.app.config import load_config
        from torch_rwpo.app.runner import DEMO_CONFIG

        if args.command == "fit":
            from torch_rwpo.app.fit import DEFAULT_KS, fit

            config = load_config(args.config)
            if args.out is not None:
                config = dataclasses.replace(config, out=args.out)
            return fit(config, args.ks or DEFAULT_KS)

        config = load_config(DEMO_CONFIG if args.command == "demo" else args.config)
        if args.command == "demo":
            config = _with_robot(config, args)
        # a demo replaces what a previous demo left in its folder: a re-run is its point
        overwrite = args.overwrite or (args.command == "demo" and not args.resume)
        return run(_with_options(config, args), checkpoint_every=args.checkpoint_every,
                   resume=args.resume, overwrite=overwrite,
                   command=shlex.join(["torch-rwpo", *argv]))
    except (ValueError, TypeError, OSError, ImportError) as err:
        print(f"torch-rwpo: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # outside the optimisation: nothing to keep
        print("\ntorch-rwpo: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
