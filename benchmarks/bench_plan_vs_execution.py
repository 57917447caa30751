"""Plan against execution: RWPO's via point distances beside MuJoCo's, on task-space families.

For every task of the task-space families (the iiwa 14 family of
:mod:`torch_rwpo.tasks.families`, and issue 24's gen3 route on the gen3-like test arm with
seeds 0-7), RWPO runs at the family's budget, the optimised mean trajectory is exported as
``torch-rwpo export`` writes it (the check's 5 s at the task's own steps, the robot's joint
names) to an MCAP file (with the extra ``ros2``; ``--format`` picks another) and read back,
then :func:`torch_rwpo.sim.execute` runs what the file holds (the robot's own file, the
check's scene) and the table
prints, per family, the worst difference between a via point's executed distance and its
planned one (the commanded path's), the worst planned and executed distances, and how many
tasks agree within 1 mm.

A second table does the same for the mean trajectories of every example and tutorial that
moves a robot arm, at their own settings (the examples' ``main``, the tutorials run as
scripts): ``iiwa_via_points.py`` (its three methods), ``iiwa_mujoco_check.py`` (the mean
and its executed samples), ``amortised_adaptation.py`` (the refined network and RWPO on
``--amortised`` unseen tasks, the network trained with the example's defaults),
``plot_3_iiwa.py`` and ``plot_4_mujoco.py`` (the optimised mean). The examples without a
robot (3D and 2D paths, the bar through a window, which has its own MuJoCo contact check)
have nothing to execute.

Run::

    MUJOCO_GL=egl python benchmarks/bench_plan_vs_execution.py [--seeds N] [--amortised N]
        [--skip-examples] [--format csv|json|yaml|mcap]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import runpy
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch

from torch_rwpo import RWPO, UnreachedWarning
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.sim import execute
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.families import iiwa_task_space

ROOT = Path(__file__).resolve().parents[1]
GEN3 = ROOT / "tests" / "data" / "robots" / "gen3_like.xml"
GEN3_TARGETS = ([0.35, -0.20, 1.00], [0.10, -0.45, 0.85], [-0.30, -0.25, 1.00])


def iiwa_rows(seed: int):
    """The optimised mean and the via points of the iiwa family's task ``seed``."""
    from torch_rwpo.kinematics import Kinematics

    kin = Kinematics.iiwa14()
    task = iiwa_task_space(seed, kinematics=kin)
    opt = RWPO(task.promp, task.objectives, samples=task.samples, n_steps=task.n_steps,
               penalties=task.penalties, generator=torch.Generator().manual_seed(seed))
    result = opt.run(task.iterations)
    return result.promp.mean_trajectory(task.n_steps), task.via_points, kin


def gen3_rows(seed: int):
    """Issue 24's gen3 route (a at 0, b without a phase, c at 1) with the command line's
    recipe, seeded."""
    import dataclasses
    import tempfile

    from torch_rwpo.app.config import load_config
    from torch_rwpo.app.runner import run_config

    names = "abc"
    text = (f'name = "gen3"\nseed = {seed}\n[demos]\nscenario = "workspace"\n[robot]\n'
            f'mjcf = "{GEN3}"\nend_link = "pinch"\n')
    for name, target, phase in zip(names, GEN3_TARGETS, (0.0, None, 1.0), strict=True):
        text += f'[[via_points]]\nname = "{name}"\ntarget = {list(target)}\n'
        text += "" if phase is None else f"phase = {phase}\n"
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "gen3.toml"
        path.write_text(text)
        config = dataclasses.replace(load_config(path), out=Path(folder) / "out")
        outcome = run_config(config)
    r = outcome.result
    vias = [ViaPoint(t, phase=z, name=n) for t, z, n in
            zip(r.targets, r.phases, r.objective_names, strict=True)]
    return r.promp.mean_trajectory(r.n_steps), vias, outcome.kinematics


def exported(mean: torch.Tensor, kin, fmt: str, folder: Path):
    """``mean`` ``(T, n)`` over the check's 5 s as an exported file of ``fmt``, read back:
    the trajectory that ``torch-rwpo check --trajectory`` executes."""
    from torch_rwpo.export import JointTrajectory, even_times, read_trajectory, write_trajectory

    traj = JointTrajectory(mean.detach(), joint_names=kin.joint_names,
                           time_ns=even_times(5.0, n_intervals=mean.shape[-2] - 1))
    return read_trajectory(write_trajectory(traj, folder / f"trajectory.{fmt}"))


def _iiwa_via(targets, names=("start", "grasp", "place")):
    from torch_rwpo.tasks.iiwa import IIWA_TASK_PHASES

    return [ViaPoint(t, phase=z, name=n)
            for t, z, n in zip(targets, IIWA_TASK_PHASES, names, strict=True)]


def _example(name: str):
    """The module of ``examples/<name>.py``, its output silenced."""
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        return __import__(name)
    finally:
        sys.path.pop(0)


def _tutorial(name: str) -> dict:
    """The globals of ``docs/tutorials/<name>.py`` run as a script in a temporary folder."""
    with tempfile.TemporaryDirectory() as folder, contextlib.chdir(folder), \
            contextlib.redirect_stdout(io.StringIO()):
        return runpy.run_path(str(ROOT / "docs" / "tutorials" / f"{name}.py"))


def example_runs(n_amortised: int):
    """``(label, execution reports)`` of each example and tutorial that moves the iiwa:
    the reports ``iiwa_mujoco_check.py`` makes itself, the others' mean trajectories
    executed here."""
    from torch_rwpo.tasks.iiwa import iiwa_table_scenario

    with tempfile.TemporaryDirectory() as out, contextlib.redirect_stdout(io.StringIO()):
        report = _example("iiwa_via_points").main(out=out)
        checked = _example("iiwa_mujoco_check").main(out=out, gif_frames=2)
        amortised = (_example("amortised_adaptation").main(n_test=n_amortised,
                                                           n_rwpo=min(n_amortised, 5),
                                                           out=out)
                     if n_amortised else {})
    from torch_rwpo.kinematics import Kinematics

    scenario = iiwa_table_scenario(Kinematics.iiwa14(), seed=0)
    via = _iiwa_via(scenario.via_points)
    def run(trajectory, via_points):
        return execute(trajectory, duration=5.0, scene="table", via_points=via_points)

    for method in ("IK conditioning + RWPO", "RWPO, task space", "two sub-tasks (cut demos)"):
        yield f"iiwa_via_points.py: {method}", [run(report[method]["mean"], via)]
    yield "iiwa_mujoco_check.py: mean and 4 samples", checked
    for method in ("network + refinement", "RWPO"):
        if method in amortised:
            r = amortised[method]
            yield (f"amortised_adaptation.py: {method}",
                   [run(traj, _iiwa_via(t)) for traj, t in zip(r["mean"], r["targets"],
                                                                 strict=True)])
    for tutorial in ("plot_3_iiwa", "plot_4_mujoco"):
        g = _tutorial(tutorial)
        yield (f"{tutorial}.py: optimised mean",
               [run(g["result"].promp.mean_trajectory(g["IIWA_N_STEPS"]), via)])


def example_rows(n_amortised: int) -> list[list[str]]:
    rows = []
    for label, reports in example_runs(n_amortised):
        gaps, planned, executed = [], [], []
        for report in reports:
            gaps.append(float(np.abs(report.via_distances - report.via_planned).max()))
            planned.append(float(report.via_planned.max()))
            executed.append(float(report.via_distances.max()))
        rows.append([label, f"{sum(g <= 1e-3 for g in gaps)}/{len(gaps)}",
                     f"{1e3 * max(gaps):.3f}", f"{1e3 * max(planned):.3f}",
                     f"{1e3 * max(executed):.3f}"])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=None, help="tasks per family")
    parser.add_argument("--amortised", type=int, default=20,
                        help="unseen tasks of the amortised example (0: skip it)")
    parser.add_argument("--skip-examples", action="store_true")
    parser.add_argument("--format", default=None, choices=["csv", "json", "yaml", "mcap"],
                        help="the exported file of the families' tasks (default: mcap where "
                        "mcap-ros2-support is installed, else csv)")
    args = parser.parse_args()
    if args.format is None:
        import importlib.util

        args.format = "mcap" if importlib.util.find_spec("mcap_ros2") else "csv"
    torch.set_num_threads(1)
    warnings.simplefilter("ignore", UnreachedWarning)
    warnings.simplefilter("ignore", UserWarning)
    families = {"iiwa 14, task space": (iiwa_rows, 16, "table"),
                "gen3-like, issue 24's route": (gen3_rows, 8, "empty")}
    rows = []
    for family, (build, n, scene) in families.items():
        gaps, planned, executed, agree = [], [], [], 0
        for seed in range(n if args.seeds is None else args.seeds):
            mean, vias, kin = build(seed)
            with tempfile.TemporaryDirectory() as folder:
                timed = exported(mean, kin, args.format, Path(folder))
            (report,) = execute(timed, scene=scene, robot=kin, via_points=vias)
            # the file holds the optimised mean, bit for bit
            assert torch.equal(timed.positions[0], mean.detach().double())
            gap = float(np.abs(report.via_distances - report.via_planned).max())
            gaps.append(gap)
            planned.append(float(report.via_planned.max()))
            executed.append(float(report.via_distances.max()))
            agree += gap <= 1e-3
        if not gaps:
            continue
        rows.append([family, f"{agree}/{len(gaps)}", f"{1e3 * max(gaps):.3f}",
                     f"{1e3 * float(np.median(gaps)):.3f}", f"{1e3 * max(planned):.3f}",
                     f"{1e3 * max(executed):.3f}"])
    if rows:  # --seeds 0 runs the examples alone
        print(f"families: the optimised mean exported as {args.format.upper()}, read back "
              f"and executed (5 s)")
        print(format_table(["family", "within 1 mm", "worst gap (mm)", "median gap (mm)",
                            "worst planned (mm)", "worst executed (mm)"], rows))
        print()
    if not args.skip_examples:
        print(format_table(["example (mean trajectories, table scene, 5 s)", "within 1 mm",
                            "worst gap (mm)", "worst planned (mm)", "worst executed (mm)"],
                           example_rows(args.amortised)))


if __name__ == "__main__":
    main()
