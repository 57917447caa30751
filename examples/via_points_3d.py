"""
3D, 3 via points: RWPO with PCC relevances against plain RWR (thesis 2.2, Fig. 2.1-2.3)
=======================================================================================

Ten synthetic demonstrations on a ~1 m scale; via points at the start, the middle and the
end of the path. Both methods run 60 iterations x 120 samples per via point (RWPO's
defaults otherwise) for several seeds; the table gives the mean distance of 1,000
trajectories sampled from each optimised ProMP to every via point, and the standard
deviation the optimised distribution keeps (averaged over time and DoFs).

With the update of the RWPO authors (the variance around the mean the samples were drawn
from) and a temperature relative to the spread of the costs, plain RWR reaches these via
points too, unlike in the thesis' Fig. 2.2 (b). What the relevances buy is the
distribution: plain RWR shrinks every weight's variance until the whole distribution is a
single trajectory, RWPO shrinks only the variances that matter for a via point and keeps
the demonstrations' variability elsewhere (which haptic guidance, for one, uses).

Run::

    python examples/via_points_3d.py [--quick] [--out out/via_points_3d]

Figures: ``relevances.png`` (Fig. 2.1), ``samples.png`` (Fig. 2.2 a/b) and
``learning_curves.png`` (Fig. 2.3).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from matplotlib.figure import Figure

from torch_rwpo import RWPO
from torch_rwpo.plotting import plot_learning_curves, plot_relevances, plot_trajectories_3d
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.scenarios import cartesian_scenario

METHODS = {"RWPO (PCC)": "pcc", "plain RWR": "uniform"}


def main(*, iterations: int = 60, samples: int = 120, seeds=(1, 2, 3, 4, 5),
         out: str | Path = "out/via_points_3d") -> dict:
    """Run the comparison; returns ``{method: (n_via_points,) mean sample distances}`` and
    ``{"std " + method: the optimised distribution's mean trajectory std}``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scenario = cartesian_scenario(3)
    promp = scenario.promp()
    distances, last, rows = {}, {}, []
    for label, relevance in METHODS.items():
        per_seed, stds = [], []
        for seed in seeds:
            opt = RWPO(promp, scenario.objectives(), samples=samples, n_steps=80,
                       relevance=relevance, generator=torch.Generator().manual_seed(seed))
            result = opt.run(iterations)
            per_seed.append(result.report.distance)  # 1,000 samples of the optimised ProMP
            stds.append(float(result.promp.std_trajectory(80).mean()))
        distances[label] = d = torch.stack(per_seed).mean(0)
        distances[f"std {label}"] = std = sum(stds) / len(stds)
        last[label] = result
        rows.append([label, *(1e3 * d).tolist(), 1e3 * float(d.max()), 1e3 * std,
                     result.seconds * 1e3])
    print(scenario.name, f"- {iterations} it x {samples} samples, mean over {len(seeds)} seeds; "
          f"the fitted ProMP's std: {1e3 * float(promp.std_trajectory(80).mean()):.1f} mm")
    print(format_table(["method", "via 1 mm", "via 2 mm", "via 3 mm", "worst mm",
                        "std kept mm", "ms/run"], rows))

    rwpo = last["RWPO (PCC)"]
    plot_relevances(rwpo.relevances, n_dofs=3, names=rwpo.objective_names,
                    dof_names=["x", "y", "z"],
                    title="PCC relevances (threshold-rescaled)").savefig(out / "relevances.png")
    fig = Figure(figsize=(11, 5), layout="constrained")
    gen = torch.Generator().manual_seed(0)
    for i, (label, result) in enumerate(last.items()):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        plot_trajectories_3d(result.promp.sample(10, 80, generator=gen), demos=scenario.demos,
                             via_points=scenario.via_points, title=label, unit="m", ax=ax)
    fig.savefig(out / "samples.png")
    plot_learning_curves(rwpo, unit="mm", scale=1e3, title="RWPO").savefig(
        out / "learning_curves.png")
    return distances


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a reduced run for smoke tests")
    parser.add_argument("--out", default="out/via_points_3d")
    args = parser.parse_args()
    kw = {"iterations": 20, "samples": 60, "seeds": (1,)} if args.quick else {}
    main(out=args.out, **kw)
