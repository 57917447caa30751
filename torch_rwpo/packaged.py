"""AOTInductor packages: a function of tensors compiled once per machine, loaded without dynamo.

:class:`PackagedOrEager` exports a function of tensors with ``torch.export`` at its first
call, compiles the graph ahead of time with AOTInductor
(``torch._inductor.aoti_compile_and_package``) into a ``.pt2`` package in
:func:`package_dir`, and runs the package from then on. A later process with the same key
loads the package with AOTInductor's C++ loader (``torch._C._aoti.AOTIModelPackageLoader``)
in milliseconds and calls it without importing dynamo or inductor and without tracing
anything: it starts at the compiled speed (``torch.compile``'s caches still leave it
seconds of imports and tracing, :mod:`torch_rwpo.compiling`).

What the graph holds besides its inputs (the attributes and closures of the function)
is baked into the package as constants, so the key of a package must name all of it: it
is the SHA-256 of the caller's ``structure`` (a dict of plain values describing those
constants, e.g. an RWPO fingerprint), the shapes, strides, dtypes and devices of the
inputs, the torch version, ATen's CPU capability and the source of torch_rwpo itself (a
package never outlives the code it was traced from). Packages are written atomically
(another process sees a whole package or none), one file per key; nothing removes old
ones (docs/performance.md, "The compile cache", says how to clear them).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
import time
import warnings
from collections.abc import Callable
from functools import cache
from pathlib import Path

import torch
from torch.utils import _pytree as pytree

from torch_rwpo.compiling import build_key, cache_dir, use_inductor_cache_dir

__all__ = ["PackagedOrEager", "package_dir", "source_digest"]


def package_dir() -> str:
    """Where the packages lie: ``aoti/<torch version>-<capability>`` in
    :func:`~torch_rwpo.compiling.cache_dir` (``<capability>`` as in
    :func:`~torch_rwpo.compiling.inductor_cache_dir`). Read without creating it."""
    return os.path.join(cache_dir(), "aoti", build_key())


@cache
def source_digest() -> str:
    """SHA-256 of torch_rwpo's Python source (every ``.py`` file of the package, by path
    and content): a package traced from other code gets another key."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


#: The packages loaded in this process, by path: (loader, output spec). A package is loaded
#: once per process, whichever wrapper asks for it.
_LOADED: dict[str, tuple] = {}


def _signature(args) -> tuple:
    """What the compiled graph assumes of its inputs: shape, stride, dtype, device."""
    return tuple((tuple(a.shape), a.stride(), str(a.dtype), str(a.device)) for a in args)


class PackagedOrEager:
    """``fn`` run from an AOTInductor package, compiled at the first call of the first
    process on a machine and loaded by every later one; eager where that fails.

    The first call looks for the package of its key (see the module's docstring) in
    :func:`package_dir`: found, it is loaded; else ``fn`` is exported, compiled (tens of
    seconds) and written there. Either says so on stderr (when ``report``): ``torch_rwpo:
    compiling <what> (AOTInductor package, ...) ... <s> s (package written to <path>)``,
    or ``torch_rwpo: loaded <what> from <path> (<s> s)``. Any failure there or later (no
    C++ compiler, an operator that does not export, inputs whose shapes differ from the
    package's) warns once, naming ``what``, and every call from then on runs ``fn``
    eagerly. Called while another function is being compiled or exported, it is ``fn``.

    Parameters
    ----------
    fn : callable
        The eager function: tensors in (positional), a tuple of tensors out. Its shapes
        are static: inputs of other shapes, strides or dtypes get a package of their own.
    what : str
        What ``fn`` computes, for the messages and the warning.
    structure : callable
        ``() -> dict`` of plain (JSON) values that names everything ``fn`` reads besides
        its inputs, called once, at the first call: part of the key.
    stacklevel : int
        Where the warning points, counted from the caller of the wrapper (as in
        ``warnings.warn``).
    report : bool
        Whether the first call says on stderr what it compiled or loaded.

    Attributes
    ----------
    compiled, loaded : int
        Packages this wrapper compiled and wrote, or loaded from the cache (a package
        loaded before in the process, by any wrapper, counts in neither).
    """

    def __init__(self, fn: Callable, *, what: str, structure: Callable[[], dict],
                 stacklevel: int = 1, report: bool = True):
        self.fn = fn
        self.what = what
        self.structure = structure
        self.stacklevel = stacklevel
        self.report = report
        self.compiled = 0
        self.loaded = 0
        self._failed = False
        self._structure: dict | None = None
        self._runners: dict[tuple, tuple] = {}  # input signature -> (loader, output spec)

    @property
    def failed(self) -> bool:
        """Whether packaging failed, so that calls run eagerly."""
        return self._failed

    def path(self, *args: torch.Tensor) -> str:
        """The package file of a call on ``args`` (it may not exist yet)."""
        if self._structure is None:
            self._structure = self.structure()
        key = json.dumps({"what": self.what, "structure": self._structure,
                          "inputs": _signature(args), "torch": torch.__version__,
                          "capability": torch.backends.cpu.get_cpu_capability(),
                          "source": source_digest()}, sort_keys=True, default=str)
        digest = hashlib.sha256(key.encode()).hexdigest()[:32]
        slug = re.sub(r"[^a-z0-9]+", "-", self.what.lower()).strip("-")
        return os.path.join(package_dir(), f"{slug}-{digest}.pt2")

    def __call__(self, *args: torch.Tensor):
        if self._failed or torch.compiler.is_compiling():
            return self.fn(*args)
        try:
            signature = _signature(args)
            runner = self._runners.get(signature)
            if runner is None:
                runner = self._runners[signature] = self._prepare(self.path(*args), args)
            loader, out_spec = runner
            return pytree.tree_unflatten(loader.run(list(args)), out_spec)
        except Exception as err:  # noqa: BLE001 - any failure to package or run means eager
            warnings.warn(f"the AOTInductor package of {self.what} failed, running it eagerly "
                          f"from now on: {type(err).__name__}: {err}", RuntimeWarning,
                          stacklevel=self.stacklevel + 1)
            self._failed = True
            self._runners.clear()
        return self.fn(*args)

    def _prepare(self, path: str, args) -> tuple:
        """Load the package at ``path``, compiling and writing it first where it is not
        there; the loader and the output's pytree spec."""
        if path in _LOADED:
            return _LOADED[path]
        tic = time.perf_counter()
        if os.path.exists(path):
            loader = self._load(path)
            self.loaded += 1
            if self.report:
                sys.stderr.write(f"torch_rwpo: loaded {self.what} from {path} "
                                 f"({time.perf_counter() - tic:.2f} s)\n")
        else:
            if self.report:
                sys.stderr.write(f"torch_rwpo: compiling {self.what} (AOTInductor package, "
                                 f"once per machine) ... ")
                sys.stderr.flush()
            try:
                self._compile(path, args)
            except Exception:
                if self.report:
                    sys.stderr.write("failed\n")
                raise
            loader = self._load(path)
            self.compiled += 1
            if self.report:
                sys.stderr.write(f"{time.perf_counter() - tic:.1f} s (package written to "
                                 f"{path})\n")
        _LOADED[path] = loader, pytree.treespec_loads(loader.get_call_spec()[1])
        return _LOADED[path]

    @staticmethod
    def _load(path: str):
        return torch._C._aoti.AOTIModelPackageLoader(path, "model", False, 1, -1)

    def _compile(self, path: str, args) -> None:
        """Export ``fn`` on copies of ``args`` and write its package to ``path``."""
        fn = self.fn

        class Graph(torch.nn.Module):
            def forward(self, *inputs):
                return tuple(fn(*inputs))

        use_inductor_cache_dir()  # inductor's own cache, per capability, as for torch.compile
        from torch._inductor import aoti_compile_and_package

        with torch.inference_mode(False), torch.no_grad():
            # ordinary tensors (a run's are inference tensors) of the same strides
            example = tuple(torch.empty_strided(a.shape, a.stride(), dtype=a.dtype,
                                                device=a.device).copy_(a) for a in args)
            exported = torch.export.export(Graph(), example, strict=False)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        part = f"{path[:-len('.pt2')]}.{os.getpid()}.part.pt2"
        try:
            aoti_compile_and_package(exported, package_path=part)
            os.replace(part, path)  # atomic: other processes see all of it or nothing
        finally:
            if os.path.exists(part):
                os.remove(part)
