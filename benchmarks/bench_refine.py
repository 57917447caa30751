"""Gradient refinement after RWPO on the iiwa demo task: via point distances before/after.

What it measures
----------------
For each seed, the iiwa demo task (:func:`torch_rwpo.tasks.iiwa.iiwa_table_scenario` with
that seed) is solved by the library's recipe (:func:`torch_rwpo.tasks.iiwa.iiwa_ik_rwpo`:
IK conditioning, then 100 iterations x 256 samples of RWPO with the length and jerk
penalties on the end-effector path), and its mean is then refined by
:func:`torch_rwpo.refine.refine_mean` (L-BFGS, 10 steps) through the same via points and
penalties, within the robot's joint limits (a penalty from 1 mrad inside them). Per via
point, the table gives:

``RWPO mean`` / ``refined mean``
    the end-effector distance (mm) of the mean trajectory (T = 100) before and after;
``RWPO samples`` / ``refined samples``
    the mean distance of 1,000 trajectories sampled from the distribution before and
    after (the covariance is kept, so the samples spread as before);

and per task whether the mean trajectory stays in the joint limits, its smallest distance
to them (rad), the L-BFGS steps and evaluations and the seconds of RWPO and of the
refinement. ``torch.set_num_threads(1)``.

How to run
----------
From the repository root::

    python benchmarks/bench_refine.py [--seeds 0 1 2 3]   # about 25 s per seed
"""

from __future__ import annotations

import argparse
import time

import torch

from torch_rwpo import Kinematics, Penalties
from torch_rwpo.refine import refine_mean
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.iiwa import (
    IIWA_N_STEPS,
    IIWA_PENALTIES,
    iiwa_ik_rwpo,
    iiwa_table_scenario,
)

NAMES = ("start", "grasp", "place")


def sample_distances(objectives, promp, seed: int) -> torch.Tensor:
    """``(O,)`` mean distance of 1,000 trajectories sampled from ``promp``."""
    traj = promp.sample(1000, IIWA_N_STEPS, generator=torch.Generator().manual_seed(seed))
    return torch.stack([obj(traj).mean() for obj in objectives])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    args = parser.parse_args()
    torch.set_num_threads(1)
    kin = Kinematics.iiwa14()
    penalties = Penalties(**IIWA_PENALTIES, map=kin.position)
    rows, tasks = [], []
    worst = 0.0
    for seed in args.seeds:
        scenario = iiwa_table_scenario(kin, seed=seed)
        objectives = scenario.objectives()
        tic = time.perf_counter()
        result, _ = iiwa_ik_rwpo(kin, scenario, seed=seed)
        rwpo_seconds = time.perf_counter() - tic
        out = refine_mean(result, objectives, n_steps=IIWA_N_STEPS, penalties=penalties,
                          limits=kin)
        before = sample_distances(objectives, result.promp, seed)
        after = sample_distances(objectives, out.promp, seed)
        for i, name in enumerate(NAMES):
            rows.append([seed, name, 1e3 * float(out.before[i]), 1e3 * float(out.after[i]),
                         1e3 * float(before[i]), 1e3 * float(after[i])])
        worst = max(worst, float(out.after.max()))
        tasks.append([seed, bool(out.within_limits_before), bool(out.within_limits),
                      float(out.clearance), out.steps, out.evaluations, rwpo_seconds,
                      out.seconds])
    print("iiwa demo task: the recipe's RWPO result, then refine_mean (L-BFGS) through the "
          "same via points and penalties, within the joint limits")
    print(format_table(["seed", "via point", "RWPO mean mm", "refined mean mm",
                        "RWPO samples mm", "refined samples mm"], rows))
    print()
    print(format_table(["seed", "in limits before", "in limits after", "clearance rad",
                        "steps", "evaluations", "RWPO s", "refine s"], tasks))
    print(f"\nworst refined via point: {1e3 * worst:.2g} mm")


if __name__ == "__main__":
    main()
