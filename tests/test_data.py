"""read_demonstrations: every format by its name, the extra named where it is missing."""

import sys

import pytest
import torch
from test_data_robomimic import write_robomimic

from torch_rwpo.data import FORMATS, read_demonstrations


def test_every_format_is_read_by_name(tmp_path):
    from test_data_lerobot import write_lerobot
    from test_data_rosbag import JOINTS, write_bag

    write_robomimic(tmp_path / "lift.hdf5")
    write_lerobot(tmp_path / "so100")
    write_bag(tmp_path / "bag")
    read = {"robomimic": read_demonstrations("robomimic", tmp_path / "lift.hdf5",
                                             "robot0_eef_pos", filter_key=None),
            "lerobot": read_demonstrations("lerobot", tmp_path / "so100", "action"),
            "rosbag": read_demonstrations("rosbag", tmp_path / "bag", joints=JOINTS)}
    assert set(read) == set(FORMATS)
    assert [read[f].trajectories[0].shape[1] for f in FORMATS] == [3, 6, 3]
    assert read["robomimic"].names[0] == "robot0_eef_pos[0]"


def test_an_unknown_format_and_a_missing_library_are_named(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match=r"format must be one of 'robomimic', 'lerobot', "
                                         r"'rosbag', got 'hdf5'"):
        read_demonstrations("hdf5", tmp_path)
    monkeypatch.setitem(sys.modules, "h5py", None)  # import h5py raises ImportError
    with pytest.raises(ImportError, match=r"reading robomimic datasets needs h5py: pip "
                                          r"install 'torch-rwpo\[hdf5\]'"):
        read_demonstrations("robomimic", tmp_path / "x.hdf5", dtype=torch.float64)
