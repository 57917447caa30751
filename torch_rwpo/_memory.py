"""Sizes refused before allocating: what a computation would need against what there is.

A size that cannot fit (``n_basis=100_000``, ``samples=10**9``, a MuJoCo duration of
``1e6`` s) would otherwise start allocating, swap the machine to a standstill or die with
an ``out of memory`` far from its cause. The public entry points estimate their largest
buffers first and raise :class:`TooLarge`, naming the argument and the size it would need.
Only sizes beyond the machine's total memory (or the cgroup's limit), or beyond the address
space this process has left under its limit (``ulimit -v``, ``RLIMIT_AS``), are refused:
what else runs is not known.
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path

import torch

__all__ = ["TooLarge", "address_space_left", "check_history_size", "check_memory",
           "check_rwpo_sizes", "format_bytes", "memory_limit"]


class TooLarge(ValueError):
    """A size that cannot fit in memory; ``argument`` names the argument that drives it."""

    def __init__(self, message: str, argument: str):
        super().__init__(message)
        self.argument = argument


def format_bytes(n: float) -> str:
    """``n`` bytes in kB, MB, GB, TB or PB, 3 significant digits."""
    for unit, scale in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def _cgroup_limit() -> int | None:
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(path).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            return int(text)
    return None


@functools.cache
def _limit(device: torch.device) -> int | None:
    if device.type == "cuda":
        index = device.index if device.index is not None else torch.cuda.current_device()
        return torch.cuda.get_device_properties(index).total_memory
    if device.type != "cpu":
        return None
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not POSIX
        return None
    limit = _cgroup_limit()
    return physical if limit is None else min(physical, limit)


def address_space_left() -> int | None:
    """Bytes of address space this process may still map under its ``RLIMIT_AS`` (``ulimit
    -v``): the soft limit less the process' virtual size now; None without a limit (or
    where the OS has none). Read at each call: the limit and the size change while the
    process runs."""
    try:
        import resource
    except ImportError:  # not POSIX
        return None
    try:
        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    except (AttributeError, ValueError, OSError):
        return None
    if soft == resource.RLIM_INFINITY or soft < 0:
        return None
    return max(soft - _virtual_size(), 0)


def _virtual_size() -> int:
    """The process' virtual size in bytes (the first field of ``/proc/self/statm``, in
    pages); 0 where there is no ``/proc``."""
    try:
        return int(Path("/proc/self/statm").read_text().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError, AttributeError):
        return 0


def _limit_and_what(device: torch.device) -> tuple[int | None, str]:
    """The bytes :func:`memory_limit` gives and what they are, for messages."""
    limit = _limit(device)
    where = "" if device.type == "cpu" else f" ({device})"
    what = f"of memory of this machine{where}"
    if device.type == "cpu":
        left = address_space_left()
        if left is not None and (limit is None or left < limit):
            return left, "of address space left to this process (its ulimit -v, RLIMIT_AS)"
    return limit, what


def memory_limit(device=None) -> int | None:
    """Bytes a process could use on ``device`` (the CPU by default): the physical memory
    (or the cgroup's limit, when lower), or the address space the process has left under
    its ``RLIMIT_AS`` when that is less (:func:`address_space_left`); a CUDA device's total
    memory; None where unknown."""
    return _limit_and_what(torch.device("cpu" if device is None else device))[0]


def check_memory(nbytes: float, argument: str, what: str, device=None) -> None:
    """Raise :class:`TooLarge` if ``nbytes`` exceed :func:`memory_limit`.

    The one size check of the public entry points. The message is ``"{what} would need
    {size}, more than the {limit} of memory of this machine"`` (or ``"of address space
    left to this process"`` under a lower ``ulimit -v``): ``what`` should start with the
    argument and its value (``"samples = 10**9: one iteration ..."``); ``argument`` is
    kept on the exception.
    """
    limit, of = _limit_and_what(torch.device("cpu" if device is None else device))
    if limit is not None and nbytes > limit:
        raise TooLarge(f"{what} would need {format_bytes(nbytes)}, more than the "
                       f"{format_bytes(limit)} {of}", argument)


def check_rwpo_sizes(opt) -> None:
    """Refuse an :class:`~torch_rwpo.rwpo.RWPO` whose iteration or relevances cannot fit.

    Estimates the largest buffers: an iteration's noise ``(O, S, *batch, N)``, one update's
    samples, trajectories and mapped trajectories ``(S, *batch, T, D)``, the ``(T, K)``
    basis, and the relevance strategy's samples (PCC: ``(R, *batch, N)`` noise and a chunk
    of trajectories; sigmoid: ``(L, M, O, *batch, N)`` weights). ``TooLarge`` names the
    size furthest above its default: ``samples``, ``n_steps``, ``relevance_samples`` (the
    samples of the relevance strategy) or PCC's ``chunk`` (where it is set; it counts up
    to the relevance samples, as PCC evaluates no more at once).
    """
    p = opt.promp
    item, batch = p.dtype.itemsize, math.prod(p.batch_shape)
    s, o, n, t, d = opt.samples, len(opt.objectives), p.n_weights, opt.n_steps, p.n_dofs
    total = item * (s * batch * (o * n + 3 * n + 4 * t * d) + t * p.n_basis)
    sizes = {"samples": (s, 120), "n_steps": (t, 100)}  # (value, default)
    rel = opt.relevance
    if hasattr(rel, "chunk_for") and hasattr(rel, "samples"):  # PCC
        chunk = rel.chunk_for(batch, p.device)
        total += item * batch * (rel.samples * n + chunk * (2 * n + 4 * t * d))
        sizes["relevance_samples"] = (rel.samples, 10_000)
        if getattr(rel, "chunk", None) is not None:  # set by the user: it may be the cause
            sizes["chunk"] = (chunk, 2048)
    elif hasattr(rel, "inner_samples"):  # sigmoid
        total += 3 * item * rel.inner_samples * rel.samples * o * batch * (n + t * d)
        sizes["relevance_samples"] = (rel.inner_samples * rel.samples, 1600)
    argument = max(sizes, key=lambda k: sizes[k][0] / sizes[k][1])
    check_memory(total, argument,
                 f"{argument} = {sizes[argument][0]}: an RWPO iteration and its relevances "
                 f"(S = {s}, O = {o}, N = {n}, T = {t}, batch {tuple(p.batch_shape)}, "
                 f"{p.dtype})", p.device)


def check_history_size(iterations: int, n_objectives: int, batch_shape) -> None:
    """Refuse a run of ``iterations`` whose history (six float64 statistics per iteration,
    objective and task, and a copy for the result) cannot fit."""
    rows = iterations * n_objectives * math.prod(batch_shape) * 6 * 8
    check_memory(2 * rows, "iterations", f"iterations = {iterations}: the history of the run")
