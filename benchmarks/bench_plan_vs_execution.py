"""Plan against execution: RWPO's via point distances beside MuJoCo's, on task-space families.

For every task of the task-space families (the iiwa 14 family of
:mod:`torch_rwpo.tasks.families`, and issue 24's gen3 route on the gen3-like test arm with
seeds 0-7), RWPO runs at the family's budget, then :func:`torch_rwpo.sim.execute` runs the
optimised mean trajectory (the check's 5 s, the robot's own file, the check's scene) and the table
prints, per family, the worst difference between a via point's executed distance and its
planned one (the commanded path's), the worst planned and executed distances, and how many
tasks agree within 1 mm.

Run::

    MUJOCO_GL=egl python benchmarks/bench_plan_vs_execution.py [--seeds N]
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
import torch

from torch_rwpo import RWPO, UnreachedWarning
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.sim import execute
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.families import iiwa_task_space

GEN3 = Path(__file__).resolve().parents[1] / "tests" / "data" / "robots" / "gen3_like.xml"
GEN3_TARGETS = ([0.35, -0.20, 1.00], [0.10, -0.45, 0.85], [-0.30, -0.25, 1.00])


def iiwa_rows(seed: int):
    """The optimised mean and the via points of the iiwa family's task ``seed``."""
    from torch_rwpo.kinematics import Kinematics

    kin = Kinematics.iiwa14()
    task = iiwa_task_space(seed, kinematics=kin)
    opt = RWPO(task.promp, task.objectives, samples=task.samples, n_steps=task.n_steps,
               penalties=task.penalties, generator=torch.Generator().manual_seed(seed))
    result = opt.run(task.iterations)
    return result.promp.mean_trajectory(task.n_steps), task.via_points, kin


def gen3_rows(seed: int):
    """Issue 24's gen3 route (a at 0, b without a phase, c at 1) with the command line's
    recipe, seeded."""
    import dataclasses
    import tempfile

    from torch_rwpo.app.config import load_config
    from torch_rwpo.app.runner import run_config

    names = "abc"
    text = (f'name = "gen3"\nseed = {seed}\n[demos]\nscenario = "workspace"\n[robot]\n'
            f'mjcf = "{GEN3}"\nend_link = "pinch"\n')
    for name, target, phase in zip(names, GEN3_TARGETS, (0.0, None, 1.0), strict=True):
        text += f'[[via_points]]\nname = "{name}"\ntarget = {list(target)}\n'
        text += "" if phase is None else f"phase = {phase}\n"
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "gen3.toml"
        path.write_text(text)
        config = dataclasses.replace(load_config(path), out=Path(folder) / "out")
        outcome = run_config(config)
    r = outcome.result
    vias = [ViaPoint(t, phase=z, name=n) for t, z, n in
            zip(r.targets, r.phases, r.objective_names, strict=True)]
    return r.promp.mean_trajectory(r.n_steps), vias, outcome.kinematics


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=None, help="tasks per family")
    args = parser.parse_args()
    torch.set_num_threads(1)
    warnings.simplefilter("ignore", UnreachedWarning)
    warnings.simplefilter("ignore", UserWarning)
    families = {"iiwa 14, task space": (iiwa_rows, 16, "table"),
                "gen3-like, issue 24's route": (gen3_rows, 8, "empty")}
    rows = []
    for family, (build, n, scene) in families.items():
        gaps, planned, executed, agree = [], [], [], 0
        for seed in range(n if args.seeds is None else args.seeds):
            mean, vias, kin = build(seed)
            report = execute(mean, duration=5.0, scene=scene, robot=kin, via_points=vias)
            gap = float(np.abs(report.via_distances - report.via_planned).max())
            gaps.append(gap)
            planned.append(float(report.via_planned.max()))
            executed.append(float(report.via_distances.max()))
            agree += gap <= 1e-3
        rows.append([family, f"{agree}/{len(gaps)}", f"{1e3 * max(gaps):.3f}",
                     f"{1e3 * float(np.median(gaps)):.3f}", f"{1e3 * max(planned):.3f}",
                     f"{1e3 * max(executed):.3f}"])
    print(format_table(["family", "within 1 mm", "worst gap (mm)", "median gap (mm)",
                        "worst planned (mm)", "worst executed (mm)"], rows))


if __name__ == "__main__":
    main()
