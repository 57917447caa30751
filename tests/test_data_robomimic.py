"""robomimic HDF5 files, written here with h5py in robomimic's documented layout."""

import json

import numpy as np
import pytest
import torch
from optional_deps import require

from torch_rwpo.data.robomimic import read_robomimic

h5py = require("h5py", "hdf5")


def write_robomimic(path, lengths=(30, 25, 41), *, control_freq=20, seed=0, masks=None):
    """A robomimic-style file: data/demo_<i> with obs/robot0_joint_pos (T, 7),
    obs/robot0_eef_pos (T, 3) and actions (T, 7); env_args as JSON; mask/<key>."""
    rng = np.random.default_rng(seed)
    written = {}
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = json.dumps({
            "env_name": "Lift", "type": 1,
            "env_kwargs": {"robots": ["Panda"], "control_freq": control_freq}})
        for i, t in enumerate(lengths):
            demo = data.create_group(f"demo_{i}")
            demo.attrs["num_samples"] = t
            q = rng.standard_normal((t, 7)).astype(np.float32)
            x = rng.standard_normal((t, 3))
            demo.create_dataset("obs/robot0_joint_pos", data=q)
            demo.create_dataset("obs/robot0_eef_pos", data=x)
            demo.create_dataset("actions", data=rng.standard_normal((t, 7)))
            demo.create_dataset("rewards", data=np.zeros(t))
            written[f"demo_{i}"] = (q, x)
        for key, names in (masks or {}).items():
            f.create_dataset(f"mask/{key}", data=np.array(names, dtype="S"))
    return written


def test_episodes_keys_times_and_metadata_round_trip(tmp_path):
    path = tmp_path / "lift.hdf5"
    # 12 demos: demo_10 and demo_11 come after demo_2, as robomimic numbers them
    written = write_robomimic(path, lengths=[20 + i for i in range(12)])
    demos = read_robomimic(path, dtype=torch.float32)
    assert demos.episodes == [f"demo_{i}" for i in range(12)]
    for name, y in zip(demos.episodes, demos.trajectories, strict=True):
        assert torch.equal(y, torch.from_numpy(written[name][0]))  # bit-identical
    assert demos.names == [f"robot0_joint_pos[{i}]" for i in range(7)]
    assert demos.metadata == {"env_name": "Lift", "robots": ["Panda"], "control_freq": 20}
    assert torch.equal(demos.times[3], torch.arange(23, dtype=torch.float64) / 20)
    both = read_robomimic(path, ["robot0_eef_pos", "obs/robot0_joint_pos"],
                          dtype=torch.float64)
    q, x = written["demo_5"]
    assert torch.equal(both.trajectories[5], torch.from_numpy(np.concatenate(
        [x, q.astype(np.float64)], axis=1)))
    assert both.names[:3] == [f"robot0_eef_pos[{i}]" for i in range(3)]
    assert read_robomimic(path, "actions").trajectories[0].shape == (20, 7)


def test_a_filter_key_reads_its_subset(tmp_path):
    path = tmp_path / "lift.hdf5"
    write_robomimic(path, masks={"valid": ["demo_2", "demo_0"], "bad": ["demo_9"]})
    assert read_robomimic(path, filter_key="valid").episodes == ["demo_0", "demo_2"]
    with pytest.raises(ValueError, match=r"lift.hdf5: no filter key 'train' \(mask/ has "
                                         r"\['bad', 'valid'\]\)"):
        read_robomimic(path, filter_key="train")
    with pytest.raises(ValueError, match=r"mask/bad names demos that data has not: "
                                         r"\['demo_9'\]"):
        read_robomimic(path, filter_key="bad")


def test_malformed_files_name_the_file_and_the_key(tmp_path):
    path = tmp_path / "lift.hdf5"
    write_robomimic(path)
    with pytest.raises(ValueError, match=r"lift.hdf5: data/demo_0 has no dataset "
                                         r"'robot0_gripper_qpos' \(obs/ has "
                                         r"\['robot0_eef_pos', 'robot0_joint_pos'\]"):
        read_robomimic(path, "robot0_gripper_qpos")
    with h5py.File(path, "a") as f:
        f["data/demo_1/obs/robot0_joint_pos"][3, 2] = np.nan
    with pytest.raises(ValueError, match=r"lift.hdf5: data/demo_1/robot0_joint_pos holds 1 "
                                         r"non-finite values .* at step 3, dimension 2"):
        read_robomimic(path)
    with h5py.File(path, "a") as f:
        del f["data/demo_1/obs/robot0_joint_pos"]
        f["data/demo_1/obs/robot0_joint_pos"] = np.zeros((25, 6))
    with pytest.raises(ValueError, match=r"demo_1/robot0_joint_pos has 6 dimensions per "
                                         r"step, but the others have 7"):
        read_robomimic(path)
    with h5py.File(path, "a") as f:
        f["data/demo_0/obs/name"] = np.array([b"a", b"b"])
    with pytest.raises(ValueError, match=r"data/demo_0/obs/name must be per-step real "
                                         r"numbers, got \|S1"):
        read_robomimic(path, "name")
    with pytest.raises(ValueError, match=r"the keys \['robot0_eef_pos', 'rewards'\] have "
                                         r"different numbers of steps"):
        with h5py.File(path, "a") as f:
            del f["data/demo_0/rewards"]
            f["data/demo_0/rewards"] = np.zeros(3)
        read_robomimic(path, ["robot0_eef_pos", "rewards"])
    (tmp_path / "not.hdf5").write_bytes(b"no hdf5 here")
    with pytest.raises(ValueError, match=r"not.hdf5: not a readable HDF5 file"):
        read_robomimic(tmp_path / "not.hdf5")
    with h5py.File(tmp_path / "other.hdf5", "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(ValueError, match=r"other.hdf5: no group 'data' \(not a robomimic"):
        read_robomimic(tmp_path / "other.hdf5")
    with pytest.raises(FileNotFoundError, match="robomimic file not found"):
        read_robomimic(tmp_path / "gone.hdf5")
    with pytest.raises(TypeError, match="key must be a dataset name"):
        read_robomimic(path, [])


def test_without_a_control_rate_there_are_no_times(tmp_path):
    path = tmp_path / "x.hdf5"
    write_robomimic(path, control_freq=None)
    assert read_robomimic(path).times is None
