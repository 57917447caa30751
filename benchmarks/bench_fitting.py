"""Fitting on real demonstrations: cross-validated K and aligned phases on LASA handwriting.

For every shape of the LASA handwriting dataset (30 shapes, 7 human demonstrations each, mm;
:mod:`torch_rwpo.data.lasa`, every ``--every``-th step), leave-one-out
(:func:`torch_rwpo.fitting.held_out.leave_one_out`) scores each fixed K and the K chosen
by :func:`torch_rwpo.fitting.selection.choose_n_basis` (per shape), with the default phases
``t / (T - 1)`` and with phases aligned by dynamic time warping
(:func:`torch_rwpo.fitting.phases.aligned_phases`). The table prints, per setting, the mean
over shapes of the mean held-out log-likelihood (per step and DoF), the shapes where it is
the best setting, and the median and worst held-out RMS error (mm) over all held-out
demonstrations.

Run::

    python benchmarks/bench_fitting.py [--every 10] [--ks 5 8 10 15 20 30]
"""

from __future__ import annotations

import argparse
import statistics

import torch

from torch_rwpo.data.lasa import lasa_shape_names, read_lasa
from torch_rwpo.fitting.phases import aligned_phases
from torch_rwpo.fitting.selection import choose_n_basis
from torch_rwpo.tables import format_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--every", type=int, default=10, help="keep every n-th step")
    parser.add_argument("--ks", type=int, nargs="*", default=[5, 8, 10, 15, 20, 30])
    args = parser.parse_args()
    torch.set_num_threads(1)
    results: dict[str, dict[str, list]] = {}
    chosen = {"even": [], "aligned": []}
    for shape in lasa_shape_names():
        demos = [y[::args.every] for y in read_lasa(shape, dtype=torch.float64).trajectories]
        for kind, phases in (("even", None), ("aligned", aligned_phases(demos))):
            selection = choose_n_basis(demos, args.ks, phases=phases)
            chosen[kind].append(selection.n_basis)
            for (k, _), held in selection.scores.items():
                row = results.setdefault(f"K = {k}, {kind}", {"ll": [], "err": [], "shape": []})
                row["ll"].append(float(held.log_likelihood.mean()))
                row["err"] += held.error.tolist()
            best = selection.scores[(selection.n_basis, selection.ridge)]
            row = results.setdefault(f"K by CV, {kind}", {"ll": [], "err": [], "shape": []})
            row["ll"].append(float(best.log_likelihood.mean()))
            row["err"] += best.error.tolist()
    n_shapes = len(lasa_shape_names())
    table = []
    for name, row in results.items():
        kind = name.rsplit(", ", 1)[1]
        rivals = [r for n, r in results.items() if n.endswith(kind) and "CV" not in n]
        wins = sum(all(row["ll"][s] >= r["ll"][s] for r in rivals) for s in range(n_shapes))
        table.append([name, statistics.mean(row["ll"]), f"{wins}/{n_shapes}",
                      statistics.median(row["err"]), max(row["err"])])
    print(f"LASA handwriting, {n_shapes} shapes x 7 demonstrations, every {args.every}th step; "
          "leave-one-out")
    print(format_table(["setting", "held-out log-lik (mean)", "best of the fixed K",
                        "held-out error median (mm)", "worst (mm)"], table))
    for kind, ks in chosen.items():
        print(f"K chosen ({kind} phases): " + ", ".join(
            f"{k}: {ks.count(k)}" for k in sorted(set(ks))))


if __name__ == "__main__":
    main()
