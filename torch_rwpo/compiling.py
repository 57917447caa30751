"""``torch.compile`` with an eager fallback, shared by RWPO and the kinematics kernels.

The first call of a compiled function compiles it, which takes seconds; that call says so
on stderr, once per function: what is being compiled, how long it took, and where
inductor keeps the compiled kernels (:func:`inductor_cache_dir`; docs/performance.md
says how to move or clear that cache).
"""

from __future__ import annotations

import getpass
import os
import re
import sys
import tempfile
import time
import warnings
from collections.abc import Callable

import torch

__all__ = ["CompiledOrEager", "inductor_cache_dir"]


def inductor_cache_dir() -> str:
    """Where inductor caches compiled kernels: ``$TORCHINDUCTOR_CACHE_DIR``, or
    ``torchinductor_<user>`` in the temporary folder (``/tmp`` on Linux).

    The same rule as torch's own (``torch._inductor.runtime.cache_dir_utils``), read
    without creating the folder.
    """
    path = os.environ.get("TORCHINDUCTOR_CACHE_DIR")
    if path is None:
        try:
            user = getpass.getuser()
        except (KeyError, ModuleNotFoundError, OSError):
            user = f"uid_{os.getuid()}" if hasattr(os, "getuid") else "unknown_user"
        path = os.path.join(tempfile.gettempdir(),
                            "torchinductor_" + re.sub(r'[\\/:*?"<>|]', "_", user))
    return os.path.abspath(path)


class CompiledOrEager:
    """``torch.compile(fn)``, which falls back to ``fn`` for good when it fails.

    Compilation happens on the first call, which writes ``torch_rwpo: compiling <what>
    ...`` and then the seconds it took to stderr (when ``report``). Any failure there or
    later (no C++ compiler, an unsupported platform or operator, ...) warns once, naming
    ``what``, and every call from then on runs ``fn`` eagerly.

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
                    sys.stderr.write(f"{time.perf_counter() - tic:.1f} s (kernels cached in "
                                     f"{inductor_cache_dir()})\n")
                return out
        return self.fn(*args)
