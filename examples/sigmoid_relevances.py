"""
3D, 4 and 5 via points: explicit sigmoid relevances against PCC (thesis 3.1, Fig. 3.1-3.3)
==========================================================================================

Sigmoid relevance functions (Ewerton et al. 2018) are learned by RWR on the reward
``exp(beta (sigma_o - sum_{i != o} sigma_i))`` - with 5 via points the sum outweighs
``sigma_o`` and learning breaks down (Fig. 3.1) - and with the thesis' normalisation of the
sum by ``n_objectives - 1`` (Fig. 3.2). PCC relevances are compared with the explicit
ones in quality and time (Fig. 3.3): 20 x 40 sigmoid iterations/samples, then 60 x 120
policy optimisation for each.

Run::

    python examples/sigmoid_relevances.py [--quick] [--out out/sigmoid_relevances]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from torch_rwpo import RWPO, SigmoidRelevance
from torch_rwpo.plotting import plot_relevances, plot_trajectories_3d
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.scenarios import cartesian_scenario


def main(*, iterations: int = 60, samples: int = 120, sigmoid_iterations: int = 20,
         sigmoid_samples: int = 40, seed: int = 1,
         out: str | Path = "out/sigmoid_relevances") -> dict:
    """Run every variant; returns ``{(n_via_points, method): RWPOResult-derived dict}``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    methods = {
        "PCC": "pcc",
        "sigmoid, normalised": SigmoidRelevance(iterations=sigmoid_iterations,
                                                samples=sigmoid_samples, normalise=True),
        "sigmoid, sum": SigmoidRelevance(iterations=sigmoid_iterations,
                                         samples=sigmoid_samples, normalise=False),
    }
    outcome, rows = {}, []
    for n_via in (4, 5):
        scenario = cartesian_scenario(n_via)
        promp = scenario.promp()
        for label, relevance in methods.items():
            opt = RWPO(promp, scenario.objectives(), samples=samples, n_steps=80,
                       relevance=relevance, generator=torch.Generator().manual_seed(seed))
            result = opt.run(iterations)
            d = opt.sample_distances(result.promp, 1000,
                                     generator=torch.Generator().manual_seed(seed)).mean(1)
            outcome[n_via, label] = {"distances": d, "result": result}
            rows.append([n_via, label, 1e3 * float(d.max()), 1e3 * float(d.mean()),
                         result.relevance_seconds, result.seconds])
            name = label.replace(", ", "_").replace(" ", "_").lower()
            plot_relevances(result.relevances, n_dofs=3, names=result.objective_names,
                            dof_names=["x", "y", "z"],
                            title=f"{n_via} via points: {label}").savefig(
                out / f"relevances_{n_via}_{name}.png")
            plot_trajectories_3d(result.promp.sample(10, 80,
                                                     generator=torch.Generator().manual_seed(0)),
                                 demos=scenario.demos, via_points=scenario.via_points,
                                 title=f"{n_via} via points: {label}", unit="m").savefig(
                out / f"samples_{n_via}_{name}.png")
    print(f"3D via points - {iterations} it x {samples} samples; sigmoid relevances "
          f"{sigmoid_iterations} it x {sigmoid_samples} samples")
    print(format_table(["via points", "relevance", "worst distance (mm)", "mean distance (mm)",
                        "relevance s", "total s"], rows))
    return outcome


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a reduced run for smoke tests")
    parser.add_argument("--out", default="out/sigmoid_relevances")
    args = parser.parse_args()
    kw = ({"iterations": 15, "samples": 40, "sigmoid_iterations": 5, "sigmoid_samples": 10}
          if args.quick else {})
    main(out=args.out, **kw)
