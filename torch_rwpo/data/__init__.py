"""Demonstrations from where they live: robot-learning datasets in, ``(T_i, D)`` tensors out.

- :func:`~torch_rwpo.data.robomimic.read_robomimic`: robomimic / robosuite HDF5 files
  (extra ``hdf5``: h5py);
- :func:`~torch_rwpo.data.lerobot.read_lerobot`: LeRobot dataset folders, parquet
  episodes and ``meta/info.json`` (extra ``parquet``: pyarrow);
- :func:`~torch_rwpo.data.rosbag.read_rosbag`: ``sensor_msgs/JointState`` topics of
  rosbag2 (sqlite3, MCAP) and ROS 1 bags (extra ``rosbag``: rosbags);
- :func:`read_demonstrations`: any of them by its format's name, as the command line's
  ``[demos] format = ...`` does.

Each returns :class:`~torch_rwpo.data.demonstrations.Demonstrations`; its
``trajectories`` go to :meth:`ProMP.fit <torch_rwpo.promp.ProMP.fit>`. The readers import
their library when called, and say which extra to install where it is missing.
"""

from __future__ import annotations

import importlib

from torch_rwpo.data.demonstrations import Demonstrations

__all__ = ["Demonstrations", "FORMATS", "read_demonstrations"]

#: format -> (module, reader, its option for the per-step data, the extra, its library)
FORMATS = {
    "robomimic": ("torch_rwpo.data.robomimic", "read_robomimic", "key", "hdf5", "h5py"),
    "lerobot": ("torch_rwpo.data.lerobot", "read_lerobot", "feature", "parquet", "pyarrow"),
    "rosbag": ("torch_rwpo.data.rosbag", "read_rosbag", "topic", "rosbag", "rosbags"),
}


def read_demonstrations(format: str, path, key=None, **options) -> Demonstrations:
    """The demonstrations of the dataset at ``path`` in ``format`` (a key of
    :data:`FORMATS`); ``key`` is the format's choice of per-step data (robomimic's ``key``,
    LeRobot's ``feature``, a bag's ``topic``; the reader's default where None), ``options``
    go to the reader (``filter_key``, ``episodes``, ``joints``, ``dtype``)."""
    if format not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(map(repr, FORMATS))}, got "
                         f"{format!r}")
    module, reader, key_name, extra, library = FORMATS[format]
    try:
        importlib.import_module(library)
    except ImportError as err:
        raise ImportError(f"reading {format} datasets needs {library}: pip install "
                          f"'torch-rwpo[{extra}]' ({err})") from err
    if key is not None:
        options[key_name] = key
    return getattr(importlib.import_module(module), reader)(path, **options)
