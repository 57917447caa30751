"""Saving and loading RWPO results, without the command line.

The file is a ``torch.save`` of a plain dictionary (tensors, numbers, strings, lists and
dicts only, so :func:`load_result` reads it with ``weights_only=True``)::

    {
      "format": "torch_rwpo.result/2",
      "version": "<torch_rwpo version that wrote it>",
      "promp": {"n_dofs", "n_basis", "width", "ridge", "cov_floor", "mean", "cov"},
      "relevances": (O, *batch, N) tensor,
      "history": {"cost_mean", ..., "distance_max"}: (iterations, O, *batch) tensors,
      "report": {"distance", "spread", "tolerance", "reached", "collapsed"}: (O, *batch),
      "objective_names": [str], "n_steps": int,
      "targets": [(P,) or (*batch, P) tensor, or None], "phases": [float or None],
      "iterations": int, "converged": bool,
      "seconds": float, "relevance_seconds": float,
      "config": {...}  # what the caller passed: scenario, hyperparameters, ...
    }
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import torch

from torch_rwpo._checks import check_device
from torch_rwpo.checkpoint import atomic_save
from torch_rwpo.diagnostics import ObjectiveReport
from torch_rwpo.promp import ProMP
from torch_rwpo.rwpo import History, RWPOResult

__all__ = ["FORMAT", "LoadedResult", "save_result", "load_result"]

FORMAT = "torch_rwpo.result/2"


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
    """
    from torch_rwpo import __version__

    if not isinstance(result, RWPOResult):
        raise TypeError(f"result must be an RWPOResult, got {type(result).__name__}")
    if config is not None and not isinstance(config, dict):
        raise TypeError(f"config must be a dict of plain values, got {type(config).__name__}")
    _check_plain(config or {}, "config")
    if not Path(path).parent.is_dir():
        raise FileNotFoundError(f"cannot save the result to {path}: its directory "
                                f"{Path(path).parent} does not exist")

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
    return atomic_save(data, path)


def load_result(path, *, device=None) -> LoadedResult:
    """Read a file written by :func:`save_result`.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If it is not a torch_rwpo result file, or one with missing or malformed entries.
    """
    path = Path(path)
    device = check_device(device)
    if not path.is_file():
        raise FileNotFoundError(f"result file not found: {path}")
    try:
        data = torch.load(path, map_location=device or "cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unreadable file gets the same message
        raise ValueError(f"{path} is not a torch_rwpo result file ({err})") from err
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not a torch_rwpo result file (format "
                         f"{data.get('format') if isinstance(data, dict) else None!r}, "
                         f"expected {FORMAT!r})")
    try:
        q = data["promp"]
        promp = ProMP(q["n_dofs"], q["n_basis"], width=q["width"], ridge=q["ridge"],
                      cov_floor=q["cov_floor"], dtype=q["mean"].dtype,
                      device=device).with_distribution(q["mean"], q["cov"])
        result = RWPOResult(promp=promp, relevances=data["relevances"],
                            history=History(**data["history"]),
                            objective_names=list(data["objective_names"]),
                            n_steps=data["n_steps"], targets=list(data["targets"]),
                            phases=list(data["phases"]),
                            iterations=data["iterations"], converged=data["converged"],
                            seconds=data["seconds"],
                            relevance_seconds=data["relevance_seconds"],
                            report=ObjectiveReport(**data["report"]))
        return LoadedResult(result=result, config=data["config"], version=data["version"])
    except KeyError as err:
        raise ValueError(f"{path} is an incomplete torch_rwpo result file: it has no entry "
                         f"{err.args[0]!r}") from err
    except (TypeError, ValueError, AttributeError) as err:
        raise ValueError(f"{path} is a malformed torch_rwpo result file: "
                         f"{type(err).__name__}: {err}") from err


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
