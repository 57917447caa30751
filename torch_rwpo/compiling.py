"""``torch.compile`` with an eager fallback, shared by RWPO and the kinematics kernels.

The first call of a compiled function compiles it, which takes seconds; that call says so
on stderr, once per function: what is being compiled, how long it took, and whether the
kernels came from the cache or were compiled into it (:func:`inductor_cache_dir`).

Only the first process on a machine compiles: a later one finds inductor's FX graphs
and AOTAutograd's artifacts in the cache and loads them (it still imports dynamo and
traces the function, which takes seconds; :mod:`torch_rwpo.packaged` skips both).
Unless ``TORCHINDUCTOR_CACHE_DIR`` is set, that cache is a folder of the user's cache
(:func:`cache_dir`) per torch version and ATen CPU capability: inductor's own cache keys
do not hold ``ATEN_CPU_CAPABILITY``, and kernels it generated for AVX2 fail to build on
the portable path (``ATEN_CPU_CAPABILITY=default``). docs/performance.md says how to move
or clear it.
"""

from __future__ import annotations

import os
import re
import sys
import time
import warnings
from collections.abc import Callable

import torch

__all__ = ["CACHE_ENV", "CompiledOrEager", "build_key", "cache_dir", "inductor_cache_dir",
           "use_inductor_cache_dir"]

#: The environment variable that moves :func:`cache_dir`.
CACHE_ENV = "TORCH_RWPO_CACHE_DIR"


def cache_dir() -> str:
    """torch_rwpo's cache folder: ``$TORCH_RWPO_CACHE_DIR``, else ``torch_rwpo`` in
    ``$XDG_CACHE_HOME`` (``~/.cache`` where that is not set). Read without creating it."""
    path = os.environ.get(CACHE_ENV)
    if not path:
        base = (os.environ.get("XDG_CACHE_HOME")
                or os.path.join(os.path.expanduser("~"), ".cache"))
        path = os.path.join(base, "torch_rwpo")
    return os.path.abspath(path)


def inductor_cache_dir() -> str:
    """Where inductor caches the compiled kernels: ``$TORCHINDUCTOR_CACHE_DIR`` where it
    is set to a folder other than torch's default (``torchinductor_<user>`` in the
    temporary folder, which importing ``torch._dynamo`` puts there), else
    ``inductor/<torch version>-<capability>`` in :func:`cache_dir`, ``<capability>``
    being ATen's CPU capability (``torch.backends.cpu.get_cpu_capability()``: ``AVX2``,
    ``AVX512``, or ``DEFAULT`` under ``ATEN_CPU_CAPABILITY=default``). Read without
    creating the folder.
    """
    from torch._inductor.runtime.cache_dir_utils import default_cache_dir

    path = os.environ.get("TORCHINDUCTOR_CACHE_DIR")
    if path and os.path.abspath(path) != os.path.abspath(default_cache_dir()):
        return os.path.abspath(path)
    return os.path.join(cache_dir(), "inductor", build_key())


def build_key() -> str:
    """``<torch version>-<capability>``, a folder name (``2.13.0+cpu-AVX2``): what compiled
    code is valid for. ``<capability>`` is ATen's CPU capability
    (``torch.backends.cpu.get_cpu_capability()``)."""
    key = f"{torch.__version__}-{torch.backends.cpu.get_cpu_capability()}"
    return re.sub(r'[\\/:*?"<>|]', "_", key)


def use_inductor_cache_dir() -> str:
    """Point inductor at :func:`inductor_cache_dir` (it reads ``TORCHINDUCTOR_CACHE_DIR``
    whenever it opens its cache) and return it."""
    path = inductor_cache_dir()
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = path
    return path


def _cache_counts() -> tuple[int, int]:
    """Inductor's FX graph cache hits and misses in this process so far."""
    from torch._dynamo.utils import counters

    return (counters["inductor"]["fxgraph_cache_hit"],
            counters["inductor"]["fxgraph_cache_miss"])


class CompiledOrEager:
    """``torch.compile(fn)``, which falls back to ``fn`` for good when it fails.

    Inductor is pointed at :func:`inductor_cache_dir`. Compilation happens on the first
    call, which writes ``torch_rwpo: compiling <what> ...``, the seconds it took and
    whether the kernels were compiled into that cache or loaded from it to stderr (when
    ``report``). Any failure there or later (no C++ compiler, an unsupported platform or
    operator, ...) warns once, naming ``what``, and every call from then on runs ``fn``
    eagerly.

    Parameters
    ----------
    fn : callable
        The eager function.
    what : str
        What ``fn`` computes, for the message and the warning.
    dynamic, fullgraph, options
        Passed to ``torch.compile``.
    stacklevel : int
        Where the warning points, counted from the caller of the wrapper (as in
        ``warnings.warn``): 2 for the caller's caller, e.g. the user of a public method
        that calls the wrapper.
    report : bool
        Whether the first call says on stderr what it compiles and how long it took.
    """

    def __init__(self, fn: Callable, *, what: str, dynamic: bool = False,
                 fullgraph: bool = False, options: dict | None = None, stacklevel: int = 1,
                 report: bool = True):
        self.fn = fn
        self.what = what
        self.stacklevel = stacklevel
        self.report = report
        self.calls = 0
        # before torch.compile imports dynamo, which would set torch's default folder
        use_inductor_cache_dir()
        self.compiled = torch.compile(fn, dynamic=dynamic, fullgraph=fullgraph,
                                      options=options)

    @property
    def failed(self) -> bool:
        """Whether compilation failed, so that calls run eagerly."""
        return self.compiled is None

    def __call__(self, *args):
        if torch.compiler.is_compiling():
            # called from inside another compiled function (the kinematics kernel in a
            # compiled RWPO iteration): that one is being traced, say nothing, time nothing
            return self.fn(*args)
        if self.compiled is not None:
            first = self.calls == 0
            self.calls += 1
            if first and self.report:
                sys.stderr.write(f"torch_rwpo: compiling {self.what} (torch.compile, first "
                                 f"call) ... ")
                sys.stderr.flush()
            cache = use_inductor_cache_dir() if first else ""
            counts = _cache_counts() if first else (0, 0)
            tic = time.perf_counter()
            try:
                out = self.compiled(*args)
            except Exception as err:  # noqa: BLE001 - any compiler failure means eager
                if first and self.report:
                    sys.stderr.write("failed\n")
                warnings.warn(f"torch.compile of {self.what} failed, running it eagerly from "
                              f"now on: {type(err).__name__}: {err}", RuntimeWarning,
                              stacklevel=self.stacklevel + 1)
                self.compiled = None
            else:
                if first and self.report:
                    hits, misses = (now - before for now, before
                                    in zip(_cache_counts(), counts, strict=True))
                    where = (f"kernels cached in {cache}" if misses
                             else f"loaded from the cache in {cache}" if hits
                             else "compiled before in this process")
                    sys.stderr.write(f"{time.perf_counter() - tic:.1f} s ({where})\n")
                return out
        return self.fn(*args)
