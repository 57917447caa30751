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

Run::

    python benchmarks/bench_threads.py [--iterations 400] [--repeats 3] [--threads 1 2]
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--iterations", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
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
