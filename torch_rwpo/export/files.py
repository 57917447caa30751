"""Writing and reading a joint trajectory in the format its file name says."""

from __future__ import annotations

from pathlib import Path

from torch_rwpo.export import ros2, tabular
from torch_rwpo.export.trajectory import JointTrajectory

__all__ = ["FORMATS", "format_of", "read_trajectory", "write_trajectory"]

#: The formats, their file name suffixes, writers and readers.
FORMATS = {
    "csv": ((".csv",), tabular.write_csv, tabular.read_csv),
    "json": ((".json",), tabular.write_json, tabular.read_json),
    "yaml": ((".yaml", ".yml"), ros2.write_yaml, ros2.read_yaml),
    "mcap": ((".mcap",), ros2.write_mcap, ros2.read_mcap),
}


def format_of(path, fmt: str | None = None, argument: str = "format") -> str:
    """``fmt`` checked, or the format of ``path``'s suffix.

    Raises
    ------
    ValueError
        Naming ``argument``: an unknown format, or a suffix of none.
    """
    if fmt is not None:
        if fmt not in FORMATS:
            raise ValueError(f"{argument} must be one of {', '.join(FORMATS)}, got {fmt!r}")
        return fmt
    suffix = Path(path).suffix.lower()
    for name, (suffixes, _, _) in FORMATS.items():
        if suffix in suffixes:
            return name
    known = ", ".join(s for suffixes, _, _ in FORMATS.values() for s in suffixes)
    raise ValueError(f"{argument}: cannot tell the format of {path} from its suffix "
                     f"{suffix!r} (known: {known}); give the format")


def write_trajectory(trajectory: JointTrajectory, path, *, format: str | None = None) -> Path:
    """Write ``trajectory`` to ``path`` as CSV, JSON, ROS 2 YAML or MCAP (``format``, or
    ``path``'s suffix); returns the path.

    Raises
    ------
    ValueError
        For an unknown format (:func:`format_of`).
    ImportError
        For MCAP without the extra ``ros2``.
    """
    return FORMATS[format_of(path, format)][1](trajectory, path)


def read_trajectory(path, *, format: str | None = None) -> JointTrajectory:
    """Read a file of :func:`write_trajectory` (``format``, or ``path``'s suffix).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        For an unknown format, or a file that is not one of its kind; the message names
        the file.
    """
    fmt = format_of(path, format)
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: no such file")
    return FORMATS[fmt][2](path)
