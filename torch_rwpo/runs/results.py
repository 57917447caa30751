"""Saving and loading RWPO results, without the command line.

The file is a ``torch.save`` of a plain dictionary (tensors, numbers, strings, lists and
dicts only, so :func:`load_result` reads it with ``weights_only=True``)::

    {
      "format": "torch_rwpo.result/3",
      "version": "<torch_rwpo version that wrote it>",
      "promp": {"n_dofs", "n_basis", "width", "ridge", "cov_floor", "mean", "cov"},
      "relevances": (O, *batch, N) tensor,
      "history": {"cost_mean", ..., "distance_max"}: (iterations, O, *batch) tensors,
      "report": {"distance", "spread", "tolerance", "reached", "collapsed", "stalled"}:
                (O, *batch) ("stalled" is absent from files of torch_rwpo 0.1: False),
      "objective_names": [str], "n_steps": int,
      "targets": [(P,) or (*batch, P) tensor, or None], "phases": [float or None],
      "iterations": int, "converged": bool,
      "seconds": float, "relevance_seconds": float,
      "config": {...},  # what the caller passed: scenario, hyperparameters, ...
      "sha256": "<hex SHA-256 of everything else>"
    }

The checksum (:mod:`torch_rwpo.runs.files`) is verified on load: torch does not check the CRCs
of its zip files, and a flipped bit in a tensor would load as a wrong number. Files of
format ``torch_rwpo.result/2`` (no checksum) are refused: write them again.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import torch

from torch_rwpo._checks import check_device
from torch_rwpo._version import __version__
from torch_rwpo.diagnostics import ObjectiveReport
from torch_rwpo.promp import ProMP
from torch_rwpo.runs._schema import (
    SchemaError,
    entry,
    expect_bool,
    expect_dict,
    expect_float,
    expect_int,
    expect_list,
    expect_str,
    expect_tensor,
)
from torch_rwpo.runs.files import check_destination, load_checked, save_checked
from torch_rwpo.rwpo import History, RWPOResult

__all__ = ["FORMAT", "LoadedResult", "save_result", "load_result"]

FORMAT = "torch_rwpo.result/3"


@dataclass(frozen=True)
class LoadedResult:
    """What :func:`load_result` returns: the result, its config and the writing version."""

    result: RWPOResult
    config: dict
    version: str


def save_result(result: RWPOResult, path, *, config: dict | None = None) -> Path:
    """Write ``result`` (and a ``config`` dict of plain values) to ``path``.

    The file is written next to its destination and renamed into place, so an interrupted
    save never leaves a half-written result.

    Raises
    ------
    TypeError
        If ``result`` is not an :class:`~torch_rwpo.rwpo.RWPOResult`, or ``config`` is not a
        dict of plain values (None, bool, int, float, str, and lists/tuples/dicts with
        string keys of them) that :func:`load_result` could read back; the message names
        the offending key.
    FileNotFoundError, ValueError
        If ``path``'s folder does not exist, ``path`` is a folder, or the folder cannot be
        written (:func:`~torch_rwpo.runs.files.check_destination`), before anything is written.
    """
    if not isinstance(result, RWPOResult):
        raise TypeError(f"result must be an RWPOResult, got {type(result).__name__}")
    if config is not None and not isinstance(config, dict):
        raise TypeError(f"config must be a dict of plain values, got {type(config).__name__}")
    _check_plain(config or {}, "config")
    check_destination(path, "result")

    p = result.promp
    data = {
        "format": FORMAT,
        "version": __version__,
        "promp": {"n_dofs": p.n_dofs, "n_basis": p.n_basis, "width": p.width,
                  "ridge": p.ridge, "cov_floor": p.cov_floor, "mean": p.mean.detach().cpu(),
                  "cov": p.cov.detach().cpu()},
        "relevances": result.relevances.detach().cpu(),
        "history": {k: v.cpu() for k, v in dataclasses.asdict(result.history).items()},
        "report": {k: v.cpu() for k, v in dataclasses.asdict(result.report).items()},
        "objective_names": list(result.objective_names),
        "n_steps": result.n_steps,
        "targets": [None if t is None else t.detach().cpu() for t in result.targets],
        "phases": list(result.phases),
        "iterations": result.iterations,
        "converged": result.converged,
        "seconds": result.seconds,
        "relevance_seconds": result.relevance_seconds,
        "config": dict(config or {}),
    }
    return save_checked(data, path)


def load_result(path, *, device=None) -> LoadedResult:
    """Read a file written by :func:`save_result`, its tensors on ``device`` (CPU by default).

    The checksum is verified and every entry checked against the format above (types,
    shapes that agree with each other, finite values, relevances in [0, 1], ``iterations``
    rows of history) before anything is built from it.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        In one line naming the file: if it is not a torch_rwpo result file (another torch
        file, a checkpoint, junk), its content does not match its checksum (corrupted or
        edited), or it has missing or malformed entries (the message names the entry).
    """
    device = check_device(device)
    data = load_checked(path, FORMAT, "result file", device=device)
    try:
        return _from_dict(data, device)
    except SchemaError as err:
        kind = "an incomplete" if str(err).startswith("it has no entry") else "a malformed"
        raise ValueError(f"{path} is {kind} torch_rwpo result file: {err}") from err
    except (TypeError, ValueError) as err:  # what ProMP and the dataclasses still refuse
        raise ValueError(f"{path} is a malformed torch_rwpo result file: {err}") from err


def _from_dict(data: dict, device) -> LoadedResult:
    """The result of a checksum-verified file's dict, every entry checked first."""
    q = expect_dict(entry(data, "promp"), "promp", _PROMP_KEYS)
    n_dofs = expect_int(q["n_dofs"], "promp.n_dofs", minimum=1)
    n_basis = expect_int(q["n_basis"], "promp.n_basis", minimum=1)
    n = n_dofs * n_basis
    width = expect_float(q["width"], "promp.width", minimum=0.0, optional=True)
    if width == 0.0:
        raise SchemaError("entry 'promp.width' must be > 0 or None, got 0")
    mean = q["mean"]
    batch = tuple(mean.shape[:-1]) if isinstance(mean, torch.Tensor) else ()
    expect_tensor(mean, "promp.mean", shape=(*batch, n), layout="(*batch, N)", finite=True)
    cov = expect_tensor(q["cov"], "promp.cov", shape=(*batch, n, n),
                        layout="(*batch, N, N)", dtype=mean.dtype, finite=True)
    relevances = entry(data, "relevances")
    n_obj = relevances.shape[0] if isinstance(relevances, torch.Tensor) and relevances.ndim else 0
    expect_tensor(relevances, "relevances", shape=(max(n_obj, 1), *batch, n),
                  layout="(O, *batch, N)", finite=True)
    if not bool(((relevances >= 0) & (relevances <= 1)).all()):
        raise SchemaError("entry 'relevances' must lie in [0, 1]")
    iterations = expect_int(entry(data, "iterations"), "iterations", minimum=0)
    history = expect_dict(entry(data, "history"), "history",
                          [f.name for f in dataclasses.fields(History)])
    for key, value in history.items():
        expect_tensor(value, f"history.{key}", shape=(iterations, n_obj, *batch),
                      layout="(iterations, O, *batch)", dtype=torch.float64)
    report = dict(expect_dict(entry(data, "report"), "report"))
    if "stalled" not in report and isinstance(report.get("reached"), torch.Tensor):
        report["stalled"] = torch.zeros_like(report["reached"])  # files of torch_rwpo 0.1
    expect_dict(report, "report", [f.name for f in dataclasses.fields(ObjectiveReport)])
    for key, value in report.items():
        expect_tensor(value, f"report.{key}", shape=(n_obj, *batch), layout="(O, *batch)",
                      dtype=torch.bool if key in ("reached", "collapsed", "stalled")
                      else "floating")
    names = expect_list(entry(data, "objective_names"), "objective_names", length=n_obj)
    for i, name in enumerate(names):
        expect_str(name, f"objective_names[{i}]")
    targets = expect_list(entry(data, "targets"), "targets", length=n_obj)
    for i, target in enumerate(targets):
        if target is not None:
            expect_tensor(target, f"targets[{i}]", finite=True)
    phases = expect_list(entry(data, "phases"), "phases", length=n_obj)
    for i, z in enumerate(phases):
        expect_float(z, f"phases[{i}]", minimum=0.0, maximum=1.0, optional=True)
    config = expect_dict(entry(data, "config"), "config")
    version = expect_str(entry(data, "version"), "version")
    promp = ProMP(n_dofs, n_basis, width=width,
                  ridge=expect_float(q["ridge"], "promp.ridge", minimum=0.0),
                  cov_floor=expect_float(q["cov_floor"], "promp.cov_floor", minimum=0.0),
                  dtype=mean.dtype, device=device).with_distribution(mean, cov)
    result = RWPOResult(
        promp=promp, relevances=relevances, history=History(**history),
        objective_names=names, n_steps=expect_int(entry(data, "n_steps"), "n_steps", minimum=2),
        targets=targets, phases=phases, iterations=iterations,
        converged=expect_bool(entry(data, "converged"), "converged"),
        seconds=expect_float(entry(data, "seconds"), "seconds", minimum=0.0),
        relevance_seconds=expect_float(entry(data, "relevance_seconds"), "relevance_seconds",
                                       minimum=0.0),
        report=ObjectiveReport(**report))
    return LoadedResult(result=result, config=config, version=version)


_PROMP_KEYS = ("n_dofs", "n_basis", "width", "ridge", "cov_floor", "mean", "cov")


_PLAIN = (type(None), bool, int, float, str)


def _check_plain(value, where: str) -> None:
    """TypeError naming the first entry of ``value`` that is not a plain value."""
    if isinstance(value, _PLAIN):
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_plain(v, f"{where}[{i}]")
        return
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"{where} keys must be strings, got {k!r}")
            _check_plain(v, f"{where}[{k!r}]")
        return
    raise TypeError(f"{where} must be a plain value (None, bool, int, float, str, list, "
                    f"dict), got {type(value).__name__}")
