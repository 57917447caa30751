"""LeRobot datasets from a local folder (``pip install 'torch-rwpo[parquet]'``, pyarrow).

The layout LeRobot documents (codebase versions 2.x and 3.0): ``meta/info.json`` with
``fps`` and ``features`` (per feature its ``dtype``, ``shape`` and ``names``), and parquet
files under ``data/`` whose rows are frames, with the columns ``episode_index``,
``frame_index``, ``timestamp`` and one per feature (``observation.state``, ``action``, a
list of numbers per row). Version 2.x keeps one episode per file
(``data/chunk-000/episode_000000.parquet``), 3.0 several (``data/chunk-000/file-000.parquet``):
both are read by grouping the rows on ``episode_index``. Nothing is downloaded: the folder is
what ``huggingface_hub.snapshot_download`` or LeRobot itself left on disk.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from torch_rwpo._checks import one_line
from torch_rwpo.data.demonstrations import Demonstrations, episode, step_times

__all__ = ["read_lerobot"]

#: The columns every LeRobot frame has besides its features.
FRAME_COLUMNS = ("episode_index", "frame_index", "timestamp")


def read_lerobot(folder, feature: str = "observation.state", *, episodes=None,
                 dtype: torch.dtype | None = None) -> Demonstrations:
    """The episodes of a LeRobot dataset, one ``(T_i, D)`` trajectory of ``feature`` each.

    Parameters
    ----------
    folder : str or Path
        The dataset's root (the folder with ``meta/`` and ``data/``).
    feature : str
        A per-frame numeric feature of ``meta/info.json`` (``observation.state``,
        ``action``).
    episodes : sequence of int, optional
        The episode indices to read (all by default), in the order given.
    dtype : torch.dtype, optional
        Of the trajectories (torch's default).

    Returns
    -------
    Demonstrations
        Frames in ``frame_index`` order; times from the ``timestamp`` column (seconds);
        dimension names from the feature's ``names`` (``feature[i]`` without);
        ``metadata``: ``fps``, ``robot_type``, ``codebase_version``.
    """
    import pyarrow.parquet as pq

    folder = Path(folder)
    if not isinstance(feature, str) or not feature:
        raise TypeError(f"feature must be a feature name, got {feature!r}")
    info_path = folder / "meta" / "info.json"
    if not info_path.is_file():
        raise FileNotFoundError(f"{folder}: no meta/info.json (not a LeRobot dataset folder)")
    try:
        info = json.loads(info_path.read_text())
    except (ValueError, UnicodeDecodeError) as err:
        raise ValueError(f"{info_path}: not JSON ({one_line(err)})") from err
    features = info.get("features") if isinstance(info, dict) else None
    if not isinstance(features, dict):
        raise ValueError(f"{info_path}: no 'features' table")
    if feature not in features:
        numeric = [k for k, v in features.items() if isinstance(v, dict)
                   and v.get("dtype") in ("float32", "float64", "int64", "int32")]
        raise ValueError(f"{info_path}: no feature {feature!r}; the numeric ones are "
                         f"{numeric}")
    spec = features[feature]
    shape = spec.get("shape") if isinstance(spec, dict) else None
    if not (isinstance(shape, list) and len(shape) == 1 and isinstance(shape[0], int)):
        raise ValueError(f"{info_path}: feature {feature!r} must be a vector per frame "
                         f"(shape [D]), got shape {shape!r}")
    n_dims = shape[0]
    names = _names(spec.get("names"), feature, n_dims)
    files = sorted((folder / "data").rglob("*.parquet"))
    if not files:
        raise ValueError(f"{folder}: no parquet files under data/")

    frames: dict[int, list] = {}
    for file in files:
        where = f"{file.relative_to(folder)}"
        try:
            table = pq.read_table(file)
        except Exception as err:  # noqa: BLE001 - pyarrow's many error types: one line
            raise ValueError(f"{where}: not a readable parquet file ({one_line(err)})") \
                from err
        missing = [c for c in (*FRAME_COLUMNS, feature) if c not in table.column_names]
        if missing:
            raise ValueError(f"{where} has no column {missing} (it has {table.column_names})")
        index = table.column("episode_index").to_numpy()
        frame = table.column("frame_index").to_numpy()
        stamp = table.column("timestamp").to_numpy()
        values = _rows(table.column(feature), where, feature, n_dims)
        for e in np.unique(index):
            rows = index == e
            frames.setdefault(int(e), []).append((frame[rows], stamp[rows], values[rows]))

    wanted = sorted(frames) if episodes is None else [_episode_index(e) for e in episodes]
    unknown = [e for e in wanted if e not in frames]
    if unknown:
        raise ValueError(f"{folder}: no episodes {unknown[:5]} (it has {len(frames)}, "
                         f"indices {min(frames)}-{max(frames)})")
    trajectories, times = [], []
    for e in wanted:
        frame, stamp, values = (np.concatenate(parts) for parts in zip(*frames[e],
                                                                         strict=True))
        order = np.argsort(frame, kind="stable")
        if (np.diff(frame[order]) == 0).any():
            raise ValueError(f"{folder}: episode {e} has a frame_index twice")
        where = f"{folder.name}: episode {e}, {feature}"
        y = episode(values[order], where, n_dims=n_dims, dtype=dtype)
        trajectories.append(y)
        times.append(step_times(stamp[order], f"{folder.name}: episode {e}", y.shape[0]))
    metadata = {k: info.get(k) for k in ("fps", "robot_type", "codebase_version")
                if k in info}
    return Demonstrations(trajectories, times, names, [f"episode {e}" for e in wanted],
                          str(folder), metadata)


def _names(names, feature: str, n_dims: int) -> list:
    """The D names of a feature: LeRobot writes a list, or a dict of one list
    (``{"motors": [...]}``); ``feature[i]`` where it has none that fit."""
    if isinstance(names, dict) and len(names) == 1:
        names = next(iter(names.values()))
    if isinstance(names, list) and len(names) == n_dims and all(isinstance(n, str)
                                                                  for n in names):
        return list(names)
    return [f"{feature}[{i}]" for i in range(n_dims)]


def _rows(column, where: str, feature: str, n_dims: int) -> np.ndarray:
    """The ``(rows, D)`` numbers of a list-per-row column."""
    import pyarrow as pa

    if not (pa.types.is_list(column.type) or pa.types.is_fixed_size_list(column.type)
            or pa.types.is_large_list(column.type)):
        raise ValueError(f"{where}: column {feature!r} must hold a list of numbers per "
                         f"frame, got {column.type}")
    if not (pa.types.is_floating(column.type.value_type)
            or pa.types.is_integer(column.type.value_type)):
        raise ValueError(f"{where}: column {feature!r} must hold numbers, got "
                         f"{column.type.value_type}")
    if column.null_count:
        raise ValueError(f"{where}: column {feature!r} has {column.null_count} empty (null) "
                         f"frames")
    column = column.combine_chunks()  # one array: its lengths and values read once
    lengths = column.value_lengths().to_numpy(zero_copy_only=False)
    if (lengths != n_dims).any():
        row = int(np.argmax(lengths != n_dims))
        raise ValueError(f"{where}: row {row} of {feature!r} has {lengths[row]} numbers, "
                         f"meta/info.json says {n_dims}")
    flat = column.flatten().to_numpy(zero_copy_only=False)
    return np.asarray(flat, dtype=np.float64).reshape(-1, n_dims)


def _episode_index(e) -> int:
    if isinstance(e, bool) or not isinstance(e, (int, np.integer)):
        raise TypeError(f"episodes must be episode indices (int), got {e!r}")
    return int(e)
