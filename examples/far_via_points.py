"""
Via points far from the demonstrations: plain and rescaled PCC (thesis 3.1.2, Fig. 3.8)
=======================================================================================

Four via points 0.1-0.25 m off the demonstrations. As in the thesis, the PCC relevances
come from 100,000 sampled trajectories (so their noise does not get rescaled into
relevance), are computed once, and the policy optimisation runs 120 iterations x 240
samples with length and jerk penalties. Plain PCCs rarely reach 1 and the samples "stick"
to the demonstrations; rescaling them (divide by the maximum, or multiply by
``s = 2 n_viapoints`` and clip at 1) explores more and gets closer to the hardest via
point, the threshold rescaling (RWPO's default) all the way.

The penalties are a twentieth of the thesis' beta_1 = 0.1, beta_2 = 1000: penalties trade
via point distance for shorter, smoother paths, and at RWPO's relative temperature the
thesis' weights leave the hardest via point centimetres short (the run's
:class:`~torch_rwpo.diagnostics.UnreachedWarning` says so).

Run::

    python examples/far_via_points.py [--quick] [--out out/far_via_points]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from torch_rwpo import RWPO, Penalties
from torch_rwpo.plotting import plot_relevances, plot_trajectories_3d
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.scenarios import cartesian_scenario

RESCALES = {"PCC": "none", "PCC / max": "max", "PCC, threshold": "threshold"}
#: A twentieth of the thesis' 3D penalties (beta_1 = 0.1, beta_2 = 1000).
PENALTIES = Penalties(length=0.005, jerk=50.0)


def main(*, iterations: int = 120, samples: int = 240, relevance_samples: int = 100_000,
         seeds=(1, 2, 3), out: str | Path = "out/far_via_points") -> dict:
    """Run the three rescalings; returns ``{label: (n_via_points,) mean sample distances}``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scenario = cartesian_scenario(4, far=True)
    promp = scenario.promp()
    distances, rows = {}, []
    for label, rescale in RESCALES.items():
        per_seed = []
        for seed in seeds:
            opt = RWPO(promp, scenario.objectives(), samples=samples, n_steps=80,
                       relevance=PCCRelevance(samples=relevance_samples, rescale=rescale),
                       penalties=PENALTIES,
                       generator=torch.Generator().manual_seed(seed))
            result = opt.run(iterations)
            per_seed.append(result.report.distance)  # 1,000 samples of the optimised ProMP
        d = torch.stack(per_seed).mean(0)
        distances[label] = d
        rows.append([label, *(1e3 * d).tolist(), result.relevance_seconds, result.seconds])
        name = rescale
        plot_relevances(result.relevances, n_dofs=3, names=result.objective_names,
                        dof_names=["x", "y", "z"], title=f"far via points: {label}").savefig(
            out / f"relevances_{name}.png")
        plot_trajectories_3d(result.promp.sample(10, 80,
                                                 generator=torch.Generator().manual_seed(0)),
                             demos=scenario.demos, via_points=scenario.via_points,
                             title=f"far via points: {label}", unit="m").savefig(
            out / f"samples_{name}.png")
    print(f"{scenario.name} - {iterations} it x {samples} samples, PCC from "
          f"{relevance_samples} samples, mean over {len(seeds)} seeds")
    print(format_table(["relevance", "via 1 (mm)", "via 2 (mm)", "via 3 (mm)", "via 4 (mm)",
                        "relevance s", "total s"], rows))
    return distances


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a reduced run for smoke tests")
    parser.add_argument("--out", default="out/far_via_points")
    args = parser.parse_args()
    kw = ({"iterations": 30, "samples": 80, "relevance_samples": 20_000, "seeds": (1,)}
          if args.quick else {})
    main(out=args.out, **kw)
