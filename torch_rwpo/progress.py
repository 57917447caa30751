"""The progress of a run on stderr: a tqdm bar on a terminal, plain lines in a log.

On a terminal, :class:`Progress` draws a tqdm bar (iterations, rate, elapsed time and ETA).
When the stream is not a terminal (a log file, a pipe, CI), carriage returns would pile up
a bar's redraws on one line, so it writes whole lines instead, with the same numbers and
from the same formatter (``tqdm.format_meter``), at most every ``interval`` seconds of
wall time, plus the last one.

Nothing is drawn before the first :meth:`Progress.update`, so what the first iteration
prints (a compilation, :mod:`torch_rwpo.compiling`) comes before the bar, not across it.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from tqdm import tqdm

__all__ = ["Progress"]

#: A line of the log output (tqdm's ``bar_format``).
_LINE = ("{n_fmt}/{total_fmt} iterations ({percentage:.0f}%) in {elapsed}, {rate_fmt}, "
         "ETA {remaining}")


class Progress:
    """Progress of ``total`` iterations, written to ``file`` (stderr by default).

    Parameters
    ----------
    total : int
        Iterations of the whole run.
    initial : int
        Iterations already done (a resumed run).
    desc : str
        Label in front of the numbers.
    file : text stream, optional
        Where to write; ``sys.stderr`` when None.
    interval : float
        Seconds between two lines when ``file`` is not a terminal.
    unit : str
        What is counted (``"it"``: iterations; ``"task"`` for many tasks).

    Examples
    --------
    >>> import io
    >>> log = io.StringIO()
    >>> with Progress(3, file=log) as progress:
    ...     for done in range(1, 4):
    ...         progress.update(done)
    >>> "\\r" in log.getvalue(), log.getvalue().splitlines()[-1].startswith("RWPO: 3/3 iterations")
    (False, True)
    """

    def __init__(self, total: int, *, initial: int = 0, desc: str = "RWPO",
                 file: TextIO | None = None, interval: float = 10.0, unit: str = "it"):
        self.total = total
        self.unit = unit
        self._line = _LINE if unit == "it" else _LINE.replace("iterations", f"{unit}s")
        self.initial = initial
        self.desc = desc
        self.file = sys.stderr if file is None else file
        self.interval = interval
        self.done = initial
        self._bar: tqdm | None = None
        self._start = time.perf_counter()
        self._last_line: float | None = None
        isatty = getattr(self.file, "isatty", None)
        self.terminal = bool(isatty is not None and isatty())

    def update(self, done: int) -> None:
        """``done`` iterations are finished (counted from the start of the run)."""
        self.done = done
        if self.terminal:
            if self._bar is None:
                self._bar = tqdm(total=self.total, initial=self.initial, desc=self.desc,
                                 file=self.file, unit=self.unit, dynamic_ncols=True, leave=True)
            self._bar.update(done - self._bar.n)
            return
        now = time.perf_counter()
        if self._last_line is None or now - self._last_line >= self.interval \
                or done >= self.total:
            self._write_line(now)

    def _write_line(self, now: float) -> None:
        self._last_line = now
        # ``initial``: the rate and the ETA count this process's iterations only
        line = tqdm.format_meter(self.done, self.total, now - self._start, unit=self.unit,
                                 initial=self.initial, bar_format=self._line)
        self.file.write(f"{self.desc}: {line}\n")
        self.file.flush()

    def close(self) -> None:
        """End the bar (a run that stopped early leaves it where it stopped)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif not self.terminal and self.done > self.initial and (
                self._last_line is None or self.done < self.total):
            self._write_line(time.perf_counter())

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
