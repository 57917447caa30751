import os
import warnings

import pytest
import torch

from torch_rwpo.compiling import CompiledOrEager, inductor_cache_dir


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


def test_the_first_call_says_what_it_compiles_and_how_long_it_took(capsys):
    wrapped = CompiledOrEager(lambda x: torch.cos(x) + 1, what="a cosine")
    x = torch.linspace(-1, 1, 17)
    wrapped(x)
    err = capsys.readouterr().err
    assert err.startswith("torch_rwpo: compiling a cosine (torch.compile, first call) ... ")
    assert err.endswith(f" s (kernels cached in {inductor_cache_dir()})\n")
    assert err.count("\n") == 1
    wrapped(x)
    wrapped(2 * x)
    assert capsys.readouterr().err == ""  # once per function
    quiet = CompiledOrEager(lambda x: x - 1, what="quiet", report=False)
    quiet(x)
    assert capsys.readouterr().err == ""


def test_inductor_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path / "cache"))
    assert inductor_cache_dir() == str(tmp_path / "cache")
    monkeypatch.delenv("TORCHINDUCTOR_CACHE_DIR")
    from torch._inductor.runtime.cache_dir_utils import default_cache_dir

    assert inductor_cache_dir() == os.path.abspath(default_cache_dir())  # torch's own rule


def test_inside_another_compiled_function_it_is_traced_silently(capsys):
    inner = CompiledOrEager(lambda x: torch.sin(x) * 3, what="the inner kernel")
    outer = torch.compile(lambda x: inner(x) + 1, fullgraph=True)  # a graph break raises
    x = torch.linspace(-1, 1, 9)
    torch.testing.assert_close(outer(x), torch.sin(x) * 3 + 1)
    assert "the inner kernel" not in capsys.readouterr().err
    assert inner.calls == 0  # its own compiled function never ran
