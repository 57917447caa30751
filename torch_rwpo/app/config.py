"""Run configurations: a user scenario in a TOML file, validated, for ``torch-rwpo run``.

A configuration names the demonstrations, optionally a robot (then the via points are
end-effector positions), the via points and the hyperparameters::

    name = "pick"                      # optional: the run's name (default: the file's stem)
    seed = 0                           # optional: seeds every random number of the run
    threads = 1                        # optional: torch's CPU threads for the run (default
                                       #   1, torch_rwpo.threads; docs/devices.md)
    out = "out/pick"                   # optional: output folder (default out/<name>),
                                       #   relative to the current directory
    scene = "table"                    # optional, with a [robot]: keep the whole arm clear of
                                       #   a scene's obstacles: "table", "empty" (none) or a
                                       #   MuJoCo scene file (relative to the
                                       #   config file); `torch-rwpo check` executes the
                                       #   result in the same scene (torch_rwpo.app.scene)

    [demos]                            # exactly one of:
    path = "demos.npz"                 #   .npy / .npz / .csv, relative to the config file
    # format = "robomimic"             #   with path: a dataset (torch_rwpo.data):
                                       #   "robomimic" (HDF5), "lerobot" (a dataset folder),
                                       #   "rosbag" (a bag or a folder of bags)
    # key = "robot0_joint_pos"         #   its per-step data: robomimic key(s), LeRobot
                                       #   feature, bag topic (the reader's default)
    # filter_key = "train"             #   robomimic: a mask; lerobot: episodes = [0, 3];
                                       #   rosbag: joints = ["joint_1", ...]
    # scenario = "iiwa_table"          #   or built-in synthetic demos: "iiwa_table" (the
                                       #   iiwa 14's 7 joints; a [robot] must have 7),
                                       #   "cartesian" (3D), "workspace" (any [robot]: demos
                                       #   and, if no [[via_points]] are given, via points
                                       #   inside its workspace)

    [robot]                            # optional; without it, everything is in joint space
    urdf = "iiwa14"                    # "iiwa14" (built-in) or a URDF path (relative to the
                                       #   config file)
    # mjcf = "arm.xml"                 #   or an MJCF path instead of urdf
    end_link = "iiwa_link_ee"          # required with a file: a link (MJCF: body or site)
    # root_link = "base"               # optional

    [promp]                            # optional
    n_basis = 21                       # default: n_dofs * number of via points
    cov_floor = 1e-2                   # default: 1e-2 rad^2 with a robot (JOINT_COV_FLOOR of
                                       #   torch_rwpo.kinematics.conditioning), else 1e-8
    phases = "index"                   # the demos' phases: "index" (t / (T - 1)),
                                       #   "arc_length" or "aligned" (DTW; torch-rwpo fit
                                       #   says which fits best)

    [[via_points]]                     # one table per via point, at least one (none with
                                       #   scenario = "workspace": the scenario's)
    target = [0.6, 0.0, 0.6]           # D numbers (3 with a robot)
    phase = 0.0                        # optional, in [0, 1]; without: the closest point
    name = "start"                     # optional

    [rwpo]                             # optional; the defaults are RWPO's
    iterations = 100
    samples = 120
    beta = 4.0                         # relative to the spread of the costs (RWPO's
    # temperature = "relative"         #   default; "absolute": the thesis' beta = 200)
    n_steps = 100
    relevance = "pcc"                  # "pcc", "sigmoid" or "uniform"
    rescale = "threshold"              # "none", "max" or "threshold"
    relevance_samples = 10000
    # relevance_every = 10
    # tol = 1e-5                       # convergence stop (with window)
    # window = 10
    # reach_tolerance = 0.01           # a via point is reached within 1% of the task's scale
    compile = false                    # true: torch.compile the iteration; "package":
                                       #   AOTInductor packages that a later process loads
                                       #   without compiling (docs/performance.md)
    condition = "ik"                   # with a robot: "ik" (IK conditioning first, the
                                       #   default) or "none"

    [penalties]                        # optional: beta_1 * length + beta_2 * jerk
    length = 0.03                      #   (on the end-effector path with a robot)
    jerk = 20.0

    [clearance]                        # optional, with scene: its cost (torch_rwpo.collision)
    margin = 0.02                      # m: a capsule pair closer than this is penalised
    weight = 1.0                       # weight * sum of (margin - clearance)^2 in m^2
    substeps = 1                       # configurations per stretch between steps
    self_collision = false             # whether the robot's own link pairs count too

Every key is checked: an unknown key, a value of the wrong type or out of range (numbers
must be finite and at most :data:`MAX_MAGNITUDE` in magnitude: TOML reads ``inf``,
``nan`` and ``1e300``), or a missing one raises a :class:`ConfigError` that names the file,
the table and the key. Sizes that cannot fit in memory (``n_basis``, ``samples``,
``n_steps``, ``relevance_samples``, ``iterations``) are refused by
:func:`~torch_rwpo.app.runner.run_config` before anything is allocated, with the size they
would need, naming the file, the table and the key too.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["ConfigError", "RunConfig", "ViaPointConfig", "load_config", "parse_config"]

BUILTIN_SCENARIOS = ("iiwa_table", "cartesian", "workspace")
BUILTIN_ROBOTS = ("iiwa14",)

_REQUIRED = object()


class ConfigError(ValueError):
    """A configuration file that cannot be run; the message names the file and the key."""


@dataclass(frozen=True)
class ViaPointConfig:
    """One ``[[via_points]]`` table."""

    target: tuple[float, ...]
    phase: float | None
    name: str


@dataclass(frozen=True)
class RunConfig:
    """A validated configuration (see the module docstring for the file format).

    Paths are resolved against the configuration file's folder (``out`` against the
    current directory); ``source`` is that file.
    """

    source: Path
    name: str
    seed: int
    out: Path
    demos_path: Path | None
    scenario: str | None
    urdf: str | None
    end_link: str | None
    root_link: str | None
    n_basis: int | None
    cov_floor: float
    via_points: tuple[ViaPointConfig, ...]
    rwpo: dict = field(default_factory=dict)
    condition: str = "none"
    penalties: dict | None = None
    mjcf: str | None = None
    threads: int | None = None
    demos_format: dict | None = None
    phases: str = "index"
    scene: str | None = None
    clearance: dict | None = None

    @property
    def has_robot(self) -> bool:
        return self.urdf is not None or self.mjcf is not None

    @property
    def robot_source(self):
        """The robot's :class:`~torch_rwpo.kinematics.source.RobotSource` (None without a
        [robot]; the built-in iiwa's file for "iiwa14")."""
        from torch_rwpo.kinematics import IIWA14_URDF, RobotSource

        if not self.has_robot:
            return None
        if self.urdf == "iiwa14":
            return RobotSource("urdf", IIWA14_URDF, "iiwa_link_ee")
        fmt, path = ("urdf", self.urdf) if self.urdf is not None else ("mjcf", self.mjcf)
        return RobotSource(fmt, Path(path), self.end_link, self.root_link)

    def to_dict(self) -> dict:
        """Plain values (strings, numbers, lists, dicts) for a result file; ``robot_source``
        is what ``torch-rwpo check`` builds the robot from."""
        source = self.robot_source
        return {
            "source": str(self.source), "name": self.name, "seed": self.seed,
            "out": str(self.out),
            "demos": str(self.demos_path) if self.demos_path else self.scenario,
            "demos_format": None if self.demos_format is None else dict(self.demos_format),
            "robot": self.urdf if self.mjcf is None else self.mjcf,
            "robot_source": None if source is None else source.to_dict(),
            "end_link": self.end_link, "root_link": self.root_link,
            "n_basis": self.n_basis, "cov_floor": self.cov_floor,
            "demo_phases": self.phases,
            "via_points": [list(v.target) for v in self.via_points],
            "phases": [v.phase for v in self.via_points],
            "via_names": [v.name for v in self.via_points],
            "rwpo": dict(self.rwpo), "condition": self.condition,
            "penalties": dict(self.penalties) if self.penalties else None,
            "threads": self.threads, "scene": self.scene,
            "clearance": None if self.clearance is None else dict(self.clearance),
        }


# (type or tuple of types, default or _REQUIRED, description of the expected value)
_RWPO_KEYS = {
    "iterations": (int, 100, "an integer >= 1"),
    "samples": (int, 120, "an integer >= 2"),
    "beta": ((int, float), 4.0, "a number > 0"),
    "temperature": (str, "relative", "one of 'relative', 'absolute'"),
    "n_steps": (int, 100, "an integer >= 2"),
    "relevance": (str, "pcc", "one of 'pcc', 'sigmoid', 'uniform'"),
    "rescale": (str, "threshold", "one of 'none', 'max', 'threshold'"),
    "relevance_samples": (int, 10_000, "an integer >= 3"),
    "relevance_every": (int, None, "an integer >= 1"),
    "tol": ((int, float), None, "a number > 0"),
    "window": (int, 10, "an integer >= 1"),
    "reach_tolerance": ((int, float), 0.01, "a number > 0"),
    "condition": (str, None, "'ik' or 'none'"),
    "compile": ((bool, str), False, "true, false or 'package'"),
}
_RANGES = {
    "iterations": lambda v: v >= 1, "samples": lambda v: v >= 2, "beta": lambda v: v > 0,
    "n_steps": lambda v: v >= 2, "relevance": lambda v: v in ("pcc", "sigmoid", "uniform"),
    "rescale": lambda v: v in ("none", "max", "threshold"),
    "temperature": lambda v: v in ("relative", "absolute"),
    "relevance_samples": lambda v: v >= 3, "relevance_every": lambda v: v >= 1,
    "tol": lambda v: v > 0, "window": lambda v: v >= 1, "reach_tolerance": lambda v: v > 0,
    "condition": lambda v: v in ("ik", "none"), "n_basis": lambda v: v >= 1,
    "cov_floor": lambda v: v >= 0, "length": lambda v: v >= 0, "jerk": lambda v: v >= 0,
    "phase": lambda v: 0 <= v <= 1, "seed": lambda v: 0 <= v < 2**64,
    "threads": lambda v: v >= 1, "margin": lambda v: v >= 0, "weight": lambda v: v >= 0,
    "substeps": lambda v: v >= 1,
    "compile": lambda v: v is True or v is False or v == "package",
}


#: The largest magnitude of a number in a configuration file: TOML reads inf, nan and 1e300,
#: and products of the task's numbers (squared distances, beta times a cost) must stay
#: finite in float32.
MAX_MAGNITUDE = 1e9


def _plausible(x) -> bool:
    return math.isfinite(x) and abs(x) <= MAX_MAGNITUDE


#: The [promp] phases of the demonstrations (torch_rwpo.fitting.phases).
PHASE_KINDS = ("index", "arc_length", "aligned")

#: The [demos] options of each dataset format besides path and format (torch_rwpo.data).
DATASET_OPTIONS = {"robomimic": ("key", "filter_key"), "lerobot": ("key", "episodes"),
                   "rosbag": ("key", "joints")}
DATASET_FORMATS = tuple(DATASET_OPTIONS)


def _dataset_options(read, demos: dict) -> dict | None:
    """``{"format": ..., option: value}`` of a [demos] table that names a dataset format,
    None for a demonstrations file or a scenario; options of another format are refused."""
    options = [k for k in ("key", "filter_key", "episodes", "joints") if demos[k] is not None]
    fmt = demos["format"]
    if fmt is None:
        if options:
            raise read.error("[demos] ", f"{options[0]} needs format (one of "
                             f"{', '.join(map(repr, DATASET_FORMATS))})")
        return None
    if fmt not in DATASET_OPTIONS:
        raise read.error("[demos] ", f"format must be one of "
                         f"{', '.join(map(repr, DATASET_FORMATS))}, got {fmt!r}")
    if demos["path"] is None:
        raise read.error("[demos] ", f"format = {fmt!r} needs path (the dataset)")
    for k in options:
        if k not in DATASET_OPTIONS[fmt]:
            raise read.error("[demos] ", f"{k} is not an option of format = {fmt!r} (its "
                             f"options: {', '.join(DATASET_OPTIONS[fmt])})")
    key = demos["key"]
    if isinstance(key, list) and (fmt != "robomimic" or not key
                                  or not all(isinstance(k, str) for k in key)):
        what = "a name or a list of names" if fmt == "robomimic" else "a name"
        raise read.error("[demos] ", f"key must be {what}, got {key!r}")
    if demos["joints"] is not None and (not demos["joints"] or not all(
            isinstance(j, str) for j in demos["joints"])):
        raise read.error("[demos] ", f"joints must be a list of joint names, got "
                         f"{demos['joints']!r}")
    if demos["episodes"] is not None and not all(
            isinstance(e, int) and not isinstance(e, bool) and e >= 0
            for e in demos["episodes"]):
        raise read.error("[demos] ", f"episodes must be a list of episode indices (integers "
                         f">= 0), got {demos['episodes']!r}")
    return {"format": fmt, **{k: demos[k] for k in options}}


class _Reader:
    """Reads the tables of one file, raising ConfigError with ``file: [table] key ...``."""

    def __init__(self, source: Path):
        self.source = source

    def error(self, where: str, message: str) -> ConfigError:
        return ConfigError(f"{self.source}: {where}{message}")

    def table(self, data: dict, name: str, keys: dict, *, where: str | None = None) -> dict:
        where = f"[{name}] " if where is None else where
        if not isinstance(data, dict):
            raise self.error("", f"{name} must be a table ([{name}]), got "
                             f"{type(data).__name__}")
        unknown = sorted(set(data) - set(keys))
        if unknown:
            raise self.error(where, f"unknown key {unknown[0]!r} (known keys: "
                             f"{', '.join(keys)})")
        out = {}
        for key, (types, default, expected) in keys.items():
            if key not in data:
                if default is _REQUIRED:
                    raise self.error(where, f"missing key {key!r} ({expected})")
                out[key] = default
                continue
            out[key] = self.value(data[key], key, types, expected, where)
        return out

    def value(self, value, key: str, types, expected: str, where: str):
        types = types if isinstance(types, tuple) else (types,)
        if (isinstance(value, bool) and bool not in types) or not isinstance(value, types):
            raise self.error(where, f"{key} must be {expected}, got {value!r}")
        if float in types and not _plausible(value):
            raise self.error(where, f"{key} must be {expected}, finite and at most "
                             f"{MAX_MAGNITUDE:g} in magnitude, got {value!r}")
        if key in _RANGES and not _RANGES[key](value):
            raise self.error(where, f"{key} must be {expected}, got {value!r}")
        return float(value) if float in types and int in types else value


def load_config(path) -> RunConfig:
    """Read and validate a TOML run configuration.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ConfigError
        If it is not valid TOML or not a valid configuration (the message names the file,
        the table and the key).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from err
    return parse_config(data, source=path)


def parse_config(data: dict, *, source) -> RunConfig:
    """Validate the parsed TOML ``data`` of the file ``source`` (see :func:`load_config`)."""
    source = Path(source)
    read = _Reader(source)
    base = source.parent
    top = read.table(data, "config", {
        "name": (str, source.stem, "a string"), "seed": (int, 0, "an integer in [0, 2**64)"),
        "threads": (int, None, "an integer >= 1"),
        "out": (str, None, "a folder path"), "demos": (dict, _REQUIRED, "a [demos] table"),
        "robot": (dict, None, "a [robot] table"), "promp": (dict, {}, "a [promp] table"),
        "via_points": (list, None, "[[via_points]] tables"),
        "rwpo": (dict, {}, "an [rwpo] table"), "penalties": (dict, None, "a [penalties] table"),
        "scene": (str, None, "a built-in scene name or a MuJoCo scene file"),
        "clearance": (dict, None, "a [clearance] table"),
    }, where="")
    demos = read.table(top["demos"], "demos", {
        "path": (str, None, "a demonstrations file (.npy, .npz, .csv) or dataset"),
        "scenario": (str, None, f"one of {', '.join(map(repr, BUILTIN_SCENARIOS))}"),
        "format": (str, None, f"one of {', '.join(map(repr, DATASET_FORMATS))}"),
        "key": ((str, list), None, "a name, or a list of names (robomimic)"),
        "filter_key": (str, None, "a robomimic mask name"),
        "episodes": (list, None, "a list of LeRobot episode indices"),
        "joints": (list, None, "a list of joint names"),
    })
    if (demos["path"] is None) == (demos["scenario"] is None):
        raise read.error("[demos] ", "give exactly one of 'path' (a demonstrations file) "
                         "and 'scenario' (built-in synthetic demonstrations)")
    if demos["scenario"] is not None and demos["scenario"] not in BUILTIN_SCENARIOS:
        raise read.error("[demos] ", f"scenario must be one of "
                         f"{', '.join(map(repr, BUILTIN_SCENARIOS))}, got "
                         f"{demos['scenario']!r}")
    demos_path = None if demos["path"] is None else base / demos["path"]
    demos_format = _dataset_options(read, demos)
    if demos_path is not None and demos_format is None and not demos_path.is_file():
        raise read.error("[demos] ", f"path: demonstrations file not found: {demos_path}")
    if demos_format is not None and not demos_path.exists():
        raise read.error("[demos] ", f"path: {demos_format['format']} dataset not found: "
                         f"{demos_path}")

    urdf = mjcf = end_link = root_link = None
    if top["robot"] is not None:
        robot = read.table(top["robot"], "robot", {
            "urdf": (str, None, "'iiwa14' or a URDF file"),
            "mjcf": (str, None, "an MJCF file"),
            "end_link": (str, None, "a link name"), "root_link": (str, None, "a link name"),
        })
        urdf, mjcf = robot["urdf"], robot["mjcf"]
        end_link, root_link = robot["end_link"], robot["root_link"]
        if (urdf is None) == (mjcf is None):
            raise read.error("[robot] ", "give exactly one of 'urdf' ('iiwa14' or a URDF "
                             "file) and 'mjcf' (an MJCF file)")
        key, file = ("urdf", urdf) if urdf is not None else ("mjcf", mjcf)
        if file not in BUILTIN_ROBOTS or key == "mjcf":
            if not (base / file).is_file():
                raise read.error("[robot] ", f"{key}: file not found: {base / file} (or use "
                                 f"the built-in urdf = 'iiwa14')")
            file = str(base / file)
            if end_link is None:
                raise read.error("[robot] ", "missing key 'end_link' (the link whose "
                                 "position the via points give)")
            urdf, mjcf = (file, None) if key == "urdf" else (None, file)
    has_robot = urdf is not None or mjcf is not None
    if demos["scenario"] == "workspace" and not has_robot:
        raise read.error("[demos] ", "scenario = 'workspace' needs a [robot] (its demos and "
                         "via points are in that robot's joint space and workspace)")

    promp = read.table(top["promp"], "promp", {
        "n_basis": (int, None, "an integer >= 1"),
        "cov_floor": ((int, float), None, "a number >= 0"),
        "phases": (str, "index", f"one of {', '.join(map(repr, PHASE_KINDS))}"),
    })
    if promp["phases"] not in PHASE_KINDS:
        raise read.error("[promp] ", f"phases must be one of "
                         f"{', '.join(map(repr, PHASE_KINDS))}, got {promp['phases']!r}")
    cov_floor = promp["cov_floor"]
    if cov_floor is None and has_robot:
        from torch_rwpo.kinematics.conditioning import JOINT_COV_FLOOR  # imports torch

        cov_floor = JOINT_COV_FLOOR
    elif cov_floor is None:
        cov_floor = 1e-8

    via_list = top["via_points"]
    if via_list is None and demos["scenario"] != "workspace":
        raise read.error("", "missing key 'via_points' ([[via_points]] tables; only "
                         "scenario = 'workspace' brings its own)")
    via_list = via_list or []
    if not via_list and demos["scenario"] != "workspace":
        raise read.error("", "via_points: give at least one [[via_points]] table")
    via_points = []
    for i, table in enumerate(via_list):
        v = read.table(table, "via_points", {
            "target": (list, _REQUIRED, "a list of numbers"),
            "phase": ((int, float), None, "a number in [0, 1]"),
            "name": (str, f"via point {i + 1}", "a string"),
        }, where=f"[[via_points]] #{i + 1} ")
        target = v["target"]
        if not target or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                 for x in target):
            raise read.error(f"[[via_points]] #{i + 1} ", f"target must be a non-empty list "
                             f"of numbers, got {target!r}")
        if not all(_plausible(x) for x in target):
            raise read.error(f"[[via_points]] #{i + 1} ", f"target must hold finite numbers "
                             f"of magnitude at most {MAX_MAGNITUDE:g}, got {target!r}")
        if has_robot and len(target) != 3:
            raise read.error(f"[[via_points]] #{i + 1} ", f"target must have 3 numbers (an "
                             f"end-effector position) with a [robot], got {len(target)}")
        via_points.append(ViaPointConfig(tuple(float(x) for x in target), v["phase"],
                                         v["name"]))
    if len({len(v.target) for v in via_points}) > 1:
        raise read.error("", "via_points: every target must have the same length, got "
                         f"{[len(v.target) for v in via_points]}")

    rwpo = read.table(top["rwpo"], "rwpo", _RWPO_KEYS)
    condition = rwpo.pop("condition") or ("ik" if has_robot else "none")
    if condition == "ik" and not has_robot:
        raise read.error("[rwpo] ", "condition = 'ik' needs a [robot] (IK conditioning on "
                         "end-effector positions)")
    penalties = None
    if top["penalties"] is not None:
        penalties = read.table(top["penalties"], "penalties", {
            "length": ((int, float), 0.0, "a number >= 0"),
            "jerk": ((int, float), 0.0, "a number >= 0"),
        })
    scene, clearance = _scene(read, top, base, has_robot)
    out = Path(top["out"]) if top["out"] is not None else Path("out") / top["name"]
    return RunConfig(source=source, name=top["name"], seed=top["seed"], out=out,
                     demos_path=demos_path, demos_format=demos_format,
                     scenario=demos["scenario"], urdf=urdf,
                     end_link=end_link, root_link=root_link, n_basis=promp["n_basis"],
                     cov_floor=float(cov_floor), via_points=tuple(via_points), rwpo=rwpo,
                     condition=condition, penalties=penalties, mjcf=mjcf,
                     threads=top["threads"], phases=promp["phases"], scene=scene,
                     clearance=clearance)


def _scene(read, top: dict, base: Path, has_robot: bool) -> tuple[str | None, dict | None]:
    """The resolved ``scene`` (a built-in name or an absolute path) and the ``[clearance]``
    settings with their defaults; (None, None) without a scene."""
    from torch_rwpo.app.scene import CLEARANCE_DEFAULTS, resolve_scene

    if top["scene"] is None:
        if top["clearance"] is not None:
            raise read.error("[clearance] ", "needs the key 'scene' (a built-in scene name or "
                             "a MuJoCo scene file; 'empty' and self_collision = true for "
                             "self-collision only)")
        return None, None
    if not has_robot:
        raise read.error("", "scene needs a [robot]: the clearance is that of the robot's "
                         "collision geometry")
    try:
        scene = resolve_scene(top["scene"], base, what="scene")
    except ValueError as err:
        raise read.error("", str(err)) from None
    expected = {"margin": "a number >= 0 (m)", "weight": "a number >= 0",
                "substeps": "an integer >= 1", "self_collision": "true or false"}
    clearance = read.table(top["clearance"] or {}, "clearance", {
        key: (type(default) if not isinstance(default, float) else (int, float), default,
              expected[key]) for key, default in CLEARANCE_DEFAULTS.items()})
    return scene, clearance
