"""Where a robot comes from: its description file (URDF or MJCF) and the chain's two ends.

A :class:`RobotSource` is what :class:`~torch_rwpo.kinematics.robot.Kinematics` was loaded
from. It travels with results (:meth:`RobotSource.to_dict`) so that the MuJoCo check
(:mod:`torch_rwpo.sim`) can build the same robot from the same file.
:func:`description_format` tells a URDF from an MJCF file by its root element.
"""

from __future__ import annotations

import stat
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

__all__ = ["FORMATS", "RobotSource", "check_regular_file", "description_format"]

#: The description formats: URDF (root element ``<robot>``) and MJCF (``<mujoco>``).
FORMATS = ("urdf", "mjcf")
_ROOT_TAGS = {"robot": "urdf", "mujoco": "mjcf"}
_SUFFIXES = {".urdf": "urdf", ".mjcf": "mjcf", ".xml": "mjcf"}


def description_format(path: str | Path) -> str:
    """``"urdf"`` or ``"mjcf"``: the format of the robot description ``path``.

    The root element decides (``<robot>``: URDF, ``<mujoco>``: MJCF); a file whose root
    element cannot be read (not XML, or truncated before it) is told by its suffix
    (``.urdf``; ``.xml`` or ``.mjcf``), so that the reader of that format reports what
    is wrong with it.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If ``path`` is not a regular file (a named pipe, a directory, ...), or if neither
        the root element nor the suffix says the format (the message names
        the file and what was found).
    """
    path = Path(path)
    check_regular_file(path, "robot description")
    tag = None
    try:
        with path.open("rb") as f:
            for _, elem in etree.iterparse(f, events=("start",), resolve_entities=False,
                                           no_network=True):
                tag = etree.QName(elem).localname
                break
    except (etree.LxmlError, ValueError, OSError):
        pass
    if tag in _ROOT_TAGS:
        return _ROOT_TAGS[tag]
    if tag is None and path.suffix.lower() in _SUFFIXES:
        return _SUFFIXES[path.suffix.lower()]
    found = f"its root element is <{tag}>" if tag else "it is not readable as XML"
    raise ValueError(f"{path}: not a robot description: {found}, expected <robot> (URDF) "
                     f"or <mujoco> (MJCF)")


def _kind(mode: int) -> str:
    for test, kind in ((stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISDIR, "a directory"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device")):
        if test(mode):
            return kind
    return "not a regular file"


def check_regular_file(path: str | Path, what: str, name: str | None = None) -> None:
    """Refuse ``path`` unless it is a regular file (symbolic links followed), before
    anything reads it: a named pipe would block the reader until someone writes to it.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist (``"{what} file not found: {path}"``).
    ValueError
        If it is a named pipe, a directory, a socket or a device; the message names
        ``name`` (the description the file belongs to) first, where given, and the file.
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} file not found: {path}") from None
    except OSError as err:
        raise ValueError(f"{name + ': ' if name else ''}{what} file {path} cannot be read: "
                         f"{err.strerror}") from err
    if not stat.S_ISREG(mode):
        raise ValueError(f"{name + ': ' if name else ''}{what} file {path} is {_kind(mode)}, "
                         f"not a regular file; it is not read (a named pipe would block "
                         f"the reader)")


@dataclass(frozen=True)
class RobotSource:
    """A robot description file and the serial chain taken from it.

    Attributes
    ----------
    format : {"urdf", "mjcf"}
        The file's format.
    path : Path
        The description file (absolute).
    end_link : str
        The chain's end: a URDF link, or an MJCF body or site.
    root_link : str or None
        The chain's base (a link or body); None for the description's root (the URDF root
        link, MJCF's world body).
    """

    format: str
    path: Path
    end_link: str
    root_link: str | None = None

    def __post_init__(self):
        if self.format not in FORMATS:
            raise ValueError(f"format must be one of {list(FORMATS)}, got {self.format!r}")
        object.__setattr__(self, "path", Path(self.path).resolve())
        for key in ("end_link", "root_link"):
            value = getattr(self, key)
            if not (isinstance(value, str) or (key == "root_link" and value is None)):
                raise TypeError(f"{key} must be a link name (str), got {value!r}")

    def to_dict(self) -> dict:
        """Plain values for a result file: ``format``, ``path``, ``end_link``, ``root_link``."""
        return {"format": self.format, "path": str(self.path), "end_link": self.end_link,
                "root_link": self.root_link}

    @classmethod
    def from_dict(cls, data: dict) -> RobotSource:
        """The inverse of :meth:`to_dict`.

        Raises
        ------
        ValueError
            If a key is missing or has the wrong type (the message names it).
        """
        if not isinstance(data, dict):
            raise ValueError(f"a robot source must be a dict, got {type(data).__name__}")
        missing = [k for k in ("format", "path", "end_link") if k not in data]
        if missing:
            raise ValueError(f"a robot source needs the keys format, path and end_link; "
                             f"missing: {', '.join(missing)}")
        try:
            return cls(data["format"], Path(data["path"]), data["end_link"],
                       data.get("root_link"))
        except TypeError as err:
            raise ValueError(f"a robot source has a bad value: {err}") from err
