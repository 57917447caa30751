"""PackagedOrEager and RWPO(compile="package"): a second process loads the AOTInductor
packages of the iteration and of the relevances' distances instead of compiling them,
without importing dynamo; a changed task, shape or dtype gets a package of its own."""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import torch
from compile_checks import require_compiler

from torch_rwpo.compiling import inductor_cache_dir
from torch_rwpo.packaged import PackagedOrEager, package_dir

# One task of the iteration's kinds: two via points without a phase (the route's ordered
# assignment in the graph), one with a phase, length and jerk penalties; float64.
_TASK = """
import torch
from torch_rwpo import RWPO, PCCRelevance, ProMP, ViaPoint
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.objectives import Penalties

WAYPOINTS = [[0.0, 0.0, 1.0], [0.5, 0.3, 1.4], [1.0, -0.2, 1.1]]
TARGETS = [[0.05, -0.05, 1.02], [0.5, 0.35, 1.35], [0.95, -0.15, 1.15]]


def task(compile, *, dtype=torch.float64, samples=24, shift=0.0, seed=5, relevance=None):
    demos = synthetic_demos(torch.tensor(WAYPOINTS, dtype=dtype), n=8, noise=0.08,
                            generator=torch.Generator().manual_seed(0), dtype=dtype)
    promp = ProMP(3, 6, dtype=dtype).fit(demos)
    targets = torch.tensor(TARGETS, dtype=dtype) + shift
    objectives = [ViaPoint(targets[0]), ViaPoint(targets[1]), ViaPoint(targets[2], phase=1.0)]
    return RWPO(promp, objectives, samples=samples, n_steps=20,
                relevance=relevance or PCCRelevance(samples=64, chunk=32),
                penalties=Penalties(length=0.1, jerk=10.0), compile=compile,
                generator=torch.Generator().manual_seed(seed))


def example(opt):
    # the iteration's inputs: mean, var (N,), eps (O, S, N), sd_relevances, relevances (O, N)
    n, o = opt.promp.n_weights, len(opt.objectives)
    d = dict(dtype=opt.promp.dtype)
    return (torch.zeros(n, **d), torch.ones(n, **d), torch.zeros(o, opt.samples, n, **d),
            torch.ones(o, n, **d), torch.ones(o, n, **d))
"""

_PROCESS = _TASK + """
import json, os, sys
opt = task("package")
result = opt.run(3)
path = opt._packaged.path(*example(opt))
others = [task("package", shift=0.01), task("package", samples=25),
          task("package", dtype=torch.float32)]
print(json.dumps({
    "compiled": [p.compiled for p in (opt._packaged, opt._packaged_distances)],
    "loaded": [p.loaded for p in (opt._packaged, opt._packaged_distances)],
    "failed": opt._packaged.failed or opt._packaged_distances.failed,
    "path": path, "exists": os.path.exists(path),
    "mean": result.promp.mean.tolist(), "distances": result.history.distance_mean.tolist(),
    "relevances": result.relevances.tolist(),
    "dynamo": "torch._dynamo" in sys.modules, "inductor": "torch._inductor" in sys.modules,
    "others": [o._packaged.path(*example(o)) for o in others],
    "others exist": [os.path.exists(o._packaged.path(*example(o))) for o in others]}))
"""


def test_a_second_process_loads_the_packages_without_dynamo_and_a_changed_task_finds_none(
        tmp_path):
    require_compiler()
    env = {k: v for k, v in os.environ.items() if k != "ATEN_CPU_CAPABILITY"}
    # inductor's own cache stays the usual one (a rerun of this test compiles faster); the
    # packages go to an empty folder
    env.update(TORCH_RWPO_CACHE_DIR=str(tmp_path / "cache"), OMP_NUM_THREADS="1",
               TORCHINDUCTOR_CACHE_DIR=inductor_cache_dir(),
               PYTHONPATH=os.pathsep.join(filter(None, [str(Path(__file__).parents[1]),
                                                       env.get("PYTHONPATH")])))

    def process():
        done = subprocess.run([sys.executable, "-c", _PROCESS], env=env, cwd=tmp_path,
                              capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout.splitlines()[-1]), done.stderr

    first, first_err = process()
    assert not first["failed"], first_err
    assert (first["compiled"], first["loaded"]) == ([1, 1], [0, 0])
    assert "compiling the RWPO iteration (AOTInductor package" in first_err
    assert "compiling the RWPO distances (AOTInductor package" in first_err
    assert first["exists"] and first["path"].startswith(str(tmp_path / "cache" / "aoti"))
    second, second_err = process()
    assert (second["compiled"], second["loaded"]) == ([0, 0], [1, 1]), second_err
    assert f"loaded the RWPO iteration from {first['path']}" in second_err
    assert not second["dynamo"] and not second["inductor"]  # neither imported, nothing traced
    # the same package on the same inputs: the same run, bit for bit
    assert second["mean"] == first["mean"] and second["distances"] == first["distances"]
    assert second["relevances"] == first["relevances"]
    # against the eager iteration: rounding only (float64)
    namespace: dict = {}
    exec(_TASK, namespace)
    eager = namespace["task"](False).run(3)
    torch.testing.assert_close(torch.tensor(first["mean"], dtype=torch.float64),
                               eager.promp.mean, rtol=1e-6, atol=0)
    torch.testing.assert_close(torch.tensor(first["distances"], dtype=torch.float64),
                               eager.history.distance_mean, rtol=1e-6, atol=0)
    # relevances in [0, 1], of correlations: absolutely close
    torch.testing.assert_close(torch.tensor(first["relevances"], dtype=torch.float64),
                               eager.relevances, rtol=0, atol=1e-6)
    # another target, sample count or dtype: another package, none of them there
    assert len({first["path"], *second["others"]}) == 4
    assert second["others exist"] == [False, False, False]


def test_the_key_holds_structure_shapes_strides_and_dtype(monkeypatch, tmp_path):
    monkeypatch.setenv("TORCH_RWPO_CACHE_DIR", str(tmp_path))

    def wrapper(structure):
        return PackagedOrEager(torch.sin, what="a sine", structure=lambda: structure)

    x = torch.zeros(4, 3)
    path = wrapper({"a": 1}).path(x)
    assert os.path.dirname(path) == package_dir()
    assert package_dir().startswith(str(tmp_path))
    assert path.endswith(".pt2") and os.path.basename(path).startswith("a-sine-")
    assert wrapper({"a": 1}).path(torch.ones(4, 3)) == path  # values are inputs, not keys
    others = [wrapper({"a": 2}).path(x), wrapper({"a": 1}).path(torch.zeros(4, 4)),
              wrapper({"a": 1}).path(torch.zeros(3, 4).T),
              wrapper({"a": 1}).path(x.double())]
    assert len({path, *others}) == 5


def test_a_failed_package_warns_once_then_runs_eagerly(monkeypatch, tmp_path):
    monkeypatch.setenv("TORCH_RWPO_CACHE_DIR", str(tmp_path))
    calls = []

    def broken(self, path, args):
        calls.append(path)
        raise RuntimeError("no compiler here")

    monkeypatch.setattr(PackagedOrEager, "_compile", broken)
    wrapped = PackagedOrEager(lambda x: (x + 1,), what="the adder", structure=dict,
                              report=False)
    x = torch.arange(3.0)
    with pytest.warns(RuntimeWarning, match="package of the adder failed.*no compiler here"):
        assert torch.equal(wrapped(x)[0], x + 1)
    assert wrapped.failed
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert torch.equal(wrapped(x)[0], x + 1)  # eager, without trying again
    assert len(calls) == 1 and not os.listdir(tmp_path)


def test_the_rwpo_key_ignores_the_seed_and_the_relevance_strategy_not_the_task(
        monkeypatch, tmp_path):
    monkeypatch.setenv("TORCH_RWPO_CACHE_DIR", str(tmp_path))
    namespace: dict = {}
    exec(_TASK, namespace)
    task, example = namespace["task"], namespace["example"]

    def path(opt):
        return opt._packaged.path(*example(opt))

    opt = task("package")
    # neither reaches the graph
    assert path(task("package", seed=6)) == path(opt)
    assert path(task("package", relevance="uniform")) == path(opt)
    assert path(task("package", shift=1e-9)) != path(opt)
    assert not os.listdir(tmp_path)  # keys only: nothing compiled or written
