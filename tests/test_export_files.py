"""Writing and reading a joint trajectory in the format of its file name."""

import pytest
import torch
from optional_deps import require

from torch_rwpo.export import (
    JointTrajectory,
    even_times,
    format_of,
    read_trajectory,
    write_trajectory,
)


@pytest.mark.parametrize("name", ["t.csv", "t.json", "t.yaml", "t.YML", "t.mcap"])
def test_every_format_reads_back_bit_identical(tmp_path, name):
    require("yaml", "ros2")
    require("mcap_ros2", "ros2")
    q = torch.randn(2, 4, 2, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    traj = JointTrajectory(q, joint_names=["a", "b"], time_ns=even_times(0.3, rate=10.0),
                           velocities=-q)
    back = read_trajectory(write_trajectory(traj, tmp_path / name))
    assert torch.equal(back.positions, q) and torch.equal(back.velocities, -q)
    assert torch.equal(back.time_ns, traj.time_ns) and back.joint_names == ("a", "b")
    # the same file under another name, its format given
    (tmp_path / "plain").write_bytes((tmp_path / name).read_bytes())
    again = read_trajectory(tmp_path / "plain", format=format_of(tmp_path / name))
    assert torch.equal(again.positions, q)


def test_formats_are_checked(tmp_path):
    assert format_of("x.csv") == "csv" and format_of("x.txt", "yaml") == "yaml"
    with pytest.raises(ValueError, match="format: cannot tell the format of x.txt"):
        format_of("x.txt")
    with pytest.raises(ValueError, match="--format must be one of csv, json, yaml, mcap"):
        format_of("x.csv", "bag", "--format")
    with pytest.raises(FileNotFoundError, match="missing.csv: no such file"):
        read_trajectory(tmp_path / "missing.csv")
