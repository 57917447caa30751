"""
KUKA iiwa 14: a 7-DoF joint-space ProMP through 3D task-space via points (thesis chapter 4)
===========================================================================================

Ten synthetic joint-space demonstrations move the end effector above a table; the via
points are given in 3D - start (phase 0), grasp (closest approach) and place (phase 1) -
and every RWPO iteration maps all sampled trajectories through the robot's forward
kinematics in one batched call, which the thesis could not afford (MoveIt took about two
minutes per via point). Length and jerk penalties beta_1 = 0.15, beta_2 = 100 (thesis
3.2.3). Three ways are compared:

- IK conditioning, then RWPO (the default, the thesis' future work, 4.3.1): inverse
  kinematics turns each 3D via point into a 7D via point for Gaussian conditioning;
  RWPO then optimises the task-space distances and the penalties. Every via point is
  reached within a millimetre or two.
- RWPO directly on the task-space via points: the grasp, which the demonstrations miss
  by ~8 cm, is approached but not reached (the thesis' 4.4.1 saw the same with 7D via
  points);
- two sub-tasks, start -> grasp and grasp -> place, each learned from the demonstrations
  cut at the grasp (thesis 4.4.2).

Run::

    python examples/iiwa_via_points.py [--quick] [--out out/iiwa_via_points]

Figures: ``end_effector_paths.png`` (sampled end-effector paths of the default method with
the robot drawn at the start, the middle and the end) and ``relevances.png``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from torch_rwpo import ProMP
from torch_rwpo.demos import cut_demos
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.plotting import plot_relevances, plot_robot_paths
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.iiwa import (
    IIWA_COV_FLOOR,
    IIWA_ITERATIONS,
    IIWA_N_BASIS,
    IIWA_N_STEPS,
    IIWA_SAMPLES,
    iiwa_ik_rwpo,
    iiwa_promp,
    iiwa_table_scenario,
    optimise_task,
)


def within_limits(kin: Kinematics, traj: torch.Tensor) -> bool:
    lower, upper = kin.joint_limits
    return bool(((traj >= lower) & (traj <= upper)).all())


def main(*, iterations: int = IIWA_ITERATIONS, samples: int = IIWA_SAMPLES, seed: int = 0,
         out: str | Path = "out/iiwa_via_points") -> dict:
    """Run the three methods; returns ``{method: {"distances": (3,), "within_limits": bool,
    "seconds": float, "mean": (T, 7)}}`` (the method's mean joint trajectory) and, under
    ``"result"``, the default method's RWPOResult."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kin = Kinematics.iiwa14()
    scenario = iiwa_table_scenario(kin, seed=seed)
    promp = iiwa_promp(scenario)
    objectives = scenario.objectives()
    report = {}

    tic = time.perf_counter()
    after_ik, d = iiwa_ik_rwpo(kin, scenario, promp=promp, iterations=iterations,
                               samples=samples,
                                      seed=seed)
    report["IK conditioning + RWPO"] = {
        "distances": d, "seconds": time.perf_counter() - tic,
        "within_limits": within_limits(kin, after_ik.promp.mean_trajectory(IIWA_N_STEPS)),
        "mean": after_ik.promp.mean_trajectory(IIWA_N_STEPS)}

    tic = time.perf_counter()
    direct, d = optimise_task(kin, promp, objectives, iterations=iterations, samples=samples,
                         seed=seed)
    report["RWPO, task space"] = {
        "distances": d, "seconds": time.perf_counter() - tic,
        "within_limits": within_limits(kin, direct.promp.mean_trajectory(IIWA_N_STEPS)),
        "mean": direct.promp.mean_trajectory(IIWA_N_STEPS)}

    # two sub-tasks from demonstrations cut where they pass closest to the grasp
    tic = time.perf_counter()
    start, grasp, place = scenario.via_points
    halves = {"start -> grasp": (cut_demos(scenario.demos, grasp, map=kin.position,
                                           keep="before"), start, grasp),
              "grasp -> place": (cut_demos(scenario.demos, grasp, map=kin.position,
                                           keep="after"), grasp, place)}
    sub_distances, sub_paths = [], []
    for name, (demos, first, last) in halves.items():
        sub = ProMP(7, 14, cov_floor=IIWA_COV_FLOOR).fit(demos)
        sub_objectives = [ViaPoint(first, phase=0.0, map=kin.position, name=f"{name}: first"),
                          ViaPoint(last, phase=1.0, map=kin.position, name=f"{name}: last")]
        result, d = optimise_task(kin, sub, sub_objectives, iterations=iterations,
                             samples=samples, seed=seed)
        sub_distances.append(d)
        sub_paths.append(result.promp.mean_trajectory(IIWA_N_STEPS // 2))
    joined = torch.cat(sub_paths)
    # start, grasp (the seam: the worse of the two halves' ends), place
    d = torch.stack([sub_distances[0][0], torch.maximum(sub_distances[0][1],
                                                        sub_distances[1][0]),
                     sub_distances[1][1]])
    report["two sub-tasks (cut demos)"] = {"distances": d,
                                           "seconds": time.perf_counter() - tic,
                                           "within_limits": within_limits(kin, joined),
                                           "mean": joined}

    rows = [[label, *(1e3 * r["distances"]).tolist(), 1e3 * float(r["distances"].max()),
             r["within_limits"], r["seconds"]] for label, r in report.items()]
    print(f"{scenario.name}: {iterations} it x {samples} samples, K = {IIWA_N_BASIS}, "
          f"T = {IIWA_N_STEPS}; mean end-effector distance (mm) of 1,000 sampled "
          f"trajectories")
    print(format_table(["method", "start (mm)", "grasp (mm)", "place (mm)", "worst (mm)",
                        "mean in limits", "s"],
                       rows))
    report["result"] = after_ik

    gen = torch.Generator().manual_seed(0)
    plot_robot_paths(kin, after_ik.promp.sample(8, IIWA_N_STEPS, generator=gen),
                     demos=scenario.demos, via_points=scenario.via_points,
                     via_names=scenario.names,
                     title="iiwa: IK conditioning + RWPO").savefig(
        out / "end_effector_paths.png")
    plot_relevances(after_ik.relevances, n_dofs=7, names=after_ik.objective_names,
                    dof_names=kin.joint_names, phases=after_ik.phases,
                    title="iiwa: PCC relevances").savefig(out / "relevances.png")
    return report


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a reduced run for smoke tests")
    parser.add_argument("--out", default="out/iiwa_via_points")
    args = parser.parse_args()
    kw = {"iterations": 30, "samples": 96} if args.quick else {}
    main(out=args.out, **kw)
