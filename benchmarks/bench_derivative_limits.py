"""Velocity limits as a cost: refine_mean with and without DerivativeLimits.

Ten seeded 2-DoF tasks: a ProMP near 0 and a via point about 1.3 away at mid-phase, which
the unconstrained mean reaches with a peak speed of ~1.7x the limit (4 units/s in 1 s).
``refine_mean`` (L-BFGS) with ``Penalties(costs=[DerivativeLimits(..., velocity=4,
margin=0.05, weight=10)])`` against the same without the cost. Rows: the peak speed of the
refined mean relative to the limit on a 20,001-step grid (``ProMP.derivative_trajectory``,
independent of the cost's own grid) and the distance to the via point.

Run::

    python benchmarks/bench_derivative_limits.py [--seeds 10]
"""

from __future__ import annotations

import argparse

import torch

from torch_rwpo import Penalties, ProMP, ViaPoint
from torch_rwpo.objectives import DerivativeLimits
from torch_rwpo.refine import refine_mean
from torch_rwpo.tables import format_table

FINE = 20001


def task(seed: int) -> tuple[ProMP, ViaPoint]:
    g = torch.Generator().manual_seed(seed)
    n_basis = 8
    mean = 0.05 * torch.randn(2 * n_basis, generator=g, dtype=torch.float64)
    promp = ProMP(2, n_basis, dtype=torch.float64).with_distribution(
        mean, 0.04 * torch.eye(2 * n_basis, dtype=torch.float64))
    target = torch.tensor([1.0, -0.8], dtype=torch.float64) + 0.1 * torch.randn(
        2, generator=g, dtype=torch.float64)
    return promp, ViaPoint(target, phase=0.5)


def peak_ratio(promp: ProMP, limits: DerivativeLimits) -> float:
    v = promp.derivative_trajectory(promp.mean, FINE, order=1, duration=limits.duration)
    return float((v.abs().amax(-2) / limits.limits[0]).max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args()
    rows, within = [], 0
    for seed in range(args.seeds):
        promp, vp = task(seed)
        limits = DerivativeLimits(promp, duration=1.0, velocity=4.0, margin=0.05, weight=10.0)
        free = refine_mean(promp, [vp], n_steps=40)
        kept = refine_mean(promp, [vp], n_steps=40, penalties=Penalties(costs=[limits]))
        ratio = peak_ratio(kept.promp, limits)
        within += ratio <= 1.0
        rows.append([seed, peak_ratio(free.promp, limits), float(free.after[0]), ratio,
                     float(kept.after[0])])
    print(format_table(["seed", "free peak / limit", "free via", "with cost peak / limit",
                        "with cost via"], rows))
    print(f"within the limit with the cost: {within}/{args.seeds}")


if __name__ == "__main__":
    main()
