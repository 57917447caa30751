"""The iiwa table task of thesis chapter 4: its via points, its demonstrations, and the
recipe that optimises it in task space.

:func:`iiwa_table_scenario` is the task: 7-DoF demonstrations and 3 end-effector via
points above a table.

:func:`iiwa_ik_rwpo` is the library's default way through 3D via points with the iiwa:
fit a joint-space ProMP, condition it on the inverse kinematics of the via points
(:func:`~torch_rwpo.kinematics.conditioning.condition_on_positions`), then run RWPO on the
task-space distances with length and jerk penalties on the end-effector path. The examples,
the benchmarks and ``torch-rwpo demo`` share it.
"""

from __future__ import annotations

import torch

from torch_rwpo._checks import check_int
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.kinematics.conditioning import JOINT_COV_FLOOR, condition_on_positions
from torch_rwpo.kinematics.protocol import KinematicsLike, check_kinematics
from torch_rwpo.objectives import Penalties
from torch_rwpo.promp import ProMP
from torch_rwpo.rwpo import RWPO, RWPOResult
from torch_rwpo.tasks.scenarios import Scenario

__all__ = [
    "IIWA_TASK",
    "IIWA_TASK_PHASES",
    "IIWA_TASK_NAMES",
    "iiwa_table_scenario",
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
#: Exploration: a ProMP from 10 demonstrations has a rank-9 covariance; the joint-space
#: floor (std 0.1 rad) lets RWPO explore every weight.
IIWA_COV_FLOOR = JOINT_COV_FLOOR
IIWA_ITERATIONS = 100  #: RWPO iterations of the recipe
IIWA_SAMPLES = 256  #: samples per RWPO update
#: Length (beta_1) and jerk (beta_2) penalties on the end-effector path: a fifth of the
#: thesis' 7-DoF weights (0.15, 100), the largest that let every via point be reached at
#: RWPO's relative temperature (``benchmarks/bench_quality.py``, penalty table): the
#: thesis' own pull the place via point up to centimetres off its target.
IIWA_PENALTIES = {"length": 0.03, "jerk": 20.0}


#: The iiwa task above a table (metres, robot base frame; the table top is z = 0): start
#: over the right of the table, grasp low in front of the robot, place over the left.
IIWA_TASK = torch.tensor([[0.45, -0.35, 0.45], [0.65, 0.0, 0.15], [0.45, 0.35, 0.45]])
#: Their phases: the start at 0, the grasp anywhere (the closest point), the place at 1.
IIWA_TASK_PHASES = (0.0, None, 1.0)
#: Their names, in the warnings, tables and figures.
IIWA_TASK_NAMES = ("start", "grasp", "place")
# Where the demonstrations pass: the grasp and place a little off the task's.
_IIWA_DEMO_OFFSET = torch.tensor([[0.0, 0.0, 0.0], [-0.05, 0.06, 0.08], [0.04, -0.05, 0.05]])


def iiwa_table_scenario(kinematics: KinematicsLike, *, n_demos: int = 10, noise: float = 0.05,
                        lengths: tuple[int, int] = (90, 110), seed: int = 0) -> Scenario:
    """7-DoF demonstrations that move the iiwa's end effector above a table (thesis 4.4).

    The demonstrations are smooth joint-space paths (:func:`synthetic_demos`, joint noise
    ``noise`` rad) through the inverse kinematics of a start, a lift, a grasp near the
    table and a place position, each passing a few centimetres from the task's grasp and
    place. The 3 via points are 3D end-effector positions: the start (phase 0), the grasp
    (minimum distance over the trajectory) and the place (phase 1), mapped through
    ``kinematics.position``.

    Parameters
    ----------
    kinematics : KinematicsLike
        The robot, e.g. ``Kinematics.iiwa14()``.
    n_demos, noise, lengths, seed
        Number of demonstrations (>= 1), their joint noise (rad, >= 0), the range of
        their lengths, and the seed (>= 0).
    """
    check_kinematics(kinematics)
    check_int(n_demos, "n_demos", minimum=1)
    check_int(seed, "seed", minimum=0)
    demo_points = IIWA_TASK + _IIWA_DEMO_OFFSET
    lift = 0.5 * (demo_points[0] + demo_points[1]) + torch.tensor([0.0, 0.0, 0.15])
    task_path = torch.stack([demo_points[0], lift, demo_points[1], demo_points[2]])
    ik = kinematics.inverse(task_path.to(kinematics.dtype))
    if float(ik.error.max()) > 1e-3:
        raise ValueError(f"the iiwa task is out of reach: IK errors {ik.error.tolist()} m")
    g = torch.Generator().manual_seed(seed)
    demos = [kinematics.clamp(d) for d in
             synthetic_demos(ik.q.to(torch.get_default_dtype()), n=n_demos, noise=noise,
                             lengths=lengths, generator=g)]
    return Scenario(name="iiwa 14, 3 task-space via points", demos=demos,
                    via_points=IIWA_TASK.clone(), phases=IIWA_TASK_PHASES,
                    map=kinematics.position, names=IIWA_TASK_NAMES)


def iiwa_promp(scenario, *, device=None) -> ProMP:
    """The joint-space ProMP of the recipe, fitted to the scenario's demonstrations."""
    _check_scenario(scenario)
    return ProMP(scenario.n_dofs, IIWA_N_BASIS, cov_floor=IIWA_COV_FLOOR,
                 device=device).fit(scenario.demos)


def optimise_task(kinematics: KinematicsLike, promp: ProMP, objectives, *,
                  iterations: int = IIWA_ITERATIONS, samples: int = IIWA_SAMPLES, seed: int = 0,
                  progress: bool = False, compile: bool = False
                  ) -> tuple[RWPOResult, torch.Tensor]:
    """RWPO with the recipe's length and jerk penalties (:data:`IIWA_PENALTIES`) on the
    end-effector path.

    ``compile`` is :class:`~torch_rwpo.rwpo.RWPO`'s: the first call compiles (seconds,
    cached on disk by inductor), and later calls in the process with the same shapes
    run the compiled kernels (docs/performance.md measures both for this recipe).

    Returns
    -------
    result : RWPOResult
    distances : torch.Tensor
        ``(O,)`` mean distance of 1,000 trajectories sampled from the result to each
        objective.
    """
    check_kinematics(kinematics)
    check_int(seed, "seed", minimum=0)
    opt = RWPO(promp, objectives, samples=samples, n_steps=IIWA_N_STEPS,
               penalties=Penalties(**IIWA_PENALTIES, map=kinematics.position),
               compile=compile,
               generator=torch.Generator().manual_seed(seed))
    result = opt.run(iterations, progress=progress)
    d = opt.sample_distances(result.promp, 1000, generator=torch.Generator().manual_seed(seed))
    return result, d.mean(1)


def iiwa_ik_rwpo(kinematics: KinematicsLike, scenario, *, promp: ProMP | None = None,
                 iterations: int = IIWA_ITERATIONS, samples: int = IIWA_SAMPLES, seed: int = 0,
                 progress: bool = False, compile: bool = False
                 ) -> tuple[RWPOResult, torch.Tensor]:
    """IK-condition a ProMP on the scenario's 3D via points, then :func:`optimise_task`
    (``iterations``, ``samples``, ``seed``, ``progress`` and ``compile`` are its).

    Parameters
    ----------
    kinematics : KinematicsLike
        The robot (``Kinematics.iiwa14()``).
    scenario : Scenario
        E.g. :func:`iiwa_table_scenario`.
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
    check_kinematics(kinematics)
    _check_scenario(scenario)
    if promp is not None and not isinstance(promp, ProMP):
        raise TypeError(f"promp must be a ProMP or None, got {type(promp).__name__}")
    promp = iiwa_promp(scenario) if promp is None else promp
    conditioned = ik_conditioned(promp, kinematics, scenario.via_points, scenario.phases,
                                 n_steps=IIWA_N_STEPS)
    return optimise_task(kinematics, conditioned, scenario.objectives(),
                         iterations=iterations, samples=samples, seed=seed,
                         progress=progress, compile=compile)


def ik_conditioned(promp: ProMP, kinematics: KinematicsLike, targets, phases, *,
                   n_steps: int) -> ProMP:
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


def _check_scenario(scenario) -> None:
    if not all(hasattr(scenario, a) for a in ("demos", "n_dofs", "via_points", "objectives")):
        raise TypeError(f"scenario must be a Scenario (e.g. iiwa_table_scenario(kinematics)), "
                        f"got {type(scenario).__name__}")
