"""The files torch_rwpo writes: atomic, checksummed, and checked for a place to go.

Result files (:mod:`torch_rwpo.runs.results`) and checkpoints (:mod:`torch_rwpo.runs.checkpoint`)
are ``torch.save`` dictionaries with a ``"format"`` entry and a ``"sha256"`` entry, the
:func:`~torch_rwpo.runs._digest.content_digest` of everything else. They are

- written atomically (:func:`atomic_save`): to a temporary file next to the destination,
  flushed to disk, then renamed into place, so that a crash leaves the previous file or the
  new one, never half a file;
- read back with ``weights_only=True`` (no code runs from a file) and the checksum
  verified (:func:`load_checked`): torch does not check the CRCs of its zip files, so a
  flipped bit in a tensor would otherwise load as a wrong number;
- given a destination checked before work starts (:func:`check_destination`), which also
  removes the temporary files that killed writers left behind.

Every error is one line that names the file and says what is wrong with it.
"""

from __future__ import annotations

import glob
import os
from pathlib import Path

import torch

from torch_rwpo._checks import first_line
from torch_rwpo.runs._digest import content_digest

__all__ = ["atomic_save", "save_checked", "load_checked", "check_destination",
           "remove_stale_temporaries"]


def _temporary(path: Path, pid: int) -> Path:
    return path.with_name(f".{path.name}.{pid}.tmp")


def atomic_save(obj, path) -> Path:
    """``torch.save(obj)`` to ``path`` through a temporary file and an atomic rename.

    The data is flushed to disk (``fsync``) before the rename, so after a crash ``path``
    holds either the previous file or the complete new one. The temporary file is
    ``.<name>.<pid>.tmp`` next to ``path``; a process killed while writing leaves it, and
    :func:`check_destination` removes it once that process is gone.
    """
    path = Path(path)
    tmp = _temporary(path, os.getpid())
    try:
        with open(tmp, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def save_checked(data: dict, path) -> Path:
    """Write the dict ``data`` (with a ``"format"`` entry) atomically, with a ``"sha256"``
    entry added: the checksum :func:`load_checked` verifies."""
    return atomic_save({**data, "sha256": content_digest(data)}, path)


def load_checked(path, fmt: str, what: str, *, device=None) -> dict:
    """Read a file written by :func:`save_checked` in format ``fmt``; the tensors are put on
    ``device`` (CPU by default). Returns the dict without its ``"sha256"`` entry.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If it is not a torch file, not of format ``fmt`` (another torch_rwpo format is
        named), has no checksum, or its content does not match its checksum; the message
        names the file and ``what`` it should have been (e.g. ``"result file"``).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path}")
    try:
        data = torch.load(path, map_location=device or "cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unreadable file gets the same message
        raise ValueError(f"{path} is not a torch_rwpo {what}: torch.load cannot read it "
                         f"(not a torch file, or a damaged one: {type(err).__name__}: "
                         f"{first_line(err)})") from err
    found = data.get("format") if isinstance(data, dict) else None
    if found != fmt:
        if isinstance(found, str) and found.startswith("torch_rwpo."):
            raise ValueError(f"{path} is not a torch_rwpo {what}: it is a {found} file "
                             f"(expected {fmt!r})")
        shown = found if isinstance(found, (str, type(None))) else type(found).__name__
        raise ValueError(f"{path} is not a torch_rwpo {what} (format {shown!r}, expected "
                         f"{fmt!r})")
    stored = data.pop("sha256", None)
    if not isinstance(stored, str):
        raise ValueError(f"{path}: this torch_rwpo {what} has no checksum (entry 'sha256'), "
                         f"so its content cannot be verified")
    try:
        actual = content_digest(data)
    except TypeError as err:
        raise ValueError(f"{path} is a malformed torch_rwpo {what}: {err}") from err
    if actual != stored:
        raise ValueError(f"{path}: the content of this {what} does not match its checksum: "
                         f"it was changed or corrupted after it was written (stored sha256 "
                         f"{stored[:12]}..., content {actual[:12]}...)")
    return data


def remove_stale_temporaries(path) -> list[Path]:
    """Remove the temporary files of :func:`atomic_save` for ``path`` whose writer is no
    longer running (killed while writing); returns those removed. Files of live processes
    (a concurrent writer) are kept."""
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        pid = tmp.name[len(path.name) + 2:-len(".tmp")]
        if not pid.isdigit() or int(pid) == os.getpid() or _running(int(pid)):
            continue
        try:
            tmp.unlink()
            removed.append(tmp)
        except OSError:  # gone already, or not ours to remove
            pass
    return removed


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    except OSError:
        return False
    return True


def check_destination(path, what: str) -> Path:
    """Check, before any work, that ``path`` can be written, and clean up after killed
    writers (:func:`remove_stale_temporaries`).

    ``path``'s folder must exist and be writable (a temporary file is created there and
    removed), and ``path`` must not be a folder. ``what`` names the file in the message
    (e.g. ``"checkpoint"``).

    Raises
    ------
    FileNotFoundError
        If the folder does not exist.
    ValueError
        If ``path`` is a folder, its parent is not a folder, or the folder cannot be
        written (permissions, a read-only file system); the message names the path.
    """
    path = Path(path)
    folder = path.parent
    if path.is_dir():
        raise ValueError(f"cannot write the {what} to {path}: it is a folder")
    if not folder.exists():
        raise FileNotFoundError(f"cannot write the {what} to {path}: its folder {folder} "
                                f"does not exist")
    if not folder.is_dir():
        raise ValueError(f"cannot write the {what} to {path}: {folder} is not a folder")
    probe = _temporary(path, os.getpid())
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # our own, from a previous call: still writable
        fd = os.open(probe, os.O_WRONLY)
    except OSError as err:
        raise ValueError(f"cannot write the {what} to {path}: the folder {folder} is not "
                         f"writable ({err.strerror or first_line(err)})") from err
    os.close(fd)
    probe.unlink()
    remove_stale_temporaries(path)
    return path
