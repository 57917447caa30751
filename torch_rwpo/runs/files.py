"""The files torch_rwpo writes: atomic, checksummed, never through a link, and checked for a
place to go.

Every file the library writes (checkpoints and their history, result files, the figures
and renders of the command line) goes through this module:

- :func:`atomic_write` (and :func:`atomic_save` for ``torch.save``) writes to a new
  temporary file next to the destination, created with ``O_EXCL | O_NOFOLLOW`` under a
  random name (a file or link planted there is never opened), flushes it to disk, then
  renames it into place, so that a crash leaves the previous file or the new one, never
  half a file; a destination that is a symbolic link is replaced by the file, never
  written through;
- :func:`open_log` opens a file that is appended to (a checkpoint's history) with
  ``O_NOFOLLOW``: a symbolic link there is refused;
- result files (:mod:`torch_rwpo.runs.results`) and checkpoints
  (:mod:`torch_rwpo.runs.checkpoint`) are ``torch.save`` dictionaries with a ``"format"``
  entry and a ``"sha256"`` entry, the :func:`~torch_rwpo.runs._digest.content_digest` of
  everything else, read back with ``weights_only=True`` (no code runs from a file) and the
  checksum verified (:func:`load_checked`): torch does not check the CRCs of its zip files,
  so a flipped bit in a tensor would otherwise load as a wrong number;
- :func:`check_destination` checks a destination before work starts: its folder exists
  and is writable, it is not a folder or a symbolic link, the file system has room for the
  bytes the caller expects to write and the file-size limit (``ulimit -f``) allows them;
  it also removes the temporary files that killed writers left behind.

Every error is one line that names the file and says what is wrong with it.
"""

from __future__ import annotations

import errno
import glob
import os
import secrets
from collections.abc import Callable, Sequence
from pathlib import Path

import torch

from torch_rwpo._checks import first_line
from torch_rwpo.runs._digest import content_digest

__all__ = ["atomic_write", "atomic_save", "open_log", "save_checked", "load_checked",
           "check_destination", "remove_stale_temporaries", "format_bytes"]

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


def _temporary(path: Path) -> tuple[int, Path]:
    """A new temporary file ``.<name>.<pid>.<random>.tmp`` next to ``path``, opened for
    writing with ``O_EXCL | O_NOFOLLOW``: never a file or link that was there before."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp  # the umask applies, as for open()
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, f"no free temporary file name next to {path}")


def _refuse_link(path: Path, what: str) -> None:
    if path.is_symlink():
        raise ValueError(f"cannot write the {what} to {path}: it is a symbolic link (to "
                         f"{os.readlink(path)}), and torch_rwpo never writes through links: "
                         f"remove it or choose another path")


def atomic_write(path, write: Callable, *, fsync: bool = True) -> Path:
    """Write a file with ``write(f)`` (``f`` a binary file object) to ``path`` through a
    new temporary file (created with ``O_EXCL | O_NOFOLLOW``) and an atomic rename.

    The data is flushed to disk (``fsync``) before the rename, so after a crash ``path``
    holds either the previous file or the complete new one. A symbolic link at ``path`` is
    replaced by the file: its target is never written. A process killed while writing
    leaves its temporary file, and :func:`check_destination` removes it once that process
    is gone; any other failure removes it and raises.
    """
    path = Path(path)
    fd, tmp = _temporary(path)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            if fsync:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.lexists(tmp):
            tmp.unlink()
    return path


def atomic_save(obj, path) -> Path:
    """``torch.save(obj)`` to ``path`` through :func:`atomic_write`."""
    return atomic_write(path, lambda f: torch.save(obj, f))


def open_log(path):
    """Open the file ``path`` (created if missing) for reading and writing in place, as a
    binary file object, refusing a symbolic link (``O_NOFOLLOW``).

    Raises
    ------
    OSError
        If ``path`` is a symbolic link (the message names it and its target) or cannot be
        opened.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | _NOFOLLOW | _CLOEXEC, 0o666)
    except OSError as err:
        if err.errno == errno.ELOOP or path.is_symlink():
            link = OSError(f"cannot write {path}: it is a symbolic link (to "
                           f"{os.readlink(path)}), and torch_rwpo never writes through links")
            link.errno = errno.ELOOP
            raise link from err
        raise
    return os.fdopen(fd, "r+b")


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
    """Remove the temporary files of :func:`atomic_write` for ``path`` whose writer is no
    longer running (killed while writing); returns those removed. Files of live processes
    (a concurrent writer) are kept; a link is removed, never its target."""
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        pid = tmp.name[len(path.name) + 2:-len(".tmp")].split(".")[0]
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


def format_bytes(n: int) -> str:
    """``n`` bytes for a message: ``"512 B"``, ``"3.2 kB"``, ``"1.5 MB"``, ``"2.0 GB"``."""
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} B"


def _file_size_limit() -> int | None:
    """The soft file-size limit of this process (``ulimit -f``) in bytes, None if none."""
    try:
        import resource
    except ImportError:  # not on this platform
        return None
    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    return None if soft == resource.RLIM_INFINITY or soft < 0 else int(soft)


def _free_bytes(folder: Path) -> int | None:
    """The bytes this user may still write on ``folder``'s file system, None if unknown."""
    try:
        st = os.statvfs(folder)
    except (AttributeError, OSError):
        return None
    return st.f_bavail * st.f_frsize


def check_destination(path, what: str, *, sizes: Sequence[int] = (),
                      largest: int | None = None) -> Path:
    """Check, before any work, that ``path`` can be written, and clean up after killed
    writers (:func:`remove_stale_temporaries`).

    ``path``'s folder must exist and be writable (a temporary file is created there and
    removed), and ``path`` must not be a folder or a symbolic link. ``sizes`` are the
    bytes of the files the caller will write there (at least): their sum must fit in the
    free space of the file system (``os.statvfs``), and the largest (or ``largest``: the
    size one file will reach) within the file-size limit (``RLIMIT_FSIZE``,
    ``ulimit -f``). ``what`` names the file in the message (e.g.
    ``"checkpoint"``).

    Raises
    ------
    FileNotFoundError
        If the folder does not exist.
    ValueError
        If ``path`` is a folder or a symbolic link, its parent is not a folder, the folder
        cannot be written (permissions, a read-only file system), or the files cannot fit;
        the message names the path and the numbers.
    """
    path = Path(path)
    folder = path.parent
    _refuse_link(path, what)
    if path.is_dir():
        raise ValueError(f"cannot write the {what} to {path}: it is a folder")
    if not folder.exists():
        raise FileNotFoundError(f"cannot write the {what} to {path}: its folder {folder} "
                                f"does not exist")
    if not folder.is_dir():
        raise ValueError(f"cannot write the {what} to {path}: {folder} is not a folder")
    try:
        fd, probe = _temporary(path)
    except OSError as err:
        raise ValueError(f"cannot write the {what} to {path}: the folder {folder} is not "
                         f"writable ({err.strerror or first_line(err)})") from err
    os.close(fd)
    probe.unlink()
    remove_stale_temporaries(path)
    largest = max(sizes, default=0) if largest is None else largest
    if sizes or largest:
        limit = _file_size_limit()
        if limit is not None and largest > limit:
            raise ValueError(f"cannot write the {what} to {path}: it needs a file of at "
                             f"least {format_bytes(largest)}, more than this process' "
                             f"file-size limit of {format_bytes(limit)} (ulimit -f): raise "
                             f"the limit or write less")
        free = _free_bytes(folder)
        if free is not None and sum(sizes) > free:
            raise ValueError(f"cannot write the {what} to {path}: it needs at least "
                             f"{format_bytes(sum(sizes))} but the file system of {folder} "
                             f"has {format_bytes(free)} free: free some space or choose "
                             f"another folder")
    return path
