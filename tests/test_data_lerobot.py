"""LeRobot dataset folders, written here with pyarrow in LeRobot's documented layouts
(codebase v2.1: one parquet file per episode; v3.0: several episodes per file)."""

import json

import numpy as np
import pytest
import torch
from optional_deps import require

from torch_rwpo.data.lerobot import read_lerobot

pa = require("pyarrow", "parquet")
pq = require("pyarrow.parquet", "parquet")

MOTORS = ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll",
          "gripper"]


def write_lerobot(root, lengths=(12, 9, 15), *, version="v2.1", fps=30, seed=0,
                  names=None):
    """A LeRobot dataset: meta/info.json and parquet frames with episode_index,
    frame_index, timestamp, index, task_index, observation.state (6) and action (6)."""
    rng = np.random.default_rng(seed)
    (root / "meta").mkdir(parents=True)
    info = {"codebase_version": version, "robot_type": "so100", "fps": fps,
            "total_episodes": len(lengths),
            "features": {
                "observation.state": {"dtype": "float32", "shape": [6],
                                      "names": names if names is not None else
                                      {"motors": MOTORS}},
                "action": {"dtype": "float32", "shape": [6], "names": MOTORS},
                "timestamp": {"dtype": "float32", "shape": [1], "names": None},
                "frame_index": {"dtype": "int64", "shape": [1], "names": None},
                "episode_index": {"dtype": "int64", "shape": [1], "names": None}}}
    (root / "meta" / "info.json").write_text(json.dumps(info))
    written, tables, start = {}, [], 0
    for e, t in enumerate(lengths):
        state = rng.standard_normal((t, 6)).astype(np.float32)
        written[e] = state
        tables.append(pa.table({
            "observation.state": pa.array(list(state), type=pa.list_(pa.float32())),
            "action": pa.array(list(rng.standard_normal((t, 6)).astype(np.float32)),
                               type=pa.list_(pa.float32())),
            "timestamp": pa.array(np.arange(t, dtype=np.float32) / fps),
            "frame_index": pa.array(np.arange(t)), "episode_index": pa.array([e] * t),
            "index": pa.array(np.arange(start, start + t)), "task_index": pa.array([0] * t)}))
        start += t
    folder = root / "data" / "chunk-000"
    folder.mkdir(parents=True)
    if version.startswith("v2"):
        for e, table in enumerate(tables):
            pq.write_table(table, folder / f"episode_{e:06d}.parquet")
    else:  # v3.0: the episodes concatenated, the frames shuffled within the file
        table = pa.concat_tables(tables)
        pq.write_table(table.take(rng.permutation(table.num_rows)), folder / "file-000.parquet")
    return written


@pytest.mark.parametrize("version", ["v2.1", "v3.0"])
def test_episodes_names_and_timestamps_round_trip(tmp_path, version):
    written = write_lerobot(tmp_path, version=version)
    demos = read_lerobot(tmp_path, dtype=torch.float32)
    assert demos.episodes == ["episode 0", "episode 1", "episode 2"]
    for e, y in enumerate(demos.trajectories):
        assert torch.equal(y, torch.from_numpy(written[e]))  # bit-identical, frame order
    assert demos.names == MOTORS
    expected = torch.from_numpy((np.arange(9, dtype=np.float32) / 30).astype(np.float64))
    assert torch.equal(demos.times[1], expected)
    assert demos.metadata == {"fps": 30, "robot_type": "so100", "codebase_version": version}
    two = read_lerobot(tmp_path, "action", episodes=[2, 0])
    assert two.episodes == ["episode 2", "episode 0"] and two.names == MOTORS
    assert two.trajectories[0].shape == (15, 6)


def test_names_without_a_list_are_numbered(tmp_path):
    write_lerobot(tmp_path, names=None)
    info = json.loads((tmp_path / "meta" / "info.json").read_text())
    info["features"]["observation.state"]["names"] = None
    (tmp_path / "meta" / "info.json").write_text(json.dumps(info))
    assert read_lerobot(tmp_path).names == [f"observation.state[{i}]" for i in range(6)]


def test_malformed_datasets_name_the_file_and_the_feature(tmp_path):
    write_lerobot(tmp_path)
    with pytest.raises(ValueError, match=r"no feature 'observation.images.top'; the numeric "
                                         r"ones are \['observation.state', 'action'"):
        read_lerobot(tmp_path, "observation.images.top")
    with pytest.raises(ValueError, match=r"no episodes \[7\] \(it has 3, indices 0-2\)"):
        read_lerobot(tmp_path, episodes=[7])
    with pytest.raises(TypeError, match="episodes must be episode indices"):
        read_lerobot(tmp_path, episodes=["0"])
    bad = tmp_path / "data" / "chunk-000" / "episode_000001.parquet"
    table = pq.read_table(bad)
    state = np.stack(table.column("observation.state").to_pylist())
    state[4, 1] = np.nan
    pq.write_table(table.set_column(table.column_names.index("observation.state"),
                                    "observation.state",
                                    pa.array(list(state), type=pa.list_(pa.float64()))), bad)
    with pytest.raises(ValueError, match=r"episode 1, observation.state holds 1 non-finite "
                                         r"values .* at step 4, dimension 1"):
        read_lerobot(tmp_path)
    pq.write_table(table.set_column(table.column_names.index("observation.state"),
                                    "observation.state",
                                    pa.array([list(r[:5]) for r in state],
                                             type=pa.list_(pa.float64()))), bad)
    with pytest.raises(ValueError, match=r"episode_000001.parquet: row 0 of "
                                         r"'observation.state' has 5 numbers, meta/info.json "
                                         r"says 6"):
        read_lerobot(tmp_path)
    pq.write_table(table.drop_columns(["timestamp"]), bad)
    with pytest.raises(ValueError, match=r"episode_000001.parquet has no column "
                                         r"\['timestamp'\]"):
        read_lerobot(tmp_path)
    bad.write_bytes(b"PAR1 not really")
    with pytest.raises(ValueError, match=r"episode_000001.parquet: not a readable parquet"):
        read_lerobot(tmp_path)
    (tmp_path / "meta" / "info.json").write_text("{")
    with pytest.raises(ValueError, match=r"info.json: not JSON"):
        read_lerobot(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"no meta/info.json \(not a LeRobot"):
        read_lerobot(tmp_path / "data")


def test_a_repeated_frame_and_unordered_timestamps_are_refused(tmp_path):
    write_lerobot(tmp_path, lengths=(6,))
    path = tmp_path / "data" / "chunk-000" / "episode_000000.parquet"
    table = pq.read_table(path)
    stamps = np.arange(6, dtype=np.float32) / 30
    stamps[3] = stamps[2]
    pq.write_table(table.set_column(table.column_names.index("timestamp"), "timestamp",
                                    pa.array(stamps)), path)
    with pytest.raises(ValueError, match=r"episode 0: timestamps must be finite and strictly "
                                         r"increasing \(step 3 is not after step 2\)"):
        read_lerobot(tmp_path)
    pq.write_table(pa.concat_tables([table, table.slice(2, 1)]), path)
    with pytest.raises(ValueError, match="episode 0 has a frame_index twice"):
        read_lerobot(tmp_path)
