"""What a user waits for: ``torch-rwpo demo`` and the iiwa recipe in fresh processes.

Rows (issue 18), each against a baseline checkout measured in the same run:

- ``torch-rwpo demo`` (``--out`` into a temporary folder, one thread) as a whole process,
  from an empty inductor cache (``TORCHINDUCTOR_CACHE_DIR`` in a fresh folder per run)
  and from a warm one (a folder per checkout, warmed by one untimed run); the optimisation
  time the demo reports on its first line in brackets.
- :func:`torch_rwpo.tasks.iiwa.iiwa_ik_rwpo` (IK conditioning + 100 iterations x 256
  samples + the 1,000-sample evaluation) in a fresh process with an empty inductor cache:
  its first call, and its second call (the median of 3 calls after the first); and, in
  the same process, how many times the second call pytorch-kinematics' FK alone would
  take for the configurations a call maps (counted in a fifth call; pk's rate measured
  on one update's 256 x 100 configurations, the median of 3): a lower bound of the speed-up
  over the same run on pk's FK, whose other work is the same.

Every process runs with one torch thread. Wall time is what a user feels; CPU time
(``RUSAGE_CHILDREN`` for the processes, ``time.process_time`` inside the recipe's
process) is what a busy shared machine changes least, so both are printed. Runs
alternate baseline and current code, so that a change of the machine's load hits both
alike; the table gives medians over ``--repeats`` runs.

The baseline is a checkout of another commit (``--baseline PATH``; by default a
temporary ``git worktree`` of ``--baseline-commit``, 81b0362, the main branch before
issue 18), put first on ``PYTHONPATH``; the current code is this repository's.

Run::

    python benchmarks/bench_fresh.py [--repeats 3] [--baseline PATH] [--skip-demo]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from torch_rwpo.tables import format_table

ROOT = Path(__file__).resolve().parent.parent
RECIPE = """
import json, time
t0 = time.perf_counter()
import torch
torch.set_num_threads(1)
from torch_rwpo import Kinematics
from torch_rwpo.tasks.iiwa import iiwa_ik_rwpo, iiwa_table_scenario
kin = Kinematics.iiwa14()
scenario = iiwa_table_scenario(kin)
t1 = time.perf_counter()

def timed():
    wall, cpu = time.perf_counter(), time.process_time()
    _, distances = iiwa_ik_rwpo(kin, scenario)
    return time.perf_counter() - wall, time.process_time() - cpu, distances.tolist()

first = timed()
second = sorted(timed() for _ in range(3))[1]

# the configurations one call maps, and pytorch-kinematics' FK rate on an update's batch
mapped = [0]
position = Kinematics.position

def counting(self, q):
    mapped[0] += q.numel() // q.shape[-1]
    return position(self, q)

Kinematics.position = counting  # a scenario of its own: its via points take the map now
iiwa_ik_rwpo(kin, iiwa_table_scenario(kin))
Kinematics.position = position
pk = Kinematics.iiwa14(backend="pk")
q = torch.rand(256, 100, 7, generator=torch.Generator().manual_seed(0))
pk_seconds = []
for _ in range(3):
    tic = time.perf_counter()
    pk.position(q)
    pk_seconds.append(time.perf_counter() - tic)
pk_rate = q.numel() // 7 / sorted(pk_seconds)[1]
print(json.dumps({"file": __import__("torch_rwpo").__file__, "setup": t1 - t0,
                  "first": first[:2], "second": second[:2], "distances": second[2],
                  "mapped": mapped[0], "pk_rate": pk_rate}))
"""
REPORTED = re.compile(r" in ([0-9.]+) s")


def run(command: list[str], env: dict[str, str], cwd: str) -> tuple[float, float, str]:
    """Wall and CPU time (user + system) of one child process, and its stdout. ``cwd``
    outside both checkouts: ``python -m`` and ``-c`` put it first on ``sys.path``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter()
    done = subprocess.run(command, env=env, cwd=cwd, check=True, capture_output=True,
                          text=True)
    wall = time.perf_counter() - wall
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.stdout


def environment(path: Path, cache: str) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(path), TORCHINDUCTOR_CACHE_DIR=cache,
                MPLBACKEND="Agg", OMP_NUM_THREADS="1")


def demo(path: Path, cache: str | None) -> tuple[float, float, float]:
    """Wall and CPU time of one ``torch-rwpo demo`` process and the time it reports; an
    empty inductor cache of its own unless ``cache``."""
    with tempfile.TemporaryDirectory() as tmp:
        env = environment(path, cache or os.path.join(tmp, "inductor"))
        wall, cpu, out = run([sys.executable, "-m", "torch_rwpo.app.cli", "demo", "--out",
                              os.path.join(tmp, "out"), "--threads", "1"], env, tmp)
    match = REPORTED.search(out.splitlines()[0])
    return wall, cpu, float(match.group(1)) if match else float("nan")


def recipe(path: Path) -> dict:
    """The recipe's first and second calls in one fresh process (empty inductor cache)."""
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu, out = run([sys.executable, "-c", RECIPE],
                             environment(path, os.path.join(tmp, "inductor")), tmp)
    result = json.loads(out.splitlines()[-1])
    result["process"] = (wall, cpu)
    return result


def baseline_checkout(commit: str, keep: list) -> Path:
    """A temporary ``git worktree`` of ``commit``."""
    tmp = tempfile.mkdtemp(prefix="bench_fresh_")
    path = Path(tmp) / "baseline"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit],
                   check=True, capture_output=True)
    keep.append((tmp, path))
    return path


def med(values) -> float:
    return statistics.median(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline", type=Path, default=None,
                        help="a checkout of the baseline (default: a worktree of "
                             "--baseline-commit)")
    parser.add_argument("--baseline-commit", default="81b0362")
    parser.add_argument("--skip-demo", action="store_true", help="the recipe rows only")
    parser.add_argument("--json", type=Path, default=None, help="also write the raw times")
    args = parser.parse_args()
    worktrees: list = []
    base = args.baseline or baseline_checkout(args.baseline_commit, worktrees)
    versions = {"baseline": base, "now": ROOT}
    load = os.getloadavg()[0]
    raw: dict[str, dict[str, list]] = {v: {"cold": [], "warm": [], "recipe": []}
                                       for v in versions}
    warm = {v: tempfile.mkdtemp(prefix=f"inductor_{v}_") for v in versions}
    try:
        if not args.skip_demo:
            for v, path in versions.items():  # warm each checkout's cache (untimed)
                demo(path, warm[v])
        for _ in range(args.repeats):
            for v, path in versions.items():  # in turns
                if not args.skip_demo:
                    raw[v]["cold"].append(demo(path, None))
                    raw[v]["warm"].append(demo(path, warm[v]))
                raw[v]["recipe"].append(recipe(path))
    finally:
        for folder in warm.values():
            shutil.rmtree(folder, ignore_errors=True)
        for tmp, path in worktrees:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(path)], capture_output=True)
            shutil.rmtree(tmp, ignore_errors=True)

    def cell_demo(v, key):
        runs = raw[v][key]
        return (f"{med(r[0] for r in runs):.2f} wall / {med(r[1] for r in runs):.2f} CPU "
                f"({med(r[2] for r in runs):.2f})")

    def cell_recipe(v, key):
        runs = raw[v]["recipe"]
        digits = 2 if key == "process" else 3
        return (f"{med(r[key][0] for r in runs):.{digits}f} wall / "
                f"{med(r[key][1] for r in runs):.{digits}f} CPU")

    rows = []
    if not args.skip_demo:
        rows += [["torch-rwpo demo, empty inductor cache", cell_demo("baseline", "cold"),
                  cell_demo("now", "cold"), "<= 6 s"],
                 ["torch-rwpo demo, warm inductor cache", cell_demo("baseline", "warm"),
                  cell_demo("now", "warm"), "<= 4 s"]]
    rows += [["iiwa_ik_rwpo, first call in a process", cell_recipe("baseline", "first"),
              cell_recipe("now", "first"), "<= 1.5 s"],
             ["iiwa_ik_rwpo, second call in a process", cell_recipe("baseline", "second"),
              cell_recipe("now", "second"), "<= 0.4 s"],
             ["recipe process (import, robot, scenario, 5 calls, pk's FK)",
              cell_recipe("baseline", "process"), cell_recipe("now", "process"), "-"]]
    # pytorch-kinematics on the FK alone of a call: the whole run on its FK takes longer
    pk = {v: med(r["mapped"] / r["pk_rate"] / r["second"][0] for r in raw[v]["recipe"])
          for v in versions}
    rows.append(["second call: pk's FK of its configurations / the call (wall)",
                 f"{pk['baseline']:.0f}x", f"{pk['now']:.0f}x", ">= 200x"])
    print(f"fresh processes, 1 thread, median of {args.repeats} (baseline and now in turns) "
          f"on {os.cpu_count()} cores; load average {load:.1f} before, "
          f"{os.getloadavg()[0]:.1f} after; seconds (demo: the optimisation time it "
          f"reports in brackets)")
    print(format_table(["what", "baseline", "now", "target"], rows))
    distances = {v: [round(1e3 * d, 3) for d in raw[v]["recipe"][-1]["distances"]]
                 for v in versions}
    print(f"recipe mean distances (mm): baseline {distances['baseline']}, "
          f"now {distances['now']}")
    print("code: " + ", ".join(f"{v} {raw[v]['recipe'][-1]['file']}" for v in versions))
    if args.json is not None:
        args.json.write_text(json.dumps(raw, indent=1))


if __name__ == "__main__":
    main()
