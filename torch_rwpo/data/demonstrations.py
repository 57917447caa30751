"""Demonstrations read from a dataset: trajectories, their timestamps and names.

Every reader of :mod:`torch_rwpo.data` returns a :class:`Demonstrations`: the ``(T_i, D)``
trajectories that :meth:`ProMP.fit <torch_rwpo.promp.ProMP.fit>` takes, each with the times
of its steps (seconds, where the dataset has them), the names of the D dimensions, the
episodes' names in the dataset, and what the dataset says about itself (``metadata``).
:func:`episode` is the one check every reader applies to what it read.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from torch_rwpo._checks import check_dtype

__all__ = ["Demonstrations", "episode", "step_times"]


@dataclass
class Demonstrations:
    """Demonstrations of one dataset.

    Attributes
    ----------
    trajectories : list of torch.Tensor
        ``(T_i, D)`` per episode, in the dataset's order.
    times : list of torch.Tensor or None
        ``(T_i,)`` float64 seconds from the episode's first step, per episode; None where
        the dataset records no time.
    names : list of str
        The D dimensions' names (a joint's, or ``key[i]``).
    episodes : list of str
        The episodes' names in the dataset (``demo_3``, ``episode 12``, a bag's file name).
    source : str
        The file or folder read.
    metadata : dict
        What the dataset says about itself (the robot, the rate, the skipped messages).
    """

    trajectories: list
    times: list | None
    names: list
    episodes: list
    source: str
    metadata: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.trajectories)


def episode(values, where: str, *, n_dims: int | None = None,
            dtype: torch.dtype | None = None) -> torch.Tensor:
    """``values`` as a ``(T, D)`` float tensor, or a ValueError naming ``where``: real
    numbers, ``T >= 2`` steps, ``D >= 1`` (``n_dims`` where given), all finite (and
    representable in ``dtype``)."""
    dtype = check_dtype(dtype) or torch.get_default_dtype()
    a = np.asarray(values)
    if a.dtype == object or a.dtype.kind not in "biuf":
        raise ValueError(f"{where} must hold real numbers, got numpy dtype {a.dtype}")
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 2 or a.shape[1] < 1:
        raise ValueError(f"{where} must be (T, D) with T >= 2 steps and D >= 1, got shape "
                         f"{tuple(a.shape)}")
    if n_dims is not None and a.shape[1] != n_dims:
        raise ValueError(f"{where} has {a.shape[1]} dimensions per step, but the others "
                         f"have {n_dims}")
    a = a.astype(np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        t, d = np.argwhere(bad)[0]
        raise ValueError(f"{where} holds {int(bad.sum())} non-finite values (NaN or Inf), "
                         f"the first at step {t}, dimension {d}")
    y = torch.from_numpy(a).to(dtype)
    if not bool(torch.isfinite(y).all()):
        raise ValueError(f"{where} holds values beyond {dtype}'s range (its largest is "
                         f"{torch.finfo(dtype).max:.3g}): pass dtype=torch.float64")
    return y


def step_times(seconds, where: str, n_steps: int) -> torch.Tensor:
    """``(T,)`` float64 seconds from the first step, strictly increasing, or a ValueError
    naming ``where``."""
    t = np.asarray(seconds, dtype=np.float64).reshape(-1)
    if t.shape[0] != n_steps:
        raise ValueError(f"{where} has {t.shape[0]} timestamps for {n_steps} steps")
    if not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        k = int(np.argmax(~(np.diff(t) > 0))) if np.isfinite(t).all() else 0
        raise ValueError(f"{where}: timestamps must be finite and strictly increasing "
                         f"(step {k + 1} is not after step {k})")
    return torch.from_numpy(t - t[0])
