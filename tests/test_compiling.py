"""CompiledOrEager: the compiled call, its fallback to eager, its messages; and
tests/compile_checks.py, which makes the compile tests fail where compiling fails."""

import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import torch
from compile_checks import compiled, require_compiler

from torch_rwpo.compiling import CompiledOrEager, cache_dir, inductor_cache_dir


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
    torch._dynamo.reset()
    wrapped = CompiledOrEager(lambda x: torch.cos(x) + 1, what="a cosine")
    x = torch.linspace(-1, 1, 17)
    wrapped(x)
    err = capsys.readouterr().err
    assert err.startswith("torch_rwpo: compiling a cosine (torch.compile, first call) ... ")
    # compiled into the cache, or loaded from it if an earlier process compiled it
    # (test_only_the_first_process_compiles_... checks which, with inductor's counters)
    assert re.fullmatch(r"[0-9.]+ s \((kernels cached in|loaded from the cache in) "
                        + re.escape(inductor_cache_dir()) + r"\)\n",
                        err.split(" ... ", 1)[1]), err
    assert err.count("\n") == 1
    wrapped(x)
    wrapped(2 * x)
    assert capsys.readouterr().err == ""  # once per function
    quiet = CompiledOrEager(lambda x: x - 1, what="quiet", report=False)
    quiet(x)
    assert capsys.readouterr().err == ""


def test_the_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    from torch._inductor.runtime.cache_dir_utils import default_cache_dir

    key = f"{torch.__version__}-{torch.backends.cpu.get_cpu_capability()}"
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path / "mine"))
    assert inductor_cache_dir() == str(tmp_path / "mine")  # the user's choice, as it is
    monkeypatch.setenv("TORCH_RWPO_CACHE_DIR", str(tmp_path / "rwpo"))
    assert cache_dir() == str(tmp_path / "rwpo")
    assert inductor_cache_dir() == str(tmp_path / "mine")
    for unset in (None, default_cache_dir()):  # torch's default is not a choice
        if unset is None:
            monkeypatch.delenv("TORCHINDUCTOR_CACHE_DIR")
        else:
            monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", unset)
        assert inductor_cache_dir() == str(tmp_path / "rwpo" / "inductor" / key)
    monkeypatch.delenv("TORCH_RWPO_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == str(tmp_path / "xdg" / "torch_rwpo")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == str(tmp_path / "home" / ".cache" / "torch_rwpo")
    assert not (tmp_path / "home").exists()  # read without creating it


# a process that compiles one function and prints inductor's and AOTAutograd's cache
# counters: a hit is an artifact loaded from the disk cache, a miss one compiled
_PROCESS = """
import json, torch
from torch._dynamo.utils import counters
from torch_rwpo.compiling import CompiledOrEager, cache_dir, inductor_cache_dir
f = CompiledOrEager(lambda x: torch.sin(x) * 3 - x, what="a sine", report=False)
x = torch.linspace(-1, 1, 37)
torch.testing.assert_close(f(x), torch.sin(x) * 3 - x)
assert not f.failed
print(json.dumps({"dir": inductor_cache_dir(), "fx": dict(counters["inductor"]),
                  "aot": dict(counters["aot_autograd"])}))
"""


def test_only_the_first_process_compiles_and_each_capability_has_a_folder(tmp_path):
    require_compiler()
    env = {k: v for k, v in os.environ.items()
           if k not in ("TORCHINDUCTOR_CACHE_DIR", "ATEN_CPU_CAPABILITY")}
    env.update(TORCH_RWPO_CACHE_DIR=str(tmp_path / "cache"), OMP_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join(filter(None, [str(Path(__file__).parents[1]),
                                                       env.get("PYTHONPATH")])))

    def process(**extra):
        done = subprocess.run([sys.executable, "-c", _PROCESS], env=dict(env, **extra),
                              cwd=tmp_path, capture_output=True, text=True, check=True)
        return json.loads(done.stdout.splitlines()[-1])

    first, second = process(), process()
    assert first["fx"].get("fxgraph_cache_miss", 0) >= 1
    assert first["aot"].get("autograd_cache_saved", 0) >= 1
    assert second["dir"] == first["dir"]
    assert second["fx"].get("fxgraph_cache_miss", 0) == 0  # nothing compiled again
    assert second["fx"].get("fxgraph_cache_hit", 0) >= 1
    assert second["aot"].get("autograd_cache_hit", 0) >= 1
    # the portable path gets a folder of its own: the first process' AVX2 kernels, found
    # under inductor's keys, fail to build there
    done = subprocess.run([sys.executable, "-c", "from torch_rwpo.compiling import "
                           "inductor_cache_dir; print(inductor_cache_dir())"],
                          env=dict(env, ATEN_CPU_CAPABILITY="default"), cwd=tmp_path,
                          capture_output=True, text=True, check=True)
    portable = done.stdout.strip()
    assert portable.endswith("-DEFAULT") and portable != first["dir"]
    assert os.path.dirname(portable) == os.path.dirname(first["dir"])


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
