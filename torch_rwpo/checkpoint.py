"""Checkpoints of RWPO runs, and the atomic file writes they and result files share.

A checkpoint holds everything a run needs to continue exactly where it stopped: the
iteration, the mean and variances of the weight distribution, the relevances, the
distances and costs seen so far (for the history), the state of the random number
generator and the run's wall time. ``RWPO.run(..., checkpoint=path, checkpoint_every=k)``
writes one every k iterations and at the end; ``resume=True`` continues from it, and the
resumed run ends bit-identical to an uninterrupted one (same seed, same device).

Files are written next to their destination and renamed into place (:func:`atomic_save`):
a process killed while writing leaves the previous checkpoint, never a half-written one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from torch_rwpo.files import atomic_save

__all__ = ["FORMAT", "Checkpoint", "atomic_save", "save_checkpoint", "load_checkpoint"]

FORMAT = "torch_rwpo.checkpoint/1"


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
    distances, costs : torch.Tensor
        ``(iteration * O, S, *batch)`` per update: the samples' distances and costs.
    rng_state : torch.Tensor
        The generator's state (``torch.Generator.get_state()``).
    converged : bool
        Whether the run had stopped on convergence.
    seconds, relevance_seconds : float
        Wall time so far, and the part spent on relevances.
    fingerprint : dict
        The optimiser's settings; resuming with different ones is refused.
    """

    iteration: int
    mean: torch.Tensor
    var: torch.Tensor
    relevances: torch.Tensor
    distances: torch.Tensor
    costs: torch.Tensor
    rng_state: torch.Tensor
    converged: bool
    seconds: float
    relevance_seconds: float
    fingerprint: dict


def save_checkpoint(checkpoint: Checkpoint, path) -> Path:
    """Write ``checkpoint`` to ``path`` atomically (:func:`atomic_save`)."""
    data = {"format": FORMAT, **{k: getattr(checkpoint, k)
                                 for k in Checkpoint.__dataclass_fields__}}
    return atomic_save(data, path)


def load_checkpoint(path) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint` (its tensors on the CPU).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If it is not a torch_rwpo checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unreadable file gets the same message
        raise ValueError(f"{path} is not a torch_rwpo checkpoint ({err})") from err
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not a torch_rwpo checkpoint (expected format "
                         f"{FORMAT!r})")
    data.pop("format")
    return Checkpoint(**data)
