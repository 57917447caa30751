"""Validation helpers for the public boundary: every error names the argument."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np
import torch


def as_tensor(value, name: str, *, dtype: torch.dtype, device) -> torch.Tensor:
    """``value`` as a floating tensor of ``dtype`` on ``device``, or a TypeError naming it."""
    if isinstance(value, torch.Tensor):
        if value.dtype.is_complex or value.dtype == torch.bool:
            raise TypeError(f"{name} must be a real floating tensor, got dtype {value.dtype}")
        return value.to(dtype=dtype, device=device)
    try:
        return torch.as_tensor(value, dtype=dtype, device=device)
    except (TypeError, ValueError, RuntimeError) as err:
        raise TypeError(f"{name} must be a tensor or array-like of numbers, got "
                        f"{type(value).__name__}") from err


def in_functorch_transform() -> bool:
    """Whether the caller runs under a ``torch.func`` transform (``vmap``, ``grad``, ...).

    Value checks (``bool`` of a tensor) are data-dependent control flow, which ``vmap``
    refuses: hot-path kernels skip them there, as they do under ``torch.compile``.
    """
    level = getattr(torch._C._functorch, "maybe_current_level", None)
    return level is not None and level() is not None


def broadcast_shapes(*shapes: Sequence[int]) -> torch.Size:
    """The broadcast of ``shapes`` (as :func:`torch.broadcast_shapes`; a RuntimeError if
    they do not broadcast).

    Pure Python: torch's own builds the result through ``torch._refs``, whose first use in
    a process costs most of a second of imports.
    """
    out: list[int] = []
    for shape in shapes:
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        if len(shape) > len(out):
            out = [1] * (len(shape) - len(out)) + out
        for i, size in enumerate(shape, start=len(out) - len(shape)):
            if size == out[i] or size == 1:
                continue
            if out[i] != 1:
                raise RuntimeError(f"shapes {shapes} do not broadcast: "
                                   f"{size} against {out[i]} at dim {i - len(out)}")
            out[i] = size
    return torch.Size(out)


def check_finite(x: torch.Tensor, name: str) -> None:
    """ValueError if ``x`` holds NaN or Inf, saying how many and where the first is."""
    bad = ~torch.isfinite(x)
    if bool(bad.any()):
        first = tuple(int(i) for i in bad.nonzero()[0])
        raise ValueError(f"{name} must be finite, but {int(bad.sum())} entries are NaN/Inf "
                         f"(first at index {first})")


def check_last_dims(x: torch.Tensor, name: str, expected: Sequence[int], layout: str) -> None:
    """ValueError unless ``x.shape[-len(expected):] == expected``."""
    n = len(expected)
    if x.ndim < n or tuple(x.shape[x.ndim - n:]) != tuple(expected):
        raise ValueError(f"{name} must have shape {layout} = (..., "
                         f"{', '.join(map(str, expected))}), got {tuple(x.shape)}")


def check_int(value, name: str, *, minimum: int) -> int:
    """``value`` as an int >= ``minimum``, or a ValueError/TypeError naming it."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an int, got {type(value).__name__} {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return value


def real_number(value, name: str) -> float:
    """``value`` as a float if it is one real number, else a TypeError naming it.

    Python and numpy ints and floats, and one-element real tensors and 0-d arrays, are
    numbers; bools, strings (``"200"``), complex numbers and anything else are not: a
    string or a bool where a number belongs is a mistake, not a value to convert.
    """
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return float(value)
    if (isinstance(value, torch.Tensor) and value.numel() == 1 and value.dtype != torch.bool
            and not value.dtype.is_complex):
        return float(value)
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        return float(value)
    raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}")


def check_positive(value, name: str, *, allow_zero: bool = False) -> float:
    """``value`` as a finite float > 0 (or >= 0): a TypeError if it is not a real number
    (:func:`real_number`), a ValueError naming it if it is out of range."""
    v = real_number(value, name)
    ok = v >= 0 if allow_zero else v > 0
    if not ok or not math.isfinite(v):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return v


def check_phase(z: torch.Tensor, name: str = "phase") -> None:
    """ValueError unless every phase lies in [0, 1]."""
    check_finite(z, name)
    if bool(((z < 0) | (z > 1)).any()):
        raise ValueError(f"{name} must lie in [0, 1] (phases, not time indices), got "
                         f"values from {float(z.min()):g} to {float(z.max()):g}")


def check_psd(cov: torch.Tensor, name: str) -> None:
    """ValueError unless ``cov`` (..., n, n) is symmetric positive semi-definite."""
    check_finite(cov, name)
    scale = float(cov.abs().amax()) if cov.numel() else 0.0
    tol = 1e-6 * scale + 1e-12
    if float((cov - cov.transpose(-1, -2)).abs().amax()) > tol:
        raise ValueError(f"{name} must be symmetric, its largest asymmetry is "
                         f"{float((cov - cov.transpose(-1, -2)).abs().amax()):g}")
    lowest = float(torch.linalg.eigvalsh(cov.double()).amin())
    if lowest < -tol:
        raise ValueError(f"{name} must be positive semi-definite, its smallest eigenvalue is "
                         f"{lowest:g}")


def as_float(value, name: str, *, dtype: torch.dtype | None = None, device=None) -> torch.Tensor:
    """``value`` as a real floating tensor, keeping a floating tensor's dtype.

    A floating tensor is returned as it is (moved to ``device`` if one is given); integer
    tensors and array-likes become ``dtype`` (the default dtype when None); bool and
    complex tensors are a TypeError naming ``name``. No value is read, so it is free.
    """
    if isinstance(value, torch.Tensor) and value.is_floating_point():
        return value if device is None else value.to(device=device)
    return as_tensor(value, name, dtype=dtype or torch.get_default_dtype(), device=device)


def check_dtype(dtype, name: str = "dtype") -> torch.dtype | None:
    """``dtype`` if it is None or a floating ``torch.dtype``, else a TypeError naming it."""
    if dtype is not None and (not isinstance(dtype, torch.dtype) or not dtype.is_floating_point):
        raise TypeError(f"{name} must be a floating torch.dtype (e.g. torch.float64), got "
                        f"{dtype!r}")
    return dtype


def check_generator(generator, name: str = "generator") -> None:
    """TypeError unless ``generator`` is None or a ``torch.Generator``."""
    if generator is not None and not isinstance(generator, torch.Generator):
        raise TypeError(f"{name} must be a torch.Generator or None, got "
                        f"{type(generator).__name__}")


def check_ndim(x: torch.Tensor, name: str, minimum: int, layout: str) -> None:
    """ValueError unless ``x`` has at least ``minimum`` dims (shape ``layout``)."""
    if x.ndim < minimum:
        raise ValueError(f"{name} must have shape {layout} (at least {minimum} dim"
                         f"{'' if minimum == 1 else 's'}), got "
                         f"{tuple(x.shape)}")


def check_bool(value, name: str) -> bool:
    """``value`` if it is a bool, else a TypeError naming it."""
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be True or False, got {type(value).__name__} {value!r}")
    return value


def check_callable(value, name: str, signature: str) -> None:
    """TypeError unless ``value`` is callable (``signature`` says what it should map)."""
    if not callable(value):
        raise TypeError(f"{name} must be callable {signature}, got {type(value).__name__}")


def check_fraction(value, name: str, *, closed: bool = False) -> float:
    """``value`` as a float in [0, 1) (or [0, 1] with ``closed``), else an error naming it."""
    v = real_number(value, name)
    if not (0.0 <= v <= 1.0 if closed else 0.0 <= v < 1.0):
        raise ValueError(f"{name} must lie in [0, 1{']' if closed else ')'}, got {value!r}")
    return v


def check_phase_value(value, name: str = "phase") -> float:
    """A single phase (a number in [0, 1]) as a float, else an error naming it."""
    return check_fraction(value, name, closed=True)


def check_sequence_of_ints(value, name: str, *, minimum: int) -> tuple[int, ...]:
    """``value`` as a tuple of ints >= ``minimum`` (a shape), else an error naming it."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise TypeError(f"{name} must be a sequence of ints (a shape), got "
                        f"{type(value).__name__} {value!r}")
    return tuple(check_int(v, f"{name}[{i}]", minimum=minimum) for i, v in enumerate(value))


def one_line(err: BaseException) -> str:
    """``err`` for a message that wraps it: its type and its text on one line (whitespace
    collapsed, at most 300 characters)."""
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text[:300]}" if text else type(err).__name__


def check_trajectory(traj, name: str, *, min_steps: int) -> torch.Tensor:
    """``traj`` as a floating ``(..., T, D)`` tensor with T >= ``min_steps``; shapes only."""
    traj = as_float(traj, name)
    if traj.ndim < 2 or traj.shape[-2] < min_steps:
        steps = f" with T >= {min_steps}" if min_steps else ""
        raise ValueError(f"{name} must have shape (..., T, D){steps}, got "
                         f"{tuple(traj.shape)}")
    return traj


def available_devices() -> list[str]:
    """The devices this torch can allocate on: ``cpu``, each ``cuda:i``, ``mps``."""
    out = ["cpu"] + [f"cuda:{i}" for i in range(torch.cuda.device_count())]
    mps = getattr(torch.backends, "mps", None)
    if mps is not None and mps.is_available():
        out.append("mps")
    return out


def check_device(device, name: str = "device") -> torch.device | None:
    """``device`` as a ``torch.device`` this torch can allocate on (None stays None).

    A ValueError naming ``name`` and listing the available devices when ``device`` is not
    a device name (``"gpu"``, ``"tpu"``) or names one this machine or this build of torch
    does not have (``"cuda"`` on a CPU-only torch, ``"cuda:7"`` on a machine with one
    GPU, ``42``); a TypeError when it is neither a str, an int nor a ``torch.device``.
    """
    if device is None:
        return None
    if isinstance(device, bool) or not isinstance(device, (str, int, torch.device)):
        raise TypeError(f"{name} must be a torch.device or a str such as 'cpu' or 'cuda:0', "
                        f"got {type(device).__name__} {device!r}")
    available = ", ".join(available_devices())
    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError) as err:
        if isinstance(device, int):  # an accelerator index, on a machine without one
            raise ValueError(f"{name} = {device} (an accelerator index) is not available "
                             f"here; available: {available}") from err
        raise ValueError(f"{name} = {device!r} is not a device name (such as 'cpu', "
                         f"'cuda', 'cuda:0' or 'mps'); available: {available}") from err
    if dev.type in ("cpu", "meta"):
        return dev
    try:
        torch.empty(0, device=dev)  # a 0-byte probe: raises where the device is missing
    except (RuntimeError, AssertionError, ValueError) as err:
        raise ValueError(f"{name} = {device!r}: {dev} is not available here "
                         f"({first_line(err)}); available: {available}") from err
    return dev


def check_to_arguments(args: tuple, kwargs: dict, name: str) -> None:
    """Check the device an ``nn.Module.to(*args, **kwargs)`` call names (a str, int or
    ``torch.device`` as its first argument or ``device=``) with :func:`check_device`."""
    device = kwargs.get("device", args[0] if args else None)
    if isinstance(device, (str, int, torch.device)) and not isinstance(device, bool):
        check_device(device, f"{name}.to: device")


def first_line(err: BaseException, limit: int = 200) -> str:
    """The first line of an exception's message, at most ``limit`` characters: torch's
    messages run over many lines, and errors here are one line."""
    lines = str(err).strip().splitlines() or [type(err).__name__]
    line = lines[0].strip()
    return line if len(line) <= limit else line[:limit - 3] + "..."
