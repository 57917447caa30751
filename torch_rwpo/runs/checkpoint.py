"""Checkpoints of RWPO runs.

A checkpoint holds everything a run needs to continue exactly where it stopped: the
iteration, the mean and variances of the weight distribution, the relevances, the history
(:mod:`torch_rwpo.runs.history`), the state of the random number generator, the run's wall
time, and the fingerprint of the settings that determine the run
(:mod:`torch_rwpo.runs.fingerprint`). ``RWPO.run(..., checkpoint=path, checkpoint_every=k)``
writes one every k iterations, at the end, and when Ctrl-C stops the run;
``resume=True`` continues from it, and the resumed run ends bit-identical to an
uninterrupted one (same settings, same seed, same device). A fresh run refuses to replace
an existing checkpoint unless asked to (``overwrite=True``).

Where a checkpoint cannot be written while the run goes on (a full disk, a file-size
limit, a folder turned read-only), the run stops and raises :class:`CheckpointWriteError`,
which carries the result so far and names the last good checkpoint: the previous one is
intact, since the state is replaced atomically and the history only grows.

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

import errno
import os
from dataclasses import dataclass
from pathlib import Path

import torch

from torch_rwpo._checks import first_line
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
from torch_rwpo.runs.files import atomic_save, check_destination, load_checked, save_checked
from torch_rwpo.runs.history import BLOCK, FIELDS, HistoryLog, HistoryRecorder

__all__ = ["FORMAT", "Checkpoint", "CheckpointWriter", "CheckpointWriteError", "atomic_save",
           "save_checkpoint", "load_checkpoint", "expected_sizes", "check_checkpoint_path",
           "refuse_existing"]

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


class CheckpointWriteError(OSError):
    """A checkpoint of :meth:`~torch_rwpo.rwpo.RWPO.run` could not be written (a full
    disk, a file-size limit, a folder turned read-only, a symbolic link planted at the
    history file): the run stopped there, and its work is in this exception.

    An ``OSError`` with the ``errno`` of the failed write.

    Attributes
    ----------
    result : RWPOResult
        The run so far (or finished): bit-identical to an uninterrupted run of
        ``result.iterations`` iterations.
    path : Path
        The checkpoint file that could not be written.
    checkpoint : Path or None
        The last good checkpoint (``path``, holding ``saved`` iterations), from which
        ``resume=True`` continues once there is room; None when no checkpoint was written.
    saved : int or None
        The iterations the last good checkpoint holds.
    iterations : int
        The iterations the run was asked for.
    """

    def __init__(self, result, path, saved: int | None, iterations: int, cause: OSError):
        self.result = result
        self.path = Path(path)
        self.saved = saved
        self.checkpoint = None if saved is None else self.path
        self.iterations = iterations
        reason = cause.strerror or first_line(cause)
        last = ("no checkpoint was written" if saved is None else
                f"the last good checkpoint is {self.path} ({saved} iterations), from which "
                f"resume=True continues")
        super().__init__(f"cannot write the checkpoint {self.path} after {result.iterations} "
                         f"of {iterations} iterations ({reason}); {last}; the result so far "
                         f"is the exception's .result")
        self.errno, self.strerror = cause.errno, cause.strerror

    def __str__(self) -> str:  # the one-line message, not OSError's "[Errno n] strerror"
        return self.args[0]


def expected_sizes(*, n_weights: int, n_objectives: int, batch_shape, samples: int,
                   iterations: int, itemsize: int, rng_bytes: int = 0) -> tuple[int, int]:
    """At least the bytes of a run's checkpoint files: ``(state, history)``.

    The state holds the ``(*batch, N)`` mean and variances, the ``(O, *batch, N)``
    relevances, and the raw distances and costs ``(O, S, *batch)`` of up to ``BLOCK - 1``
    iterations (in the dtype of ``itemsize`` bytes), and the generator's state; the
    history ``iterations`` rows of ``(6, O, *batch)`` float64 (of blocks completed). The
    files' headers and the fingerprint come on top.
    """
    batch = 1
    for b in batch_shape:
        batch *= int(b)
    state = itemsize * batch * (n_weights * (2 + n_objectives)
                                + 2 * (BLOCK - 1) * n_objectives * samples) + rng_bytes
    history = 8 * len(FIELDS) * n_objectives * batch * (iterations - iterations % BLOCK)
    return state, history


def check_checkpoint_path(path, *, state: int = 0, history: int = 0) -> Path:
    """Check, before a run, that its checkpoint ``path`` and history ``path.history`` can be
    written (:func:`~torch_rwpo.runs.files.check_destination`: neither is a symbolic link
    or a folder, the folder is writable), with room for ``state`` and ``history`` bytes
    (:func:`expected_sizes`; the history already written counts as written).

    Raises
    ------
    FileNotFoundError, ValueError
        As :func:`~torch_rwpo.runs.files.check_destination`, naming the file.
    """
    log = HistoryLog.for_checkpoint(path)
    written = log.stat().st_size if log.is_file() and not log.is_symlink() else 0
    check_destination(path, "checkpoint", sizes=(state, max(history - written, 0)),
                      largest=max(state, history))
    check_destination(log, "checkpoint's history")
    return Path(path)


def refuse_existing(path, *, resume: str = "resume=True",
                    overwrite: str = "overwrite=True") -> None:
    """Raise a FileExistsError if a checkpoint (or a link, or anything) is at ``path``: a
    fresh run would replace it. The message names the run it holds and the options that
    continue it (``resume``) or replace it (``overwrite``), as the caller spells them."""
    path = Path(path)
    if not os.path.lexists(path):
        return
    try:
        held = f"holds a run of {read_checkpoint(path)[0].iteration} iterations"
    except (OSError, ValueError):
        held = "exists (not a readable checkpoint)"
    err = FileExistsError(f"the checkpoint {path} {held}, which a fresh run would replace: "
                          f"pass {resume} to continue it, or {overwrite} to replace it")
    err.errno = errno.EEXIST
    raise err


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

    def __init__(self, path, log: HistoryLog | None = None, saved: int | None = None):
        self.path = Path(path)
        self.log = log
        #: The iterations of the last checkpoint written (or resumed from), None if none.
        self.saved = saved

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
        out = save_checked(state, self.path)
        self.saved = checkpoint.iteration
        return out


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
