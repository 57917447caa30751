"""Timing helpers shared by the benchmark scripts (run from the repository root)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import torch


def seconds(fn) -> float:
    """Wall time of one call of ``fn``."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def median_seconds(fn, repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``fn`` after one untimed warm-up call."""
    fn()
    return statistics.median(seconds(fn) for _ in range(repeats))


def time_round_robin(fns: list[Callable[..., object]], repeats: list[int],
                     device: torch.device | None = None,
                     prepare: Callable[[], tuple] | None = None,
                     clock: Callable[[], float] = time.perf_counter) -> list[float]:
    """Median wall time (s) of every ``fn``, ``repeats[i]`` calls each, after a warm-up call.

    The calls are interleaved (one call of every function per pass), so a slow spell of
    the machine lands in one or two samples of each function rather than in all the
    samples of one, and the medians stay comparable. ``prepare``, if given, makes the
    arguments of each call, untimed, just before it; on a CUDA ``device`` each call is
    synchronised before its time is taken. ``clock=time.thread_time`` measures the CPU
    time of the calling thread instead (user and system: with ``torch.set_num_threads(1)``
    on the CPU all of a call's work), which leaves out the time other processes on a
    shared machine take the core away.
    """
    def call(fn: Callable[..., object]) -> float:
        args = () if prepare is None else prepare()
        start = clock()
        fn(*args)
        if device is not None and device.type == "cuda":
            torch.cuda.synchronize(device)
        return clock() - start

    for fn in fns:
        call(fn)
    times: list[list[float]] = [[] for _ in fns]
    for i in range(max(repeats)):
        for fn, n, out in zip(fns, repeats, times, strict=True):
            if i < n:
                out.append(call(fn))
    return [statistics.median(t) for t in times]
