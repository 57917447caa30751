"""``torch-rwpo many TASKS``: solve a task set, with a progress bar and a summary table.

Results go to one shard per batch in the output folder (:mod:`~torch_rwpo.app.many.shards`);
a rerun with the same folder skips the tasks done. ``--workers N`` runs the batches in a
process pool of N processes (spawned, not forked: torch's thread pools do not survive a
fork), each with its share of the cores as torch threads (``OMP_NUM_THREADS``, unless set),
``--ray ADDRESS`` on a Ray cluster, ``--dask ADDRESS`` on a Dask cluster (``local``: one
started for the run, of ``--workers`` CPUs or worker processes). Exit code 0
when every task has a result, 1 when a batch failed (the table says which; a rerun tries
them again).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from torch_rwpo.app.many.shards import done_ids
from torch_rwpo.app.many.solve import solve_many
from torch_rwpo.app.many.taskset import read_tasks

__all__ = ["clearance_summary", "run_many", "summary_rows"]


def summary_rows(tasks, records: dict) -> list[list]:
    """One row per via point (by its index and phase): tasks with a record, how many
    reached it, the median and the worst distance (mm with a robot), then the median
    time per task."""
    done = [records[t.id] for t in tasks if t.id in records]
    if not done:
        return []
    scale = 1e3 if tasks[0].robot is not None else 1.0
    rows = []
    for i, phase in enumerate(tasks[0].phases):
        d = [float(r["report"]["distance"][i]) * scale for r in done
             if len(r["report"]["distance"]) > i]
        reached = sum(bool(r["report"]["reached"][i]) for r in done
                      if len(r["report"]["reached"]) > i)
        where = "closest point" if phase is None else f"phase {phase:g}"
        rows.append([f"via point {i} ({where})", f"{reached}/{len(d)}",
                     statistics.median(d), max(d)])
    return rows


def clearance_summary(tasks, records: dict) -> str | None:
    """One line on the tasks with a scene that have a record: how many mean trajectories
    are collision-free, and the smallest clearance (mm) of any; None if there are none."""
    done = [records[t.id]["clearance"] for t in tasks
            if t.scene is not None and "clearance" in records.get(t.id, {})]
    if not done:
        return None
    free = sum(not c["colliding"] for c in done)
    least = min(float(c["path_clearance"].min()) for c in done)
    return (f"clearance of the mean trajectories: {free} of {len(done)} tasks with a scene "
            f"collision-free, smallest {1e3 * least:.1f} mm")


def run_many(path, *, out: Path | None = None, workers: int = 1, ray: str | None = None,
             dask: str | None = None, batch_size: int = 32, progress: bool = True) -> int:
    """Solve the task set at ``path`` into ``out`` (default: ``out/<file name>``) on
    ``workers`` processes, or the Ray or the Dask cluster at ``ray`` or ``dask``
    (``"local"``: one of ``workers`` CPUs or processes, started for the run); prints the
    summary; returns the exit code."""
    from torch_rwpo.progress import Progress
    from torch_rwpo.tables import format_table

    path = Path(path)
    tasks = read_tasks(path)
    out = Path("out") / path.stem if out is None else Path(out)
    if ray is not None and dask is not None:
        raise ValueError(f"give --ray or --dask, not both (got {ray!r} and {dask!r})")
    if dask is not None:
        from torch_rwpo.app.many.dask_executor import DaskExecutor

        executor = DaskExecutor(None if dask == "local" else dask,
                                n_workers=workers if dask == "local" else None)
    elif ray is not None:
        from torch_rwpo.app.many.ray_executor import RayExecutor

        executor = RayExecutor(None if ray == "local" else ray,
                               num_cpus=workers if ray == "local" else None)
    elif workers > 1:
        # the cores shared out: processes of as many threads as cores each wait for each
        # other at every op (the spawned workers read it when they import torch)
        os.environ.setdefault("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // workers)))
        executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    else:
        executor = None
    failures = 0
    before = len(done_ids(out) & {t.id for t in tasks})
    bar = Progress(len(tasks), initial=before, desc="tasks", unit="task") if progress else None

    def on_done(records, ids, error):
        nonlocal failures
        if error is not None:
            failures += len(ids)
            print(f"torch-rwpo many: a batch of {len(ids)} tasks failed ({ids[0]}, ...): "
                  f"{error}", file=sys.stderr)
        if bar is not None:
            bar.desc = f"tasks ({failures} failed)" if failures else "tasks"
            bar.update(bar.done + len(ids))

    try:
        outcome = solve_many(tasks, out, executor=executor, batch_size=batch_size,
                             on_done=on_done)
    finally:
        if bar is not None:
            bar.close()
        if executor is not None:
            executor.shutdown()
    rows = summary_rows(tasks, outcome.records)
    seconds = [r["seconds"] for r in outcome.records.values()]
    where = (f"Ray ({ray})" if ray is not None else f"Dask ({dask})" if dask is not None else
             f"{workers} worker processes" if workers > 1 else "this process")
    print(f"{path.name}: {len(tasks)} tasks, {len(outcome.solved)} solved now in {where}, "
          f"{len(outcome.skipped)} done before, {len(outcome.failed)} failed; results in "
          f"{out}")
    if rows:
        unit = " (mm)" if tasks[0].robot is not None else ""
        print(format_table(["via point", "reached", f"median distance{unit}",
                            f"worst distance{unit}"], rows))
        line = clearance_summary(tasks, outcome.records)
        if line is not None:
            print(line)
        per_task = statistics.median(seconds) if seconds else math.nan
        print(f"time per task (median, in its batch): {per_task:.3f} s")
    if outcome.failed:
        print(f"failed: {', '.join(sorted(outcome.failed)[:10])}"
              f"{' ...' if len(outcome.failed) > 10 else ''}; run the same command again "
              f"to retry them", file=sys.stderr)
        return 1
    return 0
