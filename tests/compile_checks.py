"""Compile tests that see a failed compile.

:class:`torch_rwpo.compiling.CompiledOrEager` falls back to eager code with a
``RuntimeWarning`` when ``torch.compile`` fails, so a test comparing a compiled run with an
eager one passes whether or not anything was compiled. :func:`compiled` makes it fail
instead: it needs inductor's C++ compiler (a skip naming it outside CI, a failure in CI:
tests/optional_deps.py), turns the fallback warning into an error and asserts that dynamo
produced at least one graph inside the block.
"""

import contextlib
import warnings

import pytest
import torch
from torch._dynamo.utils import counters


def require_compiler():
    """The C++ compiler inductor uses (``$CXX``, else ``g++``), or skip saying it is
    missing; in CI (``CI=true``) the skip is a failure (tests/optional_deps.py)."""
    from torch._inductor.cpp_builder import get_cpp_compiler

    try:
        return get_cpp_compiler()
    except Exception as err:  # noqa: BLE001 - InvalidCxxCompiler, or whatever the search raises
        pytest.skip(f"torch.compile needs a C++ compiler for inductor, none found "
                    f"({type(err).__name__}: {err}): install g++ or set CXX")


@contextlib.contextmanager
def compiled(graphs=1):
    """A block in which the compiled path must run: no C++ compiler skips (fails in CI),
    a fallback to eager (``torch.compile of ... failed``) raises, and dynamo must compile
    at least ``graphs`` graphs in the block (its caches are reset first, so that a graph
    compiled by an earlier test is compiled again, from inductor's cache, and counted)."""
    require_compiler()
    assert not torch._dynamo.config.suppress_errors  # a compile error reaches the fallback
    torch._dynamo.reset()
    before = counters["stats"]["unique_graphs"]
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=r"torch\.compile of .* failed",
                                category=RuntimeWarning)
        yield
    made = counters["stats"]["unique_graphs"] - before
    assert made >= graphs, f"torch.compile made {made} graphs in the block, expected >= {graphs}"
