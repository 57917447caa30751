"""The ``torch-rwpo`` command line.

``torch-rwpo demo`` runs the built-in demonstration end to end on defaults and writes its
figures into an output folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from torch_rwpo import RWPO, __version__
from torch_rwpo.plotting import plot_learning_curves, plot_relevances, plot_trajectories_3d
from torch_rwpo.scenarios import cartesian_scenario
from torch_rwpo.tables import format_table


def demo(out: Path, *, iterations: int, seed: int) -> int:
    """RWPO on the thesis' 3D task with 3 via points; prints a table, saves figures."""
    out.mkdir(parents=True, exist_ok=True)
    scenario = cartesian_scenario(3)
    promp = scenario.promp()
    opt = RWPO(promp, scenario.objectives(), samples=120, n_steps=80,
               generator=torch.Generator().manual_seed(seed))
    result = opt.run(iterations, progress=True)
    gen = torch.Generator().manual_seed(seed)
    before = opt.sample_distances(promp, 1000, generator=gen).mean(1)
    after = opt.sample_distances(result.promp, 1000, generator=gen).mean(1)
    rows = [[name, float(b), float(a)] for name, b, a in
            zip(result.objective_names, before, after, strict=True)]
    print(f"{scenario.name}: {result.iterations} iterations in {result.seconds:.2f} s")
    print(format_table(["objective", "distance before", "distance after"], rows))
    plot_relevances(result.relevances, n_dofs=3,
                    names=result.objective_names).savefig(out / "relevances.png")
    plot_trajectories_3d(result.promp.sample(10, 80, generator=gen), demos=scenario.demos,
                         via_points=scenario.via_points,
                         title="RWPO samples").savefig(out / "samples.png")
    plot_learning_curves(result.history,
                         names=result.objective_names).savefig(out / "learning_curves.png")
    print(f"figures written to {out}/")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="torch-rwpo", description="ProMPs and Relevance "
                                     "Weighted Policy Optimization.")
    parser.add_argument("--version", action="version", version=f"torch-rwpo {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="run the built-in demonstration and save its figures")
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument("--iterations", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (2 for usage errors, as argparse does)."""
    args = build_parser().parse_args(argv)
    try:
        return demo(args.out, iterations=args.iterations, seed=args.seed)
    except (ValueError, TypeError, OSError) as err:
        print(f"torch-rwpo: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
