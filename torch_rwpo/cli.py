"""The ``torch-rwpo`` command line.

``torch-rwpo demo`` runs the built-in iiwa task end to end on defaults - synthetic 7-DoF
demonstrations, 3D via points, IK conditioning + RWPO - prints a table and writes its
figures and a result file (:mod:`torch_rwpo.results`) into an output folder;
``torch-rwpo check RESULT`` executes a saved result in MuJoCo and prints the report.
Exit codes: 0 success, 1 a user error (one line, no traceback), 2 bad usage, 3 a checked
trajectory failed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from torch_rwpo import RWPO, ViaPoint, __version__
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.pipelines import IIWA_N_STEPS, iiwa_ik_rwpo, iiwa_promp
from torch_rwpo.plotting import plot_learning_curves, plot_relevances, plot_robot_paths
from torch_rwpo.results import load_result, save_result
from torch_rwpo.scenarios import iiwa_table_scenario
from torch_rwpo.tables import format_table

VIA_NAMES = ("start", "grasp", "place")


def demo(out: Path, *, iterations: int, samples: int, seed: int) -> int:
    """The iiwa table task: 3D via points, IK conditioning + RWPO; table and figures."""
    out.mkdir(parents=True, exist_ok=True)
    kin = Kinematics.iiwa14()
    scenario = iiwa_table_scenario(kin, seed=seed)
    fitted = iiwa_promp(scenario)
    gen = torch.Generator().manual_seed(seed)
    before = RWPO(fitted, scenario.objectives(), n_steps=IIWA_N_STEPS).sample_distances(
        fitted, 1000, generator=gen).mean(1)
    result, after = iiwa_ik_rwpo(kin, scenario, promp=fitted, iterations=iterations,
                                 samples=samples, seed=seed, progress=True)
    mean = result.promp.mean_trajectory(IIWA_N_STEPS)
    lower, upper = kin.joint_limits
    inside = bool(((mean >= lower) & (mean <= upper)).all())
    rows = [[name, float(b) * 1e3, float(a) * 1e3] for name, b, a in
            zip(VIA_NAMES, before, after, strict=True)]
    print(f"{scenario.name}: IK conditioning + RWPO, {result.iterations} iterations x "
          f"{samples} samples in {result.seconds:.2f} s; mean trajectory within the joint "
          f"limits: {inside}")
    headers = ["via point", "fitted ProMP: mean distance mm", "optimised: mean distance mm"]
    print(format_table(headers, rows))
    plot_robot_paths(kin, result.promp.sample(8, IIWA_N_STEPS, generator=gen),
                     demos=scenario.demos, via_points=scenario.via_points,
                     title="iiwa 14: optimised end-effector paths").savefig(
        out / "end_effector_paths.png")
    plot_relevances(result.relevances, n_dofs=kin.n_joints,
                    names=result.objective_names).savefig(out / "relevances.png")
    plot_learning_curves(result.history,
                         names=result.objective_names).savefig(out / "learning_curves.png")
    config = {"scenario": "iiwa_table", "seed": seed, "iterations": iterations,
              "samples": samples, "n_steps": IIWA_N_STEPS, "robot": "iiwa14",
              "via_points": scenario.via_points.tolist(), "phases": list(scenario.phases),
              "via_names": list(VIA_NAMES)}
    path = save_result(result, out / "result.pt", config=config)
    print(f"figures and {path.name} written to {out}/ (check it in MuJoCo: "
          f"torch-rwpo check {path})")
    return 0


def check(path: Path, *, duration: float, samples: int, seed: int) -> int:
    """Execute a saved iiwa result in MuJoCo: its mean and a few samples. Exit code 0 when
    every trajectory passes, 3 when one fails."""
    from torch_rwpo.sim import execute, format_reports

    loaded = load_result(path)
    config = loaded.config
    if config.get("robot") != "iiwa14" or "via_points" not in config:
        raise ValueError(f"{path} holds no iiwa result with via points (config keys: "
                         f"{sorted(config)}); `torch-rwpo demo` writes one")
    promp, n_steps = loaded.result.promp, int(config.get("n_steps", IIWA_N_STEPS))
    trajectories = torch.cat([promp.mean_trajectory(n_steps)[None],
                              promp.sample(samples, n_steps,
                                           generator=torch.Generator().manual_seed(seed))])
    names = config.get("via_names") or [f"via point {i + 1}"
                                        for i in range(len(config["via_points"]))]
    via = [ViaPoint(torch.tensor(v), phase=z, name=n)
           for v, z, n in zip(config["via_points"], config["phases"], names, strict=True)]
    reports = execute(trajectories, duration=duration, scene="table", via_points=via)
    print(f"{path}: executed in MuJoCo on the table scene, {duration:g} s per trajectory")
    print(format_reports(reports, ["mean"] + [f"sample {i + 1}" for i in range(samples)]))
    return 0 if all(r.passed for r in reports) else 3


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="torch-rwpo", description="ProMPs and Relevance "
                                     "Weighted Policy Optimization.")
    parser.add_argument("--version", action="version", version=f"torch-rwpo {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="optimise the built-in iiwa task and save its figures")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument("--iterations", type=int, default=100)
    p.add_argument("--samples", type=int, default=256, help="samples per objective update")
    p.add_argument("--seed", type=int, default=0)
    p = sub.add_parser("check", help="execute a saved iiwa result in MuJoCo and report it")
    p.add_argument("result", type=Path, help="a result file written by `torch-rwpo demo`")
    p.add_argument("--duration", type=float, default=5.0, help="seconds per trajectory")
    p.add_argument("--samples", type=int, default=4, help="sampled trajectories besides the mean")
    p.add_argument("--seed", type=int, default=0)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (2 for usage errors, as argparse does)."""
    args = build_parser().parse_args(argv)
    try:
        if args.command == "check":
            return check(args.result, duration=args.duration, samples=args.samples,
                         seed=args.seed)
        return demo(args.out, iterations=args.iterations, samples=args.samples, seed=args.seed)
    except (ValueError, TypeError, OSError, ImportError) as err:
        print(f"torch-rwpo: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
