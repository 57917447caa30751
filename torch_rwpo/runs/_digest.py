"""SHA-256 digests of tensors and of nested plain content.

One encoding serves the checksums of result and checkpoint files
(:mod:`torch_rwpo.runs.results`, :mod:`torch_rwpo.runs.checkpoint`) and the fingerprints of
runs (:mod:`torch_rwpo.runs.fingerprint`): every value is fed to the hash with a tag for
its type, so that ``1``, ``1.0``, ``True`` and ``"1"`` differ, dicts in the order of their
sorted keys, floats exactly (``float.hex``), and tensors as their dtype, shape and raw
bytes.
"""

from __future__ import annotations

import hashlib

import torch

__all__ = ["content_digest"]


def content_digest(obj) -> str:
    """Hex SHA-256 of ``obj``: None, bool, int, float, str, bytes, tensors, and lists,
    tuples and dicts (with string keys) of them; a TypeError names anything else."""
    h = hashlib.sha256()
    _feed(h, obj, "content")
    return h.hexdigest()


def _feed(h, obj, where: str) -> None:
    if obj is None:
        h.update(b"N")
    elif isinstance(obj, bool):
        h.update(b"B1" if obj else b"B0")
    elif isinstance(obj, int):
        h.update(b"I%d;" % obj)
    elif isinstance(obj, float):
        h.update(b"F" + obj.hex().encode() + b";")
    elif isinstance(obj, str):
        _feed_bytes(h, b"S", obj.encode("utf-8", "surrogatepass"))
    elif isinstance(obj, bytes):
        _feed_bytes(h, b"Y", obj)
    elif isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous().reshape(-1)
        h.update(b"T" + str(obj.dtype).encode() + repr(tuple(obj.shape)).encode())
        _feed_bytes(h, b"", t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    elif isinstance(obj, (list, tuple)):
        h.update(b"L%d;" % len(obj))
        for i, item in enumerate(obj):
            _feed(h, item, f"{where}[{i}]")
    elif isinstance(obj, dict):
        h.update(b"D%d;" % len(obj))
        for key in sorted(obj, key=lambda k: (type(k).__name__, str(k))):
            if not isinstance(key, str):
                raise TypeError(f"{where} keys must be strings, got {key!r}")
            _feed(h, key, where)
            _feed(h, obj[key], f"{where}[{key!r}]")
    else:
        raise TypeError(f"{where} holds a {type(obj).__name__}, which has no digest (plain "
                        f"values, tensors, lists and dicts only)")


def _feed_bytes(h, tag: bytes, data: bytes) -> None:
    h.update(tag + b"%d;" % len(data))
    h.update(data)
