"""Ctrl-C or SIGTERM during an RWPO run: stop at the next iteration boundary, keep the work.

While :meth:`~torch_rwpo.rwpo.RWPO.run` runs in the main thread, the first SIGINT (Ctrl-C)
or SIGTERM (what schedulers such as SLURM, Kubernetes and systemd send before a SIGKILL)
only sets a flag (:class:`StopRequest`); the run finishes the iteration it is in, writes
its checkpoint (when it has one), and raises :class:`RunInterrupted`, a
``KeyboardInterrupt`` that carries the result so far and the signal. A second signal
raises a plain ``KeyboardInterrupt`` at once, without saving.

A signal's handler is only replaced where it is Python's default (SIGINT:
``signal.default_int_handler``; SIGTERM: ``SIG_DFL``, which kills the process): a program
that installed its own handler keeps it, and so does a thread other than the main one
(where handlers cannot be set). The previous handlers are restored when the run ends.
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path

__all__ = ["RunInterrupted", "StopRequest", "SIGNALS", "exit_code"]

#: The signals a run stops on after the iteration, with their defaults (what is replaced).
SIGNALS = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}


def exit_code(signum: int) -> int:
    """The exit code of a program stopped by signal ``signum``: ``128 + signum`` (130 for
    SIGINT, 143 for SIGTERM), as shells report it."""
    return 128 + int(signum)


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM stopped :meth:`~torch_rwpo.rwpo.RWPO.run` after a whole iteration.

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
    signal : signal.Signals
        The signal that stopped it: ``SIGINT`` (Ctrl-C) or ``SIGTERM``.
    """

    def __init__(self, result, checkpoint, iterations: int, signum: int = signal.SIGINT):
        self.result = result
        self.checkpoint = None if checkpoint is None else Path(checkpoint)
        self.iterations = iterations
        self.signal = signal.Signals(signum)
        where = "" if checkpoint is None else f"; checkpoint: {checkpoint}"
        super().__init__(f"RWPO interrupted ({self.signal.name}) after {result.iterations} "
                         f"of {iterations} iterations{where}")


class StopRequest:
    """A context manager under which the first SIGINT or SIGTERM sets :attr:`requested`
    (and :attr:`signal`) instead of stopping the program (see the module's docstring); the
    previous handlers are restored on exit."""

    def __init__(self):
        self.requested = False
        self.signal: signal.Signals | None = None
        self._previous: dict = {}

    def _handle(self, signum, frame):
        if self.requested:  # the second signal: stop now
            raise KeyboardInterrupt
        self.requested = True
        self.signal = signal.Signals(signum)

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for signum, default in SIGNALS.items():
                if signal.getsignal(signum) is default:
                    self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous = {}
