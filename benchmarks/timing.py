"""Timing helpers shared by the benchmark scripts (run from the repository root)."""

from __future__ import annotations

import statistics
import time


def seconds(fn) -> float:
    """Wall time of one call of ``fn``."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def median_seconds(fn, repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``fn`` after one untimed warm-up call."""
    fn()
    return statistics.median(seconds(fn) for _ in range(repeats))


def medians_in_turns(fns: list, repeats: int) -> list[float]:
    """Median wall time of ``repeats`` calls of each of ``fns``, called in turns (one call
    of each per round, after one untimed warm-up round), so that a change of the machine's
    load hits all of them alike."""
    for fn in fns:
        fn()
    times = [[seconds(fn) for fn in fns] for _ in range(repeats)]
    return [statistics.median(round_[i] for round_ in times) for i in range(len(fns))]
