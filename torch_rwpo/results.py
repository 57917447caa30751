"""Saving and loading RWPO results, without the command line.

The file is a ``torch.save`` of a plain dictionary (tensors, numbers, strings, lists and
dicts only, so :func:`load_result` reads it with ``weights_only=True``)::

    {
      "format": "torch_rwpo.result/1",
      "version": "<torch_rwpo version that wrote it>",
      "promp": {"n_dofs", "n_basis", "width", "ridge", "cov_floor", "mean", "cov"},
      "relevances": (O, *batch, N) tensor,
      "history": {"reward_mean", ..., "distance_max"}: (iterations, O, *batch) tensors,
      "objective_names": [str], "iterations": int, "converged": bool,
      "seconds": float, "relevance_seconds": float,
      "config": {...}  # what the caller passed: scenario, hyperparameters, ...
    }
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import torch

from torch_rwpo.checkpoint import atomic_save
from torch_rwpo.promp import ProMP
from torch_rwpo.rwpo import History, RWPOResult

__all__ = ["FORMAT", "LoadedResult", "save_result", "load_result"]

FORMAT = "torch_rwpo.result/1"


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
    """
    from torch_rwpo import __version__

    p = result.promp
    data = {
        "format": FORMAT,
        "version": __version__,
        "promp": {"n_dofs": p.n_dofs, "n_basis": p.n_basis, "width": p.width,
                  "ridge": p.ridge, "cov_floor": p.cov_floor, "mean": p.mean.detach().cpu(),
                  "cov": p.cov.detach().cpu()},
        "relevances": result.relevances.detach().cpu(),
        "history": {k: v.cpu() for k, v in dataclasses.asdict(result.history).items()},
        "objective_names": list(result.objective_names),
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
        If it is not a torch_rwpo result file.
    """
    path = Path(path)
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
    q = data["promp"]
    promp = ProMP(q["n_dofs"], q["n_basis"], width=q["width"], ridge=q["ridge"],
                  cov_floor=q["cov_floor"], dtype=q["mean"].dtype,
                  device=device).with_distribution(q["mean"], q["cov"])
    result = RWPOResult(promp=promp, relevances=data["relevances"],
                        history=History(**data["history"]),
                        objective_names=list(data["objective_names"]),
                        iterations=data["iterations"], converged=data["converged"],
                        seconds=data["seconds"], relevance_seconds=data["relevance_seconds"])
    return LoadedResult(result=result, config=data["config"], version=data["version"])
