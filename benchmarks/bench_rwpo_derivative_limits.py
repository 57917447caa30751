"""Velocity limits as an RWPO cost: which weight and margin reach the via point within them.

The seeded 2-DoF tasks of ``bench_derivative_limits.py`` (K = 8, duration 1 s): a ProMP
near 0 and a via point about 1.3 away at mid-phase, which RWPO without limits reaches
with a peak speed of 2-5x the limit.
RWPO (60 iterations x 60 samples, PCC relevance, relative temperature) with
``Penalties(costs=[DerivativeLimits(..., velocity=limit, ...)])`` at several limits, for
the default (``weight="auto"``, ``margin=0.1``), fixed weights, and no limit. A task is
solved when the mean passes within 1% of the task's scale of the via point (RWPO's
``reach_tolerance``) AND its peak speed on a 4001-step grid
(``ProMP.derivative_trajectory``, independent of the cost's grid) is within the limit.

Run::

    python benchmarks/bench_rwpo_derivative_limits.py [--seeds 10] [--limits 3 4 6]
"""

from __future__ import annotations

import argparse
import warnings

import torch
from bench_derivative_limits import task  # the same tasks (this script's folder)

from torch_rwpo import RWPO, Penalties
from torch_rwpo.objectives import DerivativeLimits
from torch_rwpo.tables import format_table

FINE = 4001
#: (label, keywords of DerivativeLimits or None for no limit)
SETTINGS = [("no limit", None), ("default (auto, margin 0.1)", {}),
            ("weight 100, margin 0.1", {"weight": 100.0, "margin": 0.1}),
            ("weight 1, margin 0.1", {"weight": 1.0, "margin": 0.1}),
            ("weight 0.1, margin 0.1", {"weight": 0.1, "margin": 0.1})]


def solve(seed: int, limit: float, options: dict | None) -> tuple[float, float]:
    """(via distance / task scale, peak speed / limit) of the optimised mean."""
    promp, vp = task(seed)
    penalties = None if options is None else Penalties(
        costs=[DerivativeLimits(promp, duration=1.0, velocity=limit, **options)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unreached via points are counted here
        result = RWPO(promp, [vp], samples=60, n_steps=50, penalties=penalties,
                      generator=torch.Generator().manual_seed(seed)).run(60)
    mean = result.promp
    scale = float((promp.mean_trajectory(101)[50] - vp.target).norm())
    distance = float((mean.mean_trajectory(101)[50] - vp.target).norm()) / scale
    speed = mean.derivative_trajectory(mean.mean, FINE, order=1, duration=1.0).abs().amax()
    return distance, float(speed) / limit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--limits", type=float, nargs="+", default=[3.0, 4.0, 6.0])
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for limit in args.limits:
        for label, options in SETTINGS:
            runs = [solve(seed, limit, options) for seed in range(args.seeds)]
            solved = sum(d <= 0.01 and v <= 1.0 for d, v in runs)
            rows.append([f"{limit:g}", label, f"{solved}/{args.seeds}",
                         sum(d <= 0.01 for d, _ in runs), sum(v <= 1.0 for _, v in runs),
                         max(d for d, _ in runs), max(v for _, v in runs)])
    print(format_table(["limit", "setting", "solved", "via reached", "within limit",
                        "worst via / scale", "worst peak / limit"], rows))


if __name__ == "__main__":
    main()
