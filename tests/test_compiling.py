import warnings

import pytest
import torch

from torch_rwpo.compiling import CompiledOrEager


def test_compiled_call_equals_eager():
    def fn(x):
        return torch.sin(x) * 2 + 1

    wrapped = CompiledOrEager(fn, what="a test function")
    x = torch.linspace(-1, 1, 33)
    torch.testing.assert_close(wrapped(x), fn(x))
    assert not wrapped.failed


def test_failure_warns_once_then_runs_eagerly(monkeypatch):
    calls = []

    def broken(*args):
        calls.append(args)
        raise RuntimeError("no compiler here")

    monkeypatch.setattr(torch, "compile", lambda fn, **kwargs: broken)
    wrapped = CompiledOrEager(lambda x: x + 1, what="the adder")
    with pytest.warns(RuntimeWarning, match="torch.compile of the adder failed.*no compiler here"):
        assert wrapped(1) == 2
    assert wrapped.failed
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert wrapped(2) == 3  # eager, without trying the compiled function again
    assert len(calls) == 1
