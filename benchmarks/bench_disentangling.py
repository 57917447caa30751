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

``--overhead N`` times instead, on the first N variants, one thread: ``RWPO.run`` (the
default settings' 30 iterations x 60 samples x 30 steps, float32) with the clearance cost
and without it (``weight=0``: the same run without it), ``--repeats`` interleaved runs of
each in this process (medians of wall times, noisy on a shared machine), their ratio, and
one clearance call on one update's 1,800 configurations (CPU time, and its aten operator
calls counted with ``torch.profiler``, deterministic).

Run::

    MUJOCO_GL=egl python benchmarks/bench_disentangling.py [--variants 50] [--first 0]
    python benchmarks/bench_disentangling.py --overhead 3 [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from dataclasses import replace

import torch
from torch.profiler import ProfilerActivity, profile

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


def _cost_call(costs, q: torch.Tensor, repeats: int) -> tuple[float, int]:
    """Median CPU time (s, this thread) of the summed ``costs`` on ``q`` and its aten
    operator calls (views included; deterministic)."""

    def cost(q):
        return sum(c(q) for c in costs)

    with torch.no_grad():
        cost(q)
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            cost(q)
        times = []
        for _ in range(repeats):
            start = time.thread_time()
            cost(q)
            times.append(time.thread_time() - start)
    return statistics.median(times), sum(e.count for e in prof.key_averages())


def overhead(kin, robot, seeds, repeats: int) -> None:
    """RWPO.run with and without the clearance cost, interleaved in this process."""
    settings = replace(DisentanglingSettings(), refine_steps=0)  # RWPO's run alone
    rows = []
    for seed in seeds:
        variant = disentangling_variant(seed)
        runs = {"without": [], "with": []}
        for _ in range(repeats):
            for name, weight in (("without", 0.0), ("with", settings.weight)):
                solution = solve_disentangling(kin, variant, robot=robot, seed=seed,
                                               settings=replace(settings, weight=weight))
                runs[name].append(solution.rwpo.seconds)
        # one update's configurations: 60 samples of the planned ProMP x 30 steps
        q = solution.sample(settings.samples, generator=torch.Generator().manual_seed(seed))
        call, ops = _cost_call(solution.clearance.costs, q, 2 * repeats + 1)
        without, with_costs = (statistics.median(runs[k]) for k in ("without", "with"))
        rows.append([seed, without, with_costs, with_costs / without, 1e3 * call, ops])
    print(f"RWPO.run, {settings.iterations} iterations x {settings.samples} samples x "
          f"{settings.n_steps} steps, one thread; medians of {repeats} interleaved runs "
          f"(wall time); one clearance call on {settings.samples * settings.n_steps} "
          f"configurations (CPU time, median of {2 * repeats + 1})")
    print(format_table(["variant", "without (s)", "with clearance (s)", "ratio",
                        "clearance call (ms)", "aten calls per call"], rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=50)
    parser.add_argument("--first", type=int, default=0, help="seed of the first variant")
    parser.add_argument("--overhead", type=int, default=0,
                        help="time RWPO with and without the clearance on this many variants "
                             "instead")
    parser.add_argument("--repeats", type=int, default=5,
                        help="runs of each for --overhead (medians)")
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(1)
    kin = Kinematics.iiwa14()
    robot = RobotCollision.from_kinematics(kin)
    print(f"settings: {DisentanglingSettings()}")
    if args.overhead:
        overhead(kin, robot, range(args.first, args.first + args.overhead), args.repeats)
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
