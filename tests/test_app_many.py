"""Many tasks: task sets, batches, executors, durable shards, reruns and killed runs."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from optional_deps import require

from torch_rwpo.app.cli import main
from torch_rwpo.app.many import Task, batches, read_results, read_tasks, solve_many, write_tasks
from torch_rwpo.app.many import solve as many_solve
from torch_rwpo.app.many.command import run_many
from torch_rwpo.app.many.shards import write_shard
from torch_rwpo.app.many.solutions import read_solutions
from torch_rwpo.app.many.taskset import iiwa_task_set
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.promp import ProMP
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.rwpo import RWPO
from torch_rwpo.tasks.scenarios import cartesian_scenario

ROOT = Path(__file__).resolve().parents[1]
#: Seconds after which a subprocess that neither wrote a shard nor ended counts as hung: a
#: guard against a test that never returns, far above any run here, not a claim on speed.
HANG_GUARD_S = 900.0
SETTINGS = {"iterations": 3, "samples": 12, "n_steps": 20, "relevance_samples": 100,
            "n_basis": 6, "length": 0.0, "jerk": 0.0}
PHASES = (0.0, None, 1.0)


def cartesian_tasks(n: int, settings=SETTINGS) -> list[Task]:
    """n variants of the 3D Cartesian task (no robot), task i with seed 100 + i."""
    base = cartesian_scenario(seed=0).via_points
    return [Task(id=f"c{i:02d}", seed=100 + i, via_points=(base + 0.01 * i).tolist(),
                 phases=PHASES, robot=None, demos={"scenario": "cartesian", "seed": 0},
                 settings=dict(settings)) for i in range(n)]


def stable(records: dict) -> dict:
    """The records without their timings, which are all that differs between runs."""
    return {i: {k: v for k, v in r.items() if k != "seconds"} for i, r in records.items()}


def assert_same(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for i in a:
        ra, rb = stable({i: a[i]})[i], stable({i: b[i]})[i]
        assert ra.keys() == rb.keys()
        for key in ra:
            if isinstance(ra[key], dict):  # the report, the clearance
                assert ra[key].keys() == rb[key].keys()
                for k, v in ra[key].items():
                    assert (torch.equal(v, rb[key][k]) if isinstance(v, torch.Tensor)
                            else v == rb[key][k]), (i, k)
            elif isinstance(ra[key], torch.Tensor):
                assert torch.equal(ra[key], rb[key]), (i, key)
            else:
                assert ra[key] == rb[key], (i, key)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Six tasks solved in this process in one batch: the records every other way of
    solving them must reproduce."""
    out = tmp_path_factory.mktemp("reference")
    outcome = solve_many(cartesian_tasks(6), out, batch_size=6)
    assert sorted(outcome.solved) == [f"c{i:02d}" for i in range(6)] and not outcome.failed
    return outcome.records


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_a_task_set_round_trips(tmp_path, suffix):
    if suffix == ".parquet":
        require("pyarrow", "parquet")
    tasks = cartesian_tasks(3)
    path = write_tasks(tasks, tmp_path / f"tasks{suffix}")
    assert read_tasks(path) == tasks


def test_bad_task_lines_are_named(tmp_path):
    good = json.dumps(cartesian_tasks(1)[0].to_dict())
    cases = [("{not json", "line 1: not JSON"),
             (good + "\n" + good, "line 2: the id 'c00' is taken"),
             (good.replace('"phases": [0.0, null, 1.0]', '"phases": [0.0, 1.0]'),
              "line 1: task 'c00': phases must have one entry per via point"),
             (good.replace('"seed": 100', '"seed": -1'), "seed must be an int >= 0"),
             (good.replace('"robot": null', '"robot": "ur5"'), "robot must be one of")]
    for text, match in cases:
        path = tmp_path / "bad.jsonl"
        path.write_text(text + "\n")
        with pytest.raises(ValueError, match=match):
            read_tasks(path)


def test_batches_hold_compatible_tasks_in_order():
    tasks = cartesian_tasks(5)
    other = Task(id="x", seed=1, via_points=tasks[0].via_points, phases=(0.0, 0.5, 1.0),
                 robot=None, demos={"scenario": "cartesian", "seed": 0}, settings=SETTINGS)
    groups = batches([tasks[0], other, *tasks[1:]], 2)
    assert [[t.id for t in g] for g in groups] == [["c00", "c01"], ["c02", "c03"], ["c04"],
                                                   ["x"]]
    with pytest.raises(ValueError, match="batch_size"):
        batches(tasks, 0)


def test_a_record_is_the_task_run_alone_with_its_seed(reference):
    """The record of task c03, solved in a batch of six, against RWPO run on that task
    alone (unbatched) with its seed (a sequence of its one generator: per-task streams)."""
    task = cartesian_tasks(6)[3]
    s = task.settings
    promp = ProMP(3, s["n_basis"], cov_floor=s["cov_floor"]).fit(cartesian_scenario(seed=0).demos)
    targets = torch.tensor(task.via_points)
    opt = RWPO(promp, [ViaPoint(targets[i], phase=ph) for i, ph in enumerate(PHASES)],
               samples=s["samples"], n_steps=s["n_steps"], beta=s["beta"],
               relevance=PCCRelevance(samples=s["relevance_samples"]),
               penalties=Penalties(length=s["length"], jerk=s["jerk"]),
               generator=[torch.Generator().manual_seed(task.seed)])
    with pytest.warns(Warning):  # three iterations reach nothing
        alone = opt.run(s["iterations"])
    record = reference["c03"]
    assert torch.equal(record["mean"], alone.promp.mean)
    assert torch.equal(record["var"], torch.diagonal(alone.promp.cov))
    assert torch.equal(record["report"]["distance"], alone.report.distance)
    assert record["seed"] == 103 and record["fingerprint"].startswith("sha256:")


def test_records_do_not_depend_on_the_batches(reference, tmp_path):
    """(A process pool's records: the killed worker's test below.)"""
    small = solve_many(cartesian_tasks(6), tmp_path, batch_size=4)  # batches of 4 and 2
    assert_same(small.records, reference)
    assert len(list(tmp_path.glob("shard-*.pt"))) == 2


def test_an_iiwa_record_does_not_depend_on_its_batch_and_batches_share_one_robot(tmp_path):
    """iiwa tasks (forward kinematics): task 1 in a batch of three and alone, in one
    process whose batches share the robot; its kernel is eager whatever the batch size
    (``compile_mode="never"``: "auto" would compile it in the middle of a large batch), or
    compiled for every batch, a robot of its own."""
    settings = {"iterations": 2, "samples": 12, "n_steps": 12, "relevance_samples": 32}
    tasks = iiwa_task_set(3, settings=settings)
    (tmp_path / "batch").mkdir()
    (tmp_path / "alone").mkdir()
    batch = {r["id"]: r for r in many_solve.solve_batch(tasks, tmp_path / "batch")}
    alone = {r["id"]: r for r in many_solve.solve_batch(tasks[1:2], tmp_path / "alone")}
    assert_same({"iiwa-000001": alone["iiwa-000001"]}, {"iiwa-000001": batch["iiwa-000001"]})
    assert not torch.equal(batch["iiwa-000000"]["mean"], batch["iiwa-000001"]["mean"])
    eager = many_solve._robot("iiwa14")
    assert eager is many_solve._robot("iiwa14") and eager.compile_mode == "never"
    compiled = many_solve._robot("iiwa14", compiled=True)
    assert compiled is not eager and compiled.compile_mode == "always"
    with pytest.raises(ValueError, match="robot must be 'iiwa14'"):
        many_solve._robot("ur5")


def test_solve_many_hands_the_kernel_choice_to_every_batch(tmp_path, monkeypatch):
    """``compiled_kinematics`` reaches the robot of each batch (the eager robot stands in
    for the compiled one here: compiling takes seconds to minutes)."""
    asked = []

    def robot(name, *, compiled=False):
        asked.append((name, compiled))
        return eager(name)

    eager = many_solve._robot
    monkeypatch.setattr(many_solve, "_robot", robot)
    settings = {"iterations": 1, "samples": 12, "n_steps": 12, "relevance_samples": 16}
    outcome = solve_many(iiwa_task_set(3, settings=settings), tmp_path, batch_size=2,
                         compiled_kinematics=True)
    assert not outcome.failed and len(outcome.solved) == 3
    assert asked == [("iiwa14", True), ("iiwa14", True)]  # batches of 2 and 1


def test_a_rerun_skips_done_tasks_and_a_failing_batch_is_reported(reference, tmp_path):
    tasks = cartesian_tasks(4)
    # 2D via points for a 3D ProMP: its batch fails, the others do not
    broken = Task(id="broken", seed=1, via_points=((0.0, 0.0), (0.1, 0.1), (0.2, 0.2)),
                  phases=PHASES, robot=None, demos={"scenario": "cartesian", "seed": 0},
                  settings=SETTINGS)
    first = solve_many(tasks[:2], tmp_path, batch_size=2)
    assert sorted(first.solved) == ["c00", "c01"]
    seen = []
    second = solve_many([*tasks, broken], tmp_path, batch_size=2,
                        on_done=lambda records, ids, error: seen.append((ids, error)))
    assert second.skipped == ["c00", "c01"] and sorted(second.solved) == ["c02", "c03"]
    assert list(second.failed) == ["broken"] and "ValueError" in second.failed["broken"]
    assert sorted(ids[0] for ids, _ in seen) == ["broken", "c02"]
    assert_same({i: second.records[i] for i in second.records},
                {i: reference[i] for i in ("c00", "c01", "c02", "c03")})


def test_ray_gives_the_records_of_this_process(reference, tmp_path):
    require("ray", "ray")
    from torch_rwpo.app.many.ray_executor import RayExecutor

    before = signal.getsignal(signal.SIGTERM)
    executor = RayExecutor(num_cpus=2)  # a local cluster of this test's own
    try:
        outcome = solve_many(cartesian_tasks(6), tmp_path, batch_size=3, executor=executor)
    finally:
        executor.shutdown()
    assert not outcome.failed
    assert_same(outcome.records, reference)
    # Ray's own SIGTERM handler (an exit) goes with its local cluster: a later run in this
    # process handles SIGTERM itself again (it killed this test suite when it stayed)
    assert signal.getsignal(signal.SIGTERM) is before


def test_dask_gives_the_records_of_this_process(reference, tmp_path, capsys):
    """A local Dask cluster of two one-thread worker processes, started here
    (``DaskExecutor``: ``LocalCluster(n_workers=2, threads_per_worker=1, processes=True)``
    on 127.0.0.1): through the executor, through a ``Client`` handed to solve_many, and
    through ``torch-rwpo many --dask ADDRESS`` (its ``main``)."""
    distributed = require("distributed", "dask")
    from torch_rwpo.app.many.dask_executor import DaskExecutor

    handlers = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    environ = dict(os.environ)
    executor = DaskExecutor(n_workers=2)
    try:
        # the workers: one OpenMP thread, glibc's own memory trimming (Dask's 65536 made
        # torch several times slower)
        assert executor.submit(os.environ.get, "OMP_NUM_THREADS").result() == "1"
        assert executor.submit(os.environ.get, "MALLOC_TRIM_THRESHOLD_").result() is None
        runs = {"executor": solve_many(cartesian_tasks(6), tmp_path / "executor",
                                       batch_size=3, executor=executor)}
        with distributed.Client(executor.address) as client:
            runs["client"] = solve_many(cartesian_tasks(6), tmp_path / "client",
                                        batch_size=2, executor=client)
            assert client.status == "running"  # solve_many leaves a client handed over open
        path = write_tasks(cartesian_tasks(6), tmp_path / "tasks.jsonl")
        code = main(["many", str(path), "--out", str(tmp_path / "cli"), "--dask",
                     executor.address, "--batch-size", "4"])
        assert code == 0 and f"6 solved now in Dask ({executor.address})" in \
            capsys.readouterr().out
        assert executor.submit(os.getpid).result() > 0  # the command left the cluster up
    finally:
        executor.shutdown()
    for outcome in runs.values():
        assert not outcome.failed
        assert_same(outcome.records, reference)
    assert_same(read_results(tmp_path / "cli"), reference)
    # unlike ray.init, Dask leaves this process's signal handlers as they were, and the
    # variables its nannies set here (OMP_NUM_THREADS=1, ...) are gone with the cluster
    # (but for distributed.proctitle's mark of the process that imported it)
    assert {s: signal.getsignal(s) for s in handlers} == handlers
    assert {k: v for k, v in os.environ.items() if k != "__DASK_PARENT_PID"} == environ


def test_an_executor_must_be_one(tmp_path, capsys):
    with pytest.raises(TypeError, match="executor must be a concurrent.futures.Executor or "
                                        "a Dask Client, got str"):
        solve_many(cartesian_tasks(1), tmp_path, executor="local")
    path = write_tasks(cartesian_tasks(1), tmp_path / "tasks.jsonl")
    assert main(["many", str(path), "--ray", "local", "--dask", "local"]) == 1
    assert "give --ray or --dask, not both" in capsys.readouterr().err
    require("distributed", "dask")
    from torch_rwpo.app.many.dask_executor import DaskExecutor

    with pytest.raises(ValueError, match="retries must be an int >= 0, got -1"):
        DaskExecutor(retries=-1)  # refused before a cluster starts

    class Lookalike:
        def get_executor(self):
            return None

    with pytest.raises(TypeError, match="address must be a scheduler's address .* got "
                                        "Lookalike"):
        solve_many(cartesian_tasks(1), tmp_path, executor=Lookalike())


def test_solutions_are_the_records_beside_their_tasks_targets(reference, tmp_path):
    """The reference's records of c00-c03 in a shard (c01 marked as having reached every
    via point, which none of the three-iteration runs did), read beside the task set."""
    tasks = cartesian_tasks(6)
    records = [dict(reference[i]) for i in ("c00", "c01", "c02", "c03")]
    records[1]["report"] = {**records[1]["report"],
                            "reached": torch.ones(3, dtype=torch.bool)}
    assert not any(bool(r["report"]["reached"].any()) for r in records[::2])
    write_shard(tmp_path, records)
    solutions = read_solutions(tasks[::-1], tmp_path)  # the tasks' order; c04, c05 unsolved
    assert solutions.ids == ("c03", "c02", "c01", "c00")
    for k, i in enumerate(solutions.ids):
        assert torch.equal(solutions.mean[k], reference[i]["mean"])
        assert torch.equal(solutions.var[k], reference[i]["var"])
        task = tasks[int(i[1:])]
        assert torch.equal(solutions.targets[k], torch.tensor(task.via_points))
    assert read_solutions(tasks, tmp_path, reached_only=True).ids == ("c01",)
    changed = [Task(**{**t.to_dict(), "seed": t.seed + 1}) for t in tasks]
    with pytest.raises(ValueError, match="task 'c00' .* another definition of the task"):
        read_solutions(changed, tmp_path)
    with pytest.raises(ValueError, match="no solutions of these tasks"):
        read_solutions(tasks[4:], tmp_path)
    with pytest.raises(ValueError, match="that reached every via point"):
        read_solutions(tasks[2:], tmp_path, reached_only=True)


def _command(tasks: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "torch_rwpo", "many", str(tasks), "--out", str(out),
            "--batch-size", "1", *extra]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}


def _wait_for_shard(proc, out: Path) -> None:
    """Until ``proc`` has written its first shard; fails if it ends first or hangs."""
    end = time.monotonic() + HANG_GUARD_S
    while not list(out.glob("shard-*.pt")):
        assert proc.poll() is None, proc.communicate()
        if time.monotonic() > end:
            pytest.fail(f"hung: no shard written and the run did not end in {HANG_GUARD_S:g} s")
        time.sleep(0.05)


def _children(pid: int) -> list[int]:
    """The spawned worker processes of ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (entry / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmd:
            found.append(int(entry.name))
    return found


@pytest.mark.parametrize("victim", ["driver", "worker"])
def test_a_killed_run_resumes_to_the_records_of_an_uninterrupted_one(reference, tmp_path,
                                                                     victim):
    if not Path("/proc").is_dir():
        pytest.skip("needs /proc to find the worker processes")
    path = write_tasks(cartesian_tasks(6), tmp_path / "tasks.jsonl")
    out = tmp_path / "out"
    extra = ("--workers", "2") if victim == "worker" else ()
    proc = subprocess.Popen(_command(path, out, *extra), env=_env(), cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_for_shard(proc, out)
        if victim == "driver":
            proc.send_signal(signal.SIGKILL)
        else:
            workers = _children(proc.pid)
            assert workers
            os.kill(workers[0], signal.SIGKILL)
        proc.communicate(timeout=HANG_GUARD_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode in (-signal.SIGKILL, 0, 1)
    partial = read_results(out)
    assert partial and set(partial) <= set(reference)
    again = subprocess.run(_command(path, out), env=_env(), cwd=tmp_path, capture_output=True,
                           text=True, timeout=HANG_GUARD_S)
    assert again.returncode == 0, again.stderr
    assert "done before" in again.stdout and "via point 0 (phase 0)" in again.stdout
    assert_same(read_results(out), reference)


def test_the_summary_counts_reached_via_points(reference, tmp_path, capsys):
    path = write_tasks(cartesian_tasks(6), tmp_path / "tasks.jsonl")
    out = tmp_path / "out"
    solve_many(cartesian_tasks(6), out, batch_size=6)
    assert run_many(path, out=out, progress=False) == 0
    text = capsys.readouterr().out
    assert "6 tasks, 0 solved now in this process, 6 done before, 0 failed" in text
    reached = sum(bool(r["report"]["reached"][1]) for r in reference.values())
    assert f"via point 1 (closest point)  {reached}/6" in text


IIWA_SETTINGS = {"iterations": 2, "samples": 8, "n_steps": 12, "relevance_samples": 50,
                 "n_basis": 6}


def iiwa_tasks(n: int, prefix: str, **scene) -> list[Task]:
    """n variants of the iiwa table task, with the task-set keys ``scene`` (and
    ``clearance``) given."""
    return [Task(**{**t.to_dict(), "id": f"{prefix}{i}", **scene})
            for i, t in enumerate(iiwa_task_set(n, settings=IIWA_SETTINGS))]


def test_a_scene_adds_its_clearance_to_each_tasks_costs(tmp_path, capsys):
    plain = iiwa_tasks(1, "plain")
    zero = iiwa_tasks(1, "zero", scene="table", clearance={"weight": 0.0})
    # the iiwa's wrist capsules (links 5 and 7) come within 7.5 mm of each other: with its
    # self pairs and no obstacles, a margin of 2 cm costs something in every update
    selfish = iiwa_tasks(2, "self", scene="empty", clearance={"self_collision": True,
                                                              "weight": 100.0})
    assert len(batches(plain + zero + selfish, 2)) == 3  # one scene per batch
    records = solve_many(plain + zero + selfish, tmp_path / "a", batch_size=2).records
    p, z, h = records["plain0"], records["zero0"], records["self0"]
    # weight 0: the same run, bit for bit (the cost adds exactly 0), and the report
    assert torch.equal(z["mean"], p["mean"]) and torch.equal(z["var"], p["var"])
    assert "clearance" not in p
    assert z["clearance"]["links"][1:] == tuple(f"iiwa_link_{k}" for k in range(1, 8))
    assert z["clearance"]["path_clearance"].shape == (8,)
    # the cost reaches RWPO's updates: another mean
    assert not torch.equal(h["mean"], p["mean"])
    # a task's record does not depend on its batch, with a scene too
    alone = solve_many(selfish[1:], tmp_path / "b").records
    assert_same(alone, {"self1": records["self1"]})
    path = write_tasks(plain + zero + selfish, tmp_path / "tasks.jsonl")
    assert run_many(path, out=tmp_path / "a", progress=False) == 0
    assert "clearance of the mean trajectories: " in capsys.readouterr().out


def test_scene_keys_of_a_task_set_round_trip_and_mistakes_are_named(tmp_path):
    from torch_rwpo.collision.scene import SCENES

    (tmp_path / "scenes").mkdir()
    mine = tmp_path / "scenes" / "mine.xml"
    mine.write_text((SCENES / "table.xml").read_text())
    line = iiwa_tasks(1, "t")[0].to_dict()
    path = tmp_path / "tasks.jsonl"
    path.write_text(json.dumps({**line, "scene": "scenes/mine.xml",
                                "clearance": {"margin": 0.05}}) + "\n")
    (task,) = read_tasks(path)
    assert task.scene == str(mine.resolve())  # relative to the task set's file
    assert task.clearance == {"margin": 0.05, "weight": 1.0, "substeps": 1,
                              "self_collision": False}
    for suffix in (".jsonl", ".parquet"):
        if suffix == ".parquet":
            require("pyarrow", "parquet")
        tasks = [task, iiwa_tasks(1, "u")[0]]
        assert read_tasks(write_tasks(tasks, tmp_path / f"again{suffix}")) == tasks
    cases = [({"scene": "kitchen"}, "line 1: task 't0': scene: 'kitchen' is neither a "
                                    "built-in scene"),
             ({"scene": "table", "robot": None, "via_points": [[0.0, 0.0, 0.0]] * 3},
              "scene needs a robot"),
             ({"clearance": {"margin": 0.1}}, "clearance needs the key 'scene'"),
             ({"scene": "table", "clearance": {"gap": 0.1}}, r"unknown clearance keys \['gap'\]"),
             ({"scene": "table", "clearance": {"margin": -1}},
              "clearance.margin must be a number >= 0, got -1"),
             ({"scene": "table", "clearance": {"substeps": 0}},
              "clearance.substeps must be an integer >= 1"),
             ({"scene": "table", "clearance": {"self_collision": "yes"}},
              "clearance.self_collision must be true or false"),
             ({"scene": 3}, "scene must be a built-in scene name or a MuJoCo scene file")]
    for change, match in cases:
        path.write_text(json.dumps({**line, **change}) + "\n")
        with pytest.raises(ValueError, match=match):
            read_tasks(path)
