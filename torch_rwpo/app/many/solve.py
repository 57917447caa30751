"""Solve many tasks: B-batched RWPO per batch, on any ``concurrent.futures.Executor``.

:func:`solve_many` groups the tasks not yet done into batches
(:func:`~torch_rwpo.app.many.taskset.batches`) and submits :func:`solve_batch` once per
batch to the executor: none runs them one after the other in this process; a
``ProcessPoolExecutor`` spreads them over one machine's cores; Ray
(:class:`~torch_rwpo.app.many.ray_executor.RayExecutor`) or Dask (a ``distributed.Client``,
or :class:`~torch_rwpo.app.many.dask_executor.DaskExecutor`) over many machines. The
executor schedules, places and retries; each batch writes its own shard
(:mod:`~torch_rwpo.app.many.shards`) where it ran, so a batch is saved even if the driver
is killed after submitting it.

Every task draws from its own random stream (:class:`~torch_rwpo.streams.TaskGenerators`):
its record is bit for bit the same whatever batch, worker or executor solved it (float32),
for one choice of ``compiled_kinematics``. The robot is built once per process and that
choice, and its kinematics kernel is one for every batch size: eager, or compiled for
every batch (``compiled_kinematics``), never switched in the middle of a run.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import torch

from torch_rwpo.app.many.shards import done_ids, read_results, write_shard
from torch_rwpo.app.many.taskset import Task, batches
from torch_rwpo.runs._digest import content_digest

__all__ = ["ManyOutcome", "solve_batch", "solve_many"]


@dataclass
class ManyOutcome:
    """What :func:`solve_many` did.

    Attributes
    ----------
    records : dict
        Every task's record in ``out`` (this run's and earlier ones'), by id.
    solved, skipped : list of str
        Ids solved by this call, and those already done before it.
    failed : dict
        Id -> the error of its batch (``"TypeName: message"``), for tasks without a record.
    """

    records: dict = field(default_factory=dict)
    solved: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    failed: dict = field(default_factory=dict)


@functools.cache
def _robot(name: str, *, compiled: bool = False):
    """The robot ``name`` (``"iiwa14"``) of the tasks of this process, built on the first
    call and shared by every later batch with the same ``compiled``.

    Its fused kinematics kernel runs eagerly (``compile_mode="never"``), or under
    ``torch.compile`` for every call that needs no gradient (``compiled``:
    ``compile_mode="always"``; the first call compiles, seconds, or loads the kernel from
    inductor's cache). Either way every batch size takes the same kernel, whose results
    do not depend on the size of the call: ``compile_mode="auto"`` would switch to the
    compiled kernel after its ``compile_after`` configurations, in the middle of a large
    batch, and round that batch's tasks otherwise than the same tasks alone.
    """
    from torch_rwpo.kinematics import Kinematics

    if name != "iiwa14":
        raise ValueError(f"robot must be 'iiwa14', got {name!r}")
    return Kinematics.iiwa14(compile_mode="always" if compiled else "never")


def _promp(task: Task, kinematics):
    """The task's ProMP, fitted to its demonstrations (the same for its whole batch)."""
    from torch_rwpo.promp import ProMP
    from torch_rwpo.tasks.iiwa import iiwa_table_scenario
    from torch_rwpo.tasks.scenarios import cartesian_scenario

    if isinstance(task.demos, dict):
        seed = int(task.demos.get("seed", 0))
        if task.demos["scenario"] == "iiwa_table":
            if kinematics is None:
                raise ValueError(f"task {task.id!r}: the iiwa_table demonstrations need "
                                 f"robot = 'iiwa14'")
            demos = iiwa_table_scenario(kinematics, seed=seed).demos
        else:
            demos = cartesian_scenario(seed=seed).demos
    else:
        demos = [torch.tensor(d, dtype=torch.get_default_dtype()) for d in task.demos]
    s = task.settings
    return ProMP(demos[0].shape[-1], int(s["n_basis"]), cov_floor=float(s["cov_floor"])).fit(demos)


def _clearance(task: Task, kinematics):
    """The :class:`~torch_rwpo.collision.objective.Clearance` of the task's scene (None
    without one), the same for its whole batch: the robot's self-collision pairs drawn
    with seed 0 (a property of the robot, not of the task's random stream)."""
    if task.scene is None:
        return None
    from torch_rwpo.app.scene import clearance_for, load_scene

    scene = load_scene(task.scene, what=f"task {task.id!r}: scene", dtype=kinematics.dtype)
    return clearance_for(kinematics, scene, seed=0, **task.clearance)


def fingerprint(task: Task) -> str:
    """The SHA-256 of everything that determines the task's result (all but its id)."""
    return "sha256:" + content_digest({k: v for k, v in task.to_dict().items() if k != "id"})


def solve_batch(tasks: Sequence[Task], out, *, compiled_kinematics: bool = False
                ) -> list[dict]:
    """Solve tasks of one batch (one :meth:`~Task.batch_key`) as one B-batched RWPO run,
    each task with its own random stream, and write their shard into ``out``.

    ``compiled_kinematics``: the robot's forward kinematics through its compiled kernel
    (the robot is built once per process for either choice). A task's record is then the
    same bits in every batch as well; its positions differ from the eager kernel's by
    rounding (up to ~2e-7 m), which the optimisation amplifies (docs/performance.md).

    Returns the records written (:mod:`~torch_rwpo.app.many.shards`).
    """
    import warnings

    from torch_rwpo.objectives import Penalties, ViaPoint
    from torch_rwpo.relevance import PCCRelevance
    from torch_rwpo.rwpo import RWPO
    from torch_rwpo.streams import TaskGenerators

    tasks = list(tasks)
    if len({t.batch_key() for t in tasks}) != 1:
        raise ValueError("solve_batch takes tasks of one batch (see taskset.batches)")
    start = time.perf_counter()
    first, b = tasks[0], len(tasks)
    kinematics = (None if first.robot is None
                  else _robot(first.robot, compiled=bool(compiled_kinematics)))
    promp = _promp(first, kinematics)
    targets = torch.tensor([t.via_points for t in tasks], dtype=promp.dtype)  # (B, M, P)
    position = None if kinematics is None else kinematics.position
    objectives = [ViaPoint(targets[:, i], phase=phase, map=position)
                  for i, phase in enumerate(first.phases)]
    s = first.settings
    clearance = _clearance(first, kinematics)
    opt = RWPO(promp.expand(b), objectives, samples=int(s["samples"]), beta=float(s["beta"]),
               n_steps=int(s["n_steps"]),
               relevance=PCCRelevance(samples=int(s["relevance_samples"])),
               penalties=Penalties(length=float(s["length"]), jerk=float(s["jerk"]),
                                   map=position,
                                   costs=() if clearance is None else (clearance,)),
               generator=TaskGenerators.from_seeds([t.seed for t in tasks]))
    with warnings.catch_warnings():  # unreached via points are in the records
        warnings.simplefilter("ignore")
        result = opt.run(int(s["iterations"]))
    seconds = (time.perf_counter() - start) / b
    report, mean = result.report, result.promp.mean
    var = torch.diagonal(result.promp.cov, dim1=-2, dim2=-1)
    records = [{"id": t.id, "seed": t.seed, "fingerprint": fingerprint(t),
                "report": {"distance": report.distance[:, k].clone(),
                           "spread": report.spread[:, k].clone(),
                           "tolerance": report.tolerance[:, k].clone(),
                           "reached": report.reached[:, k].clone()},
                "mean": mean[k].clone(), "var": var[k].clone(),
                "iterations": result.iterations, "converged": result.converged,
                "seconds": seconds} for k, t in enumerate(tasks)]
    if clearance is not None:
        paths = result.promp.mean_trajectory(int(s["n_steps"]))  # (B, T, 7)
        for record, path in zip(records, paths, strict=True):
            report = clearance.report(path)
            record["clearance"] = {"links": report.links,
                                   "path_clearance": torch.tensor(report.path_clearance),
                                   "colliding": report.colliding}
    write_shard(out, records)
    return records


def solve_many(tasks: Sequence[Task], out, *, executor: Executor | None = None,
               batch_size: int = 32, compiled_kinematics: bool = False,
               on_done: Callable[[list[dict], list[str], str | None], None] | None = None
               ) -> ManyOutcome:
    """Solve every task of ``tasks`` that has no record in the folder ``out`` yet.

    Parameters
    ----------
    tasks : sequence of Task
        Ids unique.
    out : str or Path
        Folder of the result shards (created); tasks with a record there are skipped.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where the batches run: in this process, one after the other, when None; any
        executor otherwise (``ProcessPoolExecutor``, ``RayExecutor``, ``DaskExecutor``), or
        a Dask client (its scheduler's workers; the client stays open). The workers must
        import torch_rwpo and reach ``out``.
    batch_size : int
        Tasks per batched RWPO run (at most; a batch holds tasks of one batch key).
    compiled_kinematics : bool
        The robot's forward kinematics compiled (:func:`solve_batch`): each process
        compiles it once (or loads it from inductor's cache), for every batch.
    on_done : callable, optional
        Called in this process after each batch with its records, its ids and its error
        (``"TypeName: message"``, or None): for a progress bar.

    Returns
    -------
    ManyOutcome
        A batch that raised (or whose worker died) is in ``failed``, the others go on; a
        rerun solves the failed ones again.
    """
    if executor is not None and not isinstance(executor, Executor):
        if not callable(getattr(executor, "get_executor", None)):
            raise TypeError(f"executor must be a concurrent.futures.Executor or a Dask "
                            f"Client, got {type(executor).__name__}")
        from torch_rwpo.app.many.dask_executor import DaskExecutor

        executor = DaskExecutor(executor)
    ids = [t.id for t in tasks]
    if len(set(ids)) != len(ids):
        raise ValueError("task ids must be unique")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    done = done_ids(out)
    outcome = ManyOutcome(skipped=[i for i in ids if i in done])
    todo = batches([t for t in tasks if t.id not in done], batch_size)

    def finished(batch: list[Task], records: list[dict] | None, error: str | None) -> None:
        batch_ids = [t.id for t in batch]
        if error is None:
            outcome.solved.extend(batch_ids)
        else:
            outcome.failed.update(dict.fromkeys(batch_ids, error))
        if on_done is not None:
            on_done(records or [], batch_ids, error)

    if executor is None:
        for batch in todo:
            try:
                records = solve_batch(batch, out, compiled_kinematics=compiled_kinematics)
            except Exception as err:  # noqa: BLE001 - a failed batch is reported, others go on
                finished(batch, None, f"{type(err).__name__}: {err}")
            else:
                finished(batch, records, None)
    else:
        futures = {executor.submit(solve_batch, batch, str(out),
                                   compiled_kinematics=compiled_kinematics): batch
                   for batch in todo}
        for future in as_completed(futures):
            error = future.exception()
            finished(futures[future], None if error else future.result(),
                     None if error is None else f"{type(error).__name__}: {error}")
    outcome.records = read_results(out)
    return outcome
