"""Loading a :class:`~torch_rwpo.kinematics.robot.Kinematics` from a description file.

The bodies of :meth:`Kinematics.from_file <torch_rwpo.kinematics.robot.Kinematics.from_file>`,
``from_urdf`` and ``from_mjcf`` (the public API, which documents them): the format is told
by :func:`~torch_rwpo.kinematics.source.description_format`, a URDF is read by
:mod:`~torch_rwpo.kinematics.description`, an MJCF file by
:mod:`~torch_rwpo.kinematics.mjcf`, and pytorch-kinematics builds the chain, which is
checked before the Kinematics is made of it. Each function takes the class to build
(``cls``, :class:`Kinematics` or a subclass) first.
"""

from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import pytorch_kinematics as pk
import torch

from torch_rwpo._checks import check_device, one_line
from torch_rwpo.kinematics.description import check_chain_ends, parse_urdf
from torch_rwpo.kinematics.offsets import serial_chain, urdf_offsets
from torch_rwpo.kinematics.source import RobotSource, check_regular_file, description_format

__all__ = ["load_file", "load_urdf", "load_mjcf", "from_chain"]


def _check_dtype(dtype) -> None:
    if not (isinstance(dtype, torch.dtype) and dtype.is_floating_point):
        raise TypeError(f"dtype must be a floating torch.dtype, got {dtype!r}")


def _check_chain_values(chain: pk.SerialChain, name: str) -> None:
    """ValueError unless the chain's offsets and axes are finite and its offsets small enough
    that forward kinematics cannot overflow the chain's dtype."""
    bound = math.sqrt(torch.finfo(chain.dtype).max)
    for frame_name in chain.get_frame_names(exclude_fixed=False):
        frame = chain.find_frame(frame_name)
        for kind, owner, offset in (("link", frame.link.name, frame.link.offset),
                                    ("joint", frame.joint.name, frame.joint.offset)):
            if offset is None:
                continue
            mat = offset.get_matrix()
            if not bool(torch.isfinite(mat).all()):
                raise ValueError(f"{name}: {kind} {owner!r} has an <origin> that is not finite "
                                 f"in {chain.dtype}")
            size = float(mat[..., :3, 3].abs().max())
            if size > bound:
                raise ValueError(f"{name}: {kind} {owner!r} has an <origin> xyz of {size:.3g} "
                                 f"m, too large for {chain.dtype} (at most {bound:.3g})")
        if frame.joint.joint_type != "fixed" and not bool(torch.isfinite(frame.joint.axis).all()):
            raise ValueError(f"{name}: joint {frame.joint.name!r} has an <axis> that is not "
                             f"finite in {chain.dtype}: give a unit vector, e.g. xyz='1 0 0'")


def _quietly(build, *args):
    """``build(*args)`` with pytorch-kinematics' parser chatter on stderr (e.g. "Unknown
    tag ...") kept from the user."""
    with contextlib.redirect_stderr(io.StringIO()):
        return build(*args)


def load_file(cls, path: str | Path, end_link: str, *, root_link: str | None = None,
              **kwargs):
    """:meth:`Kinematics.from_file <torch_rwpo.kinematics.robot.Kinematics.from_file>`."""
    fmt = description_format(path)
    load = cls.from_urdf if fmt == "urdf" else cls.from_mjcf
    return load(path, end_link, root_link=root_link, **kwargs)


def load_urdf(cls, path: str | Path, end_link: str, *, root_link: str | None = None,
              dtype: torch.dtype = torch.float32, device: torch.device | str | None = None,
              backend: str = "fused", **kwargs):
    """:meth:`Kinematics.from_urdf <torch_rwpo.kinematics.robot.Kinematics.from_urdf>`."""

    def chain(path: Path, name: str):
        urdf = parse_urdf(path.read_bytes(), name)
        mimic = check_chain_ends(urdf, end_link, root_link, name)
        return lambda: serial_chain(_quietly(pk.build_chain_from_urdf, urdf.document),
                                    end_link, root_link or "",
                                    urdf_offsets(urdf.document)), {"mimic": mimic}

    return _load(cls, "urdf", path, end_link, root_link, chain, dtype=dtype, device=device,
                 backend=backend, **kwargs)


def load_mjcf(cls, path: str | Path, end_link: str, *, root_link: str | None = None,
              dtype: torch.dtype = torch.float32, device: torch.device | str | None = None,
              backend: str = "fused", **kwargs):
    """:meth:`Kinematics.from_mjcf <torch_rwpo.kinematics.robot.Kinematics.from_mjcf>`."""
    from torch_rwpo.kinematics.mjcf import build_chain, read_mjcf

    def chain(path: Path, name: str):
        read = read_mjcf(path, end_link, root_link, name)
        return lambda: build_chain(read), {}

    return _load(cls, "mjcf", path, end_link, root_link, chain, dtype=dtype, device=device,
                 backend=backend, **kwargs)


def _load(cls, kind: str, path, end_link: str, root_link: str | None, read, *, dtype,
          device, backend: str, **kwargs):
    """The Kinematics of the ``kind`` ("urdf" or "mjcf") file ``path``: the file and the
    options checked, ``read(path, name)`` validates the description and gives ``(build,
    options)``, ``build()`` the chain; pytorch-kinematics' own errors in building it are
    one line naming the file."""
    path = Path(path)
    check_regular_file(path, kind.upper())
    _check_dtype(dtype)
    device = check_device(device)
    name = str(path)
    build, options = read(path, name)
    try:
        chain = build()
    except Exception as err:  # a problem the validation of read does not know about
        raise ValueError(f"{name}: pytorch-kinematics could not build the chain: "
                         f"{one_line(err)}") from err
    source = RobotSource(kind, path, end_link, root_link)
    return from_chain(cls, chain, name, dtype=dtype, device=device, backend=backend,
                      source=source, **options, **kwargs)


def from_chain(cls, chain: pk.SerialChain, name: str, *, dtype, device, **kwargs):
    """The Kinematics (``cls``) of a chain read from the file ``name``."""
    chain = chain.to(dtype=dtype, device=torch.device(device or "cpu"))
    _check_chain_values(chain, name)
    try:
        return cls(chain, **kwargs)
    except (TypeError, ValueError):  # the options' own errors
        raise
    except Exception as err:
        raise ValueError(f"{name}: could not build the kinematics of the chain from "
                         f"pytorch-kinematics: {one_line(err)}") from err
