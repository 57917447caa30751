"""Time scaling of the iiwa recipe within the iiwa 14's published joint speeds.

The recipe (:func:`torch_rwpo.tasks.iiwa.iiwa_ik_rwpo`: IK-conditioned ProMP, RWPO on
three task-space via points) gives a ProMP in phase. With KUKA's published LBR iiwa 14 R820
joint speeds (85, 85, 100, 75, 130, 135, 135 deg/s, which ``Kinematics.velocity_limits``
reads from the built-in URDF), :func:`torch_rwpo.timing.shortest_duration` picks the
duration for the mean and for every one of ``--samples`` sampled trajectories
(``fraction=1``). The check is independent of its peak search: the same samples'
velocities (``ProMP.derivative_trajectory``) on a grid of ``--fine`` steps, and a
bisection on that grid for the shortest duration at which all of them are within limits.

Targets (issue 28): every sampled trajectory within the limits at the chosen duration
(on the fine grid), and the chosen duration within 5% of the bisected shortest one.

Run::

    python benchmarks/bench_time_scaling.py [--seeds 3] [--iterations 100] [--samples 1000]
"""

from __future__ import annotations

import argparse
import math

import torch

from torch_rwpo import Kinematics
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.iiwa import iiwa_ik_rwpo, iiwa_table_scenario
from torch_rwpo.timing import shortest_duration


def fine_peak_ratio(promp, w: torch.Tensor, limits: torch.Tensor, n_fine: int) -> torch.Tensor:
    """``(S,)`` the largest |joint speed| / limit of each trajectory at duration 1 (phase
    units) on a grid of ``n_fine`` steps: at duration T it is this divided by T."""
    out = []
    for part in w.split(100):
        v = promp.derivative_trajectory(part.double(), n_fine, order=1)  # (s, T, 7)
        out.append((v.abs().amax(-2) / limits).amax(-1))
    return torch.cat(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=100)
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--fine", type=int, default=20001)
    args = parser.parse_args()
    kin = Kinematics.iiwa14()
    limits = kin.velocity_limits.double()
    print("iiwa 14 joint speed limits (deg/s):",
          ", ".join(f"{float(v):.0f}" for v in torch.rad2deg(limits)))
    rows = []
    for seed in range(args.seeds):
        scenario = iiwa_table_scenario(kin, seed=seed)
        result, distances = iiwa_ik_rwpo(kin, scenario, iterations=args.iterations, seed=seed)
        promp = result.promp.to(torch.float64)
        mean = shortest_duration(promp, velocity=limits)
        timing = shortest_duration(promp, velocity=limits, fraction=1.0,
                                   n_samples=args.samples,
                                   generator=torch.Generator().manual_seed(seed))
        w = promp.sample_weights(args.samples, generator=torch.Generator().manual_seed(seed))
        ratio = fine_peak_ratio(promp, w, limits, args.fine)  # the same samples
        chosen = float(timing.duration)
        within = int((ratio / chosen <= 1.0 + 1e-9).sum())
        # the shortest duration at which every sample is within limits on the fine grid,
        # by bisection (the closed form would be ratio.max(); bisect to check it)
        lo, hi = 1e-3, 1e3
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if bool((ratio / mid > 1.0).any()) else (lo, mid)
        rows.append([seed, 1e3 * float(distances.max()), float(mean.duration), chosen, hi,
                     100 * (chosen / hi - 1), f"{within}/{args.samples}"])
        print(timing.report())
    print(format_table(["seed", "worst via point mm", "mean s", "all samples s",
                        "bisected s", "excess %", "within"], rows))


if __name__ == "__main__":
    main()
