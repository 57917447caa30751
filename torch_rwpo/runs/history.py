"""The per-iteration history of an RWPO run, kept at a cost independent of the run's length.

:class:`~torch_rwpo.rwpo.History` holds, per iteration and objective, the mean, min and max
of the distances and costs of the samples of that objective's update. A run records them
with a :class:`HistoryRecorder`: the raw ``(O, S, *batch)`` distances and costs of the
iterations of the current block of :data:`BLOCK` iterations (blocks counted from
iteration 0) are kept as they are and reduced to float64 statistics once the block is
full. Every block is reduced as one tensor of the same shape, so the statistics are the
same bits whether a run was interrupted and resumed or not, and recording costs a list
append per iteration.

A checkpoint stores the raw samples of the current block (at most ``BLOCK - 1``
iterations) and appends the statistics of the blocks completed since the previous
checkpoint to a :class:`HistoryLog`, a file that only grows: the cost of a checkpoint does
not depend on how long the run has been going.
"""

from __future__ import annotations

import hashlib
import os
from collections import deque
from pathlib import Path

import numpy as np
import torch

from torch_rwpo.runs.files import open_log

__all__ = ["BLOCK", "FIELDS", "HistoryRecorder", "HistoryLog"]

#: Iterations whose raw samples are reduced together (and that a checkpoint holds raw).
BLOCK = 16
#: The statistics of a row, in the order of :class:`~torch_rwpo.rwpo.History`'s fields.
FIELDS = ("cost_mean", "cost_min", "cost_max", "distance_mean", "distance_min",
          "distance_max")


def _statistics(distances: list[torch.Tensor], costs: list[torch.Tensor]) -> torch.Tensor:
    """``(k, 6, O, *batch)`` float64 rows (:data:`FIELDS`) of ``k`` iterations' samples
    ``(O, S, *batch)``."""
    d = torch.stack(distances).double()  # (k, O, S, *batch)
    c = torch.stack(costs).double()
    return torch.stack([c.mean(2), c.amin(2), c.amax(2), d.mean(2), d.amin(2), d.amax(2)], 1)


class HistoryRecorder:
    """The history of a run so far: reduced rows, the raw samples of the current block, and
    the mean distances of the last iterations (for the convergence test).

    Parameters
    ----------
    n_objectives : int
        O.
    batch_shape : tuple of int
        The batch shape of the run.
    rows : torch.Tensor, optional
        ``(R, 6, O, *batch)`` float64 rows already reduced (R a multiple of :data:`BLOCK`).
    pending : tuple of torch.Tensor, optional
        ``(k, O, S, *batch)`` raw distances and costs of the current block, k < BLOCK.
    recent : torch.Tensor, optional
        ``(m, O, *batch)`` per-iteration mean distances of the last m iterations.
    """

    def __init__(self, n_objectives: int, batch_shape, *, rows: torch.Tensor | None = None,
                 pending: tuple[torch.Tensor, torch.Tensor] | None = None,
                 recent: torch.Tensor | None = None):
        self.n_objectives = n_objectives
        self.batch_shape = tuple(batch_shape)
        self._blocks: list[torch.Tensor] = [] if rows is None or not len(rows) else [rows]
        self._rows = 0 if rows is None else rows.shape[0]
        self._distances: list[torch.Tensor] = [] if pending is None else list(pending[0])
        self._costs: list[torch.Tensor] = [] if pending is None else list(pending[1])
        self.recent: deque[torch.Tensor] = deque([] if recent is None else recent.unbind(0))

    def to(self, device) -> HistoryRecorder:
        """A copy with every tensor on ``device`` (a checkpoint loads on the CPU)."""
        rows = [b.to(device) for b in self._blocks]
        out = HistoryRecorder(self.n_objectives, self.batch_shape)
        out._blocks, out._rows = rows, self._rows
        out._distances = [t.to(device) for t in self._distances]
        out._costs = [t.to(device) for t in self._costs]
        out.recent = deque(t.to(device) for t in self.recent)
        return out

    @property
    def iterations(self) -> int:
        """Iterations recorded."""
        return self._rows + len(self._distances)

    @property
    def rows(self) -> int:
        """Iterations reduced to rows (a multiple of :data:`BLOCK`)."""
        return self._rows

    def add(self, distances: torch.Tensor, costs: torch.Tensor) -> None:
        """Record one iteration: the ``(O, S, *batch)`` distances and costs of its updates."""
        self._distances.append(distances)
        self._costs.append(costs)
        if len(self._distances) == BLOCK:
            self._blocks.append(_statistics(self._distances, self._costs))
            self._rows += BLOCK
            self._distances, self._costs = [], []

    def remember(self, mean_distances: torch.Tensor, keep: int) -> None:
        """Keep ``(O, *batch)`` mean distances of an iteration, the last ``keep`` of them."""
        self.recent.append(mean_distances)
        while len(self.recent) > keep:
            self.recent.popleft()

    def blocks_after(self, rows: int) -> list[torch.Tensor]:
        """The reduced rows after the first ``rows`` (a multiple of :data:`BLOCK`), as
        blocks, without copying the earlier ones."""
        out, start = [], 0
        for block in self._blocks:
            end = start + block.shape[0]
            if end > rows:
                out.append(block[max(rows - start, 0):])
            start = end
        return out

    def pending(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The raw distances and costs of the current block, ``(k, O, S, *batch)`` each
        (``like``'s dtype and device when k = 0)."""
        if not self._distances:
            empty = like.new_zeros(0, self.n_objectives, 0, *self.batch_shape)
            return empty, empty
        return torch.stack(self._distances), torch.stack(self._costs)

    def recent_tensor(self, like: torch.Tensor) -> torch.Tensor:
        """The remembered mean distances, ``(m, O, *batch)``."""
        if not self.recent:
            return like.new_zeros(0, self.n_objectives, *self.batch_shape)
        return torch.stack(list(self.recent))

    def fields(self) -> dict[str, torch.Tensor]:
        """Every recorded iteration, as :class:`~torch_rwpo.rwpo.History`'s fields
        ``(iterations, O, *batch)`` float64."""
        blocks = list(self._blocks)
        if self._distances:
            blocks.append(_statistics(self._distances, self._costs))
        if not blocks:
            rows = torch.zeros(0, len(FIELDS), self.n_objectives, *self.batch_shape,
                               dtype=torch.float64)
        else:
            rows = torch.cat(blocks) if len(blocks) > 1 else blocks[0]
        return {name: rows[:, i].clone() for i, name in enumerate(FIELDS)}


class HistoryLog:
    """An append-only file of history rows, next to a checkpoint (``<checkpoint>.history``).

    Rows are ``(6, O, *batch)`` float64 (:data:`FIELDS`), little-endian, one after the
    other. The checkpoint says how many rows belong to it and their SHA-256, so rows written
    after it (by a run killed before its next checkpoint) are ignored, and cut off by the
    next append.

    Parameters
    ----------
    path : str or Path
        The log file.
    row_shape : tuple of int
        ``(6, O, *batch)``.
    rows : int
        Rows at the start of the file that are already part of the run.
    digest : hashlib object, optional
        The running SHA-256 of those rows (:meth:`read` verifies them).
    """

    def __init__(self, path, row_shape, rows: int = 0, digest=None):
        self.path = Path(path)
        self.row_shape = tuple(row_shape)
        self.rows = rows
        self._hash = digest if digest is not None else hashlib.sha256()

    @staticmethod
    def for_checkpoint(checkpoint) -> Path:
        """The log file of the checkpoint file ``checkpoint``."""
        checkpoint = Path(checkpoint)
        return checkpoint.with_name(checkpoint.name + ".history")

    @property
    def row_bytes(self) -> int:
        return 8 * int(np.prod(self.row_shape))

    @property
    def sha256(self) -> str:
        """Hex SHA-256 of the rows written so far."""
        return self._hash.hexdigest()

    def append(self, blocks: list[torch.Tensor]) -> None:
        """Write ``(k, *row_shape)`` blocks after the first :attr:`rows` rows (cutting off
        anything beyond them) and flush them to disk (``fsync``). The file is opened with
        ``O_NOFOLLOW`` (:func:`~torch_rwpo.runs.files.open_log`): a symbolic link there is
        refused, its target never written."""
        data = b"".join(_bytes(b) for b in blocks)
        offset = self.rows * self.row_bytes
        with open_log(self.path) as f:
            f.truncate(offset)
            f.seek(offset)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        self._hash.update(data)
        self.rows += len(data) // self.row_bytes

    @classmethod
    def read(cls, path, rows: int, row_shape, sha256: str) -> tuple[HistoryLog, torch.Tensor]:
        """The first ``rows`` rows ``(rows, *row_shape)`` of the log at ``path``, verified
        against ``sha256``, and the log, positioned after them.

        Raises
        ------
        ValueError
            If the file is missing or shorter than ``rows`` rows, or their SHA-256 is not
            ``sha256``; the message names the file.
        """
        log = cls(path, row_shape)
        size = rows * log.row_bytes
        if rows and not log.path.is_file():
            raise ValueError(f"{log.path}: the history file of the checkpoint is missing (it "
                             f"needs {rows} rows); keep it next to its checkpoint")
        data = b""
        if rows:
            with open(log.path, "rb") as f:
                data = f.read(size)
        if len(data) < size:
            raise ValueError(f"{log.path}: the history file holds {len(data) // log.row_bytes} "
                             f"of the {rows} rows its checkpoint needs (truncated, or from "
                             f"another run)")
        log._hash.update(data)
        if log.sha256 != sha256:
            raise ValueError(f"{log.path}: the history does not match the checksum its "
                             f"checkpoint holds: it was changed or corrupted, or belongs to "
                             f"another run")
        log.rows = rows
        array = np.frombuffer(data, dtype="<f8").reshape(rows, *log.row_shape)
        return log, torch.from_numpy(array.astype(np.float64))


def _bytes(block: torch.Tensor) -> bytes:
    return block.detach().cpu().contiguous().numpy().astype("<f8", copy=False).tobytes()
