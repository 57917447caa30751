"""Running a :class:`~torch_rwpo.app.config.RunConfig`: demonstrations -> ProMP -> RWPO.

:func:`run_config` is what ``torch-rwpo run CONFIG.toml`` and ``torch-rwpo demo`` do
before they print and plot: load or generate the demonstrations, load the robot, fit the
ProMP, optionally IK-condition it on the end-effector via points, and optimise it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from torch_rwpo.app.config import ConfigError, RunConfig
from torch_rwpo.demos import load_demos
from torch_rwpo.diagnostics import REPORT_SAMPLES
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.promp import ProMP
from torch_rwpo.relevance import PCCRelevance, SigmoidRelevance, UniformRelevance
from torch_rwpo.rwpo import RWPO, RWPOResult
from torch_rwpo.tasks.scenarios import cartesian_scenario
from torch_rwpo.threads import num_threads

# the robot's modules (pytorch-kinematics) are imported by the runs that have a robot or
# the iiwa scenario

__all__ = ["RunOutcome", "run_config", "DEMO_CONFIG"]

#: The configuration of ``torch-rwpo demo`` (the iiwa table task); a template for your own.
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
    threads : int
        torch's CPU threads during the run (the config's ``threads``,
        :mod:`torch_rwpo.threads`).
    """

    result: RWPOResult
    fitted: ProMP
    demos: list
    kinematics: object
    before: torch.Tensor
    after: torch.Tensor
    threads: int = 1


def _demos(config: RunConfig, kinematics):
    if config.demos_path is not None:
        return load_demos(config.demos_path)
    if config.scenario == "cartesian":
        return cartesian_scenario(3, seed=config.seed).demos
    # "iiwa_table": demonstrations of the iiwa 14's 7 joints, made with the configured
    # robot's inverse kinematics, or without a [robot] (joint space) with the iiwa 14's
    from torch_rwpo.kinematics import Kinematics
    from torch_rwpo.tasks.iiwa import iiwa_table_scenario

    if kinematics is None:
        kinematics = Kinematics.iiwa14()
    elif kinematics.n_joints != 7:
        raise ConfigError(f"{config.source}: [demos] scenario = 'iiwa_table' demonstrates the "
                          f"7 joints of the iiwa 14, but [robot] urdf = {config.urdf!r} has "
                          f"{kinematics.n_joints} joints; use urdf = 'iiwa14' (or another "
                          f"7-joint robot), or your own demonstrations ([demos] path)")
    return iiwa_table_scenario(kinematics, seed=config.seed).demos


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
    return Kinematics.from_urdf(config.urdf, config.end_link, root_link=config.root_link)


def run_config(config: RunConfig, *, progress: bool = False, checkpoint_every: int | None = None,
               resume: bool = False) -> RunOutcome:
    """Run the scenario of ``config``.

    With ``checkpoint_every`` (or ``resume``), RWPO checkpoints into
    ``config.out / "checkpoint.pt"`` every k iterations and at the end; ``resume``
    continues from that file (:meth:`~torch_rwpo.rwpo.RWPO.run`).

    Raises
    ------
    ConfigError
        If ``[demos] scenario = "iiwa_table"`` (the iiwa 14's 7 joints) meets a ``[robot]``
        with another number of joints.
    ValueError
        If the demonstrations do not match the robot or the via points (the message says
        which file and which numbers), or IK cannot reach a via point.

    The run uses ``config.threads`` CPU threads (:func:`torch_rwpo.threads.num_threads`:
    one by default), and restores torch's setting afterwards.
    """
    with num_threads(config.threads):
        return _run(config, progress=progress, checkpoint_every=checkpoint_every,
                    resume=resume)


def _run(config: RunConfig, *, progress: bool, checkpoint_every: int | None,
         resume: bool) -> RunOutcome:
    kin = _kinematics(config)
    demos = _demos(config, kin)
    n_dofs = demos[0].shape[-1]
    where = config.demos_path or f"scenario {config.scenario!r}"
    if kin is not None and n_dofs != kin.n_joints:
        raise ValueError(f"{config.source}: the demonstrations ({where}) have {n_dofs} DoFs "
                         f"but the robot has {kin.n_joints} joints")
    if kin is None and len(config.via_points[0].target) != n_dofs:
        raise ValueError(f"{config.source}: via point targets have "
                         f"{len(config.via_points[0].target)} numbers but the demonstrations "
                         f"({where}) have {n_dofs} DoFs (joint space, no [robot])")
    n_basis = config.n_basis or n_dofs * len(config.via_points)
    fitted = ProMP(n_dofs, n_basis, cov_floor=config.cov_floor).fit(demos)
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
    penalties = (None if config.penalties is None
                 else Penalties(**config.penalties, map=position))
    opt = RWPO(promp, objectives, penalties=penalties,
               generator=torch.Generator().manual_seed(config.seed), **options)
    checkpoint = None
    if checkpoint_every is not None or resume:
        config.out.mkdir(parents=True, exist_ok=True)
        checkpoint = config.out / "checkpoint.pt"
    result = opt.run(iterations, progress=progress, checkpoint=checkpoint,
                     checkpoint_every=checkpoint_every, resume=resume)
    gen = torch.Generator().manual_seed(config.seed)
    before = opt.sample_distances(fitted, REPORT_SAMPLES, generator=gen).mean(1)
    after = result.report.distance  # REPORT_SAMPLES trajectories of the optimised ProMP
    return RunOutcome(result=result, fitted=fitted, demos=demos, kinematics=kin,
                      before=before, after=after, threads=torch.get_num_threads())
