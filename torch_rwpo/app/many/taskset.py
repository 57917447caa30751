"""Task sets: one optimisation task per record, in a JSON Lines or Parquet file.

A task is a robot (``"iiwa14"``, or none: via points in the ProMP's own space), where its
ProMP comes from (a built-in scenario's demonstrations, or demonstrations given inline),
its via points and their phases, the RWPO settings and a seed. One JSON object per line::

    {"id": "t0", "seed": 7, "robot": "iiwa14",
     "demos": {"scenario": "iiwa_table", "seed": 0},
     "via_points": [[0.45, -0.35, 0.45], [0.65, 0.0, 0.15], [0.45, 0.35, 0.45]],
     "phases": [0.0, null, 1.0],
     "settings": {"iterations": 40, "samples": 64}}

A task with a robot may name a ``scene`` (``"table"``, ``"empty"`` or a MuJoCo scene file,
relative to the task set's file) and a ``clearance`` object (``margin``, ``weight``,
``substeps``, ``self_collision``; the defaults of the app's ``[clearance]`` table,
:data:`~torch_rwpo.app.scene.CLEARANCE_DEFAULTS`): its RWPO run then adds the
:class:`~torch_rwpo.collision.objective.Clearance` of the robot's collision capsules
against the scene to every update's costs, as ``scene = ...`` does for ``torch-rwpo run``::

    {"id": "t1", "seed": 8, "robot": "iiwa14", "scene": "table",
     "clearance": {"margin": 0.03}, "via_points": ..., "phases": ...}

Parquet files hold the same records, one row per task, with ``demos``, ``settings`` and
``clearance`` as JSON strings. :func:`batches` groups tasks that differ only in their id,
seed and via point targets (the same robot, demonstrations, phases, settings and scene:
one batched RWPO run).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Task", "SETTINGS", "read_tasks", "write_tasks", "batches", "iiwa_task_set"]

#: The RWPO settings a task may give, and their defaults.
SETTINGS = {"iterations": 40, "samples": 64, "n_steps": 50, "beta": 4.0, "n_basis": 21,
            "cov_floor": 0.01, "relevance_samples": 1000, "length": 0.03, "jerk": 20.0}
ROBOTS = ("iiwa14", None)
SCENARIOS = ("iiwa_table", "cartesian")


@dataclass(frozen=True)
class Task:
    """One optimisation task.

    Attributes
    ----------
    id : str
        Unique in its task set.
    seed : int
        Seed of the task's own random stream (>= 0): its result depends on nothing else.
    via_points : tuple of tuple of float
        ``(M, P)``: end-effector positions with a robot (P = 3), else points of the ProMP's
        space (P = D).
    phases : tuple of float or None
        ``(M,)``: each via point's phase, or None (the closest point of the path).
    demos : dict or list
        ``{"scenario": "iiwa_table" | "cartesian", "seed": int}``, or the demonstrations
        themselves: a list of ``(T_i, D)`` nested lists.
    robot : str or None
        ``"iiwa14"``, or None (no forward kinematics).
    settings : dict
        Any of :data:`SETTINGS` (the others take their defaults).
    scene : str or None
        A built-in scene (:data:`~torch_rwpo.app.scene.BUILTIN_SCENES`) or a MuJoCo scene
        file (kept as an absolute path: relative to the current folder here, to the task
        set's file in :func:`read_tasks`), or None (no clearance cost). Needs a robot.
    clearance : dict
        Any of :data:`~torch_rwpo.app.scene.CLEARANCE_DEFAULTS` (the others take their
        defaults); only with a scene.
    """

    id: str
    seed: int
    via_points: tuple
    phases: tuple
    demos: dict | list = field(default_factory=lambda: {"scenario": "iiwa_table", "seed": 0})
    robot: str | None = "iiwa14"
    settings: dict = field(default_factory=dict)
    scene: str | None = None
    clearance: dict | None = None

    def __post_init__(self):
        where = f"task {self.id!r}"
        if not isinstance(self.id, str) or not self.id:
            raise ValueError(f"a task's id must be a non-empty string, got {self.id!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"{where}: seed must be an int >= 0, got {self.seed!r}")
        if self.robot not in ROBOTS:
            raise ValueError(f"{where}: robot must be one of {ROBOTS}, got {self.robot!r}")
        points = tuple(tuple(float(x) for x in p) for p in self.via_points)
        if not points or len({len(p) for p in points}) != 1:
            raise ValueError(f"{where}: via_points must be a non-empty (M, P) list of "
                             f"points of one size, got {self.via_points!r}")
        if not all(math.isfinite(x) for p in points for x in p):
            raise ValueError(f"{where}: via_points must be finite")
        phases = tuple(None if ph is None else float(ph) for ph in self.phases)
        if len(phases) != len(points):
            raise ValueError(f"{where}: phases must have one entry per via point ("
                             f"{len(points)}), got {len(phases)}")
        if any(ph is not None and not 0.0 <= ph <= 1.0 for ph in phases):
            raise ValueError(f"{where}: phases must lie in [0, 1] or be null, got {phases}")
        if isinstance(self.demos, dict):
            if self.demos.get("scenario") not in SCENARIOS:
                raise ValueError(f"{where}: demos must name a scenario of {SCENARIOS} "
                                 f"({{'scenario': ..., 'seed': 0}}) or list the "
                                 f"demonstrations, got {self.demos!r}")
        elif not isinstance(self.demos, list) or not self.demos:
            raise ValueError(f"{where}: demos must be a dict naming a scenario or a "
                             f"non-empty list of (T_i, D) demonstrations")
        unknown = sorted(set(self.settings) - set(SETTINGS))
        if unknown:
            raise ValueError(f"{where}: unknown settings {unknown}; known: {sorted(SETTINGS)}")
        object.__setattr__(self, "via_points", points)
        object.__setattr__(self, "phases", phases)
        object.__setattr__(self, "settings", {**SETTINGS, **self.settings})
        scene, clearance = _scene(self.scene, self.clearance, self.robot, Path.cwd(), where)
        object.__setattr__(self, "scene", scene)
        object.__setattr__(self, "clearance", clearance)

    def to_dict(self) -> dict:
        """The task as plain JSON values (what :func:`write_tasks` writes); ``scene`` and
        ``clearance`` only where it has a scene (so a task without one keeps the record and
        fingerprint it had before tasks could have one)."""
        out = dataclasses.asdict(self)
        out["via_points"] = [list(p) for p in self.via_points]
        out["phases"] = list(self.phases)
        if self.scene is None:
            del out["scene"], out["clearance"]
        return out

    def batch_key(self) -> str:
        """What tasks of one batch share: everything but the id, the seed and the targets."""
        shared = {k: v for k, v in self.to_dict().items() if k not in ("id", "seed",
                                                                         "via_points")}
        shared["point_size"] = len(self.via_points[0])
        return json.dumps(shared, sort_keys=True)


def _scene(scene, clearance, robot, base: Path, where: str) -> tuple[str | None, dict | None]:
    """The resolved ``scene`` (a built-in name or an absolute path, files relative to
    ``base``) and the ``clearance`` settings with their defaults; (None, None) without a
    scene. A ValueError begins with ``where`` and names the key."""
    from torch_rwpo.app.scene import CLEARANCE_DEFAULTS, resolve_scene

    if scene is None:
        if clearance is not None:
            raise ValueError(f"{where}: clearance needs the key 'scene' (a built-in scene "
                             f"name or a MuJoCo scene file), got clearance = {clearance!r}")
        return None, None
    if not isinstance(scene, str) or not scene:
        raise ValueError(f"{where}: scene must be a built-in scene name or a MuJoCo scene "
                         f"file, got {scene!r}")
    if robot is None:
        raise ValueError(f"{where}: scene needs a robot (\"robot\": \"iiwa14\"): the "
                         f"clearance is that of the robot's collision geometry")
    resolved = resolve_scene(scene, base, what=f"{where}: scene")
    if clearance is None:
        clearance = {}
    if not isinstance(clearance, dict):
        raise ValueError(f"{where}: clearance must be an object of "
                         f"{sorted(CLEARANCE_DEFAULTS)}, got {clearance!r}")
    unknown = sorted(set(clearance) - set(CLEARANCE_DEFAULTS))
    if unknown:
        raise ValueError(f"{where}: unknown clearance keys {unknown}; known: "
                         f"{sorted(CLEARANCE_DEFAULTS)}")
    out = {**CLEARANCE_DEFAULTS, **clearance}
    for key, value in out.items():
        if key == "self_collision":
            ok = isinstance(value, bool)
            expected = "true or false"
        elif key == "substeps":
            ok = isinstance(value, int) and not isinstance(value, bool) and value >= 1
            expected = "an integer >= 1"
        else:
            ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
                  and math.isfinite(value) and value >= 0)
            expected = "a number >= 0"
        if not ok:
            raise ValueError(f"{where}: clearance.{key} must be {expected}, got {value!r}")
    return resolved, out


def read_tasks(path) -> list[Task]:
    """The tasks of a ``.jsonl`` (JSON Lines) or ``.parquet`` file; a ValueError names the
    file, the line (or row) and the problem; ids must be unique."""
    path = Path(path)
    if path.suffix == ".parquet":
        rows = _pyarrow()[1].read_table(path).to_pylist()
        records = [{**r, "demos": json.loads(r["demos"]), "settings": json.loads(r["settings"]),
                    **({"clearance": json.loads(r["clearance"])} if "clearance" in r else {})}
                   for r in rows]
        where = "row"
    else:
        records, where = [], "line"
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if not line.strip():
                records.append(None)
                continue
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError as err:
                raise ValueError(f"{path}, line {n}: not JSON ({err.msg})") from err
    tasks, seen = [], set()
    for n, record in enumerate(records, 1):
        if record is None:
            continue
        try:
            if isinstance(record, dict) and isinstance(record.get("scene"), str):
                # a scene file relative to the task set's folder, not to the current one
                record = {**record, "scene": _scene(
                    record["scene"], record.get("clearance"), record.get("robot", "iiwa14"),
                    path.parent, f"task {record.get('id')!r}")[0]}
            task = Task(**record)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{path}, {where} {n}: {err}") from err
        if task.id in seen:
            raise ValueError(f"{path}, {where} {n}: the id {task.id!r} is taken by an earlier "
                             f"task: ids must be unique")
        seen.add(task.id)
        tasks.append(task)
    return tasks


def write_tasks(tasks: Iterable[Task], path) -> Path:
    """Write ``tasks`` as JSON Lines (``.jsonl``) or Parquet (``.parquet``)."""
    path = Path(path)
    records = [t.to_dict() for t in tasks]
    if path.suffix == ".parquet":
        pa, pq = _pyarrow()
        rows = [{**r, "demos": json.dumps(r["demos"]), "settings": json.dumps(r["settings"]),
                 "scene": r.get("scene"), "clearance": json.dumps(r.get("clearance"))}
                for r in records]
        pq.write_table(pa.Table.from_pylist(rows), path)
    else:
        path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return path


def batches(tasks: Sequence[Task], batch_size: int) -> list[list[Task]]:
    """Tasks grouped by :meth:`Task.batch_key`, in the order they first appear, cut into
    batches of at most ``batch_size``."""
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be an int >= 1, got {batch_size!r}")
    groups: dict[str, list[Task]] = {}
    for task in tasks:
        groups.setdefault(task.batch_key(), []).append(task)
    return [group[i:i + batch_size] for group in groups.values()
            for i in range(0, len(group), batch_size)]


def _pyarrow():
    """pyarrow and pyarrow.parquet, or an ImportError naming the extra."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as err:
        raise ImportError("Parquet task sets need pyarrow: pip install 'torch-rwpo[parquet]' "
                          "(or use JSON Lines, .jsonl)") from err
    return pa, pq


def iiwa_task_set(n: int, *, seed: int = 0, spread: float = 0.05,
                  settings: dict | None = None) -> list[Task]:
    """``n`` variants of the iiwa table task (:data:`~torch_rwpo.tasks.iiwa.IIWA_TASK`):
    each via point moved by up to ``spread`` m in each coordinate (uniform, from ``seed``),
    task i with seed ``seed + i``; the same demonstrations for all (one batch key)."""
    import torch

    from torch_rwpo.tasks.iiwa import IIWA_TASK, IIWA_TASK_PHASES

    g = torch.Generator().manual_seed(seed)
    shift = (torch.rand(n, *IIWA_TASK.shape, generator=g, dtype=torch.float64) * 2 - 1) * spread
    return [Task(id=f"iiwa-{i:06d}", seed=seed + i,
                 via_points=(IIWA_TASK.double() + shift[i]).tolist(), phases=IIWA_TASK_PHASES,
                 settings=dict(settings or {})) for i in range(n)]
