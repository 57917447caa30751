"""End-to-end recipes: the iiwa table task of thesis chapter 4, optimised in task space.

:func:`iiwa_ik_rwpo` is the library's default way through 3D via points with the iiwa:
fit a joint-space ProMP, condition it on the inverse kinematics of the via points
(:func:`~torch_rwpo.kinematics.conditioning.condition_on_positions`), then run RWPO on the
task-space distances with the thesis' 7D length and jerk penalties. The examples, the
benchmarks and ``torch-rwpo demo`` share it.
"""

from __future__ import annotations

import torch

from torch_rwpo._checks import check_int
from torch_rwpo.kinematics.conditioning import condition_on_positions
from torch_rwpo.objectives import Penalties
from torch_rwpo.promp import ProMP
from torch_rwpo.rwpo import RWPO, RWPOResult

__all__ = [
    "IIWA_N_BASIS",
    "IIWA_N_STEPS",
    "IIWA_COV_FLOOR",
    "IIWA_ITERATIONS",
    "IIWA_SAMPLES",
    "IIWA_PENALTIES",
    "iiwa_promp",
    "ik_conditioned",
    "optimise_task",
    "iiwa_ik_rwpo",
]

IIWA_N_BASIS = 21  #: K = n_dofs * n_viapoints (thesis 3.2.1)
IIWA_N_STEPS = 100  #: T of the optimised trajectories
#: Exploration: a ProMP from 10 demonstrations has a rank-9 covariance; this floor
#: (std 0.1 rad) lets RWPO explore every weight.
IIWA_COV_FLOOR = 1e-2
IIWA_ITERATIONS = 100  #: RWPO iterations of the recipe
IIWA_SAMPLES = 256  #: samples per RWPO update
#: The thesis' 7-DoF penalties: beta_1 (length) and beta_2 (jerk), on the end-effector path
IIWA_PENALTIES = {"length": 0.15, "jerk": 100.0}


def iiwa_promp(scenario, *, device=None) -> ProMP:
    """The joint-space ProMP of the recipe, fitted to the scenario's demonstrations."""
    _check_scenario(scenario)
    return ProMP(scenario.n_dofs, IIWA_N_BASIS, cov_floor=IIWA_COV_FLOOR,
                 device=device).fit(scenario.demos)


def optimise_task(kinematics, promp: ProMP, objectives, *, iterations: int = IIWA_ITERATIONS,
                  samples: int = IIWA_SAMPLES, seed: int = 0,
                  progress: bool = False) -> tuple[RWPOResult, torch.Tensor]:
    """RWPO with the thesis' 7D penalties (beta_1 = 0.15, beta_2 = 100) on the
    end-effector path.

    Returns
    -------
    result : RWPOResult
    distances : torch.Tensor
        ``(O,)`` mean distance of 1,000 trajectories sampled from the result to each
        objective.
    """
    _check_kinematics(kinematics)
    check_int(seed, "seed", minimum=0)
    opt = RWPO(promp, objectives, samples=samples, n_steps=IIWA_N_STEPS,
               penalties=Penalties(**IIWA_PENALTIES, map=kinematics.position),
               generator=torch.Generator().manual_seed(seed))
    result = opt.run(iterations, progress=progress)
    d = opt.sample_distances(result.promp, 1000, generator=torch.Generator().manual_seed(seed))
    return result, d.mean(1)


def iiwa_ik_rwpo(kinematics, scenario, *, promp: ProMP | None = None,
                 iterations: int = IIWA_ITERATIONS, samples: int = IIWA_SAMPLES, seed: int = 0,
                 progress: bool = False) -> tuple[RWPOResult, torch.Tensor]:
    """IK-condition a ProMP on the scenario's 3D via points, then :func:`optimise_task`.

    Parameters
    ----------
    kinematics : Kinematics
        The robot (``Kinematics.iiwa14()``).
    scenario : Scenario
        E.g. :func:`~torch_rwpo.scenarios.iiwa_table_scenario`.
    promp : ProMP, optional
        The fitted ProMP to start from; :func:`iiwa_promp` of the scenario by default.

    Returns
    -------
    result : RWPOResult
    distances : torch.Tensor
        ``(3,)`` mean sample distances to the via points (m).

    Raises
    ------
    ValueError
        If IK cannot reach a via point within 1 mm (outside the robot's workspace): the
        message lists the IK errors (m). Nothing is optimised then.
    """
    _check_kinematics(kinematics)
    _check_scenario(scenario)
    if promp is not None and not isinstance(promp, ProMP):
        raise TypeError(f"promp must be a ProMP or None, got {type(promp).__name__}")
    promp = iiwa_promp(scenario) if promp is None else promp
    conditioned = ik_conditioned(promp, kinematics, scenario.via_points, scenario.phases,
                                 n_steps=IIWA_N_STEPS)
    return optimise_task(kinematics, conditioned, scenario.objectives(),
                         iterations=iterations, samples=samples, seed=seed,
                         progress=progress)


def ik_conditioned(promp: ProMP, kinematics, targets, phases, *, n_steps: int) -> ProMP:
    """:func:`~torch_rwpo.kinematics.conditioning.condition_on_positions`, refusing via
    points that IK cannot reach within 1 mm.

    Raises
    ------
    ValueError
        If IK misses a via point by more than 1 mm (outside the robot's workspace): the
        message lists the IK errors (m).
    """
    conditioned, _, _, ik_error = condition_on_positions(promp, kinematics, targets, phases,
                                                         n_steps=n_steps)
    if float(ik_error.max()) > 1e-3:
        raise ValueError(f"IK did not reach the via points within 1 mm: errors "
                         f"{[round(e, 4) for e in ik_error.tolist()]} m (a via point outside "
                         f"the robot's workspace?)")
    return conditioned


def _check_kinematics(kinematics) -> None:
    if not all(hasattr(kinematics, a) for a in ("n_joints", "position", "inverse")):
        raise TypeError(f"kinematics must be a Kinematics (e.g. Kinematics.iiwa14()), got "
                        f"{type(kinematics).__name__}")


def _check_scenario(scenario) -> None:
    if not all(hasattr(scenario, a) for a in ("demos", "n_dofs", "via_points", "objectives")):
        raise TypeError(f"scenario must be a Scenario (e.g. iiwa_table_scenario(kinematics)), "
                        f"got {type(scenario).__name__}")
