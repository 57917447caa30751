"""The compile wait in the first and in later fresh processes on one machine.

Each row of the first table is a fresh process with one thread, all of them sharing one
empty torch_rwpo cache folder (``TORCH_RWPO_CACHE_DIR`` in a temporary folder,
``TORCHINDUCTOR_CACHE_DIR`` unset), in order: ``--processes`` processes of

- ``iiwa_ik_rwpo(kin, scenario, compile="package")`` (the RWPO iteration as an
  AOTInductor package, :mod:`torch_rwpo.packaged`: the first process compiles and writes
  it, a later one loads it): its first call, which compiles or loads, and the median of
  ``--warm`` calls after it in the same process;
- the same with ``compile=True`` (``torch.compile``: the RWPO iteration and the
  relevances' distances compiled, FK traced into them; a later process loads inductor's
  FX graphs but traces with dynamo again);
- the compiled FK kernel, ``Kinematics.iiwa14(compile_mode="always").position`` on
  (25,600, 7) float32 configurations: its first call, and its rate (configurations/s, the
  fastest of 5 blocks of 20 calls) after it;

and, as the reference, the eager recipe (``compile=False``) in a process of its own: its
first call and the median of ``--warm`` calls. The last columns say whether the process
imported dynamo (``torch._dynamo``), and what came from a cache: inductor's FX graph cache
hits and misses (``torch._dynamo.utils.counters``), or the packages compiled and loaded.
Wall time is what a user waits for; CPU time (``time.process_time`` in the process; the
compile workers' time is not in it) changes less on a busy machine; both are printed.

The second table is one more process (on the same cache, so nothing compiles) that runs
the three recipes in turns (:func:`timing.time_round_robin`, after a warm-up call each):
the medians of ``--warm`` calls each, and their ratios to the eager one, measured in the
same process, and the time pytorch-kinematics' FK takes for the configurations one call
maps (its rate on one update's (256, 100) batch, timed in the same turns) over each. On
the shared 2-core test machine the wall times swing by 2x between runs: compare the rows
of one run, and the counts.

Run::

    python benchmarks/bench_compile_cache.py [--processes 2] [--warm 5]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from torch_rwpo.tables import format_table

ROOT = Path(__file__).resolve().parent.parent
RECIPE = """
import json, statistics, sys, time
import torch
torch.set_num_threads(1)
from torch_rwpo import Kinematics
from torch_rwpo.tasks.iiwa import iiwa_ik_rwpo, iiwa_table_scenario
kin = Kinematics.iiwa14()
scenario = iiwa_table_scenario(kin)
compile = {"eager": False, "compiled": True, "package": "package"}[sys.argv[1]]

def timed():
    wall, cpu = time.perf_counter(), time.process_time()
    iiwa_ik_rwpo(kin, scenario, compile=compile)
    return [time.perf_counter() - wall, time.process_time() - cpu]

first = timed()
warm = [timed() for _ in range(int(sys.argv[2]))]
fx = {}
if "torch._dynamo" in sys.modules:  # not imported by a process that loads a package
    from torch._dynamo.utils import counters
    fx = dict(counters["inductor"])
print(json.dumps({"first": first, "warm": [statistics.median(t) for t in zip(*warm)],
                  "fx": fx, "dynamo": "torch._dynamo" in sys.modules}))
"""
WARM = """
import json, sys
import torch
torch.set_num_threads(1)
from timing import time_round_robin
from torch_rwpo import Kinematics
from torch_rwpo.tasks.iiwa import iiwa_ik_rwpo, iiwa_table_scenario
kin = Kinematics.iiwa14()
scenario = iiwa_table_scenario(kin)
modes = [False, True, "package"]
calls = [lambda c=c: iiwa_ik_rwpo(kin, scenario, compile=c) for c in modes]
# pytorch-kinematics' FK on one update's batch, in the same turns (the issue's >= 200x)
pk = Kinematics.iiwa14(backend="pk")
q = torch.rand(256, 100, 7, generator=torch.Generator().manual_seed(0))
calls.append(lambda: pk.position(q))
n = int(sys.argv[1])
medians = time_round_robin(calls, [n] * len(calls))
mapped = [0]  # the configurations a call maps (every objective maps through position)
position = Kinematics.position

def counting(self, q):
    mapped[0] += q.numel() // q.shape[-1]
    return position(self, q)

Kinematics.position = counting
iiwa_ik_rwpo(kin, iiwa_table_scenario(kin))  # a scenario of its own: its map is counted
print(json.dumps({"medians": medians[:-1], "pk_call": mapped[0] / (25600 / medians[-1])}))
"""
KERNEL = """
import json, time
import torch
torch.set_num_threads(1)
from torch._dynamo.utils import counters
from torch_rwpo import Kinematics
kin = Kinematics.iiwa14(compile_mode="always")
q = torch.rand(25600, 7, generator=torch.Generator().manual_seed(0)) - 0.5
wall, cpu = time.perf_counter(), time.process_time()
kin.position(q)
first = [time.perf_counter() - wall, time.process_time() - cpu]
best = float("inf")
for _ in range(5):
    tic = time.perf_counter()
    for _ in range(20):
        kin.position(q)
    best = min(best, (time.perf_counter() - tic) / 20)
print(json.dumps({"first": first, "rate": 25600 / best, "fx": dict(counters["inductor"])}))
"""


def run(script: str, cache: str, *args: str) -> tuple[dict, str]:
    """One fresh process of ``script`` on the shared cache folder; its JSON line and what
    it wrote to stderr."""
    env = {k: v for k, v in os.environ.items() if k != "TORCHINDUCTOR_CACHE_DIR"}
    env.update(TORCH_RWPO_CACHE_DIR=cache, OMP_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "benchmarks")]))
    with tempfile.TemporaryDirectory() as cwd:
        done = subprocess.run([sys.executable, "-c", script, *args], env=env, cwd=cwd,
                              check=True, capture_output=True, text=True)
    return json.loads(done.stdout.splitlines()[-1]), done.stderr


def cache_cell(fx: dict) -> str:
    return (f"FX graphs: {fx.get('fxgraph_cache_hit', 0)} hit / "
            f"{fx.get('fxgraph_cache_miss', 0)} miss")


def package_cell(err: str) -> str:
    """The packages a process compiled and loaded, from its messages on stderr."""
    return (f"packages: {err.count('(AOTInductor package, once per machine)')} compiled / "
            f"{err.count('torch_rwpo: loaded ')} loaded")


def times(pair) -> str:
    return f"{pair[0]:.2f} / {pair[1]:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--warm", type=int, default=5, help="warm calls per process")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    rows = []
    warm = str(args.warm)
    with tempfile.TemporaryDirectory(prefix="torch_rwpo_cache_") as cache:
        for k in range(args.processes):
            r, err = run(RECIPE, cache, "package", warm)
            rows.append([f'recipe, compile="package", process {k + 1}', times(r["first"]),
                         times(r["warm"]), "yes" if r["dynamo"] else "no", package_cell(err)])
        for k in range(args.processes):
            r, _ = run(RECIPE, cache, "compiled", warm)
            rows.append([f"recipe, compile=True, process {k + 1}", times(r["first"]),
                         times(r["warm"]), "yes" if r["dynamo"] else "no", cache_cell(r["fx"])])
        for k in range(args.processes):
            r, _ = run(KERNEL, cache)
            rows.append([f"FK kernel compiled, process {k + 1}", times(r["first"]),
                         f"{r['rate']:.3g} conf/s", "yes", cache_cell(r["fx"])])
        r, _ = run(RECIPE, cache, "eager", warm)
        rows.append(["recipe, eager (reference)", times(r["first"]), times(r["warm"]),
                     "yes" if r["dynamo"] else "no", "-"])
        medians, _ = run(WARM, cache, warm)
    print(f"fresh processes in order on one empty cache folder, 1 thread, {os.cpu_count()} "
          f"cores; load average {load:.1f} before, {os.getloadavg()[0]:.1f} after "
          f"(a loaded machine swings these times by 2x); seconds wall / CPU")
    print(format_table(["process", "first call", f"warm, median of {args.warm} (or rate)",
                        "dynamo imported", "from the caches"], rows))
    print(f"\nthe warm recipe in one process (on that cache), in turns, median of "
          f"{args.warm} calls each, seconds wall; load average {os.getloadavg()[0]:.1f}")
    eager, pk_call = medians["medians"][0], medians["pk_call"]
    print(format_table(["recipe", "warm call (s)", "eager / this",
                        "pk's FK of the call's configurations / this (target >= 200x)"],
                       [[name, f"{t:.3f}", f"{eager / t:.2f}", f"{pk_call / t:.0f}x"]
                        for name, t in zip(["eager", "compile=True", 'compile="package"'],
                                           medians["medians"], strict=True)]))


if __name__ == "__main__":
    main()
