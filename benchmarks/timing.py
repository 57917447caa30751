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
