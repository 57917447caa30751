"""``torch.compile`` with an eager fallback, shared by RWPO and the kinematics kernels."""

from __future__ import annotations

import warnings
from collections.abc import Callable

import torch

__all__ = ["CompiledOrEager"]


class CompiledOrEager:
    """``torch.compile(fn)``, which falls back to ``fn`` for good when it fails.

    Compilation happens on the first call; any failure there or later (no C++ compiler,
    an unsupported platform or operator, ...) warns once, naming ``what``, and every call
    from then on runs ``fn`` eagerly.

    Parameters
    ----------
    fn : callable
        The eager function.
    what : str
        What ``fn`` computes, for the warning.
    dynamic, fullgraph, options
        Passed to ``torch.compile``.
    stacklevel : int
        Where the warning points, counted from the caller of the wrapper (as in
        ``warnings.warn``): 2 for the caller's caller, e.g. the user of a public method
        that calls the wrapper.
    """

    def __init__(self, fn: Callable, *, what: str, dynamic: bool = False,
                 fullgraph: bool = False, options: dict | None = None, stacklevel: int = 1):
        self.fn = fn
        self.what = what
        self.stacklevel = stacklevel
        self.compiled = torch.compile(fn, dynamic=dynamic, fullgraph=fullgraph,
                                      options=options)

    @property
    def failed(self) -> bool:
        """Whether compilation failed, so that calls run eagerly."""
        return self.compiled is None

    def __call__(self, *args):
        if self.compiled is not None:
            try:
                return self.compiled(*args)
            except Exception as err:  # noqa: BLE001 - any compiler failure means eager
                warnings.warn(f"torch.compile of {self.what} failed, running it eagerly from "
                              f"now on: {type(err).__name__}: {err}", RuntimeWarning,
                              stacklevel=self.stacklevel + 1)
                self.compiled = None
        return self.fn(*args)
