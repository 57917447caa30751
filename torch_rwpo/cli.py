"""The ``torch-rwpo`` command line.

``torch-rwpo demo`` runs the built-in iiwa task end to end on defaults - synthetic 7-DoF
demonstrations, 3D via points, IK conditioning + RWPO - prints a table and writes its
figures into an output folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from torch_rwpo import RWPO, ProMP, __version__
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.pipelines import IIWA_COV_FLOOR, IIWA_N_BASIS, IIWA_N_STEPS, iiwa_ik_rwpo
from torch_rwpo.plotting import plot_learning_curves, plot_relevances, plot_robot_paths
from torch_rwpo.scenarios import iiwa_table_scenario
from torch_rwpo.tables import format_table


def demo(out: Path, *, iterations: int, samples: int, seed: int) -> int:
    """The iiwa table task: 3D via points, IK conditioning + RWPO; table and figures."""
    out.mkdir(parents=True, exist_ok=True)
    kin = Kinematics.iiwa14()
    scenario = iiwa_table_scenario(kin, seed=seed)
    fitted = ProMP(kin.n_joints, IIWA_N_BASIS, cov_floor=IIWA_COV_FLOOR).fit(scenario.demos)
    gen = torch.Generator().manual_seed(seed)
    before = RWPO(fitted, scenario.objectives(), n_steps=IIWA_N_STEPS).sample_distances(
        fitted, 1000, generator=gen).mean(1)
    result, after = iiwa_ik_rwpo(kin, scenario, iterations=iterations, samples=samples,
                                 seed=seed, progress=True)
    mean = result.promp.mean_trajectory(IIWA_N_STEPS)
    lower, upper = kin.joint_limits
    inside = bool(((mean >= lower) & (mean <= upper)).all())
    rows = [[name, float(b) * 1e3, float(a) * 1e3] for name, b, a in
            zip(("start", "grasp", "place"), before, after, strict=True)]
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
    print(f"figures written to {out}/")
    return 0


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
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (2 for usage errors, as argparse does)."""
    args = build_parser().parse_args(argv)
    try:
        return demo(args.out, iterations=args.iterations, samples=args.samples, seed=args.seed)
    except (ValueError, TypeError, OSError) as err:
        print(f"torch-rwpo: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
