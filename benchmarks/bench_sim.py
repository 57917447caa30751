"""MuJoCo execution check timings on this machine: one table from one run.

The trajectories are those of ``examples/iiwa_mujoco_check.py``: 256 samples of the iiwa
ProMP after IK conditioning + RWPO (100 iterations x 256 samples, the example's full
size), each executed for 2 s at the model's 2 ms time step (1,001 steps) on the table
scene. Rows (median of ``--repeats`` runs after a warm-up; the RWPO run, which takes
longest, ``--rwpo-repeats`` times):

- the RWPO run that produced the trajectories: the first in the process (it compiles the
  kinematics kernel) and, the baseline of the last column, the median of the runs after it;
- :func:`torch_rwpo.sim.execute` on all 256 with 1 and 2 threads: resampling, the rollout,
  the end-effector reference (float64 :class:`Kinematics`) and the 256 reports;
- of which ``mujoco.rollout`` alone, with 1 and 2 threads.

Run::

    python benchmarks/bench_sim.py [--repeats 5] [--rwpo-repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics

import torch
from timing import median_seconds, seconds  # benchmarks/timing.py

from torch_rwpo.kinematics import Kinematics
from torch_rwpo.sim import execute, load_model
from torch_rwpo.sim.execute import initial_states, servo_setpoints
from torch_rwpo.sim.resample import resample
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.iiwa import IIWA_N_STEPS, iiwa_ik_rwpo, iiwa_table_scenario

N_TRAJECTORIES = 256
DURATION = 2.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rwpo-repeats", type=int, default=3)
    args = parser.parse_args()

    import mujoco
    import mujoco.rollout

    kin = Kinematics.iiwa14()
    scenario = iiwa_table_scenario(kin, seed=0)
    runs = []

    def rwpo():
        runs.append(iiwa_ik_rwpo(kin, scenario, iterations=100,
                                                                samples=256, seed=0)[0])

    t_first = seconds(rwpo)  # also the warm-up of the runs after it
    t_rwpo = statistics.median(seconds(rwpo) for _ in range(args.rwpo_repeats))
    trajectories = runs[-1].promp.sample(N_TRAJECTORIES, IIWA_N_STEPS,
                                         generator=torch.Generator().manual_seed(0))

    sim = load_model("table")
    q_ref, qd_ref = resample(trajectories.double().numpy(), DURATION, sim.timestep)
    states, control = initial_states(mujoco, sim, q_ref), servo_setpoints(sim, q_ref, qd_ref)
    n_steps = control.shape[0] * control.shape[1]
    rows = [["RWPO run (IK conditioning + RWPO, 100 it x 256), first", "-", t_first, "-",
             t_first / t_rwpo],
            ["RWPO run, warm: the baseline", "-", t_rwpo, "-", 1.0]]
    for threads in (1, 2):
        t = median_seconds(lambda th=threads: execute(
            trajectories, duration=DURATION, scene="table", threads=th), args.repeats)
        rows.append([f"execute, {N_TRAJECTORIES} x {DURATION:g} s", threads, t, n_steps / t,
                     t / t_rwpo])
    for threads in (1, 2):
        datas = [mujoco.MjData(sim.model) for _ in range(threads)]

        def rollout(datas=datas, threads=threads):
            with mujoco.rollout.Rollout(nthread=threads if threads > 1 else 0) as pool:
                pool.rollout(sim.model, datas, states, control)

        t = median_seconds(rollout, args.repeats)
        rows.append(["  of which mujoco.rollout", threads, t, n_steps / t, t / t_rwpo])

    print(f"MuJoCo {mujoco.__version__}, torch {torch.__version__}, {os.cpu_count()} CPUs "
          f"(load average {os.getloadavg()[0]:.1f} at the end); {N_TRAJECTORIES} "
          f"trajectories x {control.shape[1]} steps of {1e3 * sim.timestep:g} ms; median of "
          f"{args.repeats} runs (RWPO: {args.rwpo_repeats})")
    print(format_table(["step", "threads", "s", "simulated steps/s", "x RWPO run"], rows))


if __name__ == "__main__":
    main()
