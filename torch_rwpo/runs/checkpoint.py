"""Checkpoints of RWPO runs.

A checkpoint holds everything a run needs to continue exactly where it stopped: the
iteration, the mean and variances of the weight distribution, the relevances, the history
(:mod:`torch_rwpo.runs.history`), the state of the random number generator, the run's wall
time, and the fingerprint of the settings that determine the run
(:mod:`torch_rwpo.runs.fingerprint`). ``RWPO.run(..., checkpoint=path, checkpoint_every=k)``
writes one every k iterations, at the end, and when Ctrl-C stops the run;
``resume=True`` continues from it, and the resumed run ends bit-identical to an
uninterrupted one (same settings, same seed, same device).

A checkpoint is two files:

- ``path``, the state, format ``torch_rwpo.checkpoint/2``: a dictionary with a SHA-256
  checksum (:mod:`torch_rwpo.runs.files`), written to a temporary file and renamed into place,
  so that a process killed while writing leaves the previous checkpoint, never half a
  one. Its size does not depend on the run's length: besides the state it holds the raw
  samples of fewer than :data:`~torch_rwpo.runs.history.BLOCK` iterations;
- ``path.history``, the history's rows, a file that only grows
  (:class:`~torch_rwpo.runs.history.HistoryLog`): each checkpoint appends the rows completed
  since the previous one, and the state says how many rows are its own and their SHA-256.

Loading checks the checksums and every entry (types, shapes that agree, finite values);
each problem is one line naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from torch_rwpo.runs._schema import (
    SchemaError,
    entry,
    expect_bool,
    expect_dict,
    expect_float,
    expect_int,
    expect_str,
    expect_tensor,
)
from torch_rwpo.runs.files import atomic_save, load_checked, save_checked
from torch_rwpo.runs.history import BLOCK, FIELDS, HistoryLog, HistoryRecorder

__all__ = ["FORMAT", "Checkpoint", "CheckpointWriter", "atomic_save", "save_checkpoint",
           "load_checkpoint"]

FORMAT = "torch_rwpo.checkpoint/2"


@dataclass(frozen=True)
class Checkpoint:
    """The state of an RWPO run after ``iteration`` iterations.

    Attributes
    ----------
    iteration : int
        Iterations done.
    mean, var : torch.Tensor
        ``(*batch, N)`` mean and variances of the weight distribution.
    relevances : torch.Tensor
        ``(O, *batch, N)`` the relevances in use.
    history : HistoryRecorder
        The per-iteration statistics so far (:mod:`torch_rwpo.runs.history`).
    rng_state : torch.Tensor
        The generator's state (``torch.Generator.get_state()``).
    converged : bool
        Whether the run had stopped on convergence.
    seconds, relevance_seconds : float
        Wall time so far, and the part spent on relevances.
    fingerprint : dict
        The settings that determine the run (:func:`~torch_rwpo.runs.fingerprint.fingerprint`);
        resuming with different ones is refused, and so is an empty fingerprint.
    """

    iteration: int
    mean: torch.Tensor
    var: torch.Tensor
    relevances: torch.Tensor
    history: HistoryRecorder
    rng_state: torch.Tensor
    converged: bool
    seconds: float
    relevance_seconds: float
    fingerprint: dict


class CheckpointWriter:
    """Writes the checkpoints of one run to ``path``, appending to its history log.

    Parameters
    ----------
    path : str or Path
        The checkpoint file; the history goes to ``path.history``.
    log : HistoryLog, optional
        The log as :func:`load_checkpoint` verified it (a resumed run); a fresh run starts
        an empty one, cutting off the rows of whatever run wrote there before.
    """

    def __init__(self, path, log: HistoryLog | None = None):
        self.path = Path(path)
        self.log = log

    def save(self, checkpoint: Checkpoint) -> Path:
        """Append the history rows completed since the last save, then write the state
        atomically: its cost does not grow with the run's length."""
        recorder = checkpoint.history
        if self.log is None:
            row_shape = (len(FIELDS), recorder.n_objectives, *recorder.batch_shape)
            self.log = HistoryLog(HistoryLog.for_checkpoint(self.path), row_shape)
        if recorder.rows < self.log.rows:
            raise ValueError(f"checkpoint {self.path}: the history has {recorder.rows} rows, "
                             f"fewer than the {self.log.rows} already written")
        if recorder.rows > self.log.rows or not self.log.path.exists():
            self.log.append(recorder.blocks_after(self.log.rows))
        distances, costs = recorder.pending(checkpoint.mean)
        state = {
            "format": FORMAT,
            "iteration": checkpoint.iteration,
            "mean": checkpoint.mean, "var": checkpoint.var,
            "relevances": checkpoint.relevances,
            "pending_distances": distances, "pending_costs": costs,
            "recent": recorder.recent_tensor(checkpoint.mean),
            "history_rows": self.log.rows, "history_sha256": self.log.sha256,
            "rng_state": checkpoint.rng_state,
            "converged": checkpoint.converged,
            "seconds": checkpoint.seconds,
            "relevance_seconds": checkpoint.relevance_seconds,
            "fingerprint": checkpoint.fingerprint,
        }
        return save_checked(state, self.path)


def save_checkpoint(checkpoint: Checkpoint, path) -> Path:
    """Write ``checkpoint`` to ``path`` (and its whole history to ``path.history``)."""
    return CheckpointWriter(path).save(checkpoint)


def load_checkpoint(path) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint` (its tensors on the CPU).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        In one line naming the file: if it is not a torch_rwpo checkpoint, its content or
        its history does not match their checksums, or an entry is missing or malformed
        (the message names it).
    """
    return read_checkpoint(path)[0]


def read_checkpoint(path) -> tuple[Checkpoint, HistoryLog]:
    """:func:`load_checkpoint`, and the history log positioned for the next append."""
    path = Path(path)
    data = load_checked(path, FORMAT, "checkpoint")
    try:
        fields, (rows, row_shape, sha256), pending, recent = _from_dict(data)
    except SchemaError as err:
        raise ValueError(f"checkpoint {path} is malformed: {err}") from err
    log, history = HistoryLog.read(HistoryLog.for_checkpoint(path), rows, row_shape, sha256)
    recorder = HistoryRecorder(row_shape[1], row_shape[2:], rows=history, pending=pending,
                               recent=recent)
    return Checkpoint(history=recorder, **fields), log


def _from_dict(data: dict):
    """The fields of a checksum-verified state dict, every entry checked, and what to read
    from its history log."""
    iteration = expect_int(entry(data, "iteration"), "iteration", minimum=0)
    mean = expect_tensor(entry(data, "mean"), "mean", finite=True)
    if mean.ndim < 1:
        raise SchemaError(f"entry 'mean' must have shape (*batch, N), got {tuple(mean.shape)}")
    batch, n = tuple(mean.shape[:-1]), mean.shape[-1]
    var = expect_tensor(entry(data, "var"), "var", shape=mean.shape, layout="(*batch, N)",
                        dtype=mean.dtype, finite=True)
    if bool((var < 0).any()):
        raise SchemaError("entry 'var' holds negative variances")
    relevances = entry(data, "relevances")
    n_obj = relevances.shape[0] if isinstance(relevances, torch.Tensor) and relevances.ndim else 0
    expect_tensor(relevances, "relevances", shape=(max(n_obj, 1), *batch, n),
                  layout="(O, *batch, N)", dtype=mean.dtype, finite=True)
    if not bool(((relevances >= 0) & (relevances <= 1)).all()):
        raise SchemaError("entry 'relevances' must lie in [0, 1]")
    pending = entry(data, "pending_distances")
    k = iteration % BLOCK
    samples = pending.shape[2] if isinstance(pending, torch.Tensor) and pending.ndim > 2 else None
    shape = (k, n_obj, samples if k else None, *batch)
    layout = "(iteration % BLOCK, O, S, *batch)"
    expect_tensor(pending, "pending_distances", shape=shape, layout=layout, dtype=mean.dtype)
    costs = expect_tensor(entry(data, "pending_costs"), "pending_costs", shape=pending.shape,
                          layout=layout, dtype=mean.dtype)
    recent = entry(data, "recent")
    expect_tensor(recent, "recent", shape=(None, n_obj, *batch), layout="(m, O, *batch)",
                  dtype=mean.dtype)
    if recent.shape[0] > iteration:
        raise SchemaError(f"entry 'recent' has {recent.shape[0]} rows for {iteration} "
                          f"iterations")
    rows = expect_int(entry(data, "history_rows"), "history_rows", minimum=0)
    if rows != iteration - k:
        raise SchemaError(f"entry 'history_rows' must be iteration - iteration % {BLOCK} = "
                          f"{iteration - k}, got {rows}")
    sha256 = expect_str(entry(data, "history_sha256"), "history_sha256")
    rng_state = expect_tensor(entry(data, "rng_state"), "rng_state", shape=(None,),
                              layout="(bytes,)", dtype=torch.uint8)
    fingerprint = expect_dict(entry(data, "fingerprint"), "fingerprint")
    if not fingerprint:
        raise SchemaError("entry 'fingerprint' is empty: it cannot say which run wrote it")
    seconds = expect_float(entry(data, "seconds"), "seconds", minimum=0.0)
    relevance_seconds = expect_float(entry(data, "relevance_seconds"), "relevance_seconds",
                                     minimum=0.0)
    fields = dict(iteration=iteration, mean=mean, var=var, relevances=relevances,
                  rng_state=rng_state, converged=expect_bool(entry(data, "converged"), "converged"),
                  seconds=seconds, relevance_seconds=relevance_seconds, fingerprint=fingerprint)
    return fields, (rows, (len(FIELDS), n_obj, *batch), sha256), (pending, costs), recent
