"""Determinism and resumable runs: bit-identical results, atomic checkpoints."""

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.runs.checkpoint import atomic_save, load_checkpoint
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
    # a fresh optimiser with the same seed: its generator continues from the checkpoint's
    # state, not from the seed
    resumed = make(dtype).run(14, checkpoint=path, resume=True)
    assert_identical(resumed, full)
    assert load_checkpoint(path).iteration == 14
    # resuming a finished run returns it
    assert_identical(make(dtype).run(14, checkpoint=path, resume=True), full)
    # asking for fewer iterations than the checkpoint holds is refused (it cannot go back)
    with pytest.raises(ValueError, match=r"holds 14 iterations, more than the 3 asked for"):
        make(dtype).run(3, checkpoint=path, resume=True)
    # and asking for more continues it
    assert_identical(make(dtype).run(17, checkpoint=path, resume=True), make(dtype).run(17))
    # another seed is another run
    with pytest.raises(ValueError, match=r"seed: 3 in the checkpoint, 99 here"):
        make(dtype, seed=99).run(20, checkpoint=path, resume=True)


def test_resume_with_the_default_generator(tmp_path):
    path = tmp_path / "run.ckpt"
    torch.manual_seed(5)
    full = make(generator=False).run(8)
    torch.manual_seed(5)
    with pytest.raises(Interrupt):
        make(generator=False).run(8, checkpoint=path, checkpoint_every=2,
                                  callback=interrupt_at(5))
    torch.manual_seed(1234)  # the default generator's seed is the run's seed
    with pytest.raises(ValueError, match=r"seed: 5 in the checkpoint, 1234 here"):
        make(generator=False).run(8, checkpoint=path, resume=True)
    torch.manual_seed(5)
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
    with pytest.raises(ValueError, match=r"was written by another run: samples: 40 in the "
                                         r"checkpoint, 41 here"):
        RWPO(make().promp, make().objectives, samples=41, n_steps=40,
             relevance=PCCRelevance(samples=500),
             relevance_every=4, penalties=make().penalties).run(5, checkpoint=path,
                                                                resume=True)
    with pytest.raises(ValueError, match=r"beta: 4.0 in the checkpoint, 3.0 here"):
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


def _checkpoint_written_since(path, before, proc, deadline):
    """Wait until ``proc`` has (re)written ``path`` since ``before`` (its mtime then)."""
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and path.stat().st_mtime_ns != before:
            return True
        time.sleep(0.01)
    return False


def test_killed_process_never_leaves_a_half_written_checkpoint(tmp_path):
    """SIGKILL a run that checkpoints every iteration at random moments, four times, each
    time resuming the killed run in a new process: the checkpoint always loads with its
    history, and the run finished from it is bit-identical to an uninterrupted one.

    The killed processes have far more iterations to do than they can in the test's time
    (a kill that came after the end, on a fast machine, proved nothing and failed); the
    run is finished a few iterations past the last kill, which resuming allows."""
    budget = 100_000
    path = tmp_path / "run.ckpt"
    seen = []
    for attempt, delay in enumerate((0.05, 0.3, 0.12, 0.45)):
        code = SETUP + f"\nmake(relevance_every=None).run({budget}, " \
                       f"checkpoint={str(path)!r}, checkpoint_every=1, resume={attempt > 0})\n"
        before = path.stat().st_mtime_ns if path.exists() else None
        proc = subprocess.Popen([sys.executable, "-c", code], env=dict(os.environ))
        try:
            assert _checkpoint_written_since(path, before, proc, time.monotonic() + 180), \
                f"attempt {attempt}: no checkpoint written (exit code {proc.poll()})"
            time.sleep(delay)
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        state = load_checkpoint(path)  # never half-written, its history consistent
        assert 1 <= state.iteration < budget
        assert state.history.iterations == state.iteration
        seen.append(state.iteration)
    assert seen == sorted(seen) and len(set(seen)) == len(seen), seen  # each resume advanced
    iterations = seen[-1] + 5
    resumed = make(relevance_every=None).run(iterations, checkpoint=path, resume=True)
    assert_identical(resumed, make(relevance_every=None).run(iterations))


# ------------------------------------------------------------------ the fingerprint
def _build(promp=None, objectives=None, generator=None, **settings):
    """An RWPO like make()'s, with some of its parts or settings replaced."""
    base = make()
    kw = dict(samples=40, n_steps=40, relevance=PCCRelevance(samples=500), relevance_every=4,
              penalties=base.penalties)
    kw.update(settings)
    return RWPO(base.promp if promp is None else promp,
                base.objectives if objectives is None else objectives,
                generator=torch.Generator().manual_seed(3) if generator is None else generator,
                **kw)


def _changed(name):
    """A factory of make()'s RWPO with the setting ``name`` changed."""
    from torch_rwpo import Penalties, ProMP, ViaPoint, synthetic_demos
    from torch_rwpo.relevance import UniformRelevance

    base = make()
    waypoints = torch.tensor([[0.0, 0.0, 1.0], [0.5, 0.3, 1.4], [1.0, -0.2, 1.1]])
    demos = synthetic_demos(waypoints, n=8, generator=torch.Generator().manual_seed(0))

    def objectives_with(i, **kw):
        o = base.objectives[i]
        args = dict(phase=o.phase, map=o.map, name=o.name)
        args.update(kw)
        changed = ViaPoint(args.pop("target", o.target), **args)
        return [changed if j == i else base.objectives[j] for j in range(3)]

    def advanced_generator():
        g = torch.Generator().manual_seed(3)
        torch.randn(3, generator=g)  # the same seed, but the generator has moved on
        return g

    cases = {
        "target": lambda: _build(objectives=objectives_with(
            1, target=torch.tensor([0.5, 0.36, 1.35]))),
        "phase": lambda: _build(objectives=objectives_with(0, phase=0.05)),
        "no phase": lambda: _build(objectives=objectives_with(2, phase=None)),
        "map": lambda: _build(objectives=objectives_with(1, map=lambda x: 2 * x)),
        "name": lambda: _build(objectives=objectives_with(1, name="grasp")),
        "objective count": lambda: _build(objectives=list(base.objectives[:2])),
        "user objective": lambda: _build(objectives=[*base.objectives[:2],
                                                     lambda t: t[..., -1, 0].abs()]),
        "n_basis": lambda: _build(promp=ProMP(3, 8).fit(demos)),
        "width": lambda: _build(promp=ProMP(3, 7, width=0.01).fit(demos)),
        "initial mean": lambda: _build(promp=base.promp.with_distribution(
            base.promp.mean + 1e-3, base.promp.cov)),
        "initial cov": lambda: _build(promp=base.promp.with_distribution(
            base.promp.mean, base.promp.cov * 1.01)),
        "n_steps": lambda: _build(n_steps=41),
        "penalties length": lambda: _build(penalties=Penalties(length=0.2, jerk=10.0)),
        "penalties jerk": lambda: _build(penalties=Penalties(length=0.1, jerk=11.0)),
        "penalties map": lambda: _build(penalties=Penalties(length=0.1, jerk=10.0,
                                                            map=lambda x: x[..., :2])),
        "no penalties": lambda: _build(penalties=None),
        "relevance strategy": lambda: _build(relevance=UniformRelevance()),
        "relevance samples": lambda: _build(relevance=PCCRelevance(samples=501)),
        "relevance rescale": lambda: _build(relevance=PCCRelevance(samples=500, rescale="max")),
        "relevance_every": lambda: _build(relevance_every=5),
        "relevance chunk": lambda: _build(relevance=PCCRelevance(samples=500, chunk=100)),
        "beta": lambda: _build(beta=3.0),
        "temperature": lambda: _build(temperature="absolute"),
        "variance_update": lambda: _build(variance_update="weighted_mean"),
        "var_floor": lambda: _build(var_floor=1e-9),
        "tol": lambda: _build(tol=1e-3),
        "window": lambda: _build(window=11),
        "compile": lambda: _build(compile=True),
        "samples": lambda: _build(samples=41),
        "seed": lambda: _build(generator=torch.Generator().manual_seed(4)),
        "generator state": lambda: _build(generator=advanced_generator()),
        "dtype": lambda: make(dtype=torch.float64),
        "batch shape": lambda: _build(promp=base.promp.expand(2)),
    }
    return cases[name]


FINGERPRINT_CASES = {
    "target": r"objectives\[1\] \('via point \[0.5, 0.35, 1.35\]'\).target: \[0.5, "
              r"0.3499999940395355, 1.350000023841858\] in the checkpoint, \[0.5, 0.36",
    "phase": r"objectives\[0\] .*\.phase: 0.0 in the checkpoint, 0.05 here",
    "no phase": r"objectives\[2\] .*\.phase: 1.0 in the checkpoint, None here",
    "map": r"objectives\[1\] .*\.map: None in the checkpoint, '.*<lambda>' here",
    "name": r"objectives: \[.*\] in the checkpoint, \[.*'grasp'.*\] here",
    "objective count": r"objectives: .* in the checkpoint",
    "user objective": r"objectives\[2\] \('objective 2'\).kind: 'ViaPoint' in the checkpoint, "
                      r"'.*<lambda>' here",
    "n_basis": r"n_basis: 7 in the checkpoint, 8 here",
    "width": r"width: None in the checkpoint, 0.01 here",
    "initial mean": r"initial mean differs",
    "initial cov": r"initial cov differs",
    "n_steps": r"n_steps: 40 in the checkpoint, 41 here",
    "penalties length": r"penalties.length: 0.1 in the checkpoint, 0.2 here",
    "penalties jerk": r"penalties.jerk: 10.0 in the checkpoint, 11.0 here",
    "penalties map": r"penalties.map: None in the checkpoint, '.*<lambda>' here",
    "no penalties": r"penalties: '.*Penalties' in the checkpoint, None here",
    "relevance strategy": r"relevance: '.*PCCRelevance' in the checkpoint, "
                          r"'.*UniformRelevance' here",
    "relevance samples": r"relevance.samples: 500 in the checkpoint, 501 here",
    "relevance rescale": r"relevance.rescale: 'threshold' in the checkpoint, 'max' here",
    "relevance_every": r"relevance_every: 4 in the checkpoint, 5 here",
    "relevance chunk": r"relevance.chunk: 500 in the checkpoint, 100 here",
    "beta": r"beta: 4.0 in the checkpoint, 3.0 here",
    "temperature": r"temperature: 'relative' in the checkpoint, 'absolute' here",
    "variance_update": r"variance_update: 'sampling_mean' in the checkpoint, 'weighted_mean'",
    "var_floor": r"var_floor: 1e-10 in the checkpoint, 1e-09 here",
    "tol": r"tol: None in the checkpoint, 0.001 here",
    "window": r"window: 10 in the checkpoint, 11 here",
    "compile": r"compile: False in the checkpoint, True here",
    "samples": r"samples: 40 in the checkpoint, 41 here",
    "seed": r"seed: 3 in the checkpoint, 4 here",
    "generator state": r"generator state differs",
    "dtype": r"dtype: 'torch.float32' in the checkpoint, 'torch.float64' here",
    "batch shape": r"batch_shape: \[\] in the checkpoint, \[2\] here",
}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A checkpoint of make() after 2 iterations."""
    path = tmp_path_factory.mktemp("fingerprint") / "run.ckpt"
    make().run(2, checkpoint=path)
    return path


@pytest.mark.parametrize("name", list(FINGERPRINT_CASES))
def test_resume_refuses_a_change_of_any_setting_naming_it(written, name, request):
    # before the fingerprint, only names, sizes and dtype were compared: each of these
    # resumed the old run's distribution for the new problem
    if name == "compile":  # the message only: torch.compile as the identity, no compiler
        request.getfixturevalue("compile_calls")
    opt = _changed(name)()
    with pytest.raises(ValueError, match=r"was written by another run: .*"
                                         + FINGERPRINT_CASES[name]) as err:
        opt.run(4, checkpoint=written, resume=True)
    assert "\n" not in str(err.value)
    assert load_checkpoint(written).iteration == 2  # nothing was written


def test_resume_accepts_the_same_settings_and_a_new_reach_tolerance(written, tmp_path):
    import shutil

    for suffix in ("", ".history"):
        if (written.parent / f"run.ckpt{suffix}").exists():
            shutil.copy(written.parent / f"run.ckpt{suffix}", tmp_path / f"run.ckpt{suffix}")
    path = tmp_path / "run.ckpt"
    # reach_tolerance only decides what the final report calls reached
    resumed = make(reach_tolerance=0.5).run(4, checkpoint=path, resume=True)
    assert_identical(resumed, make().run(4))


def test_relevances_computed_once_resume_whatever_the_chunk(tmp_path):
    # the checkpoint holds relevances computed once: the chunk that computed them (which
    # changes them by rounding only) does not decide whether a run resumes
    path = tmp_path / "run.ckpt"
    _build(relevance_every=None).run(2, checkpoint=path)
    other_chunk = _build(relevance_every=None, relevance=PCCRelevance(samples=500, chunk=64))
    resumed = other_chunk.run(4, checkpoint=path, resume=True)
    assert_identical(resumed, _build(relevance_every=None).run(4))


def test_fixed_relevance_values_are_part_of_the_fingerprint(tmp_path):
    from torch_rwpo.relevance import FixedRelevance

    base = make()
    path = tmp_path / "run.ckpt"
    ones = torch.ones(3, base.promp.n_weights)

    def fixed(values):
        return RWPO(base.promp, base.objectives, samples=40, n_steps=40,
                    relevance=FixedRelevance(values), generator=torch.Generator().manual_seed(3))

    fixed(ones).run(2, checkpoint=path)
    with pytest.raises(ValueError, match=r"relevance.values differs"):
        fixed(ones * 0.5).run(3, checkpoint=path, resume=True)
    assert fixed(ones.clone()).run(3, checkpoint=path, resume=True).iterations == 3


# ------------------------------------------------------------------ corrupt checkpoints
def _state(path):
    data = torch.load(path, weights_only=True)
    data.pop("sha256")
    return data


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(fingerprint={}), r"entry 'fingerprint' is empty"),
    (lambda d: d.pop("fingerprint"), r"it has no entry 'fingerprint'"),
    (lambda d: d.pop("mean"), r"it has no entry 'mean'"),
    (lambda d: d.update(rng_state=torch.zeros(3, dtype=torch.uint8)),
     r"its rng_state has 3 bytes, the state of a cpu generator has 5056"),
    (lambda d: d.update(rng_state=torch.zeros(3)), r"entry 'rng_state' must be a torch.uint8"),
    (lambda d: d.update(iteration=-1), r"entry 'iteration' must be an int >= 0, got int -1"),
    (lambda d: d.update(var=-d["var"]), r"entry 'var' holds negative variances"),
    (lambda d: d.update(relevances=d["relevances"][:2]),
     r"entry 'pending_distances' must be a torch.float32 tensor of shape \(iteration % BLOCK, "
     r"O, S, \*batch\) = \(2, 2, 40\), got a torch.float32 tensor of shape \(2, 3, 40\)"),
    (lambda d: d.update(history_rows=16), r"entry 'history_rows' must be iteration - "
                                          r"iteration % 16 = 0, got 16"),
    (lambda d: d.update(converged="no"), r"entry 'converged' must be True or False"),
])
def test_a_corrupt_checkpoint_is_one_line_naming_the_file(written, tmp_path, edit, message):
    from torch_rwpo.runs.files import save_checked

    data = _state(written)
    edit(data)
    path = save_checked(data, tmp_path / "edited.ckpt")
    with pytest.raises(ValueError, match=message) as err:
        make().run(3, checkpoint=path, resume=True)
    assert "edited.ckpt" in str(err.value) and "\n" not in str(err.value)


def test_a_flipped_bit_or_a_damaged_history_is_refused(tmp_path):
    import shutil
    import struct
    import zipfile

    path = tmp_path / "run.ckpt"
    make().run(40, checkpoint=path)  # 2 blocks of history rows in run.ckpt.history
    log = tmp_path / "run.ckpt.history"
    assert log.stat().st_size == 32 * 6 * 3 * 8

    def fresh():
        for name in ("run.ckpt", "run.ckpt.history"):
            shutil.copy(tmp_path / name, tmp_path / f"copy-{name}")
        return tmp_path / "copy-run.ckpt", tmp_path / "copy-run.ckpt.history"

    ck, history = fresh()
    data = bytearray(ck.read_bytes())
    info = next(i for i in zipfile.ZipFile(ck).infolist() if i.filename.endswith("data/0"))
    n, m = struct.unpack("<HH", data[info.header_offset + 26:info.header_offset + 30])
    data[info.header_offset + 30 + n + m + 1] ^= 0x04
    ck.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"copy-run.ckpt: the content of this checkpoint "
                                         r"does not match its checksum"):
        load_checkpoint(ck)
    ck, history = fresh()
    raw = bytearray(history.read_bytes())
    raw[100] ^= 0x01
    history.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match=r"copy-run.ckpt.history: the history does not match "
                                         r"the checksum"):
        make().run(50, checkpoint=ck, resume=True)
    ck, history = fresh()
    history.write_bytes(history.read_bytes()[:1000])
    with pytest.raises(ValueError, match=r"the history file holds 6 of the 32 rows"):
        load_checkpoint(ck)
    ck, history = fresh()
    history.unlink()
    with pytest.raises(ValueError, match=r"the history file of the checkpoint is missing"):
        load_checkpoint(ck)
    # rows written after the state (a writer killed between the two) are ignored, then cut
    ck, history = fresh()
    with open(history, "ab") as f:
        f.write(b"\x00" * 6 * 3 * 8 * 5)
    assert_identical(make().run(50, checkpoint=ck, resume=True), make().run(50))
    assert history.stat().st_size == 48 * 6 * 3 * 8


# ------------------------------------------------------------------ the cost of a checkpoint
def test_a_checkpoint_does_not_grow_with_the_run_and_its_history_is_appended(tmp_path):
    # a checkpoint re-wrote every sample's distance and cost of the whole run: 18.7 MB and
    # 4 ms per iteration after 10,000 iterations. Now the state is the same size at
    # iteration 32 and 320, and each checkpoint appends to the history
    sizes, logs = {}, {}

    class Spy:
        def __init__(self, path):
            self.path = path

        def __call__(self, info):
            done = info.iteration + 1
            if done % 32 == 0:
                sizes[done] = self.path.stat().st_size
                logs[done] = (self.path.parent / "run.ckpt.history").read_bytes()

    path = tmp_path / "run.ckpt"
    make(relevance_every=None).run(330, checkpoint=path, checkpoint_every=32,
                                   callback=Spy(path))
    assert set(sizes) == set(range(32, 321, 32))
    assert max(sizes.values()) - min(sizes.values()) < 100, sizes  # pickled ints' widths
    for a, b in zip(sorted(logs)[:-1], sorted(logs)[1:], strict=True):
        assert logs[b][:len(logs[a])] == logs[a]  # appended, never rewritten
        assert len(logs[b]) - len(logs[a]) == 32 * 6 * 3 * 8


# ------------------------------------------------------------------ destinations
def test_an_unwritable_checkpoint_destination_fails_before_the_first_iteration(tmp_path):
    calls = []

    def count(info):
        calls.append(info.iteration)

    (tmp_path / "a_file").write_text("x")
    for path, error, message in (
            (tmp_path / "no_such_dir" / "ck.pt", FileNotFoundError,
             r"cannot write the checkpoint to .*ck.pt: its folder .*no_such_dir does not exist"),
            (tmp_path, ValueError, r"cannot write the checkpoint to .*: it is a folder"),
            (tmp_path / "a_file" / "ck.pt", ValueError, r"a_file is not a folder")):
        with pytest.raises(error, match=message):
            make().run(300, checkpoint=path, callback=count)
    assert calls == []  # nothing ran: on main the whole run ran, then the save failed


def test_a_read_only_folder_fails_before_the_first_iteration(tmp_path, monkeypatch):
    # the folder refuses new files, as a read-only one does for a user (root writes there
    # anyway, so the refusal is made for every user: CI may run as root)
    import torch_rwpo.runs.files as files

    folder = tmp_path / "ro"
    folder.mkdir()
    real_open = os.open

    def refusing_open(path, flags, *args):
        if Path(path).parent == folder and flags & os.O_CREAT:
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, flags, *args)

    monkeypatch.setattr(files.os, "open", refusing_open)
    calls = []
    with pytest.raises(ValueError, match=r"the folder .*ro is not writable \(Permission denied"):
        make().run(300, checkpoint=folder / "ck.pt", callback=lambda info: calls.append(1))
    assert calls == []


def test_temporaries_of_killed_writers_are_removed(tmp_path):
    path = tmp_path / "ck.pt"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = tmp_path / f".ck.pt.{dead}.tmp"
    live = tmp_path / f".ck.pt.{os.getppid()}.tmp"  # a running process: maybe still writing
    other = tmp_path / f".other.pt.{dead}.tmp"
    for f in (stale, live, other):
        f.write_bytes(b"half a checkpoint")
    make().run(2, checkpoint=path)
    assert not stale.exists() and live.exists() and other.exists()


# ------------------------------------------------------------------ Ctrl-C
def test_ctrl_c_stops_between_iterations_and_keeps_the_work(tmp_path):
    from torch_rwpo.runs.interrupt import RunInterrupted

    def press_ctrl_c_at(iteration):
        def callback(info):
            if info.iteration + 1 == iteration:
                signal.raise_signal(signal.SIGINT)
        return callback

    path = tmp_path / "run.ckpt"
    with pytest.raises(RunInterrupted) as stop:
        make().run(14, checkpoint=path, callback=press_ctrl_c_at(6))
    assert isinstance(stop.value, KeyboardInterrupt)
    assert stop.value.result.iterations == 6 and stop.value.checkpoint == path
    assert_identical(stop.value.result, make().run(6))  # the work so far, exactly
    assert load_checkpoint(path).iteration == 6
    assert_identical(make().run(14, checkpoint=path, resume=True), make().run(14))
    # without a checkpoint the result is still there
    with pytest.raises(RunInterrupted) as stop:
        make().run(14, callback=press_ctrl_c_at(3))
    assert stop.value.checkpoint is None and stop.value.result.iterations == 3
    # the handler is put back: Ctrl-C outside a run raises KeyboardInterrupt as before
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_second_ctrl_c_stops_at_once(tmp_path):
    def press_twice(info):
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)

    with pytest.raises(KeyboardInterrupt) as stop:
        make().run(14, checkpoint=tmp_path / "run.ckpt", callback=press_twice)
    assert type(stop.value) is KeyboardInterrupt  # not RunInterrupted: nothing was saved
    assert not (tmp_path / "run.ckpt").exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_map_that_computes_something_else_is_refused(tmp_path):
    # maps are compared by their name and by what they compute, not by identity: the same
    # lambda with another closure value (another robot, another scale) is another run
    from torch_rwpo import ViaPoint

    def scaled(k):
        return lambda x: k * x

    base = make()

    def run(k, iterations, **kw):
        via = [ViaPoint(o.target, phase=o.phase, map=scaled(k)) for o in base.objectives]
        return _build(objectives=via).run(iterations, checkpoint=tmp_path / "run.ckpt", **kw)

    run(1.0, 2)
    with pytest.raises(ValueError, match=r"what objectives\[0\] \('via point \[0.05, -0.05, "
                                         r"1.02\]'\) computes differs"):
        run(1.01, 3, resume=True)
    assert run(1.0, 3, resume=True).iterations == 3  # the same map again (a new object)
