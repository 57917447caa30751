"""robomimic / robosuite HDF5 datasets (``pip install 'torch-rwpo[hdf5]'``, h5py).

The layout robomimic documents (its "Dataset Structure"): a group ``data`` whose attribute
``env_args`` is a JSON string (``env_name``, ``env_kwargs`` with ``robots`` and
``control_freq``), one group ``data/demo_<i>`` per episode with datasets ``actions``,
``rewards``, ``dones``, ``states`` and a group ``obs`` of per-step observations
(``robot0_joint_pos``, ``robot0_eef_pos``, ...); and optionally ``mask/<filter_key>``, a
dataset of the demo names of a subset (``train``, ``valid``, ``20_percent``).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import torch

from torch_rwpo._checks import one_line
from torch_rwpo.data.demonstrations import Demonstrations, episode

__all__ = ["read_robomimic"]


def read_robomimic(path, key="robot0_joint_pos", *, filter_key: str | None = None,
                   dtype: torch.dtype | None = None) -> Demonstrations:
    """The episodes of a robomimic HDF5 file, one ``(T_i, D)`` trajectory each.

    Parameters
    ----------
    path : str or Path
        The ``.hdf5`` file.
    key : str or sequence of str
        The per-step dataset(s) of each demo: an observation (``robot0_joint_pos``, read from
        ``obs/``), a dataset of the demo itself (``actions``), or a path inside the demo
        (``obs/robot0_eef_pos``); several are joined along D, in the order given.
    filter_key : str, optional
        Read only the demos that ``mask/<filter_key>`` lists.
    dtype : torch.dtype, optional
        Of the trajectories (torch's default).

    Returns
    -------
    Demonstrations
        Episodes in the order of their number (``demo_2`` before ``demo_10``); times from
        ``env_args``' ``control_freq`` where it has one; dimension names ``key[i]``;
        ``metadata``: ``env_name``, ``robots`` and ``control_freq`` as far as ``env_args``
        has them.
    """
    import h5py

    path = Path(path)
    keys = [key] if isinstance(key, str) else list(key)
    if not keys or not all(isinstance(k, str) and k for k in keys):
        raise TypeError(f"key must be a dataset name or a list of them, got {key!r}")
    if not path.is_file():
        raise FileNotFoundError(f"robomimic file not found: {path}")
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise ValueError(f"{path.name}: not a readable HDF5 file ({one_line(err)})") from err
    with f:
        if "data" not in f or not isinstance(f["data"], h5py.Group):
            raise ValueError(f"{path.name}: no group 'data' (not a robomimic dataset)")
        data = f["data"]
        metadata = _env_args(data, path.name)
        names = sorted((n for n in data if isinstance(data[n], h5py.Group)), key=_number)
        if filter_key is not None:
            names = _filtered(f, filter_key, names, path.name)
        if not names:
            raise ValueError(f"{path.name}: no demos in 'data'")
        trajectories, dims = [], None
        for name in names:
            parts = [_dataset(data[name], k, f"{path.name}: data/{name}") for k in keys]
            lengths = {p.shape[0] for p in parts}
            if len(lengths) > 1:
                raise ValueError(f"{path.name}: data/{name}: the keys {keys} have different "
                                 f"numbers of steps {[p.shape[0] for p in parts]}")
            where = f"{path.name}: data/{name}/{'+'.join(keys)}"
            y = episode(_joined(parts), where, n_dims=dims, dtype=dtype)
            dims = y.shape[1]
            trajectories.append(y)
        dim_names = [f"{k}[{i}]" for k, p in zip(keys, parts, strict=True)
                     for i in range(1 if p.ndim == 1 else p.shape[1])]
    rate = metadata.get("control_freq")
    times = (None if not isinstance(rate, (int, float)) or rate <= 0 else
             [torch.arange(y.shape[0], dtype=torch.float64) / float(rate)
              for y in trajectories])
    return Demonstrations(trajectories, times, dim_names, names, str(path), metadata)


def _number(name: str):
    """``demo_10`` after ``demo_2``: by the name's trailing number, then by name."""
    match = re.search(r"(\d+)$", name)
    return (0, int(match.group(1)), name) if match else (1, 0, name)


def _env_args(data, file: str) -> dict:
    raw = data.attrs.get("env_args")
    if raw is None:
        return {}
    try:
        args = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
    except ValueError as err:
        raise ValueError(f"{file}: data.attrs['env_args'] is not JSON ({one_line(err)})") \
            from err
    kwargs = args.get("env_kwargs", {}) if isinstance(args, dict) else {}
    out = {"env_name": args.get("env_name")} if isinstance(args, dict) else {}
    for k in ("robots", "control_freq"):
        if isinstance(kwargs, dict) and k in kwargs:
            out[k] = kwargs[k]
    return out


def _filtered(f, filter_key: str, names: list, file: str) -> list:
    if not isinstance(filter_key, str):
        raise TypeError(f"filter_key must be a str, got {type(filter_key).__name__}")
    masks = f["mask"] if "mask" in f else {}
    if filter_key not in masks:
        raise ValueError(f"{file}: no filter key {filter_key!r} (mask/ has "
                         f"{sorted(masks) or 'nothing'})")
    wanted = [n.decode() if isinstance(n, bytes) else str(n) for n in masks[filter_key][()]]
    unknown = [n for n in wanted if n not in names]
    if unknown:
        raise ValueError(f"{file}: mask/{filter_key} names demos that data has not: "
                         f"{unknown[:5]}")
    return sorted(wanted, key=_number)


def _dataset(demo, key: str, where: str):
    import h5py

    for candidate in (f"obs/{key}", key):
        if candidate in demo and isinstance(demo[candidate], h5py.Dataset):
            values = demo[candidate][()]
            if getattr(values, "ndim", 0) == 0 or values.dtype.kind not in "biuf":
                raise ValueError(f"{where}/{candidate} must be per-step real numbers, got "
                                 f"{getattr(values, 'dtype', type(values).__name__)} of shape "
                                 f"{getattr(values, 'shape', ())}")
            return values
    inside = sorted(demo["obs"]) if "obs" in demo else []
    raise ValueError(f"{where} has no dataset {key!r} (obs/ has {inside or 'nothing'}; the "
                     f"demo has {sorted(n for n in demo if n != 'obs')})")


def _joined(parts):
    import numpy as np

    return np.concatenate([p.reshape(p.shape[0], -1) if p.ndim != 1 else p[:, None]
                           for p in parts], axis=1)
