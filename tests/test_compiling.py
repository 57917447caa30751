"""CompiledOrEager: the compiled call, its fallback to eager, its messages; and
tests/compile_checks.py, which makes the compile tests fail where compiling fails."""

import os
import warnings

import pytest
import torch
from compile_checks import compiled, require_compiler

from torch_rwpo.compiling import CompiledOrEager, inductor_cache_dir


def test_compiled_call_equals_eager():
    def fn(x):
        return torch.sin(x) * 2 + 1

    wrapped = CompiledOrEager(fn, what="a test function")
    x = torch.linspace(-1, 1, 33)
    with compiled():
        torch.testing.assert_close(wrapped(x), fn(x))
    assert not wrapped.failed and wrapped.calls == 1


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
    require_compiler()  # without one the first call says "failed"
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
    with compiled():
        torch.testing.assert_close(outer(x), torch.sin(x) * 3 + 1)
    assert "the inner kernel" not in capsys.readouterr().err
    assert inner.calls == 0  # its own compiled function never ran


def test_compiled_blocks_fail_where_compiling_falls_back(monkeypatch):
    # the check of the compile tests: a fallback to eager is an error inside compiled(),
    # and a block that compiles nothing fails its count
    monkeypatch.setattr(torch, "compile", lambda fn, **kwargs: _broken)
    wrapped = CompiledOrEager(lambda x: x + 1, what="the adder", report=False)
    with pytest.raises(RuntimeWarning, match="torch.compile of the adder failed"):
        with compiled():
            wrapped(1)
    with pytest.raises(AssertionError, match="made 0 graphs in the block, expected >= 1"):
        with compiled():
            pass


def test_without_a_cpp_compiler_the_compile_tests_skip_naming_it(monkeypatch):
    from torch._inductor import cpp_builder
    from torch._inductor.exc import InvalidCxxCompiler

    def missing():
        raise InvalidCxxCompiler

    monkeypatch.setattr(cpp_builder, "get_cpp_compiler", missing)
    with pytest.raises(pytest.skip.Exception, match="needs a C.. compiler for inductor"):
        require_compiler()


def _broken(*args):
    raise RuntimeError("no compiler here")
