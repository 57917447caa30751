"""Checks of the content of loaded files (results, checkpoints): each names the entry.

A file that loads is not yet a file that is right: ``torch.load`` returns whatever was
pickled. The loaders read every entry through these functions, which raise a
:class:`SchemaError` naming the entry and what was expected (``entry 'iterations' must be
an int >= 0, got -5``); the loader puts the file's name in front.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

__all__ = ["SchemaError", "entry", "expect_bool", "expect_dict", "expect_float", "expect_int",
           "expect_list", "expect_str", "expect_tensor"]


class SchemaError(ValueError):
    """Loaded content that does not have the documented form."""


def _what(value) -> str:
    if isinstance(value, torch.Tensor):
        return f"a {value.dtype} tensor of shape {tuple(value.shape)}"
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


def entry(data: dict, key: str, where: str = ""):
    """``data[key]``, or a SchemaError saying the entry is missing."""
    if key not in data:
        raise SchemaError(f"it has no entry {where + key!r}")
    return data[key]


def expect_dict(value, key: str, keys: Sequence[str] | None = None) -> dict:
    """``value`` if it is a dict (with exactly ``keys``, when given)."""
    if not isinstance(value, dict):
        raise SchemaError(f"entry {key!r} must be a dict, got {_what(value)}")
    if keys is not None and set(value) != set(keys):
        missing, extra = sorted(set(keys) - set(value)), sorted(set(value) - set(keys))
        raise SchemaError(f"entry {key!r} must have the keys {sorted(keys)}"
                          + (f"; missing {missing}" if missing else "")
                          + (f"; unexpected {extra}" if extra else ""))
    return value


def expect_int(value, key: str, *, minimum: int | None = None) -> int:
    """``value`` if it is an int (not a bool) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int) or (
            minimum is not None and value < minimum):
        bound = "" if minimum is None else f" >= {minimum}"
        raise SchemaError(f"entry {key!r} must be an int{bound}, got {_what(value)}")
    return value


def expect_float(value, key: str, *, minimum: float | None = None,
                 maximum: float | None = None, optional: bool = False) -> float | None:
    """``value`` as a float if it is a finite real number in [minimum, maximum] (None too,
    when ``optional``)."""
    if value is None and optional:
        return None
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value) and (minimum is None or value >= minimum)
          and (maximum is None or value <= maximum))
    if not ok:
        bounds = "".join([f" >= {minimum:g}" if minimum is not None else "",
                          f" <= {maximum:g}" if maximum is not None else ""])
        none = " or None" if optional else ""
        raise SchemaError(f"entry {key!r} must be a finite number{bounds}{none}, got "
                          f"{_what(value)}")
    return float(value)


def expect_bool(value, key: str) -> bool:
    if not isinstance(value, bool):
        raise SchemaError(f"entry {key!r} must be True or False, got {_what(value)}")
    return value


def expect_str(value, key: str) -> str:
    if not isinstance(value, str):
        raise SchemaError(f"entry {key!r} must be a str, got {_what(value)}")
    return value


def expect_list(value, key: str, *, length: int | None = None) -> list:
    """``value`` as a list if it is a list or tuple (of ``length`` items, when given)."""
    if not isinstance(value, (list, tuple)) or (length is not None and len(value) != length):
        size = "" if length is None else f" of {length} items"
        raise SchemaError(f"entry {key!r} must be a list{size}, got {_what(value)}")
    return list(value)


def expect_tensor(value, key: str, *, shape: Sequence[int | None] | None = None,
                  layout: str = "", dtype: torch.dtype | str = "floating",
                  finite: bool = False) -> torch.Tensor:
    """``value`` if it is a tensor of ``dtype`` (``"floating"``: any real floating dtype)
    and ``shape`` (None entries match any size; ``layout`` names the dims), with finite
    values when ``finite``."""
    ok = isinstance(value, torch.Tensor) and (
        value.is_floating_point() if dtype == "floating" else value.dtype == dtype)
    if ok and shape is not None:
        ok = value.ndim == len(shape) and all(
            s is None or s == n for s, n in zip(shape, value.shape, strict=True))
    if not ok:
        kind = "a floating" if dtype == "floating" else f"a {dtype}"
        dims = ""
        if shape is not None:
            sizes = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            dims = f" of shape {layout} = {sizes}" if layout else f" of shape {sizes}"
        raise SchemaError(f"entry {key!r} must be {kind} tensor{dims}, got {_what(value)}")
    if finite and not bool(torch.isfinite(value).all()):
        raise SchemaError(f"entry {key!r} holds NaN/Inf")
    return value
