"""
KUKA iiwa 14: execute the RWPO-optimised trajectories in MuJoCo (thesis 4.4.3)
==============================================================================

The thesis ran its learnt trajectories in gazebo and saw the robot reach every via point.
Here the trajectories of ``iiwa_via_points.py``'s best method - a joint-space ProMP
(K = 21, covariance floor 1e-2) fitted to the table scenario's demonstrations, conditioned
on the IK solutions of the 3 task-space via points, then optimised by RWPO with the length
and jerk penalties - are tracked by the iiwa's position servos in MuJoCo
(:mod:`torch_rwpo.sim`) on the disentangling table of ``torch_rwpo/robots/scenes/table.xml``: the
mean trajectory and a few samples, each over 5 s. The table reports, per trajectory, the
distance of the *executed* end effector to the start, grasp and place, the tracking error,
contacts with the table and the U/S shapes, joint limit violations and stability.

Run::

    python examples/iiwa_mujoco_check.py [--quick] [--out out/iiwa_mujoco_check]

Pictures: ``grasp.png`` (the mean trajectory at its closest approach to the grasp) and
``execution.gif`` (the whole mean trajectory, in real time).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering: before MuJoCo is imported

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

from torch_rwpo import ViaPoint  # noqa: E402
from torch_rwpo.kinematics import Kinematics  # noqa: E402
from torch_rwpo.sim import execute, format_reports, save_gif, save_png  # noqa: E402
from torch_rwpo.tasks.iiwa import (  # noqa: E402
    IIWA_ITERATIONS,
    IIWA_N_STEPS,
    IIWA_SAMPLES,
    IIWA_TASK_NAMES,
    iiwa_ik_rwpo,
    iiwa_table_scenario,  # noqa: E402
)

#: Seconds for one trajectory (its joint velocities stay within their limits: the report
#: checks it).
DURATION = 5.0
VIA_NAMES = IIWA_TASK_NAMES


def main(*, iterations: int = IIWA_ITERATIONS, samples: int = IIWA_SAMPLES,
         n_executed_samples: int = 4, seed: int = 0, gif_frames: int = 50,
         out: str | Path = "out/iiwa_mujoco_check"):
    """Optimise, execute the mean and ``n_executed_samples`` samples; returns their reports
    (the mean's first)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kin = Kinematics.iiwa14()
    scenario = iiwa_table_scenario(kin, seed=seed)
    result, distances = iiwa_ik_rwpo(kin, scenario, iterations=iterations, samples=samples,
                                     seed=seed)
    n_steps = IIWA_N_STEPS
    mean = result.promp.mean_trajectory(n_steps)  # (T, 7)
    sampled = result.promp.sample(n_executed_samples, n_steps,
                                  generator=torch.Generator().manual_seed(seed))  # (S, T, 7)
    via = [ViaPoint(v.target, phase=v.phase, name=name)
           for v, name in zip(scenario.objectives(), VIA_NAMES, strict=True)]
    reports = execute(torch.cat([mean[None], sampled]), duration=DURATION, scene="table",
                      via_points=via)

    print(f"{scenario.name}: IK conditioning + RWPO, {iterations} it x {samples} samples; "
          f"mean distance of 1,000 sampled trajectories (kinematic, mm): "
          + ", ".join(f"{n} {1e3 * d:.2f}" for n, d in zip(VIA_NAMES, distances.tolist(),
                                                          strict=True)))
    print(f"Executed in MuJoCo on the table scene, {DURATION:g} s per trajectory "
          f"(passed: {reports[0].thresholds.describe()})")
    print(format_reports(reports, ["mean"] + [f"sample {i + 1}"
                                              for i in range(n_executed_samples)]))
    for name, report in zip(["mean"] + [f"sample {i + 1}" for i in range(n_executed_samples)],
                            reports, strict=True):
        for failure in report.failures:
            print(f"  {name}: {failure}")

    grasp = reports[0].via_points[VIA_NAMES.index("grasp")]
    t_grasp = reports[0].time[np.argmin(np.linalg.norm(reports[0].ee_path - grasp, axis=-1))]
    save_png(reports[0], out / "grasp.png", time=float(t_grasp), width=640, height=480)
    save_gif(reports[0], out / "execution.gif", n_frames=gif_frames, width=400, height=300)
    return reports


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a reduced run for smoke tests")
    parser.add_argument("--out", default="out/iiwa_mujoco_check")
    args = parser.parse_args()
    kw = {"iterations": 30, "samples": 96, "n_executed_samples": 2, "gif_frames": 20} \
        if args.quick else {}
    main(out=args.out, **kw)
