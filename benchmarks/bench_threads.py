"""``torch-rwpo demo`` on a shared machine: torch's threads against a busy core.

Each row runs ``torch-rwpo demo --iterations N --threads T`` in a fresh process, with or
without another process spinning on core 0 (the CPU-heavy neighbour of a shared machine),
and gives the median over ``--repeats`` runs of the process' wall time and of the
optimisation's own time (the "in X s" of the demo's first line: relevances, which
include the first call of the compiled kinematics kernel, and the iterations). The
baseline is one thread without the neighbour, measured in the same run; the load average
before and after says how busy the machine was anyway. A last row starts from an empty
inductor cache (``TORCHINDUCTOR_CACHE_DIR`` in a fresh folder): the first run on a new
machine.

``--per-call`` measures instead what the threads gain per number of configurations per
call: RWPO iterations of the iiwa task (IK-conditioned ProMP, 3 via points, length and
jerk penalties through the kinematics, uniform relevances, T = 100) with S samples per
update, i.e. S x 100 configurations per call of the kinematics and rows of every other
operation, at each thread count, in one process per core set, the thread counts in turns
(``torch.set_num_threads`` between blocks of iterations, the fastest of ``--repeats``
blocks each); on all cores, and with ``taskset`` on one core (a machine with fewer cores
than threads). Seconds per iteration and the ratio to one thread.

Run::

    python benchmarks/bench_threads.py [--iterations 400] [--repeats 3] [--threads 1 2]
    python benchmarks/bench_threads.py --per-call [--samples 32 256 2048] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

from torch_rwpo.tables import format_table

SPIN = "import os\nif hasattr(os, 'sched_setaffinity'): os.sched_setaffinity(0, {0})\n" \
       "while True: pass\n"


def demo(iterations: int, threads: int, cache: str | None) -> tuple[float, float]:
    """Wall time of one ``torch-rwpo demo`` process and the RWPO time it prints."""
    with tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, MPLBACKEND="Agg")
        if cache is not None:
            env["TORCHINDUCTOR_CACHE_DIR"] = cache
        tic = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "torch_rwpo", "demo", "--iterations",
                               str(iterations), "--threads", str(threads), "--out", out],
                              capture_output=True, text=True, env=env, check=True)
        wall = time.perf_counter() - tic
    rwpo = float(re.search(r"samples in ([0-9.]+) s", proc.stdout).group(1))
    return wall, rwpo


def row(iterations: int, threads: int, busy: bool, repeats: int, *,
        empty_cache: bool = False) -> tuple[float, float]:
    """Median wall and RWPO seconds of ``repeats`` demos."""
    spinner = subprocess.Popen([sys.executable, "-c", SPIN]) if busy else None
    try:
        runs = []
        for _ in range(repeats):
            if empty_cache:
                with tempfile.TemporaryDirectory() as cache:
                    runs.append(demo(iterations, threads, cache))
            else:
                runs.append(demo(iterations, threads, None))
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()
    return statistics.median(w for w, _ in runs), statistics.median(r for _, r in runs)


PER_CALL = r"""
import json, sys, time, warnings
import torch
warnings.simplefilter("ignore")
from torch_rwpo import RWPO, Kinematics
from torch_rwpo.objectives import Penalties
from torch_rwpo.tasks.iiwa import IIWA_PENALTIES, iiwa_promp, iiwa_table_scenario, ik_conditioned
samples, threads, repeats = int(sys.argv[1]), json.loads(sys.argv[2]), int(sys.argv[3])
kin = Kinematics.iiwa14(compile_mode="never")
sc = iiwa_table_scenario(kin)
promp = ik_conditioned(iiwa_promp(sc), kin, sc.via_points, sc.phases, n_steps=100)
opt = RWPO(promp, sc.objectives(), samples=samples, n_steps=100,
           relevance=torch.ones(3, promp.n_weights), generator=torch.Generator().manual_seed(0),
           penalties=Penalties(**IIWA_PENALTIES, map=kin.position))
iterations = max(2, 20480 // samples)
best = {t: float("inf") for t in threads}
for _ in range(repeats + 1):  # the first round warms up
    for t in threads:
        torch.set_num_threads(t)
        tic = time.perf_counter()
        opt.run(iterations)  # the final report is a fixed cost inside, alike for all threads
        best[t] = min(best[t], (time.perf_counter() - tic) / iterations)
print(json.dumps(best))
"""


def per_call(samples: list[int], threads: list[int], repeats: int) -> None:
    """Seconds per RWPO iteration per thread count and samples per update, on all cores
    and on one (``taskset -c 0``, where available)."""
    import json
    import shutil

    cores = [("all", [])]
    if shutil.which("taskset"):
        cores.append(("1 (taskset)", ["taskset", "-c", "0"]))
    load = os.getloadavg()
    rows = []
    for s in samples:
        for name, prefix in cores:
            env = dict(os.environ, OMP_NUM_THREADS=str(max(threads)))
            done = subprocess.run([*prefix, sys.executable, "-c", PER_CALL, str(s),
                                   json.dumps(threads), str(repeats)], env=env,
                                  capture_output=True, text=True, check=True)
            best = {int(k): v for k, v in json.loads(done.stdout.splitlines()[-1]).items()}
            rows += [[f"{s * 100:,}", s, name, t, 1e3 * best[t], best[t] / best[threads[0]]]
                     for t in threads]
    print(f"RWPO iterations of the iiwa task per configurations per call (S x 100), the "
          f"fastest of {repeats} blocks, thread counts in turns in one process; "
          f"{os.cpu_count()} cores, load average before {load[0]:.1f}, after "
          f"{os.getloadavg()[0]:.1f} (other jobs share this machine)")
    print(format_table(["configurations per call", "samples", "cores", "threads",
                        "ms / iteration", f"/ {threads[0]} thread"], rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--iterations", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--per-call", action="store_true",
                        help="RWPO iterations per configurations per call instead")
    parser.add_argument("--samples", type=int, nargs="+", default=[32, 256, 2048])
    args = parser.parse_args()
    if args.per_call:
        per_call(args.samples, args.threads, args.repeats)
        return
    load = os.getloadavg()
    demo(5, 1, None)  # warm the inductor cache and the file system
    results = {}
    for busy in (False, True):
        for threads in args.threads:
            results[threads, busy] = row(args.iterations, threads, busy, args.repeats)
    empty = row(args.iterations, 1, False, args.repeats, empty_cache=True)
    base_wall, base_rwpo = results[args.threads[0], False]
    rows = [[threads, "yes" if busy else "no", "warm", wall, rwpo, wall / base_wall]
            for (threads, busy), (wall, rwpo) in results.items()]
    rows.append([args.threads[0], "no", "empty", *empty, empty[0] / base_wall])
    print(f"torch-rwpo demo --iterations {args.iterations}: median of {args.repeats} fresh "
          f"processes on {os.cpu_count()} cores; load average before "
          f"{load[0]:.1f}, after {os.getloadavg()[0]:.1f}")
    print(format_table(["threads", "busy core", "inductor cache", "wall s", "RWPO s",
                        f"wall / ({args.threads[0]} thread, idle)"], rows))


if __name__ == "__main__":
    main()
