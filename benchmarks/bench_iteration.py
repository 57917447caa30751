"""RWPO's time per iteration against a baseline checkout, in fresh processes taken in turns.

Rows (warm runs: each process builds the task, runs it once untimed, then times
``--repeats`` runs of each length; one thread, float32, CPU; median over the processes).
The time per iteration is the marginal one: the fastest run of twice the iterations less
the fastest run of them, over their number, so the run's fixed costs (the final report
of 1,000 sampled trajectories) are left out, and a busy moment of the machine, which
only ever slows a run, does not count:

- ``iiwa recipe``: the demo's task space run (IK-conditioned ProMP, 100 iterations x 256
  samples x 100 steps, 3 via points, the grasp without a phase between two phased ones,
  length and jerk penalties through the kinematics);
- ``3D, no phases``: the thesis' 3D task with 3 via points without a phase, 60 iterations
  x 120 samples x 80 steps (all three on the route);
- ``3D, mixed``: the thesis' 3D task with 4 via points, the first at phase 0, the last at
  phase 1, the two between without (the route with phased neighbours), 60 x 120 x 80.

Relevances are given (uniform), so the rows time the iterations alone. The ratio is this
checkout's time over the baseline's, measured in the same run.

Run::

    python benchmarks/bench_iteration.py --baseline ../other-checkout [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

WORKER = r"""
import json, statistics, sys, time, warnings
import torch
warnings.simplefilter("ignore")
torch.set_num_threads(1)
from torch_rwpo import RWPO
from torch_rwpo.objectives import Penalties, ViaPoint

def iiwa():
    from torch_rwpo.kinematics import Kinematics
    from torch_rwpo.tasks.iiwa import (IIWA_PENALTIES, iiwa_promp, iiwa_table_scenario,
                                       ik_conditioned)
    kin = Kinematics.iiwa14()
    sc = iiwa_table_scenario(kin, seed=0)
    promp = ik_conditioned(iiwa_promp(sc), kin, sc.via_points, sc.phases, n_steps=100)
    vias = [ViaPoint(v, phase=z, map=kin.position) for v, z in zip(sc.via_points, sc.phases)]
    return promp, vias, dict(samples=256, n_steps=100,
                             penalties=Penalties(**IIWA_PENALTIES, map=kin.position)), 100

def free_3d():
    from torch_rwpo.tasks.families import thesis_3d
    t = thesis_3d(0, n_via_points=3)
    return t.promp, t.objectives, dict(samples=t.samples, n_steps=t.n_steps), t.iterations

def mixed_3d():
    from torch_rwpo.tasks.families import thesis_3d
    t = thesis_3d(0, n_via_points=4)
    vias = [ViaPoint(v.target, phase=z) for v, z in zip(t.objectives, (0.0, None, None, 1.0))]
    return t.promp, vias, dict(samples=t.samples, n_steps=t.n_steps), t.iterations

promp, objectives, options, iterations = {"iiwa recipe": iiwa, "3D, no phases": free_3d,
                                          "3D, mixed": mixed_3d}[sys.argv[1]]()
relevance = torch.ones(len(objectives), promp.n_weights)

def seconds(n):
    opt = RWPO(promp, objectives, relevance=relevance,
               generator=torch.Generator().manual_seed(0), **options)
    tic = time.perf_counter()
    opt.run(n)
    return time.perf_counter() - tic

# the marginal cost, without the run's fixed costs (its final report): the fastest run of
# twice the iterations less the fastest run of them, over their number (the fastest of
# several is what a busy moment cannot inflate)
seconds(iterations)
short, long = [], []
for _ in range(int(sys.argv[2])):
    short.append(seconds(iterations))
    long.append(seconds(2 * iterations))
print(json.dumps((min(long) - min(short)) / iterations))
"""

ROWS = ("iiwa recipe", "3D, no phases", "3D, mixed")


def per_iteration(checkout: Path, row: str, repeats: int) -> float:
    """Seconds per iteration of ``row`` with the torch_rwpo of ``checkout``, in a fresh
    process."""
    env = {**os.environ, "PYTHONPATH": str(checkout), "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", WORKER, row, str(repeats)], env=env,
                         capture_output=True, text=True, check=True, cwd=checkout)
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="another checkout")
    parser.add_argument("--rounds", type=int, default=3, help="process pairs per row")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per process")
    args = parser.parse_args()
    here = Path(__file__).resolve().parent.parent
    print(f"{'row':<16}{'this (ms/it)':>14}{'baseline (ms/it)':>18}{'ratio':>8}")
    for row in ROWS:
        mine, base = [], []
        for _ in range(args.rounds):  # in turns: a busy moment hits both
            mine.append(per_iteration(here, row, args.repeats))
            base.append(per_iteration(args.baseline.resolve(), row, args.repeats))
        m, b = statistics.median(mine), statistics.median(base)
        print(f"{row:<16}{1e3 * m:>14.3f}{1e3 * b:>18.3f}{m / b:>8.3f}")


if __name__ == "__main__":
    main()
