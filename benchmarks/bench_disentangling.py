"""The iiwa disentangling task (issue 27): how many seeded variants are solved clear of the
scene.

Each variant (``torch_rwpo.tasks.disentangling.disentangling_variant(seed)``) moves both
U-shapes (with their S-shapes) by up to 3 cm on the table; its demonstrations reach the
S-shape from below and sweep the wrist through the U-shape's bar. ``solve_disentangling``
(the default ``DisentanglingSettings``, float32) plans start, grasp and place. A variant is
solved when

- every via point is within 1 cm of the planned mean's end-effector path;
- the mean is collision-free in torch on the variant's full scene (every geom of the file,
  the table's boxes included: ``Clearance(robot, variant.scene(), ignore=excluded)``, at
  the steps) and on the planning scene;
- at least 95% of 1,000 trajectories sampled from the planned ProMP are collision-free in
  torch at the steps, on the planning scene (the table's geoms bounded by the half space
  below its top, so that this is the stricter test);
- MuJoCo (``check_in_mujoco``: the mean tracked by the servos over 8 s on the variant's
  scene file) reports no contact.

The table also says whether the demonstrations' mean collided (the task's premise) and the
seconds per variant (wall time of fitting, conditioning, RWPO and refinement; noisy on a
shared machine).

``--overhead N`` times instead, on the first N variants (medians, wall time, one thread):
the clearance cost on one RWPO update's configurations (3 objectives x 60 samples x 30
steps) unsplit on the full scene, unsplit on the planning scene and split
(``task_clearance``), and ``solve_disentangling`` with and without the clearance costs
(``weight=0``: the same RWPO run and refinement without them).

Run::

    MUJOCO_GL=egl python benchmarks/bench_disentangling.py [--variants 50] [--first 0]
    python benchmarks/bench_disentangling.py --overhead 3
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace

import torch

from torch_rwpo.collision import Clearance, RobotCollision
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.disentangling import (
    DisentanglingSettings,
    check_in_mujoco,
    disentangling_variant,
    solve_disentangling,
)

SAMPLES = 1000
SAMPLE_RATE = 0.95
VIA_TOLERANCE = 0.01


def evaluate(kin, robot, seed: int, directory: str) -> dict:
    variant = disentangling_variant(seed)
    solution = solve_disentangling(kin, variant, robot=robot, seed=seed)
    full = Clearance(robot, variant.scene(), ignore=solution.clearance.excluded)
    demo = full.report(solution.demo_mean)
    mean = full.report(solution.mean)
    planned = float(solution.clearance.min_distance(solution.mean))
    samples = solution.sample(SAMPLES, generator=torch.Generator().manual_seed(seed))
    free = float((solution.clearance.min_distance(samples) > 0).double().mean())
    report = check_in_mujoco(solution, directory)
    via = float(solution.via_distances.max())
    ok = (via <= VIA_TOLERANCE and mean.collision_free and planned > 0
          and free >= SAMPLE_RATE and not report.contacts)
    return {"seed": seed, "demo collides": not demo.collision_free,
            "demo depth": min(demo.clearance), "via": via, "mean clearance": min(mean.clearance),
            "planned clearance": planned, "free": free, "contacts": len(report.contacts),
            "seconds": solution.seconds, "ok": ok}


def _seconds(costs, q: torch.Tensor, repeats: int = 3) -> float:
    """Median wall time of the summed ``costs`` on trajectories ``q``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        sum(c(q) for c in costs)
        times.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2]


def overhead(kin, robot, seeds) -> None:
    settings = DisentanglingSettings()
    rows = []
    for seed in seeds:
        variant = disentangling_variant(seed)
        with_costs = solve_disentangling(kin, variant, robot=robot, seed=seed)
        without = solve_disentangling(kin, variant, robot=robot, seed=seed,
                                      settings=replace(settings, weight=0.0))
        q = with_costs.sample(3 * settings.samples,
                              generator=torch.Generator().manual_seed(seed))
        excluded = with_costs.clearance.excluded
        full = Clearance(robot, variant.scene(), ignore=excluded)
        planning = Clearance(robot, variant.planning_scene(), ignore=excluded)
        split = with_costs.clearance.costs
        with torch.no_grad():
            t_full = _seconds([full], q)
            t_planning = _seconds([planning], q)
            t_split = _seconds(split, q)
        rows.append([seed, 1e3 * t_full, 1e3 * t_planning, 1e3 * t_split, t_full / t_split,
                     without.seconds, with_costs.seconds,
                     with_costs.seconds / without.seconds,
                     1e3 * float(without.via_distances.max()),
                     1e3 * min(full.report(without.mean).clearance)])
    print(format_table(["variant", "full scene (ms)", "planning scene (ms)", "split (ms)",
                        "full / split", "solve without (s)", "solve with (s)", "ratio",
                        "without: farthest via (mm)", "without: clearance (mm)"], rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=50)
    parser.add_argument("--first", type=int, default=0, help="seed of the first variant")
    parser.add_argument("--overhead", type=int, default=0,
                        help="time the clearance costs on this many variants instead")
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(1)
    kin = Kinematics.iiwa14()
    robot = RobotCollision.from_kinematics(kin)
    print(f"settings: {DisentanglingSettings()}")
    if args.overhead:
        overhead(kin, robot, range(args.first, args.first + args.overhead))
        return
    rows, results = [], []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as directory:
        for seed in range(args.first, args.first + args.variants):
            r = evaluate(kin, robot, seed, directory)
            results.append(r)
            rows.append([r["seed"], "yes" if r["demo collides"] else "no",
                         1e3 * r["demo depth"], 1e3 * r["via"], 1e3 * r["mean clearance"],
                         1e3 * r["planned clearance"], 100 * r["free"], r["contacts"],
                         r["seconds"], "yes" if r["ok"] else "NO"])
            print(f"variant {seed}: {'solved' if r['ok'] else 'NOT solved'} "
                  f"({', '.join(f'{k} {v:.4g}' for k, v in r.items() if k != 'seed')})",
                  flush=True)
    print(format_table(["variant", "demos' mean collides", "its clearance (mm)",
                        "farthest via (mm)", "mean clearance (mm)", "planning scene (mm)",
                        "samples free (%)", "MuJoCo contacts", "seconds", "solved"], rows))
    n = len(results)

    def count(key, test):
        return sum(bool(test(r[key])) for r in results)

    seconds = sorted(r["seconds"] for r in results)
    print(f"\n{n} variants, {time.perf_counter() - start:.0f} s in all; median "
          f"{seconds[n // 2]:.1f} s per variant (solve)")
    print(format_table(["criterion", "variants"], [
        ["demonstrations' mean collides (premise)", count("demo collides", bool)],
        [f"every via point within {1e3 * VIA_TOLERANCE:g} mm", count(
            "via", lambda v: v <= VIA_TOLERANCE)],
        ["mean collision-free in torch (full scene)", count("mean clearance", lambda c: c > 0)],
        [f">= {100 * SAMPLE_RATE:g}% of {SAMPLES} samples collision-free", count(
            "free", lambda f: f >= SAMPLE_RATE)],
        ["no MuJoCo contact on the mean", count("contacts", lambda c: c == 0)],
        ["solved (all of the above)", count("ok", bool)],
    ]))
    print(f"target: >= 95% of the variants solved; here {100 * count('ok', bool) / n:.0f}%")


if __name__ == "__main__":
    main()
