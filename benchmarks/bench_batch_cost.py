"""What a task costs in a batch of B: counted work, wall time and the floor (issues 30, 31).

The tasks are those of ``bench_many.py`` (iiwa table task variants, 20 iterations x 64
samples, T = 50, PCC relevances from 1,000 samples, one generator per task:
:class:`~torch_rwpo.streams.TaskGenerators`), each batch solved by
:func:`~torch_rwpo.app.many.solve.solve_batch` (robot, ProMP fit, RWPO, report and shard)
in this process, one torch thread.

Table "counted", per task (deterministic: the same on any load): the aten calls, the
standard normal numbers drawn (``aten::normal_`` elements), the sines and cosines
(``aten::sin``/``aten::cos`` elements) and the flops of the matrix products (``aten::mm``,
``bmm``, ``addmm``, ``baddbmm``: 2 m k n), from ``torch.profiler`` over one solve per B.

Table "time": the time per task, the median of ``--repeats`` solves per B taken in turns
(B = 1 solves a different task each time), and its ratio to B = 1 measured in the same
run: the process's CPU time (``time.process_time``, one thread: it leaves out the time
the process waits for a core on a shared machine) and the wall time of the whole solve
(issue 30's measure: the robot and the ProMP fit per batch included), and the CPU time of
the batched ``RWPO.run`` call alone (issue 31's: RWPO's relevances, iterations and
report). The goal: at most 1/8 of B = 1 at B = 64 (issue 31) and B = 128 (issue 30).

Table "floor": this CPU's rates for the three kinds of counted work (sin + cos of a
``(6, 409,600)`` float32 tensor, a task's draw of ``(3, 64, 147)`` normal numbers from its
own generator, a ``(57,344, 21) @ (21, 50)`` float32 product; CPU time, medians of
5 x ``--repeats``),
and what the counted work of a task at the largest B takes at those rates: the part of a
batched task that no reordering of the remaining small operations removes, against 1/8
of ``RWPO.run`` and of the whole solve at B = 1.

Run::

    python benchmarks/bench_batch_cost.py [--sizes 1 8 32 64 128] [--repeats 3]
"""

from __future__ import annotations

import argparse
import collections
import math
import statistics
import tempfile
import time
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile

from torch_rwpo.app.many.solve import solve_batch
from torch_rwpo.app.many.taskset import iiwa_task_set
from torch_rwpo.rwpo import RWPO
from torch_rwpo.tables import format_table

SETTINGS = {"iterations": 20, "samples": 64, "n_steps": 50, "relevance_samples": 1000}
PRODUCTS = {"aten::mm", "aten::bmm", "aten::addmm", "aten::baddbmm"}


class RunClock:
    """CPU seconds spent in ``RWPO.run`` while it is on (the method wrapped, then restored)."""

    def __init__(self):
        self.seconds = 0.0

    def __enter__(self):
        self._run = run = RWPO.run

        def timed(opt, *args, **kwargs):
            start = time.process_time()
            try:
                return run(opt, *args, **kwargs)
            finally:
                self.seconds += time.process_time() - start

        RWPO.run = timed
        return self

    def __exit__(self, *exc):
        RWPO.run = self._run


def solve_seconds(tasks) -> tuple[float, float, float]:
    """CPU and wall seconds of one solve, and the CPU seconds of its ``RWPO.run``."""
    with tempfile.TemporaryDirectory() as out, RunClock() as clock:
        cpu, wall = time.process_time(), time.perf_counter()
        solve_batch(tasks, Path(out))
        return time.process_time() - cpu, time.perf_counter() - wall, clock.seconds


def flops(name: str, shapes) -> int:
    """2 m k n of a matrix product's input shapes (the last two operands for addmm)."""
    a, b = (shapes[1], shapes[2]) if name in ("aten::addmm", "aten::baddbmm") else shapes[:2]
    return 2 * math.prod(a) * b[-1]


def counted(tasks) -> dict:
    """Aten calls, normal numbers, sin/cos elements and product flops of one solve."""
    with tempfile.TemporaryDirectory() as out, profile(activities=[ProfilerActivity.CPU],
                                                       record_shapes=True) as prof:
        solve_batch(tasks, Path(out))
    out = collections.Counter()
    for event in prof.events():
        if not event.name.startswith("aten::"):
            continue
        out["aten"] += 1
        shapes = event.input_shapes
        if event.name == "aten::normal_":
            out["normal"] += math.prod(shapes[0])
        elif event.name in ("aten::sin", "aten::cos"):
            out["trig"] += math.prod(shapes[0])
        elif event.name in PRODUCTS:
            out["flops"] += flops(event.name, shapes)
    return out


def cpu_median(fn, repeats: int) -> float:
    """Median CPU seconds of ``repeats`` calls of ``fn`` after a warm-up call."""
    fn()
    out = []
    for _ in range(repeats):
        start = time.process_time()
        fn()
        out.append(time.process_time() - start)
    return statistics.median(out)


def rates(repeats: int) -> dict:
    """Elements, numbers and flops per CPU second of this CPU (one thread)."""
    x = torch.rand(6, 409_600, generator=torch.Generator().manual_seed(0))
    g = torch.Generator().manual_seed(0)
    a, b = torch.rand(57_344, 21), torch.rand(21, 50)
    trig = cpu_median(lambda: (torch.sin(x), torch.cos(x)), 5 * repeats)
    draw = cpu_median(lambda: [torch.randn(3, 64, 147, generator=g) for _ in range(100)],
                      5 * repeats) / 100
    gemm = cpu_median(lambda: a @ b, 5 * repeats)
    return {"trig": 2 * x.numel() / trig, "normal": 3 * 64 * 147 / draw,
            "flops": 2 * a.numel() * b.shape[1] / gemm}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 32, 64, 128])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    sizes = sorted(set(args.sizes) | {1})
    tasks = iiwa_task_set(max(sizes) + args.repeats, settings=SETTINGS)
    solve_seconds(tasks[:1])  # warm-up: imports, the robot's first load
    counts = {b: counted(tasks[:b]) for b in sizes}
    times = collections.defaultdict(list)
    for r in range(args.repeats):  # in turns: a slow spell of the machine hits every B
        for b in sizes:
            batch = tasks[r:r + 1] if b == 1 else tasks[:b]
            times[b].append([s / b for s in solve_seconds(batch)])
    cpu, wall, run = ({b: statistics.median(x[i] for x in t) for b, t in times.items()}
                      for i in range(3))
    alone = cpu[1]
    print(f"torch {torch.__version__}, 1 thread, float32, CPU; iiwa tasks, {SETTINGS}, "
          f"one generator per task")
    print()
    print("counted, per task")
    print(format_table(["B", "aten calls", "normal numbers", "sin + cos", "product flops"],
                       [[b, c["aten"] / b, c["normal"] / b, c["trig"] / b, c["flops"] / b]
                        for b, c in counts.items()]))
    print()
    print(f"time, per task (median of {args.repeats})")
    print(format_table(["B", "solve: CPU ms per task", "vs B = 1 (goal: <= 0.125)",
                        "wall ms per task", "vs B = 1", "RWPO.run: CPU ms per task",
                        "vs B = 1 (goal: <= 0.125)"],
                       [[b, cpu[b] * 1e3, cpu[b] / alone, wall[b] * 1e3, wall[b] / wall[1],
                         run[b] * 1e3, run[b] / run[1]] for b in sizes]))
    print()
    rate = rates(args.repeats)
    big = max(sizes)
    work = {k: counts[big][k] / big for k in rate}
    floor = {k: work[k] / rate[k] for k in rate}
    print(f"floor: the counted work of a task at B = {big} at this CPU's rates (CPU time; "
          f"RWPO.run at B = 1: {run[1] * 1e3:.1f} ms, 1/8 of it: {run[1] / 8 * 1e3:.1f} ms; "
          f"measured at B = {big}: {run[big] * 1e3:.1f} ms; the whole solve at B = 1: "
          f"{alone * 1e3:.1f} ms, 1/8: {alone / 8 * 1e3:.1f} ms)")
    names = {"trig": "sin + cos (elements)", "normal": "normal numbers (per-task draws)",
             "flops": "matrix products (flops)"}
    rows = [[names[k], work[k], rate[k], floor[k] * 1e3, floor[k] / (run[1] / 8),
             floor[k] / (alone / 8)] for k in rate]
    total = sum(floor.values())
    rows.append(["all three", "", "", total * 1e3, total / (run[1] / 8), total / (alone / 8)])
    print(format_table(["work", "per task", "per second", "ms per task",
                        "of 1/8 of RWPO.run at B = 1", "of 1/8 of the solve at B = 1"], rows))


if __name__ == "__main__":
    main()
