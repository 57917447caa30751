"""The compile wait in the first and in later fresh processes on one machine.

Each row is a fresh process with one thread, all of them sharing one empty torch_rwpo
cache folder (``TORCH_RWPO_CACHE_DIR`` in a temporary folder, ``TORCHINDUCTOR_CACHE_DIR``
unset), in order: ``--processes`` processes of

- ``iiwa_ik_rwpo(kin, scenario, compile=True)`` (the RWPO iteration and the relevances'
  distances compiled, FK traced into them): its first call, which compiles or loads, and
  its second call in the same process; and
- the compiled FK kernel, ``Kinematics.iiwa14(compile_mode="always").position`` on
  (25,600, 7) float32 configurations: its first call, and its rate (configurations/s, the
  fastest of 5 blocks of 20 calls) after it;

and, as the reference, the eager recipe (``compile=False``) in a process of its own: its
first and second call. A compile's graphs come from inductor's FX graph cache where the
process reports hits and no misses (inductor's counters, ``torch._dynamo.utils.counters``).
Wall time is what a user waits for; CPU time (``time.process_time`` in the process; the
compile workers' time is not in it) changes less on a busy machine; both are printed.
On the shared 2-core test machine the wall times swing by 2x between runs: compare the
rows of one run, and the counts.

Run::

    python benchmarks/bench_compile_cache.py [--processes 3]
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
import json, sys, time
import torch
torch.set_num_threads(1)
from torch._dynamo.utils import counters
from torch_rwpo import Kinematics
from torch_rwpo.tasks.iiwa import iiwa_ik_rwpo, iiwa_table_scenario
kin = Kinematics.iiwa14()
scenario = iiwa_table_scenario(kin)
compile = sys.argv[1] == "compiled"

def timed():
    wall, cpu = time.perf_counter(), time.process_time()
    _, distances = iiwa_ik_rwpo(kin, scenario, compile=compile)
    return [time.perf_counter() - wall, time.process_time() - cpu]

first = timed()
second = timed()
print(json.dumps({"first": first, "second": second, "fx": dict(counters["inductor"])}))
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


def run(script: str, cache: str, *args: str) -> dict:
    """One fresh process of ``script`` on the shared cache folder; its JSON line."""
    env = {k: v for k, v in os.environ.items() if k != "TORCHINDUCTOR_CACHE_DIR"}
    env.update(TORCH_RWPO_CACHE_DIR=cache, OMP_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    with tempfile.TemporaryDirectory() as cwd:
        done = subprocess.run([sys.executable, "-c", script, *args], env=env, cwd=cwd,
                              check=True, capture_output=True, text=True)
    return json.loads(done.stdout.splitlines()[-1])


def cache_cell(fx: dict) -> str:
    return f"{fx.get('fxgraph_cache_hit', 0)} hit / {fx.get('fxgraph_cache_miss', 0)} miss"


def times(pair) -> str:
    return f"{pair[0]:.2f} / {pair[1]:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--processes", type=int, default=3)
    args = parser.parse_args()
    load = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory(prefix="torch_rwpo_cache_") as cache:
        for k in range(args.processes):
            r = run(RECIPE, cache, "compiled")
            rows.append([f"recipe, compile=True, process {k + 1}", times(r["first"]),
                         times(r["second"]), cache_cell(r["fx"])])
        for k in range(args.processes):
            r = run(KERNEL, cache)
            rows.append([f"FK kernel compiled, process {k + 1}", times(r["first"]),
                         f"{r['rate']:.3g} conf/s", cache_cell(r["fx"])])
        r = run(RECIPE, cache, "eager")
        rows.append(["recipe, eager (reference)", times(r["first"]), times(r["second"]),
                     "-"])
    print(f"fresh processes in order on one empty cache folder, 1 thread, {os.cpu_count()} "
          f"cores; load average {load:.1f} before, {os.getloadavg()[0]:.1f} after "
          f"(a loaded machine swings these times by 2x); seconds wall / CPU")
    print(format_table(["process", "first call", "second call (or rate)",
                        "inductor FX graph cache"], rows))


if __name__ == "__main__":
    main()
