"""Determinism and resumable runs: bit-identical results, atomic checkpoints."""

import dataclasses
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from torch_rwpo.checkpoint import atomic_save, load_checkpoint
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.rwpo import RWPO

# Shared by this process and the child that gets killed: the same optimiser in both.
SETUP = """
import torch
from torch_rwpo import ProMP, RWPO, ViaPoint, Penalties, synthetic_demos
from torch_rwpo.relevance import PCCRelevance

def make(dtype=torch.float32, seed=3, relevance_every=4, generator=True, **kw):
    waypoints = torch.tensor([[0.0, 0.0, 1.0], [0.5, 0.3, 1.4], [1.0, -0.2, 1.1]])
    demos = synthetic_demos(waypoints, n=8, generator=torch.Generator().manual_seed(0))
    promp = ProMP(3, 7, dtype=dtype).fit(demos)
    targets = torch.tensor([[0.05, -0.05, 1.02], [0.5, 0.35, 1.35], [0.95, -0.15, 1.15]])
    via = [ViaPoint(t.to(dtype), phase=z) for t, z in zip(targets, (0.0, None, 1.0))]
    gen = torch.Generator().manual_seed(seed) if generator else None
    kw.setdefault("penalties", Penalties(length=0.1, jerk=10.0))
    return RWPO(promp, via, samples=40, n_steps=40, relevance=PCCRelevance(samples=500),
                relevance_every=relevance_every, generator=gen, **kw)
"""
namespace: dict = {}
exec(SETUP, namespace)
make = namespace["make"]


def assert_identical(a, b):
    assert a.iterations == b.iterations and a.converged == b.converged
    assert torch.equal(a.promp.mean, b.promp.mean) and torch.equal(a.promp.cov, b.promp.cov)
    assert torch.equal(a.relevances, b.relevances)
    for field in dataclasses.fields(a.history):
        assert torch.equal(getattr(a.history, field.name), getattr(b.history, field.name))


class Interrupt(Exception):
    pass


def interrupt_at(iteration):
    def callback(info):
        if info.iteration + 1 == iteration:
            raise Interrupt
    return callback


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_same_seed_bit_identical(dtype):
    assert_identical(make(dtype).run(9), make(dtype).run(9))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_resumed_run_is_bit_identical(tmp_path, dtype):
    full = make(dtype).run(14)
    path = tmp_path / "run.ckpt"
    with pytest.raises(Interrupt):
        make(dtype).run(14, checkpoint=path, checkpoint_every=3, callback=interrupt_at(10))
    assert load_checkpoint(path).iteration == 9  # the last checkpoint before the crash
    # a fresh optimiser, its generator seeded differently: the checkpoint's state wins
    resumed = make(dtype, seed=99).run(14, checkpoint=path, resume=True)
    assert_identical(resumed, full)
    assert load_checkpoint(path).iteration == 14
    # resuming a finished run returns it
    assert_identical(make(dtype).run(14, checkpoint=path, resume=True), full)
    # and asking for more continues it
    assert_identical(make(dtype).run(17, checkpoint=path, resume=True), make(dtype).run(17))


def test_resume_with_the_default_generator(tmp_path):
    path = tmp_path / "run.ckpt"
    torch.manual_seed(5)
    full = make(generator=False).run(8)
    torch.manual_seed(5)
    with pytest.raises(Interrupt):
        make(generator=False).run(8, checkpoint=path, checkpoint_every=2,
                                  callback=interrupt_at(5))
    torch.manual_seed(1234)
    assert_identical(make(generator=False).run(8, checkpoint=path, resume=True), full)


def test_converged_run_stays_converged(tmp_path):
    path = tmp_path / "run.ckpt"
    result = make(tol=1e-1, window=2).run(50, checkpoint=path)
    assert result.converged and result.iterations < 50
    again = make(tol=1e-1, window=2).run(50, checkpoint=path, resume=True)
    assert_identical(again, result)


def test_resume_refuses_other_settings_and_bad_arguments(tmp_path):
    path = tmp_path / "run.ckpt"
    make().run(3, checkpoint=path)
    with pytest.raises(ValueError, match="written by an RWPO with samples = 40, this one has"):
        RWPO(make().promp, make().objectives, samples=41, n_steps=40,
             relevance=PCCRelevance(samples=500),
             relevance_every=4, penalties=make().penalties).run(5, checkpoint=path,
                                                                resume=True)
    with pytest.raises(ValueError, match="beta = 4.0"):
        make(beta=3.0).run(5, checkpoint=path, resume=True)
    with pytest.raises(FileNotFoundError, match="checkpoint not found"):
        make().run(5, checkpoint=tmp_path / "absent.ckpt", resume=True)
    with pytest.raises(ValueError, match="need a checkpoint file"):
        make().run(5, checkpoint_every=2)
    with pytest.raises(ValueError, match="checkpoint_every must be"):
        make().run(5, checkpoint=path, checkpoint_every=0)
    (tmp_path / "junk.ckpt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="is not a torch_rwpo checkpoint"):
        make().run(5, checkpoint=tmp_path / "junk.ckpt", resume=True)


def test_failed_write_leaves_the_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "a.pt"
    atomic_save({"x": torch.arange(3)}, path)

    def broken_save(obj, f):
        f.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        atomic_save({"x": torch.arange(5)}, path)
    monkeypatch.undo()
    assert torch.equal(torch.load(path, weights_only=True)["x"], torch.arange(3))
    assert [p.name for p in tmp_path.iterdir()] == ["a.pt"]  # no temporary file left


def test_killed_process_never_leaves_a_half_written_checkpoint(tmp_path):
    """SIGKILL a run that checkpoints every iteration at random moments: the file always
    loads, and resuming from it ends bit-identical to an uninterrupted run."""
    iterations = 150
    full = make(relevance_every=None).run(iterations)
    interrupted = []
    for attempt, delay in enumerate((0.05, 0.3)):
        path = tmp_path / f"run{attempt}.ckpt"
        code = SETUP + f"\nmake(relevance_every=None).run({iterations}, " \
                       f"checkpoint={str(path)!r}, checkpoint_every=1)\n"
        proc = subprocess.Popen([sys.executable, "-c", code], env=dict(os.environ))
        try:
            deadline = time.monotonic() + 120
            while not path.exists() and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.02)
            time.sleep(delay)
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        state = load_checkpoint(path)
        assert 1 <= state.iteration <= iterations
        interrupted.append(state.iteration < iterations)
        resumed = make(relevance_every=None, seed=7).run(iterations, checkpoint=path,
                                                         resume=True)
        assert_identical(resumed, full)
    assert any(interrupted)  # at least one kill came mid-run
