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
(B = 1 solves a different task each time; every mode and B solved once before), and its
ratio to B = 1 of the same mode measured in the same run, for each ``--modes``:
``eager`` (what ``solve_batch`` does by default), ``compiled-kinematics``
(``solve_batch(..., compiled_kinematics=True)``: the robot's compiled FK kernel in every
batch, B = 1 included), ``compiled-rwpo`` (every ``RWPO`` built with ``compile=True``: the
relevance evaluation and the iteration compiled, once per B: minutes per B on a loaded
2-core machine, so not in the default modes). The CPU time is the process's
(``time.process_time``, one thread: it leaves out the time the process waits for a core
on a shared machine) and the wall time of the whole solve (issue 30's measure: the ProMP
fit per batch included; the robot is built once per process), and the CPU time of
the batched ``RWPO.run`` call alone (issue 31's: RWPO's relevances, iterations and
report). The goal: at most 1/8 of B = 1 at B = 64 (issue 31) and B = 128 (issue 30).

Table "floor": this CPU's rates for the three kinds of counted work (sin + cos of a
``(6, 409,600)`` float32 tensor, a task's draw of ``(3, 64, 147)`` normal numbers from its
own generator, a ``(57,344, 21) @ (21, 50)`` float32 product; CPU time, medians of
5 x ``--repeats``),
and what the counted work of a task at the largest B takes at those rates: the part of a
batched task that no reordering of the remaining small operations removes, against 1/8
of ``RWPO.run`` and of the whole solve at B = 1 (of the eager mode). With
``compiled-kinematics`` among the modes, a row for the compiled FK kernel too (its rate on
``(7, 409,600 / 6)`` joint-major configurations, the configurations of a task: its sines
/ 6), which replaces the sines and cosines in the second total.

Run::

    python benchmarks/bench_batch_cost.py [--sizes 1 8 32 64 128] [--repeats 3]
        [--modes eager compiled-kinematics compiled-rwpo]
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import math
import statistics
import tempfile
import time
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile

from torch_rwpo.app.many import solve as many_solve
from torch_rwpo.app.many.solve import solve_batch
from torch_rwpo.app.many.taskset import iiwa_task_set
from torch_rwpo.rwpo import RWPO
from torch_rwpo.tables import format_table

SETTINGS = {"iterations": 20, "samples": 64, "n_steps": 50, "relevance_samples": 1000}
MODES = ("eager", "compiled-kinematics", "compiled-rwpo")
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


@contextlib.contextmanager
def rwpo_compiled(on: bool):
    """Every ``RWPO`` built meanwhile with ``compile=True`` (where ``on``)."""
    init = RWPO.__init__

    def compiled(opt, *args, **kwargs):
        init(opt, *args, **{**kwargs, "compile": True})

    if on:
        RWPO.__init__ = compiled
    try:
        yield
    finally:
        RWPO.__init__ = init


def solve_seconds(tasks, mode: str = "eager") -> tuple[float, float, float]:
    """CPU and wall seconds of one solve in ``mode``, and the CPU seconds of its
    ``RWPO.run``."""
    with (tempfile.TemporaryDirectory() as out, RunClock() as clock,
          rwpo_compiled(mode == "compiled-rwpo")):
        cpu, wall = time.process_time(), time.perf_counter()
        solve_batch(tasks, Path(out), compiled_kinematics=mode == "compiled-kinematics")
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


def rates(repeats: int, compiled_kinematics: bool) -> dict:
    """Elements, numbers, flops (and configurations of the compiled FK kernel) per CPU
    second of this CPU (one thread)."""
    x = torch.rand(6, 409_600, generator=torch.Generator().manual_seed(0))
    g = torch.Generator().manual_seed(0)
    a, b = torch.rand(57_344, 21), torch.rand(21, 50)
    trig = cpu_median(lambda: (torch.sin(x), torch.cos(x)), 5 * repeats)
    draw = cpu_median(lambda: [torch.randn(3, 64, 147, generator=g) for _ in range(100)],
                      5 * repeats) / 100
    gemm = cpu_median(lambda: a @ b, 5 * repeats)
    out = {"trig": 2 * x.numel() / trig, "normal": 3 * 64 * 147 / draw,
           "flops": 2 * a.numel() * b.shape[1] / gemm}
    if compiled_kinematics:
        kin = many_solve._robot("iiwa14", compiled=True)  # the kernel solve_batch runs
        q = torch.rand(7, x.shape[1], generator=torch.Generator().manual_seed(0))
        fk = cpu_median(lambda: kin.position(q.T), 5 * repeats)  # joint-major, no copy
        out["fk"] = q.shape[1] / fk
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 32, 64, 128])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--modes", nargs="+", choices=MODES,
                        default=["eager", "compiled-kinematics"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    sizes = sorted(set(args.sizes) | {1})
    modes = list(dict.fromkeys(["eager", *args.modes]))  # eager: the counts and the floor
    tasks = iiwa_task_set(max(sizes) + args.repeats, settings=SETTINGS)
    for mode in modes:  # warm-up: imports, the robot's first load, compiling (per B: the
        for b in sizes if mode != "eager" else [1]:  # kinematics kernel recompiles too)
            solve_seconds(tasks[:b], mode)
    counts = {b: counted(tasks[:b]) for b in sizes}
    times = collections.defaultdict(list)
    for r in range(args.repeats):  # in turns: a slow spell of the machine hits every B
        for mode in modes:
            for b in sizes:
                batch = tasks[r:r + 1] if b == 1 else tasks[:b]
                times[mode, b].append([s / b for s in solve_seconds(batch, mode)])
    cpu, wall, run = ({key: statistics.median(x[i] for x in t) for key, t in times.items()}
                      for i in range(3))
    alone = cpu["eager", 1]
    print(f"torch {torch.__version__}, 1 thread, float32, CPU; iiwa tasks, {SETTINGS}, "
          f"one generator per task")
    print()
    print("counted, per task")
    print(format_table(["B", "aten calls", "normal numbers", "sin + cos", "product flops"],
                       [[b, c["aten"] / b, c["normal"] / b, c["trig"] / b, c["flops"] / b]
                        for b, c in counts.items()]))
    print()
    print(f"time, per task (median of {args.repeats}; ratios to B = 1 of the same mode, and "
          f"RWPO.run's to the eager B = 1 too)")
    print(format_table(["mode", "B", "solve: CPU ms per task", "vs B = 1 (goal: <= 0.125)",
                        "wall ms per task", "vs B = 1", "RWPO.run: CPU ms per task",
                        "vs B = 1 (goal: <= 0.125)", "vs eager B = 1"],
                       [[m, b, cpu[m, b] * 1e3, cpu[m, b] / cpu[m, 1], wall[m, b] * 1e3,
                         wall[m, b] / wall[m, 1], run[m, b] * 1e3, run[m, b] / run[m, 1],
                         run[m, b] / run["eager", 1]] for m in modes for b in sizes]))
    print()
    rate = rates(args.repeats, "compiled-kinematics" in modes)
    big = max(sizes)
    work = {k: counts[big][k] / big for k in ("trig", "normal", "flops")}
    if "fk" in rate:
        work["fk"] = work["trig"] / 12  # 6 sines and 6 cosines per configuration
    floor = {k: work[k] / rate[k] for k in rate}
    run1 = run["eager", 1]
    print(f"floor: the counted work of a task at B = {big} at this CPU's rates (CPU time; "
          f"eager RWPO.run at B = 1: {run1 * 1e3:.1f} ms, 1/8 of it: {run1 / 8 * 1e3:.1f} ms; "
          f"measured at B = {big}: {run['eager', big] * 1e3:.1f} ms; the whole solve at "
          f"B = 1: {alone * 1e3:.1f} ms, 1/8: {alone / 8 * 1e3:.1f} ms)")
    names = {"trig": "sin + cos (elements)", "normal": "normal numbers (per-task draws)",
             "flops": "matrix products (flops)",
             "fk": "compiled FK kernel (configurations)"}
    rows = [[names[k], work[k], rate[k], floor[k] * 1e3, floor[k] / (run1 / 8),
             floor[k] / (alone / 8)] for k in rate]
    for label, kinds in (("all three", ("trig", "normal", "flops")),
                         ("compiled FK, normal numbers, products", ("fk", "normal", "flops"))):
        if all(k in floor for k in kinds):
            total = sum(floor[k] for k in kinds)
            rows.append([label, "", "", total * 1e3, total / (run1 / 8), total / (alone / 8)])
    print(format_table(["work", "per task", "per second", "ms per task",
                        "of 1/8 of RWPO.run at B = 1", "of 1/8 of the solve at B = 1"], rows))


if __name__ == "__main__":
    main()
