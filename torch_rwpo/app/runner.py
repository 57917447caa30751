"""Running a :class:`~torch_rwpo.app.config.RunConfig`: demonstrations -> ProMP -> RWPO.

:func:`run_config` is what ``torch-rwpo run CONFIG.toml`` and ``torch-rwpo demo`` do
before they print and plot: load or generate the demonstrations (and, for the
``workspace`` scenario, the via points), load the robot, fit the ProMP, optionally
IK-condition it on the end-effector via points, and optimise it.
"""

from __future__ import annotations

import dataclasses
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from torch_rwpo._checks import first_line
from torch_rwpo._memory import TooLarge, check_history_size
from torch_rwpo.app.config import ConfigError, RunConfig, ViaPointConfig
from torch_rwpo.app.scene import clearance_for, load_scene
from torch_rwpo.demos import load_demos
from torch_rwpo.diagnostics import REPORT_SAMPLES
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.promp import ProMP
from torch_rwpo.relevance import PCCRelevance, SigmoidRelevance, UniformRelevance
from torch_rwpo.restarts import rerun_stalled
from torch_rwpo.runs.checkpoint import refuse_existing
from torch_rwpo.runs.files import check_destination
from torch_rwpo.rwpo import RWPO, RWPOResult
from torch_rwpo.tasks.scenarios import cartesian_scenario
from torch_rwpo.threads import num_threads

# the robot's modules (pytorch-kinematics) are imported by the runs that have a robot or
# the iiwa scenario
if TYPE_CHECKING:
    from torch_rwpo.collision import ClearanceReport

__all__ = ["RunOutcome", "run_config", "prepare_output", "DEMO_CONFIG"]

#: The configuration of ``torch-rwpo demo`` (the iiwa table task), package data
#: (``torch_rwpo/app/configs/demo.toml``); a template for your own.
#:
#: :meta hide-value:
DEMO_CONFIG = Path(__file__).parent / "configs" / "demo.toml"


@dataclass(frozen=True)
class RunOutcome:
    """What :func:`run_config` produced.

    Attributes
    ----------
    result : RWPOResult
    fitted : ProMP
        The ProMP fitted to the demonstrations (before conditioning and RWPO).
    demos : list of torch.Tensor
        The demonstrations ``(T_i, D)``.
    kinematics : Kinematics or None
        The robot, when the configuration has one.
    before, after : torch.Tensor
        ``(O,)`` mean distances of 1,000 trajectories sampled from the fitted and from the
        optimised ProMP to each via point (``after`` is the result's report).
    config : RunConfig
        The configuration that ran: ``config`` with the via points of the ``workspace``
        scenario filled in when it had none.
    threads : int
        torch's CPU threads during the run (the config's ``threads``,
        :mod:`torch_rwpo.threads`).
    first : RWPOResult or None
        Where a via point of the first run stalled and a run at a smaller phase gap did
        better (:func:`~torch_rwpo.restarts.rerun_stalled`): the first run's result;
        None otherwise.
    phase_gaps : tuple of float or None
        With ``first``: the phase gaps of the first run and of ``result``'s.
    clearance : ClearanceReport or None
        With a ``scene``: the optimised mean trajectory's (``n_steps`` steps) minimum
        clearance per link and its colliding pairs
        (:meth:`~torch_rwpo.collision.objective.Clearance.report`).
    """

    result: RWPOResult
    fitted: ProMP
    demos: list
    kinematics: object
    before: torch.Tensor
    after: torch.Tensor
    config: RunConfig | None = None
    threads: int = 1
    first: RWPOResult | None = None
    phase_gaps: tuple[float, float] | None = None
    clearance: ClearanceReport | None = None


def demo_phases(kind: str, demos) -> list | None:
    """The phases of ``[promp] phases = kind`` for ``demos`` (None for "index", the
    default ``t / (T - 1)``; :mod:`torch_rwpo.fitting.phases`)."""
    from torch_rwpo.fitting import aligned_phases, phases_from_arc_length

    return {"index": lambda: None, "arc_length": lambda: phases_from_arc_length(demos),
            "aligned": lambda: aligned_phases(demos)}[kind]()


def demonstrations(config: RunConfig) -> list:
    """The demonstrations ``(T_i, D)`` of ``config``'s ``[demos]`` (a file, a dataset or a
    built-in scenario, on its robot where it needs one)."""
    # only the built-in scenarios make their demonstrations with the robot
    needs_robot = config.demos_path is None and config.scenario != "cartesian"
    return _demos(config, _kinematics(config) if needs_robot else None)[0]


def _demos(config: RunConfig, kinematics) -> tuple[list, RunConfig]:
    """The demonstrations, and ``config`` with the workspace scenario's via points if it
    has none."""
    if config.demos_format is not None:
        from torch_rwpo.data import read_demonstrations

        options = dict(config.demos_format)
        return read_demonstrations(options.pop("format"), config.demos_path,
                                   **options).trajectories, config
    if config.demos_path is not None:
        return load_demos(config.demos_path), config
    if config.scenario == "cartesian":
        return cartesian_scenario(3, seed=config.seed).demos, config
    if config.scenario == "workspace":
        from torch_rwpo.tasks.workspace import workspace_scenario

        scenario = workspace_scenario(kinematics, seed=config.seed)
        if not config.via_points:
            via = tuple(ViaPointConfig(tuple(v.tolist()), z, name) for v, z, name in
                        zip(scenario.via_points, scenario.phases, scenario.via_point_names,
                            strict=True))
            config = dataclasses.replace(config, via_points=via)
        return scenario.demos, config
    # "iiwa_table": demonstrations of the iiwa 14's 7 joints, made with the configured
    # robot's inverse kinematics, or without a [robot] (joint space) with the iiwa 14's
    from torch_rwpo.kinematics import Kinematics
    from torch_rwpo.tasks.iiwa import iiwa_table_scenario

    if kinematics is None:
        kinematics = Kinematics.iiwa14()
    elif kinematics.n_joints != 7:
        robot = f"urdf = {config.urdf!r}" if config.urdf else f"mjcf = {config.mjcf!r}"
        raise ConfigError(f"{config.source}: [demos] scenario = 'iiwa_table' demonstrates the "
                          f"7 joints of the iiwa 14, but [robot] {robot} has "
                          f"{kinematics.n_joints} joints; use urdf = 'iiwa14' (or another "
                          f"7-joint robot), or your own demonstrations ([demos] path)")
    return iiwa_table_scenario(kinematics, seed=config.seed).demos, config


def _relevance(name: str, rescale: str, samples: int):
    """The relevance strategy of the config's ``[rwpo] relevance``, ``rescale`` and
    ``relevance_samples`` (the last two are PCC's)."""
    if name == "pcc":
        return PCCRelevance(samples=samples, rescale=rescale)
    return SigmoidRelevance() if name == "sigmoid" else UniformRelevance()


def _kinematics(config: RunConfig):
    if not config.has_robot:
        return None
    from torch_rwpo.kinematics import Kinematics

    if config.urdf == "iiwa14":
        return Kinematics.iiwa14()
    source = config.robot_source
    return Kinematics.from_file(source.path, source.end_link, root_link=source.root_link)


def prepare_output(out: Path) -> Path:
    """Create the output folder ``out`` (and its parents) and check that files can be
    written there, before a run starts: a run must not end unable to save its result.

    Raises
    ------
    ValueError
        If ``out`` is a file, cannot be created, or is not writable; the message names it.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"the output folder {out} is a file, not a folder (choose another "
                         f"--out)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"cannot create the output folder {out}: "
                         f"{err.strerror or first_line(err)}") from err
    check_destination(out / "result.pt", "result")
    return out


@contextmanager
def _named_in(config: RunConfig, table: str):
    """Sizes that cannot fit (:class:`~torch_rwpo._memory.TooLarge`) become a ConfigError
    naming the file and the table; their message names the key and the size."""
    try:
        yield
    except TooLarge as err:
        raise ConfigError(f"{config.source}: {table}{err}") from err


def run_config(config: RunConfig, *, progress: bool = False, checkpoint_every: int | None = None,
               resume: bool = False, overwrite: bool = False) -> RunOutcome:
    """Run the scenario of ``config``.

    The output folder ``config.out`` is created and checked to be writable first
    (:func:`prepare_output`), before any work. RWPO checkpoints into
    ``config.out / "checkpoint.pt"`` at the end, when Ctrl-C stops it
    (:class:`~torch_rwpo.runs.interrupt.RunInterrupted`, which this function lets through), and
    every ``checkpoint_every`` iterations when given; ``resume`` continues from that file
    (:meth:`~torch_rwpo.rwpo.RWPO.run`: the same settings and seed, and at least as many
    iterations as it holds). Without ``resume`` or ``overwrite``, a checkpoint already there
    is refused before any work (a FileExistsError that names ``--resume`` and
    ``--overwrite``, the command line's options); ``overwrite`` replaces it.

    Raises
    ------
    ValueError
        If the output folder cannot be written, the demonstrations do not match the robot
        or the via points (the message says which file and which numbers), IK cannot reach
        a via point, or a checkpoint to resume from belongs to another run.

    The run uses ``config.threads`` CPU threads (:func:`torch_rwpo.threads.num_threads`:
    one by default), and restores torch's setting afterwards.
    """
    prepare_output(config.out)
    if not resume and not overwrite:
        refuse_existing(config.out / "checkpoint.pt", resume="--resume",
                        overwrite="--overwrite")
    with num_threads(config.threads):
        return _run(config, progress=progress, checkpoint_every=checkpoint_every,
                    resume=resume, overwrite=overwrite)


def _run(config: RunConfig, *, progress: bool, checkpoint_every: int | None,
         resume: bool, overwrite: bool) -> RunOutcome:
    kin = _kinematics(config)
    demos, config = _demos(config, kin)
    n_dofs = demos[0].shape[-1]
    where = config.demos_path or f"scenario {config.scenario!r}"
    if kin is not None and n_dofs != kin.n_joints:
        hint = ("; [demos] scenario = 'workspace' makes demonstrations for any robot"
                if config.scenario == "iiwa_table" else "")
        raise ValueError(f"{config.source}: the demonstrations ({where}) have {n_dofs} DoFs "
                         f"but the robot has {kin.n_joints} joints{hint}")
    if kin is None and len(config.via_points[0].target) != n_dofs:
        raise ValueError(f"{config.source}: via point targets have "
                         f"{len(config.via_points[0].target)} numbers but the demonstrations "
                         f"({where}) have {n_dofs} DoFs (joint space, no [robot])")
    n_basis = config.n_basis or n_dofs * len(config.via_points)
    with _named_in(config, "[promp] "):
        fitted = ProMP(n_dofs, n_basis, cov_floor=config.cov_floor).fit(
            demos, phases=demo_phases(config.phases, demos))
    position = None if kin is None else kin.position
    objectives = [ViaPoint(torch.tensor(v.target), phase=v.phase, map=position, name=v.name)
                  for v in config.via_points]
    options = dict(config.rwpo)
    iterations, n_steps = options.pop("iterations"), options["n_steps"]
    options["relevance"] = _relevance(options.pop("relevance"), options.pop("rescale"),
                                      options.pop("relevance_samples"))
    promp = fitted
    if config.condition == "ik":
        targets = torch.tensor([v.target for v in config.via_points])
        from torch_rwpo.tasks.iiwa import ik_conditioned

        promp = ik_conditioned(fitted, kin, targets, [v.phase for v in config.via_points],
                               n_steps=n_steps)
    clearance = None
    if config.scene is not None:  # the whole arm clear of the scene, in every update
        scene = load_scene(config.scene, what=f"{config.source}: scene", dtype=kin.dtype)
        clearance = clearance_for(kin, scene, seed=config.seed, **config.clearance)
    penalties = None
    if config.penalties is not None or clearance is not None:
        penalties = Penalties(**(config.penalties or {}),
                              map=None if config.penalties is None else position,
                              costs=() if clearance is None else (clearance,))
    with _named_in(config, "[rwpo] "):
        opt = RWPO(promp, objectives, penalties=penalties,
                   generator=torch.Generator().manual_seed(config.seed), **options)
        check_history_size(iterations, len(objectives), promp.batch_shape)
    result = opt.run(iterations, progress=progress, checkpoint=config.out / "checkpoint.pt",
                     checkpoint_every=checkpoint_every, resume=resume, overwrite=overwrite)
    # a local optimum of the route: the task once more at a smaller phase gap; Ctrl-C then
    # hands back the finished first run, which the checkpoint holds
    restart = rerun_stalled(opt, result, iterations, progress=progress,
                            checkpoint=config.out / "checkpoint.pt")
    first = None
    if restart is not None:
        first, result = result, restart.result
    gen = torch.Generator().manual_seed(config.seed)
    before = opt.sample_distances(fitted, REPORT_SAMPLES, generator=gen).mean(1)
    after = result.report.distance  # REPORT_SAMPLES trajectories of the optimised ProMP
    report = (None if clearance is None
              else clearance.report(result.promp.mean_trajectory(n_steps)))
    return RunOutcome(result=result, fitted=fitted, demos=demos, kinematics=kin,
                      before=before, after=after, config=config,
                      threads=torch.get_num_threads(), first=first,
                      phase_gaps=None if restart is None
                      else (opt.phase_gap, restart.phase_gap), clearance=report)
