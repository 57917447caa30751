"""Demonstrations: a generator of human-like ones, and loaders for .npy/.npz/.csv files."""

from __future__ import annotations

import csv
import math
import zipfile
import zlib
from pathlib import Path

import numpy as np
import torch

from torch_rwpo._checks import (
    as_float,
    as_tensor,
    check_callable,
    check_dtype,
    check_finite,
    check_fraction,
    check_generator,
    check_int,
    check_positive,
    one_line,
)
from torch_rwpo._memory import check_memory

__all__ = ["minimum_jerk", "synthetic_demos", "cut_demos", "load_demos"]


def minimum_jerk(s: torch.Tensor) -> torch.Tensor:
    """Minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` clamped to [0, 1].

    ``s`` is a floating tensor, or an integer tensor/array-like (default dtype); NaN stays NaN.
    """
    s = as_float(s, "s").clamp(0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


def synthetic_demos(waypoints, *, n: int = 10, lengths: tuple[int, int] = (70, 90),
                    noise: float = 0.05, overlap: float = 0.5,
                    generator: torch.Generator | None = None,
                    dtype: torch.dtype | None = None) -> list[torch.Tensor]:
    """Smooth human-like demonstrations through noisy intermediate points.

    Each demonstration perturbs every waypoint by Gaussian noise of std ``noise`` and
    blends minimum-jerk steps between consecutive waypoints; neighbouring steps overlap by
    ``overlap`` of a segment, so the motion flows through the intermediate points instead
    of stopping at them. It starts at the first perturbed waypoint and ends at the last.

    Parameters
    ----------
    waypoints : torch.Tensor
        ``(M, D)`` nominal points, M >= 2, D >= 1, finite, in the order they are visited.
    n : int
        Number of demonstrations.
    lengths : (int, int)
        Each demonstration's length is drawn uniformly from ``[lengths[0], lengths[1]]``.
    noise : float
        Std of the waypoint perturbation.
    overlap : float
        In [0, 1): overlap of neighbouring minimum-jerk steps, in segment durations.

    Returns
    -------
    list of torch.Tensor
        ``n`` demonstrations ``(T_i, D)``.
    """
    dtype = check_dtype(dtype) or torch.get_default_dtype()
    points = as_tensor(waypoints, "waypoints", dtype=dtype, device=None)
    if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] < 1:
        raise ValueError(f"waypoints must have shape (M, D) with M >= 2, D >= 1, got "
                         f"{tuple(points.shape)}")
    check_finite(points, "waypoints")
    check_int(n, "n", minimum=1)
    if isinstance(lengths, (str, bytes)) or not hasattr(lengths, "__len__") or len(lengths) != 2:
        raise TypeError(f"lengths must be a pair (min, max) of ints >= 2, got {lengths!r}")
    lo, hi = (check_int(v, "lengths", minimum=2) for v in lengths)
    if hi < lo:
        raise ValueError(f"lengths must be (min, max) with min <= max, got {lengths}")
    check_positive(noise, "noise", allow_zero=True)
    overlap = check_fraction(overlap, "overlap")
    check_generator(generator)
    n_seg = points.shape[0] - 1
    knots = torch.linspace(0.0, 1.0, n_seg + 1, dtype=dtype)
    half = 0.5 * overlap / n_seg
    demos = []
    for _ in range(n):
        n_steps = int(torch.randint(lo, hi + 1, (1,), generator=generator))
        p = points + noise * torch.randn(points.shape, dtype=dtype, generator=generator)
        t = torch.linspace(0.0, 1.0, n_steps, dtype=dtype)
        # segment j blends from knot j - half to knot j + 1 + half, squeezed into [0, 1]
        a = (knots[:-1] - half).clamp_min(0.0)
        b = (knots[1:] + half).clamp_max(1.0)
        s = minimum_jerk((t[:, None] - a) / (b - a))  # (T, n_seg)
        demos.append(p[0] + s @ torch.diff(p, dim=0))
    return demos


def cut_demos(demos, target, *, map=None, margin: float = 0.05,
              keep: str = "after") -> list[torch.Tensor]:
    """Cut demonstrations at their closest approach to ``target`` (thesis 4.4.2).

    To split a task into sub-tasks, each demonstration is cut where it passes closest to a
    via point: ``keep="after"`` keeps it from a little before that point (``margin`` of its
    length) to its end, the demonstrations of the second sub-task; ``keep="before"`` keeps
    it from its start to a little after that point, those of the first sub-task.

    Parameters
    ----------
    demos : sequence of torch.Tensor
        ``(T_i, D)`` demonstrations, ``T_i >= 2``, finite. An empty sequence gives ``[]``.
    target : torch.Tensor
        ``(P,)`` point in the space of ``map``, finite.
    map : callable, optional
        ``(T, D) -> (T, P)``, e.g. ``Kinematics.position``; identity by default. Its output
        must be finite.
    margin : float
        In [0, 1): fraction of each demonstration's length kept beyond the cut.
    keep : {"after", "before"}

    Returns
    -------
    list of torch.Tensor
        The cut demonstrations, each at least 2 steps long.
    """
    if keep not in ("after", "before"):
        raise ValueError(f"keep must be 'after' or 'before', got {keep!r}")
    margin = check_fraction(margin, "margin")
    target = as_float(target, "target")
    if target.ndim != 1 or target.shape[0] < 1:
        raise ValueError(f"target must have shape (P,) with P >= 1, got {tuple(target.shape)}")
    check_finite(target, "target")
    if map is not None:
        check_callable(map, "map", "(T, D) -> (T, P)")
    if isinstance(demos, torch.Tensor) and demos.ndim == 3:
        demos = list(demos.unbind(0))
    if isinstance(demos, (str, bytes, torch.Tensor)) or not hasattr(demos, "__iter__"):
        raise TypeError(f"demos must be a sequence of (T_i, D) tensors, got "
                        f"{type(demos).__name__}")
    out = []
    for i, demo in enumerate(demos):
        demo = as_float(demo, f"demos[{i}]")
        if demo.ndim != 2 or demo.shape[0] < 2:
            raise ValueError(f"demos[{i}] must have shape (T_i, D) with T_i >= 2, got "
                             f"{tuple(demo.shape)}")
        check_finite(demo, f"demos[{i}]")
        x = demo if map is None else map(demo)
        if not isinstance(x, torch.Tensor) or x.ndim != 2 or x.shape[-1] != target.shape[-1]:
            shape = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
            raise ValueError(f"demos[{i}] mapped to {shape}, expected (T_i, "
                             f"{target.shape[-1]}) like target")
        check_finite(x, f"map(demos[{i}])")
        n_steps = demo.shape[0]
        closest = int(torch.linalg.vector_norm(x - target.to(x), dim=-1).argmin())
        extra = int(round(margin * n_steps))
        if keep == "after":
            start = min(max(closest - extra, 0), n_steps - 2)
            out.append(demo[start:])
        else:
            stop = max(min(closest + extra + 1, n_steps), 2)
            out.append(demo[:stop])
    return out


def load_demos(path, *, dtype: torch.dtype | None = None) -> list[torch.Tensor]:
    """Load demonstrations ``(T_i, D)`` from a file.

    - ``.npy``: an ``(n, T, D)`` array, or a ``(T, D)`` array for one demonstration;
    - ``.npz``: one ``(T_i, D)`` array per demonstration (in the archive's order);
    - ``.csv``: a header row; with a first column named ``demo``, rows are grouped by its
      value, any text (``1``, ``a``, ``run-3``; in order of first appearance), and the
      other columns are the DoFs, numbers; without it every column is a DoF and the whole
      file is one demonstration.

    Every demonstration must be real, finite, ``(T_i, D)`` with ``T_i >= 2`` and the same
    ``D >= 1`` as the others; anything else, and files that numpy or the CSV reader cannot
    parse, is a ValueError naming the file (and the demonstration, row or column).

    Returns
    -------
    list of torch.Tensor
        Demonstrations as float tensors (default dtype).
    """
    if not isinstance(path, (str, Path)):
        raise TypeError(f"path must be a str or Path, got {type(path).__name__}")
    path = Path(path)
    dtype = check_dtype(dtype) or torch.get_default_dtype()
    if not path.is_file():
        raise FileNotFoundError(f"demonstrations file not found: {path}")
    suffix = path.suffix.lower()
    if suffix not in (".npy", ".npz", ".csv"):
        raise ValueError(f"demonstrations file must be .npy, .npz or .csv, got {path.name}")
    try:
        if suffix == ".npy":
            with path.open("rb") as fh:  # the header first: its shape may be a lie
                _check_npy_header(fh, path.stat().st_size, path.name, dtype)
            arr = np.load(path, allow_pickle=False)
            arrays = [arr] if arr.ndim <= 2 else list(arr)
        elif suffix == ".npz":
            arrays = _read_npz(path, dtype)
        else:
            arrays = _read_csv(path)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        if isinstance(err, ValueError) and str(err).startswith(path.name):
            raise
        raise ValueError(f"{path.name}: not a readable {suffix} demonstrations file "
                         f"({one_line(err)})") from err
    demos = []
    for i, a in enumerate(arrays):
        name = f"{path.name}: demo {i}"
        a = np.asarray(a)
        if a.dtype.kind not in "biuf":
            raise ValueError(f"{name} must hold real numbers, got numpy dtype {a.dtype}")
        values = a.astype(float)
        if values.ndim != 2 or values.shape[0] < 2 or values.shape[1] < 1:
            raise ValueError(f"{name} must have shape (T, D) with T >= 2 steps and D >= 1, "
                             f"got {tuple(values.shape)}")
        if demos and values.shape[1] != demos[0].shape[1]:
            raise ValueError(f"{name} has D = {values.shape[1]} columns, but demo 0 has "
                             f"{demos[0].shape[1]}: every demonstration needs the same DoFs")
        check_finite(torch.from_numpy(values), name)  # the file's own NaN/Inf
        y = as_tensor(values, name, dtype=dtype, device=None)
        if not bool(torch.isfinite(y).all()):  # finite in the file, beyond the dtype
            raise ValueError(f"{name} holds values up to {float(np.abs(values).max()):.3g}, "
                             f"which overflow {dtype} (largest {torch.finfo(dtype).max:.3g}):"
                             f" load them as float64 (load_demos(..., dtype=torch.float64)) "
                             f"or rescale them")
        demos.append(y)
    if not demos:
        raise ValueError(f"{path.name} holds no demonstrations")
    return demos


def _check_npy_header(fh, available: int, name: str, dtype: torch.dtype) -> None:
    """Read the header of the .npy at ``fh``, and refuse (a ValueError naming ``name``)
    an array that claims more bytes than the ``available`` ones after the header (a
    truncated or lying file: a 200-byte file that claims ``(1e10, 3)``), or whose values
    and their copy in ``dtype`` cannot fit in memory. Nothing of the array is read."""
    from numpy.lib import format as npy

    start = fh.tell()
    version = npy.read_magic(fh)
    read = npy.read_array_header_1_0 if version == (1, 0) else npy.read_array_header_2_0
    shape, _, descr = read(fh)
    count = math.prod(shape)
    size = count * descr.itemsize
    data = available - (fh.tell() - start)
    if size > data:
        raise ValueError(f"{name}: its header claims an array of shape {shape} ({descr}, "
                         f"{size:,} bytes), but the file holds {max(data, 0):,} bytes after "
                         f"the header: a truncated or damaged file")
    check_memory(size + count * (8 + dtype.itemsize), "path",
                 f"{name}: demonstrations of shape {shape} ({descr}) and their copies in "
                 f"float64 and {dtype}")


def _read_npz(path: Path, dtype: torch.dtype) -> list[np.ndarray]:
    """The arrays of a .npz, each member's header checked first (:func:`_check_npy_header`)."""
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            if info.filename.endswith(".npy"):
                with archive.open(info) as fh:
                    _check_npy_header(fh, info.file_size, f"{path.name}: {info.filename}",
                                      dtype)
    with np.load(path, allow_pickle=False) as archive:
        return [archive[k] for k in archive.files]


def _read_csv(path: Path) -> list[np.ndarray]:
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except (UnicodeDecodeError, csv.Error) as err:
        raise ValueError(f"{path.name}: not a text CSV file ({one_line(err)})") from err
    if len(rows) < 2:
        raise ValueError(f"{path.name}: a CSV needs a header row and at least one data row")
    header, body = rows[0], rows[1:]
    for r, row in enumerate(body):
        if len(row) != len(header):
            raise ValueError(f"{path.name}: row {r + 2} has {len(row)} values, the header has "
                             f"{len(header)} columns")
    grouped = header[0].strip().lower() == "demo"
    first = 1 if grouped else 0  # the demo column holds ids of any kind: "a", "1", "run-3"
    try:
        values = [[float(v) for v in row[first:]] for row in body]
    except ValueError as err:
        where = "after the header and the demo column" if grouped else "after the header"
        raise ValueError(f"{path.name}: every value {where} must be a number ({err})") from err
    data = np.asarray(values, dtype=float).reshape(len(body), len(header) - first)
    if not grouped:
        return [data]
    groups: dict[str, list[np.ndarray]] = {}
    for row, values_ in zip(body, data, strict=True):
        groups.setdefault(row[0].strip(), []).append(values_)
    return [np.stack(g) for g in groups.values()]
