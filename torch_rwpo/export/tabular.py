"""CSV and JSON files of joint trajectories.

CSV (:func:`write_csv`): one row per trajectory and time stamp, with a header::

    trajectory,time,<joint 1>,...,<joint n>[,velocity_<joint 1>,...][,acceleration_<joint 1>,...]

``trajectory`` counts the trajectories from 0, ``time`` is seconds from the start. JSON
(:func:`write_json`)::

    {"format": "torch_rwpo.joint_trajectory/1", "joint_names": [n names],
     "time_ns": [T ints], "time": [T seconds],
     "positions": S x T x n, "velocities": S x T x n or null, "accelerations": ... or null}

Both write floats as Python's shortest round-trip representation: reading a file back
gives the same float64 values, bit for bit; time stamps are whole nanoseconds.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import torch

from torch_rwpo.export.trajectory import JointTrajectory

__all__ = ["JSON_FORMAT", "read_csv", "read_json", "write_csv", "write_json"]

#: The ``"format"`` entry of a JSON file.
JSON_FORMAT = "torch_rwpo.joint_trajectory/1"

_DERIVATIVES = ("velocities", "accelerations")
_PREFIX = {"velocities": "velocity_", "accelerations": "acceleration_"}


def _check(trajectory) -> JointTrajectory:
    if not isinstance(trajectory, JointTrajectory):
        raise TypeError(f"trajectory must be a JointTrajectory, got "
                        f"{type(trajectory).__name__}")
    return trajectory


def _write_text(path, text: str) -> Path:
    from torch_rwpo.runs.files import atomic_write

    data = text.encode()
    return atomic_write(Path(path), lambda f: f.write(data))


def write_csv(trajectory: JointTrajectory, path) -> Path:
    """Write ``trajectory`` to the CSV file ``path`` (atomically); returns it."""
    traj = _check(trajectory)
    fields = [f for f in _DERIVATIVES if getattr(traj, f) is not None]
    header = ["trajectory", "time", *traj.joint_names,
              *(_PREFIX[f] + n for f in fields for n in traj.joint_names)]
    columns = torch.cat([traj.positions.to(torch.float64),
                         *(getattr(traj, f).to(torch.float64) for f in fields)], -1).tolist()
    times = [repr(t) for t in traj.time.tolist()]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for s, rows in enumerate(columns):
        writer.writerows([s, t, *map(repr, row)] for t, row in zip(times, rows, strict=True))
    return _write_text(path, out.getvalue())


def read_csv(path) -> JointTrajectory:
    """Read a file of :func:`write_csv`.

    Raises
    ------
    ValueError
        Naming the file and the line: a header without ``trajectory,time`` and joints,
        rows of the wrong length or with entries that are not numbers, trajectories that
        do not share their time stamps.
    """
    path = Path(path)
    rows = list(csv.reader(path.read_text().splitlines()))
    if not rows or rows[0][:2] != ["trajectory", "time"] or len(rows[0]) < 3:
        raise ValueError(f"{path} is not a joint trajectory CSV file: its header must start "
                         f"with trajectory,time and name the joints")
    header = rows[0][2:]
    names = [h for h in header if not h.startswith(tuple(_PREFIX.values()))]
    fields = [f for f in _DERIVATIVES if f"{_PREFIX[f]}{names[0]}" in header]
    expected = ["trajectory", "time", *names, *(_PREFIX[f] + n for f in fields for n in names)]
    if rows[0] != expected:
        raise ValueError(f"{path}: its header must be {','.join(expected)}, got "
                         f"{','.join(rows[0])}")
    by_trajectory: dict[int, list] = {}
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(expected):
            raise ValueError(f"{path}, line {line}: {len(row)} entries, the header has "
                             f"{len(expected)}")
        try:
            s, values = int(row[0]), [float(x) for x in row[1:]]
        except ValueError as err:
            raise ValueError(f"{path}, line {line}: {err}") from err
        by_trajectory.setdefault(s, []).append(values)
    if sorted(by_trajectory) != list(range(len(by_trajectory))) or not by_trajectory:
        raise ValueError(f"{path}: the trajectory column must count 0, 1, ..., got "
                         f"{sorted(by_trajectory)}")
    tables = [torch.tensor(by_trajectory[s], dtype=torch.float64)
              for s in range(len(by_trajectory))]
    if len({t.shape for t in tables}) != 1 or not all(
            torch.equal(t[:, 0], tables[0][:, 0]) for t in tables):
        raise ValueError(f"{path}: every trajectory must have the same time stamps")
    data, n = torch.stack(tables), len(names)
    time_ns = torch.round(data[0, :, 0] * 1e9).to(torch.int64)
    parts = {f: data[..., 1 + n * (i + 1):1 + n * (i + 2)] for i, f in enumerate(fields)}
    return JointTrajectory(data[..., 1:1 + n], joint_names=names, time_ns=time_ns, **parts)


def write_json(trajectory: JointTrajectory, path) -> Path:
    """Write ``trajectory`` to the JSON file ``path`` (atomically); returns it."""
    traj = _check(trajectory)
    data = {"format": JSON_FORMAT, "joint_names": list(traj.joint_names),
            "time_ns": traj.time_ns.tolist(), "time": traj.time.tolist(),
            "positions": traj.positions.to(torch.float64).tolist()}
    for f in _DERIVATIVES:
        value = getattr(traj, f)
        data[f] = None if value is None else value.to(torch.float64).tolist()
    return _write_text(path, json.dumps(data) + "\n")


def read_json(path) -> JointTrajectory:
    """Read a file of :func:`write_json`.

    Raises
    ------
    ValueError
        Naming the file: not JSON, another ``format``, missing entries, or values that
        :class:`JointTrajectory` refuses.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not a JSON file: {err}") from err
    if not isinstance(data, dict) or data.get("format") != JSON_FORMAT:
        raise ValueError(f"{path} is not a joint trajectory file: its format must be "
                         f"{JSON_FORMAT!r}")
    missing = [k for k in ("joint_names", "time_ns", "positions") if k not in data]
    if missing:
        raise ValueError(f"{path} has no entry {', '.join(missing)}")
    try:
        return JointTrajectory(
            torch.tensor(data["positions"], dtype=torch.float64),
            joint_names=data["joint_names"], time_ns=torch.tensor(data["time_ns"]),
            **{f: None if data.get(f) is None else torch.tensor(data[f], dtype=torch.float64)
               for f in _DERIVATIVES})
    except (TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{path}: {err}") from err
