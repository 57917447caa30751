"""How many CPU threads torch uses for a run, and a context that sets them.

RWPO's tensors are small (a few hundred samples x 100 steps): torch's intra-op thread
pool splits each operation over its threads, and the hand-offs cost more than the split
gains. On a machine where other processes keep a core busy it gets much worse: a pool
thread that waits for its turn on a busy core stalls every operation of the others
(docs/performance.md has the measurements). The command line therefore runs on one thread
unless told otherwise (``--threads N``, ``threads = N`` in a configuration file); the
library itself never changes the process' setting outside :func:`num_threads`.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Iterator

__all__ = ["AUTO", "available_cores", "num_threads", "resolve_threads"]

#: The threads of a run when nothing says otherwise: one (see the module docstring).
AUTO = 1


def available_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def resolve_threads(threads: int | None) -> int:
    """The number of threads for a run: ``threads``, or :data:`AUTO` when None; at most
    the :func:`available_cores`.

    More threads than cores only wait for each other (``threads = 10000`` ran 7x slower
    than one thread): they are capped at the cores, with a warning.

    Raises
    ------
    ValueError
        If ``threads`` is not an integer >= 1.

    Warns
    -----
    UserWarning
        If ``threads`` exceeds the cores this process may run on (naming both).
    """
    if threads is None:
        return AUTO
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    cores = available_cores()
    if threads > cores:
        warnings.warn(f"threads = {threads} is more than the {cores} CPU cores this process "
                      f"may run on: using {cores} (threads beyond the cores only wait for "
                      f"each other)", UserWarning, stacklevel=3)
        return cores
    return threads


@contextlib.contextmanager
def num_threads(threads: int | None) -> Iterator[int]:
    """Run the block with ``torch.set_num_threads(resolve_threads(threads))``, then restore
    the previous setting; yields the number of threads.

    Examples
    --------
    >>> import torch
    >>> before = torch.get_num_threads()
    >>> with num_threads(1) as n:
    ...     n, torch.get_num_threads()
    (1, 1)
    >>> torch.get_num_threads() == before
    True
    """
    import torch

    n = resolve_threads(threads)
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield n
    finally:
        torch.set_num_threads(previous)
