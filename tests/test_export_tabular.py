"""CSV and JSON joint trajectory files: read back by the csv and json modules, bit for bit."""

import csv
import json

import pytest
import torch

from torch_rwpo.export import (
    JointTrajectory,
    even_times,
    read_csv,
    read_json,
    write_csv,
    write_json,
)

NAMES = ["shoulder", "elbow", "wrist 1"]
# values whose shortest representations are awkward: subnormal, huge, negative zero
ODD = [5e-324, 1e-300, 1e16, -0.0, 0.1, 1 / 3]


def _trajectory(dtype, *, derivatives=True, n=3):
    g = torch.Generator().manual_seed(0)
    q = torch.randn(n, 7, 3, generator=g, dtype=torch.float64).to(dtype)
    q.view(-1)[:len(ODD)] = torch.tensor(ODD, dtype=dtype)
    extra = {"velocities": 3 * q, "accelerations": -q / 7} if derivatives else {}
    return JointTrajectory(q, joint_names=NAMES, time_ns=even_times(0.6, rate=10.0), **extra)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("derivatives", [True, False])
def test_csv_reads_back_bit_identical(tmp_path, dtype, derivatives):
    traj = _trajectory(dtype, derivatives=derivatives)
    path = write_csv(traj, tmp_path / "t.csv")
    rows = list(csv.reader(path.open()))  # the csv module: the layout of the docs
    n = 3 * (3 if derivatives else 1)
    assert rows[0][:5] == ["trajectory", "time", "shoulder", "elbow", "wrist 1"]
    assert len(rows) == 1 + 3 * 7 and all(len(r) == 2 + n for r in rows)
    values = torch.tensor([[float(x) for x in r[2:]] for r in rows[1:]], dtype=torch.float64)
    assert torch.equal(values[:, :3], traj.positions.double().reshape(-1, 3))
    assert [float(r[1]) for r in rows[1:8]] == [k / 10 for k in range(7)]
    back = read_csv(path)
    assert back.joint_names == tuple(NAMES) and torch.equal(back.time_ns, traj.time_ns)
    assert torch.equal(back.positions, traj.positions.double())
    assert bool(torch.signbit(back.positions.reshape(-1)[3]))  # -0.0 stays negative
    for f in ("velocities", "accelerations"):
        mine = getattr(traj, f)
        assert (getattr(back, f) is None) if mine is None else torch.equal(
            getattr(back, f), mine.double())


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_json_reads_back_bit_identical(tmp_path, dtype):
    traj = _trajectory(dtype)
    data = json.loads(write_json(traj, tmp_path / "t.json").read_text())
    assert data["format"] == "torch_rwpo.joint_trajectory/1"
    assert data["joint_names"] == NAMES and data["time_ns"] == traj.time_ns.tolist()
    assert torch.equal(torch.tensor(data["positions"], dtype=torch.float64),
                       traj.positions.double())
    back = read_json(tmp_path / "t.json")
    assert torch.equal(back.positions, traj.positions.double())
    assert torch.equal(back.velocities, traj.velocities.double())
    assert torch.equal(back.accelerations, traj.accelerations.double())


def test_readers_refuse_files_naming_them(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,a\n0,1\n")
    with pytest.raises(ValueError, match="bad.csv is not a joint trajectory CSV file"):
        read_csv(bad)
    bad.write_text("trajectory,time,a\n0,0.0,1.0\n0,0.1\n")
    with pytest.raises(ValueError, match="bad.csv, line 3: 2 entries"):
        read_csv(bad)
    bad.write_text("trajectory,time,a\n0,0.0,x\n0,0.1,1.0\n")
    with pytest.raises(ValueError, match="bad.csv, line 2"):
        read_csv(bad)
    bad.write_text("trajectory,time,a\n0,0.0,1.0\n0,0.0,1.0\n")
    with pytest.raises(ValueError, match="time_ns must be strictly increasing"):
        read_csv(bad)
    bad.write_text("trajectory,time,a\n0,0.0,nan\n0,0.1,1.0\n")
    with pytest.raises(ValueError, match="positions must be finite"):
        read_csv(bad)
    js = tmp_path / "bad.json"
    js.write_text("{")
    with pytest.raises(ValueError, match="bad.json is not a JSON file"):
        read_json(js)
    js.write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match="its format must be"):
        read_json(js)
    js.write_text(json.dumps({"format": "torch_rwpo.joint_trajectory/1", "joint_names": ["a"],
                              "time_ns": [0, 1], "positions": [[[0.0, 1.0], [0.0, 1.0]]]}))
    with pytest.raises(ValueError, match=r"bad.json: positions must have shape"):
        read_json(js)
    with pytest.raises(TypeError, match="trajectory must be a JointTrajectory"):
        write_csv(torch.zeros(3, 2), tmp_path / "x.csv")
