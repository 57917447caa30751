"""ROS bags: ``sensor_msgs/JointState`` topics (``pip install 'torch-rwpo[rosbag]'``, rosbags).

rosbag2 folders (``metadata.yaml`` with sqlite3 or MCAP storage) and ROS 1 ``.bag`` files,
read by ``rosbags``' ``AnyReader``, which decodes the messages without a ROS installation.
Each bag is one demonstration: the positions of the chosen joints at every message that
has them, stamped with the message's header time (the bag's receive time where the header
has none).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from torch_rwpo._checks import one_line
from torch_rwpo.data.demonstrations import Demonstrations, episode, step_times

__all__ = ["read_rosbag", "bag_paths"]

JOINT_STATE = "sensor_msgs/msg/JointState"


def bag_paths(path) -> list[Path]:
    """The bags at ``path``: a rosbag2 folder (it has ``metadata.yaml``) or a ``.bag`` file
    is one; another folder holds several (its rosbag2 folders and ``.bag`` files, by name)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"bag not found: {path}")
    if path.is_file() or (path / "metadata.yaml").is_file():
        return [path]
    bags = sorted(p for p in path.iterdir()
                  if (p.is_dir() and (p / "metadata.yaml").is_file())
                  or (p.is_file() and p.suffix == ".bag"))
    if not bags:
        raise ValueError(f"{path}: no bags in it (rosbag2 folders with metadata.yaml, or "
                         f".bag files)")
    return bags


def read_rosbag(path, topic: str = "/joint_states", *, joints=None,
                dtype: torch.dtype | None = None) -> Demonstrations:
    """One demonstration per bag: the joint positions of a ``JointState`` topic.

    Parameters
    ----------
    path : str, Path or sequence of them
        A bag (a rosbag2 folder, a ROS 1 ``.bag`` file), a folder of bags
        (:func:`bag_paths`), or a list of bags.
    topic : str
        The ``sensor_msgs/JointState`` topic.
    joints : sequence of str, optional
        The joints to read, in this order (D = their number); by default those of the
        first message, in its order. Messages without all of them (another publisher's,
        e.g. a gripper's alone) are skipped and counted in ``metadata["skipped"]``.
    dtype : torch.dtype, optional
        Of the trajectories (torch's default).

    Returns
    -------
    Demonstrations
        Times from the messages' header stamps (seconds from the first); dimension names
        the joints'; ``metadata``: ``topic``, ``skipped`` (per bag).
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not isinstance(topic, str) or not topic:
        raise TypeError(f"topic must be a topic name, got {topic!r}")
    if joints is not None:
        if isinstance(joints, str) or not all(isinstance(j, str) for j in joints) or \
                len(set(joints)) != len(joints) or not joints:
            raise TypeError(f"joints must be a list of distinct joint names, got {joints!r}")
        joints = list(joints)
    paths = ([q for p in path for q in bag_paths(p)] if isinstance(path, (list, tuple))
             else bag_paths(path))
    typestore = get_typestore(Stores.ROS2_HUMBLE)  # for bags that carry no definitions
    trajectories, times, skipped = [], [], []
    for bag in paths:
        try:
            with AnyReader([bag], default_typestore=typestore) as reader:
                connections = [c for c in reader.connections if c.topic == topic]
                if not connections:
                    raise ValueError(f"{bag.name}: no topic {topic!r} (it has "
                                     f"{sorted({c.topic for c in reader.connections})})")
                kinds = {c.msgtype for c in connections}
                if kinds != {JOINT_STATE}:
                    raise ValueError(f"{bag.name}: topic {topic!r} has type "
                                     f"{', '.join(sorted(kinds))}, not {JOINT_STATE}")
                rows, stamps, missed = [], [], 0
                for connection, receive, raw in reader.messages(connections=connections):
                    msg = reader.deserialize(raw, connection.msgtype)
                    names = list(msg.name)
                    if joints is None:
                        joints = names
                    where = {n: i for i, n in enumerate(names)}
                    if not all(j in where for j in joints):
                        missed += 1
                        continue
                    position = np.asarray(msg.position, dtype=np.float64)
                    if position.shape[0] != len(names):
                        raise ValueError(f"{bag.name}: a message on {topic!r} has "
                                         f"{len(names)} names but {position.shape[0]} "
                                         f"positions")
                    rows.append(position[[where[j] for j in joints]])
                    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                    stamps.append(stamp if stamp > 0 else 1e-9 * receive)
        except ValueError:
            raise
        except Exception as err:  # noqa: BLE001 - rosbags' many error types: one line
            raise ValueError(f"{bag}: not a readable bag ({one_line(err)})") from err
        if not rows:
            raise ValueError(f"{bag.name}: no message on {topic!r} has the joints {joints}")
        y = episode(np.stack(rows), f"{bag.name}: {topic}", n_dims=len(joints), dtype=dtype)
        trajectories.append(y)
        times.append(step_times(stamps, f"{bag.name}: {topic}", y.shape[0]))
        skipped.append(missed)
    return Demonstrations(trajectories, times, list(joints), [p.name for p in paths],
                          str(path), {"topic": topic, "skipped": skipped})
