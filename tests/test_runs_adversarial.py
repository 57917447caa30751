"""Lost work at the edges (issue 25): SIGTERM, full disks and file-size limits, read-only
folders, re-runs without ``resume``, planted symbolic links, an objective that turns NaN
and relevance strategies that return bad values.

Every case goes through the public API or the command line (in subprocesses where a signal
or a process limit is the point), in ``tmp_path``, and asserts that the work is handed back
or saved, and that no file outside the run's own is touched.
"""

from __future__ import annotations

import errno
import json
import os
import shlex
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import torch

from torch_rwpo.app.cli import main
from torch_rwpo.relevance import Relevance, check_relevances
from torch_rwpo.runs import files
from torch_rwpo.runs.checkpoint import CheckpointWriteError, expected_sizes, load_checkpoint
from torch_rwpo.runs.interrupt import RunInterrupted
from torch_rwpo.runs.results import save_result

# Shared by this process and its children: the same optimiser in both.
SETUP = """
import torch
from torch_rwpo import ProMP, RWPO, ViaPoint, synthetic_demos
from torch_rwpo.relevance import PCCRelevance

def make(relevance=None, extra=(), **kw):
    waypoints = torch.tensor([[0.0, 0.0, 1.0], [0.5, 0.3, 1.4], [1.0, -0.2, 1.1]])
    demos = synthetic_demos(waypoints, n=6, generator=torch.Generator().manual_seed(0))
    promp = ProMP(3, 6).fit(demos)
    targets = torch.tensor([[0.05, -0.05, 1.02], [0.95, -0.15, 1.15]])
    via = [ViaPoint(t, phase=z) for t, z in zip(targets, (0.0, 1.0))]
    return RWPO(promp, via + list(extra), samples=20, n_steps=30,
                relevance=relevance or PCCRelevance(samples=200),
                generator=torch.Generator().manual_seed(3), **kw)
"""
namespace: dict = {}
exec(SETUP, namespace)
make = namespace["make"]

CONFIG = ('[demos]\nscenario = "cartesian"\n[[via_points]]\ntarget = [0.0, 0.0, 1.0]\n'
          '[[via_points]]\ntarget = [1.0, -0.2, 1.1]\n[rwpo]\niterations = 6\nsamples = 30\n'
          'n_steps = 30\nrelevance_samples = 200\n')

ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False


def same_run(a, b) -> bool:
    return (a.iterations == b.iterations and torch.equal(a.promp.mean, b.promp.mean)
            and torch.equal(a.promp.cov, b.promp.cov)
            and torch.equal(a.history.distance_mean, b.history.distance_mean))


def child(code: str, *, limit: int | None = None, **kw) -> subprocess.Popen:
    """A Python child running ``SETUP + code``, with a file-size limit if given."""
    def preexec():
        if limit is not None:
            import resource

            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return subprocess.Popen([sys.executable, "-c", SETUP + code], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, MPLBACKEND="Agg"), preexec_fn=preexec, **kw)


def cli(*argv, limit: int | None = None) -> subprocess.Popen:
    def preexec():
        if limit is not None:
            import resource

            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return subprocess.Popen([sys.executable, "-m", "torch_rwpo", *map(str, argv)], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, MPLBACKEND="Agg"), preexec_fn=preexec)


def victim(tmp_path: Path) -> Path:
    """A file outside the run that a symbolic link points at: it must stay untouched."""
    path = tmp_path / "elsewhere" / "precious.txt"
    path.parent.mkdir()
    path.write_text("keep me")
    return path


# ------------------------------------------------------------------ SIGTERM
def test_sigterm_stops_after_the_iteration_saves_and_resumes_bit_identically(tmp_path):
    """A scheduler's SIGTERM, sent to a process in the middle of a long run: the run stops
    after the iteration, the checkpoint holds it, and resuming gives the uninterrupted run."""
    path = tmp_path / "ck.pt"
    code = f"""
import json, signal, sys
from torch_rwpo.runs.interrupt import RunInterrupted

def started(info):
    if info.iteration == 3:
        print("running", flush=True)

try:
    make().run(1_000_000, checkpoint={str(path)!r}, checkpoint_every=100_000, callback=started)
except RunInterrupted as stop:
    print(json.dumps(dict(done=stop.result.iterations, signal=stop.signal.name,
                          checkpoint=str(stop.checkpoint),
                          restored=signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)))
    sys.exit(143)
"""
    proc = child(code)
    try:
        assert proc.stdout.readline().strip() == "running", proc.communicate()
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        proc.kill()
    assert proc.returncode == 143, stderr
    report = json.loads(stdout.strip().splitlines()[-1])
    assert report["signal"] == "SIGTERM" and report["restored"] is True
    assert report["checkpoint"] == str(path)
    done = report["done"]
    assert 4 <= done < 1_000_000 and load_checkpoint(path).iteration == done
    resumed = make().run(done + 3, checkpoint=path, resume=True)
    assert same_run(resumed, make().run(done + 3))


def test_sigterm_in_process_carries_the_signal_and_restores_the_handlers(tmp_path):
    path = tmp_path / "ck.pt"

    def term(info):
        if info.iteration == 4:
            signal.raise_signal(signal.SIGTERM)

    with pytest.raises(RunInterrupted, match=r"interrupted \(SIGTERM\) after 5 of 50") as stop:
        make().run(50, checkpoint=path, callback=term)
    assert stop.value.signal == signal.SIGTERM and isinstance(stop.value, KeyboardInterrupt)
    assert load_checkpoint(path).iteration == 5 and same_run(stop.value.result, make().run(5))
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_own_sigterm_handlers_and_other_threads_are_left_alone(tmp_path):
    seen = []

    def mine(signum, frame):
        seen.append(signum)

    previous = signal.signal(signal.SIGTERM, mine)
    try:
        during = []
        make().run(3, callback=lambda info: during.append(signal.getsignal(signal.SIGTERM)))
        assert during == [mine] * 3 and signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, previous)
    # in another thread nothing is installed (Python cannot set handlers there)
    out = {}

    def work():
        out["handler"] = []
        out["result"] = make().run(
            2, callback=lambda info: out["handler"].append(signal.getsignal(signal.SIGTERM)))

    thread = threading.Thread(target=work)
    thread.start()
    thread.join()
    assert out["handler"] == [signal.SIG_DFL] * 2 and out["result"].iterations == 2


# ------------------------------------------------------------------ full disks and limits
def test_a_file_size_limit_too_small_for_the_run_is_refused_up_front(tmp_path):
    path = tmp_path / "ck.pt"
    code = f"""
calls = []
try:
    make().run(20_000, checkpoint={str(path)!r}, callback=lambda info: calls.append(1))
except ValueError as err:
    print(len(calls), err)
"""
    proc = child(code, limit=200_000)  # the history of 20,000 iterations needs ~2.9 MB
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 0, stderr
    assert stdout.startswith("0 cannot write the checkpoint to "), stdout
    assert "more than this process' file-size limit of 200.0 kB (ulimit -f)" in stdout
    assert not path.exists()


def test_a_file_size_limit_hit_at_the_end_hands_the_finished_result_back(tmp_path):
    """The limit lets the up-front check pass (it counts the tensors only) but not the
    final checkpoint: the finished run comes back in the exception."""
    path = tmp_path / "ck.pt"
    code = f"""
import errno, resource
from torch_rwpo.runs.checkpoint import CheckpointWriteError, expected_sizes

opt = make()
state, _ = expected_sizes(n_weights=18, n_objectives=2, batch_shape=(), samples=20,
                          iterations=12, itemsize=4, rng_bytes=opt._rng().get_state().numel())
resource.setrlimit(resource.RLIMIT_FSIZE, (state + 64, state + 64))
try:
    opt.run(12, checkpoint={str(path)!r})
except CheckpointWriteError as err:
    print(err.result.iterations, err.saved, err.errno == errno.EFBIG,
          torch.equal(err.result.promp.mean, make().run(12).promp.mean))
    print(err)
"""
    stdout, stderr = child(code).communicate(timeout=180)
    first, message = stdout.strip().splitlines()
    assert first == "12 None True True", (stdout, stderr)
    assert message.startswith(f"cannot write the checkpoint {path} after 12 of 12 "
                              f"iterations (File too large); no checkpoint was written")


def test_cli_a_file_size_limit_on_the_figures_keeps_the_finished_run(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    out = tmp_path / "out"
    proc = cli("run", config, "--out", out, limit=30_000)  # the checkpoint fits, figures not
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 1, stderr
    assert stderr.count("\n") - stderr.count("RWPO:") == 1 and "Traceback" not in stderr
    line = stderr.strip().splitlines()[-1]
    assert line.startswith(f"torch-rwpo: error: cannot write the figures and the result to "
                           f"{out} (File too large); the finished run is in the checkpoint "
                           f"{out / 'checkpoint.pt'}"), line
    assert load_checkpoint(out / "checkpoint.pt").iteration == 6
    command = shlex.split(line.rsplit("write them with: ", 1)[1])
    assert command[-1] == "--resume"
    assert main(command[1:]) == 0  # without the limit: the figures and the result written
    from torch_rwpo.runs.results import load_result

    assert load_result(out / "result.pt").result.iterations == 6
    assert (out / "trajectories.png").stat().st_size > 10_000


def _failing_saves(monkeypatch, after: int, err=errno.ENOSPC):
    """torch.save fails with ``err`` after ``after`` successful calls."""
    real, calls = torch.save, []

    def save(obj, f, *args, **kw):
        calls.append(1)
        if len(calls) > after:
            raise OSError(err, os.strerror(err))
        return real(obj, f, *args, **kw)

    monkeypatch.setattr(torch, "save", save)


def test_a_disk_that_fills_up_mid_run_hands_the_result_back(tmp_path, monkeypatch):
    path = tmp_path / "ck.pt"
    _failing_saves(monkeypatch, after=2)  # the checkpoints at 3 and 6; the one at 9 fails
    with pytest.raises(CheckpointWriteError) as failed:
        make().run(20, checkpoint=path, checkpoint_every=3)
    monkeypatch.undo()
    err = failed.value
    assert isinstance(err, OSError) and err.errno == errno.ENOSPC
    assert err.result.iterations == 9 and err.saved == 6 and err.checkpoint == path
    assert str(err).startswith(f"cannot write the checkpoint {path} after 9 of 20 iterations "
                               f"(No space left on device); the last good checkpoint is "
                               f"{path} (6 iterations)")
    assert same_run(err.result, make().run(9))
    assert load_checkpoint(path).iteration == 6
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []
    assert same_run(make().run(20, checkpoint=path, resume=True), make().run(20))


def test_a_history_that_cannot_grow_hands_the_result_back(tmp_path, monkeypatch):
    import torch_rwpo.runs.history as history

    path = tmp_path / "ck.pt"
    real = history.open_log

    def full(p):
        f = real(p)
        if f.seek(0, 2) > 0:  # the second append: the disk is full
            f.close()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return f

    monkeypatch.setattr(history, "open_log", full)
    with pytest.raises(CheckpointWriteError, match=r"after 32 of 40 iterations \(No space "
                                                   r"left on device\); the last good "
                                                   r"checkpoint is .* \(16 iterations\)") as e:
        make().run(40, checkpoint=path, checkpoint_every=16)
    monkeypatch.undo()
    assert same_run(e.value.result, make().run(32))
    assert same_run(make().run(40, checkpoint=path, resume=True), make().run(40))


def test_a_folder_turned_read_only_mid_run_hands_the_result_back(tmp_path, monkeypatch):
    """chmod where it works; as root (which writes anyway), the folder's refusal is made
    by os.open, as in tests/test_runs_checkpoint.py."""
    folder = tmp_path / "ro"
    folder.mkdir()
    path = folder / "ck.pt"
    real_open = os.open

    def refusing_open(p, flags, *args):
        if Path(p).parent == folder and flags & os.O_CREAT:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(p))
        return real_open(p, flags, *args)

    def turn_read_only(info):
        if info.iteration == 4:
            if ROOT:
                monkeypatch.setattr(files.os, "open", refusing_open)
            else:
                folder.chmod(0o500)

    try:
        with pytest.raises(CheckpointWriteError, match="Permission denied") as failed:
            make().run(20, checkpoint=path, checkpoint_every=3, callback=turn_read_only)
    finally:
        folder.chmod(0o700)
        monkeypatch.undo()
    assert failed.value.result.iterations == 6 and failed.value.saved == 3
    assert load_checkpoint(path).iteration == 3
    assert same_run(failed.value.result, make().run(6))


def test_cli_a_full_disk_mid_run_says_where_the_last_good_checkpoint_is(tmp_path, monkeypatch,
                                                                        capsys):
    config = tmp_path / "c.toml"
    config.write_text(CONFIG.replace("iterations = 6", "iterations = 12"))
    out = tmp_path / "out"
    argv = ["run", str(config), "--out", str(out), "--checkpoint-every", "4"]
    _failing_saves(monkeypatch, after=1)  # the checkpoint at 4; the one at 8 fails
    assert main(argv) == 1
    monkeypatch.undo()
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if not line.startswith("RWPO:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0] == (
        f"torch-rwpo: error: cannot write the checkpoint {out / 'checkpoint.pt'} after 8 of "
        f"12 iterations (No space left on device); the last good checkpoint is "
        f"{out / 'checkpoint.pt'} (4 iterations): make room and continue with: "
        f"{shlex.join(['torch-rwpo', *argv, '--resume'])}; the result so far could not be "
        f"written (No space left on device)")
    assert main([*argv, "--resume"]) == 0
    from torch_rwpo.runs.results import load_result

    assert load_result(out / "result.pt").result.iterations == 12


def test_too_little_free_space_is_refused_up_front(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(files, "_free_bytes", lambda folder: 1000)
    calls = []
    with pytest.raises(ValueError, match=r"it needs at least 1[0-9.]+ kB but the file system "
                                         r"of .* has 1.0 kB free"):
        make().run(5, checkpoint=tmp_path / "ck.pt", callback=lambda info: calls.append(1))
    assert calls == [] and not (tmp_path / "ck.pt").exists()
    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    assert main(["run", str(config), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "has 1.0 kB free" in err, err


def test_expected_sizes_are_a_lower_bound_of_the_files(tmp_path):
    path = tmp_path / "ck.pt"
    make().run(40, checkpoint=path, checkpoint_every=7)
    state, history = expected_sizes(n_weights=18, n_objectives=2, batch_shape=(), samples=20,
                                    iterations=40, itemsize=4,
                                    rng_bytes=torch.Generator().get_state().numel())
    assert history == (path.parent / "ck.pt.history").stat().st_size == 32 * 6 * 2 * 8
    assert 0.5 * path.stat().st_size < state <= path.stat().st_size


# ------------------------------------------------------------------ re-runs
def test_a_fresh_run_at_an_existing_checkpoint_is_refused_unless_asked(tmp_path):
    path = tmp_path / "ck.pt"
    make().run(5, checkpoint=path)
    written = path.read_bytes(), (tmp_path / "ck.pt.history").read_bytes()
    calls = []
    with pytest.raises(FileExistsError, match=r"the checkpoint .*ck.pt holds a run of 5 "
                                              r"iterations, which a fresh run would replace: "
                                              r"pass resume=True to continue it, or "
                                              r"overwrite=True to replace it"):
        make().run(3, checkpoint=path, callback=lambda info: calls.append(1))
    assert calls == [] and (path.read_bytes(), (tmp_path / "ck.pt.history").read_bytes()) \
        == written
    assert same_run(make().run(3, checkpoint=path, overwrite=True), make().run(3))
    assert load_checkpoint(path).iteration == 3
    with pytest.raises(ValueError, match="resume=True continues the checkpoint and "
                                         "overwrite=True replaces it"):
        make().run(3, checkpoint=path, resume=True, overwrite=True)
    with pytest.raises(ValueError, match="overwrite need a checkpoint file"):
        make().run(3, overwrite=True)
    (tmp_path / "junk.pt").write_bytes(b"junk")  # not a checkpoint: still not replaced
    with pytest.raises(FileExistsError, match=r"junk.pt exists \(not a readable checkpoint\)"):
        make().run(3, checkpoint=tmp_path / "junk.pt")
    assert (tmp_path / "junk.pt").read_bytes() == b"junk"


def test_cli_a_re_run_without_resume_is_refused_and_overwrite_replaces(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 0
    kept = (out / "checkpoint.pt").read_bytes()
    capsys.readouterr()
    assert main(["run", str(config), "--out", str(out), "--iterations", "2"]) == 1
    err = capsys.readouterr().err
    assert err == (f"torch-rwpo: error: the checkpoint {out / 'checkpoint.pt'} holds a run of 6 "
                   f"iterations, which a fresh run would replace: pass --resume to continue "
                   f"it, or --overwrite to replace it\n")
    assert (out / "checkpoint.pt").read_bytes() == kept
    assert main(["run", str(config), "--out", str(out), "--iterations", "2",
                 "--overwrite"]) == 0
    assert load_checkpoint(out / "checkpoint.pt").iteration == 2
    with pytest.raises(SystemExit) as usage:
        main(["run", str(config), "--out", str(out), "--resume", "--overwrite"])
    assert usage.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_cli_demo_twice_into_the_same_folder_works(tmp_path, capsys):
    out = tmp_path / "demo"
    argv = ["demo", "--out", str(out), "--iterations", "2", "--samples", "16"]
    assert main(argv) == 0
    assert main([*argv[:-3], "3", "--samples", "16"]) == 0  # replaces the demo's own files
    assert load_checkpoint(out / "checkpoint.pt").iteration == 3


# ------------------------------------------------------------------ symbolic links
def test_a_symlinked_checkpoint_or_history_is_refused_and_its_target_untouched(tmp_path):
    target = victim(tmp_path)
    for name in ("ck.pt", "ck.pt.history"):
        folder = tmp_path / name.replace(".", "_")
        folder.mkdir()
        (folder / name).symlink_to(target)
        with pytest.raises(ValueError, match=r"is a symbolic link \(to .*precious.txt\), and "
                                             r"torch_rwpo never writes through links"):
            make().run(3, checkpoint=folder / "ck.pt", overwrite=True)
        assert target.read_text() == "keep me"


def test_a_history_link_planted_mid_run_is_never_written_through(tmp_path):
    target = victim(tmp_path)
    path = tmp_path / "ck.pt"
    log = tmp_path / "ck.pt.history"

    def plant(info):
        if info.iteration == 20:  # after the checkpoint at 16, before the one at 32
            log.unlink()
            log.symlink_to(target)

    with pytest.raises(CheckpointWriteError, match=r"is a symbolic link .*; the last good "
                                                   r"checkpoint is .* \(16 iterations\)") as e:
        make().run(40, checkpoint=path, checkpoint_every=16, callback=plant)
    assert target.read_text() == "keep me" and e.value.result.iterations == 32


def test_planted_temporary_files_are_never_written_through(tmp_path, monkeypatch):
    """A link at the temporary name of the previous version (``.ck.pt.<pid>.tmp``) and at
    the next random one: neither target is touched, the checkpoint is written."""
    target = victim(tmp_path)
    path = tmp_path / "ck.pt"
    (tmp_path / f".ck.pt.{os.getpid()}.tmp").symlink_to(target)
    names = iter(["aaaa", "aaaa", "bbbb"] + [f"{i:04x}" for i in range(1000)])
    monkeypatch.setattr(files.secrets, "token_hex", lambda n: next(names))
    (tmp_path / f".ck.pt.{os.getpid()}.aaaa.tmp").symlink_to(target)
    make().run(4, checkpoint=path, checkpoint_every=1)
    assert target.read_text() == "keep me" and load_checkpoint(path).iteration == 4
    assert (tmp_path / f".ck.pt.{os.getpid()}.aaaa.tmp").is_symlink()  # not ours: left


def test_a_symlinked_result_is_refused_and_a_written_file_replaces_a_link(tmp_path):
    target = victim(tmp_path)
    result = make().run(2)
    (tmp_path / "result.pt").symlink_to(target)
    with pytest.raises(ValueError, match="result to .*result.pt: it is a symbolic link"):
        save_result(result, tmp_path / "result.pt")
    (tmp_path / "figure.png").symlink_to(target)
    files.atomic_write(tmp_path / "figure.png", lambda f: f.write(b"png"))
    assert not (tmp_path / "figure.png").is_symlink()
    assert (tmp_path / "figure.png").read_bytes() == b"png"
    (tmp_path / "log").symlink_to(target)
    with pytest.raises(OSError, match="log: it is a symbolic link"):
        files.open_log(tmp_path / "log")
    assert target.read_text() == "keep me"


def test_cli_a_symlinked_figure_gets_replaced_and_its_target_untouched(tmp_path, capsys):
    target = victim(tmp_path)
    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    out = tmp_path / "out"
    out.mkdir()
    (out / "trajectories.png").symlink_to(target)
    assert main(["run", str(config), "--out", str(out)]) == 0
    assert target.read_text() == "keep me"
    assert not (out / "trajectories.png").is_symlink()
    assert (out / "trajectories.png").read_bytes()[:4] == b"\x89PNG"
    (out / "result.pt").unlink()
    (out / "result.pt").symlink_to(target)
    capsys.readouterr()
    assert main(["run", str(config), "--out", str(out), "--overwrite"]) == 1
    assert "it is a symbolic link" in capsys.readouterr().err
    assert target.read_text() == "keep me"


# ------------------------------------------------------------------ NaN and relevances
class Flaky:
    """An objective that turns NaN once ``broken`` is set (by a callback, mid-run)."""

    def __init__(self):
        self.broken = False
        self.target = torch.tensor([0.5, 0.3, 1.4])

    def __call__(self, traj):
        d = (traj[..., 15, :] - self.target).norm(dim=-1)
        return d + float("nan") if self.broken else d


def test_an_objective_that_turns_nan_keeps_the_good_iterations(tmp_path):
    path = tmp_path / "ck.pt"
    flaky = Flaky()

    def breaks(info):
        if info.iteration == 19:
            flaky.broken = True

    with pytest.raises(ValueError, match=r"returned NaN/Inf at iteration 20: .*; the 20 good "
                                         r"iterations before it are saved in the checkpoint"):
        make(extra=[flaky]).run(40, checkpoint=path, callback=breaks)
    saved = load_checkpoint(path)
    assert saved.iteration == 20
    reference = make(extra=[Flaky()]).run(20)
    assert torch.equal(saved.mean, reference.promp.mean)
    flaky.broken = False  # the resumed run continues exactly where the good ones ended
    resumed = make(extra=[flaky]).run(25, checkpoint=path, resume=True)
    assert same_run(resumed, make(extra=[Flaky()]).run(25))


def test_an_objective_that_raises_mid_run_keeps_the_good_iterations(tmp_path):
    class Raising(Flaky):
        def __call__(self, traj):
            if self.broken:
                raise RuntimeError("the simulator went away")
            return super().__call__(traj)

    path = tmp_path / "ck.pt"
    raising = Raising()

    def breaks(info):
        if info.iteration == 6:
            raising.broken = True

    with pytest.raises(RuntimeError, match="the simulator went away") as err:
        make(extra=[raising]).run(40, checkpoint=path, callback=breaks)
    assert any("the 7 good iterations before it are saved" in n for n in err.value.__notes__)
    assert load_checkpoint(path).iteration == 7


class Constant(Relevance):
    """A user strategy returning one value everywhere, or a tensor of another shape."""

    def __init__(self, value, shape=None, on_call=1):
        self.value, self.shape, self.on_call, self.calls = value, shape, on_call, 0

    def __repr__(self) -> str:  # what the fingerprint sees: the same for every value
        return "Constant()"

    def __call__(self, mean, var, evaluate, *, n_objectives, **kw):
        self.calls += 1
        value = self.value if self.calls >= self.on_call else 0.5
        return torch.full(self.shape or (n_objectives, *mean.shape), value, dtype=mean.dtype)


@pytest.mark.parametrize(("value", "shape", "message"), [
    (1.5, None, r"Constant returned a relevance 1.5 at objective 0, weight 0 \(36 of 36 values "
                r"outside \[0, 1\]\)"),
    (2.0, None, r"Constant returned a relevance 2 at objective 0, weight 0"),
    (-0.1, None, r"Constant returned a relevance -0.1 at objective 0"),
    (float("nan"), None, r"Constant returned a relevance nan .* values NaN/Inf"),
    (0.5, (2, 17), r"Constant returned relevances of shape \(2, 17\), expected \(O, \*batch, "
                   r"N\) = \(2, 18\)"),
])
def test_bad_relevances_are_refused_naming_the_strategy(tmp_path, value, shape, message):
    path = tmp_path / "ck.pt"
    with pytest.raises(ValueError, match=message):
        make(relevance=Constant(value, shape)).run(5, checkpoint=path)
    assert not path.exists()  # nothing that resume would refuse


def test_bad_relevances_recomputed_mid_run_keep_a_checkpoint_that_resumes(tmp_path):
    path = tmp_path / "ck.pt"
    with pytest.raises(ValueError, match=r"Constant returned a relevance 1.5 .*; the 4 good "
                                         r"iterations before it are saved"):
        make(relevance=Constant(1.5, on_call=2), relevance_every=4).run(10, checkpoint=path)
    assert load_checkpoint(path).iteration == 4  # a checkpoint that loads
    resumed = make(relevance=Constant(0.5), relevance_every=4).run(4, checkpoint=path,
                                                                   resume=True)
    assert resumed.iterations == 4


def test_check_relevances_names_type_device_and_task():
    strategy = Constant(0.5)
    mean = torch.zeros(2, 3, 4)
    with pytest.raises(TypeError, match="Constant must return a real floating-point tensor"):
        check_relevances([[0.5]], strategy, n_objectives=1, mean=mean)
    with pytest.raises(TypeError, match="got torch.int64"):
        check_relevances(torch.ones(1, 2, 3, 4, dtype=torch.long), strategy, n_objectives=1,
                         mean=mean)
    bad = torch.full((1, 2, 3, 4), 0.5)
    bad[0, 1, 2, 3] = 1.25
    with pytest.raises(ValueError, match=r"1.25 at objective 0, weight 3, task \(1, 2\) \(1 of "
                                         r"24 values"):
        check_relevances(bad, strategy, n_objectives=1, mean=mean)
    ok = torch.full((1, 2, 3, 4), 0.5, dtype=torch.float64)
    assert check_relevances(ok, strategy, n_objectives=1, mean=mean).dtype == torch.float32
