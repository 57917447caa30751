"""Ctrl-C during an RWPO run: stop at the next iteration boundary and keep the work.

While :meth:`~torch_rwpo.rwpo.RWPO.run` runs in the main thread with Python's default
SIGINT handler in place, the first Ctrl-C (SIGINT) only sets a flag (:class:`StopRequest`);
the run finishes the iteration it is in, writes its checkpoint (when it has one), and
raises :class:`RunInterrupted`, a ``KeyboardInterrupt`` that carries the result so far. A
second Ctrl-C raises a plain ``KeyboardInterrupt`` at once, without saving. Elsewhere (a
thread other than the main one, or a program that installed its own SIGINT handler)
nothing changes.
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path

__all__ = ["RunInterrupted", "StopRequest"]


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped :meth:`~torch_rwpo.rwpo.RWPO.run` after a whole iteration.

    A ``KeyboardInterrupt``: code that does not catch it stops as before.

    Attributes
    ----------
    result : RWPOResult
        The run so far: bit-identical to an uninterrupted run of ``result.iterations``
        iterations (0 when the relevances were still being computed).
    checkpoint : Path or None
        The checkpoint written at that iteration (``run(..., checkpoint=...)``), from which
        ``resume=True`` continues.
    iterations : int
        The iterations the run was asked for.
    """

    def __init__(self, result, checkpoint, iterations: int):
        self.result = result
        self.checkpoint = None if checkpoint is None else Path(checkpoint)
        self.iterations = iterations
        where = "" if checkpoint is None else f"; checkpoint: {checkpoint}"
        super().__init__(f"RWPO interrupted after {result.iterations} of {iterations} "
                         f"iterations{where}")


class StopRequest:
    """A context manager under which the first SIGINT sets :attr:`requested` instead of
    raising (see the module's docstring); the previous handler is restored on exit."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def _handle(self, signum, frame):
        if self.requested:  # the second Ctrl-C: stop now
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> StopRequest:
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None
