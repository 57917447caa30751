"""The scene of a run: the config's ``scene`` key and ``--scene``, the obstacles the whole arm
keeps clear of, and the same world for the MuJoCo check.

``scene = "table"`` (a built-in scene: :data:`BUILTIN_SCENES`) or a MuJoCo scene file adds
:class:`~torch_rwpo.collision.objective.Clearance` of the robot's collision capsules against
the scene's obstacles (and its self-collision pairs) to the run's
:class:`~torch_rwpo.objectives.penalties.Penalties`; ``torch-rwpo check`` then executes the
result in the same scene file and names every contact with a geom the planner's scene does
not model (:attr:`~torch_rwpo.sim.report.ExecutionReport.unplanned_contacts`).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["BUILTIN_SCENES", "CLEARANCE_DEFAULTS", "clearance_for", "load_scene",
           "resolve_scene"]

_SCENES = Path(__file__).resolve().parents[1] / "robots" / "scenes"

#: The built-in scenes, ``torch_rwpo/robots/scenes/<name>.xml``: "table" (the thesis' table
#: with its U- and S-shapes, laid out for the iiwa) and "empty" (no obstacles: with
#: ``self_collision = true``, the robot's self-collision pairs only).
BUILTIN_SCENES = tuple(sorted(p.stem for p in _SCENES.glob("*.xml")))

#: The ``[clearance]`` keys' defaults: the clearance (m) below which a pair is penalised,
#: the cost's weight (its unit is m^2 summed over the steps and pairs:
#: :class:`~torch_rwpo.collision.objective.Clearance`), the configurations per stretch
#: between steps, and whether the robot's self pairs count. Self pairs are off by default:
#: the iiwa's capsules of links 5 and 7 come within 7.5 mm of each other in ordinary
#: configurations (the capsules bound the links from outside), so a margin pushes them
#: apart for nothing: on the demo's task at 10 iterations x 32 samples x 30 steps the
#: grasp ended 21 mm from its target with them, 11 mm without (and without a scene;
#: benchmarks/bench_scene_run.py, docs/performance.md).
CLEARANCE_DEFAULTS = {"margin": 0.02, "weight": 1.0, "substeps": 1, "self_collision": False}


def resolve_scene(value: str, base: Path, *, what: str) -> str:
    """A scene's name or file: ``value`` itself where it is a built-in scene, else the
    absolute path of the file ``value`` relative to the folder ``base``.

    Raises
    ------
    ValueError
        If ``value`` is neither a built-in scene nor a file; the message begins with
        ``what`` (the config key or the command-line flag) and lists the built-in scenes.
    """
    if value in BUILTIN_SCENES:
        return value
    path = (Path(base) / value).resolve()
    if not path.is_file():
        raise ValueError(f"{what}: {value!r} is neither a built-in scene "
                         f"({', '.join(BUILTIN_SCENES)}) nor a MuJoCo scene file "
                         f"(no such file {path})")
    return str(path)


def load_scene(scene: str, *, what: str, dtype=None):
    """The :class:`~torch_rwpo.collision.scene.Scene` of a resolved ``scene``
    (:func:`resolve_scene`), in ``dtype`` (float32 by default).

    Raises
    ------
    ValueError
        If the file cannot be read or is not a MuJoCo model; the message begins with
        ``what`` and gives MuJoCo's reason.
    ImportError
        If MuJoCo (the extra ``sim``) is not installed, naming ``what``.
    """
    import torch

    from torch_rwpo.collision import Scene

    try:
        import mujoco  # noqa: F401
    except ImportError as err:
        raise ImportError(f"{what}: reading a scene needs MuJoCo: pip install "
                          f"'torch-rwpo[sim]'") from err
    try:
        return Scene.from_mjcf(scene, dtype=dtype or torch.float32)
    except (ValueError, OSError) as err:  # MuJoCo's parse and compile errors are ValueErrors
        reason = " ".join(str(err).split())
        raise ValueError(f"{what}: cannot read the scene {scene}: {reason}") from err


def clearance_for(kin, scene, *, margin: float, weight: float, substeps: int,
                  self_collision: bool, seed: int):
    """:class:`~torch_rwpo.collision.objective.Clearance` of ``kin``'s collision model
    (:meth:`~torch_rwpo.collision.model.RobotCollision.from_kinematics`, its self pairs
    drawn with a generator seeded by ``seed``) against ``scene``."""
    import torch

    from torch_rwpo.collision import Clearance, RobotCollision

    robot = RobotCollision.from_kinematics(kin, generator=torch.Generator().manual_seed(seed))
    return Clearance(robot, scene.to(kin.dtype), margin=margin, weight=weight,
                     substeps=substeps, self_collision=self_collision)
