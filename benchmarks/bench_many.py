"""Many iiwa tasks: tasks per second vs batch size and workers (issue 30).

Table "solve": variants of the iiwa table task (:func:`~torch_rwpo.app.many.taskset.
iiwa_task_set`) solved by :func:`~torch_rwpo.app.many.solve.solve_many` into a fresh
folder, per batch size B (1, 8, 32, 128) in this process, and at B = 32 on 2 workers: a
spawned process pool, a local Ray cluster of 2 CPUs (extra ``ray``) and a local Dask
cluster of 2 one-thread worker processes (extra ``dask``); the workers' start is not
timed. Goal: the cost per task at B = 128 at most 1/8 of B = 1. Each row's time includes
the ProMP fit and the robot per batch and the shard writes. The B = 1 row solves
``--tasks-alone`` tasks (a few suffice: every task costs the same alone), the others
``--tasks``; timings are one run each, on a shared machine: noisy. One torch thread per
process (``--threads``), as Ray gives its workers.

Table "draws": the random numbers of one iteration of those tasks (3 objectives x S
samples x B tasks x 147 weights) from one generator (``torch.randn`` once) and from one
generator per task (:class:`~torch_rwpo.streams.TaskGenerators`: B draws), per task,
medians of ``--repeats`` runs in turns.

Run::

    python benchmarks/bench_many.py [--tasks 1024] [--tasks-alone 8] [--repeats 7]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import torch
from timing import time_round_robin  # benchmarks/timing.py

from torch_rwpo.app.many import solve_many
from torch_rwpo.app.many.taskset import iiwa_task_set
from torch_rwpo.streams import TaskGenerators, normal
from torch_rwpo.tables import format_table

SETTINGS = {"iterations": 20, "samples": 64, "n_steps": 50, "relevance_samples": 1000}


def _ready() -> int:
    """A call that starts a worker and imports what a batch imports, before the timing."""
    import torch_rwpo.app.many.solve  # noqa: F401
    import torch_rwpo.kinematics  # noqa: F401
    import torch_rwpo.rwpo  # noqa: F401

    return os.getpid()


def warm(executor, workers: int = 2) -> None:
    """Start the executor's workers (calls of seconds each, submitted together, go to
    different idle workers)."""
    for future in [executor.submit(_ready) for _ in range(workers)]:
        future.result()


def solve_row(label: str, tasks, batch_size: int, executor=None) -> tuple[str, int, int, float]:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        outcome = solve_many(tasks, Path(out), executor=executor, batch_size=batch_size)
        seconds = time.perf_counter() - start
    if outcome.failed:
        raise RuntimeError(f"{label}: {len(outcome.failed)} tasks failed: "
                           f"{next(iter(outcome.failed.values()))}")
    print(f"{label}, B = {batch_size}: {len(tasks)} tasks in {seconds:.1f} s", file=sys.stderr,
          flush=True)
    return label, batch_size, len(tasks), seconds


def draw_rows(repeats: int) -> list[list]:
    rows = []
    for b in (1, 8, 32, 128):
        one = torch.Generator().manual_seed(0)
        per_task = TaskGenerators.from_seeds(range(b))
        shape = ((3, SETTINGS["samples"]), (b,), (147,))
        t_one, t_per_task = time_round_robin(
            [lambda shape=shape, g=one: normal(*shape, dtype=torch.float32, device="cpu",
                                               generator=g),
             lambda shape=shape, g=per_task: normal(*shape, dtype=torch.float32,
                                                    device="cpu", generator=g)],
            [repeats, repeats])
        rows.append([b, t_one / b * 1e3, t_per_task / b * 1e3, t_per_task / t_one])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=1024)
    parser.add_argument("--tasks-alone", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads here and in each worker (Ray's workers: 1)")
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray row")
    parser.add_argument("--no-dask", action="store_true", help="skip the Dask row")
    args = parser.parse_args()
    # two threads per process on a shared 2-core machine wait for each other at every op
    # (a task alone took 60x longer under load): one per process, the workers in parallel
    torch.set_num_threads(args.threads)
    os.environ["OMP_NUM_THREADS"] = str(args.threads)  # the spawned workers inherit it
    tasks = iiwa_task_set(args.tasks, settings=SETTINGS)
    load = os.getloadavg()
    rows = [solve_row("in-process", tasks[:args.tasks_alone], 1)]
    for b in (8, 32, 128):
        rows.append(solve_row("in-process", tasks, b))
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(2, mp_context=spawn) as pool:
        warm(pool)
        rows.append(solve_row("process pool, 2 workers", tasks, 32, pool))
    engines = []
    if not args.no_ray:
        from torch_rwpo.app.many.ray_executor import RayExecutor

        engines.append(("Ray, local cluster of 2 CPUs", lambda: RayExecutor(num_cpus=2)))
    if not args.no_dask:
        from torch_rwpo.app.many.dask_executor import DaskExecutor

        engines.append(("Dask, local cluster of 2 workers", lambda: DaskExecutor(n_workers=2)))
    for name, start in engines:
        executor = start()
        try:
            warm(executor)
            rows.append(solve_row(name, tasks, 32, executor))
        finally:
            executor.shutdown()
    alone = rows[0][3] / rows[0][2]
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, float32, CPU; "
          f"iiwa tasks, {SETTINGS}; load average {load} before, {os.getloadavg()} after")
    print(format_table(
        ["where", "B", "tasks", "s", "tasks/s", "ms per task", "vs B = 1 (goal at B = 128: "
         "<= 0.125)"],
        [[where, b, n, s, n / s, s / n * 1e3, s / n / alone] for where, b, n, s in rows]))
    print()
    print("draws of one iteration, per task (ms)")
    print(format_table(["B", "one generator", "a generator per task", "ratio"],
                       draw_rows(args.repeats)))


if __name__ == "__main__":
    main()
