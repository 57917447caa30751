"""Timed joint trajectories for robot controllers: CSV, JSON, ROS 2 YAML and MCAP.

:func:`from_promp` evaluates a ProMP's mean (and samples) at the time stamps of a
duration and a rate as a :class:`JointTrajectory`; :func:`write_trajectory` writes it in
the format of the file's suffix and :func:`read_trajectory` reads it back, bit for bit.
MCAP needs the extra ``ros2`` (``pip install 'torch-rwpo[ros2]'``).

>>> import torch
>>> from torch_rwpo import ProMP
>>> from torch_rwpo.export import from_promp, yaml_text
>>> promp = ProMP(2, 4).with_distribution(torch.zeros(8), torch.eye(8))
>>> traj = from_promp(promp, duration=1.0, rate=2.0, joint_names=["a", "b"])
>>> traj.positions.shape, traj.time.tolist()
(torch.Size([1, 3, 2]), [0.0, 0.5, 1.0])
>>> yaml_text(traj).splitlines()[5:12]
['joint_names:', '- a', '- b', 'points:', '- positions:', '  - 0.0', '  - 0.0']
"""

from torch_rwpo.export.files import FORMATS, format_of, read_trajectory, write_trajectory
from torch_rwpo.export.ros2 import (
    MESSAGE_DEFINITION,
    MESSAGE_TYPE,
    TOPIC,
    from_messages,
    read_mcap,
    read_yaml,
    to_messages,
    write_mcap,
    write_yaml,
    yaml_text,
)
from torch_rwpo.export.tabular import JSON_FORMAT, read_csv, read_json, write_csv, write_json
from torch_rwpo.export.trajectory import JointTrajectory, even_times, from_promp

__all__ = [
    "FORMATS",
    "JSON_FORMAT",
    "MESSAGE_DEFINITION",
    "MESSAGE_TYPE",
    "TOPIC",
    "JointTrajectory",
    "even_times",
    "format_of",
    "from_messages",
    "from_promp",
    "read_csv",
    "read_json",
    "read_mcap",
    "read_trajectory",
    "read_yaml",
    "to_messages",
    "write_csv",
    "write_json",
    "write_mcap",
    "write_trajectory",
    "write_yaml",
    "yaml_text",
]
