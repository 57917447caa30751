"""A small joint-space task with one obstacle: the iiwa's wrist swept through a ball.

:func:`ball_on_the_path` builds it: the straight joint-space path from the iiwa's home
configuration to a goal (:data:`BALL_GOAL_OFFSET` added to the home) sweeps the wrist (the
origin of ``iiwa_link_7``) through a ball of radius 5 cm centred where the wrist is at the
path's middle; a ProMP fitted to demonstrations around that path (each bowed by a seeded
random amount, so their mean still goes through the ball); the two joint-space via points
(the start at phase 0, the goal at phase 1) and the
:class:`~torch_rwpo.collision.objective.Clearance` of the arm's capsules against the ball.
A run with ``Penalties(costs=[task.clearance])`` has to leave the straight path to reach the
goal clear of the ball: the task of the clearance tests of RWPO and ``refine_mean``
(tests/test_collision_objective.py), of ``benchmarks/bench_collision.py --rwpo`` and of the
collision tutorial (docs/collision_figures.py, which hangs the ball over the table scene).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_int, check_positive
from torch_rwpo.collision import Clearance, Obstacle, RobotCollision, Scene
from torch_rwpo.objectives import ViaPoint
from torch_rwpo.promp import ProMP

__all__ = ["BALL_GOAL_OFFSET", "BallTask", "ball_on_the_path"]

#: The goal's offset from the iiwa's home configuration (rad): the first joint turns most,
#: which sweeps the wrist sideways across the table.
BALL_GOAL_OFFSET = (1.2, 0.3, 0.0, -0.2, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class BallTask:
    """The ball-on-the-path task (:func:`ball_on_the_path`).

    Attributes
    ----------
    start, goal : torch.Tensor
        ``(7,)`` joint configurations (rad) at phase 0 and 1.
    scene : Scene
        The ball (one sphere obstacle named ``"ball"``).
    clearance : Clearance
        The arm's capsules against the ball, without self-collision pairs.
    promp : ProMP
        Joint-space, fitted to the demonstrations.
    demos : torch.Tensor
        ``(n_demos, n_steps, 7)`` the demonstrations.
    """

    start: torch.Tensor
    goal: torch.Tensor
    scene: Scene
    clearance: Clearance
    promp: ProMP
    demos: torch.Tensor

    @property
    def via_points(self) -> list[ViaPoint]:
        """The start at phase 0 and the goal at phase 1, in joint space."""
        return [ViaPoint(self.start, phase=0.0), ViaPoint(self.goal, phase=1.0)]


def ball_on_the_path(kin, robot: RobotCollision | None = None, *, n_steps: int = 16,
                     n_demos: int = 8, n_basis: int = 5, radius: float = 0.05,
                     margin: float = 0.03, weight: float = 1e3, bow: float = 0.15,
                     seed: int = 0) -> BallTask:
    """The iiwa's wrist swept through a ball on the straight joint path to a goal.

    Parameters
    ----------
    kin : Kinematics
        The iiwa 14 (:meth:`~torch_rwpo.kinematics.robot.Kinematics.iiwa14`); the task is in
        its dtype and device.
    robot : RobotCollision, optional
        Its collision model; built from ``kin`` by default, without self-collision pairs
        (the clearance does not use them).
    n_steps : int
        Steps of each demonstration.
    n_demos : int
        Demonstrations, each the straight path from the start to the goal plus
        ``sin(pi s) * bow * e`` at phase ``s``, ``e`` ``(7,)`` standard normal.
    n_basis : int
        Basis functions per joint of the ProMP.
    radius : float
        The ball's radius (m).
    margin, weight : float
        Of the :class:`~torch_rwpo.collision.objective.Clearance`.
    bow : float
        Scale of the demonstrations' bows (rad).
    seed : int
        Of the demonstrations' bows (drawn in float64 on the CPU, whatever ``kin``'s dtype).

    Returns
    -------
    BallTask
        The demonstrations' mean passes through the ball (by about 10 cm with the
        defaults).

    Raises
    ------
    ValueError
        If ``kin`` does not have the iiwa's 7 joints, naming it.
    """
    if kin.n_joints != len(BALL_GOAL_OFFSET):
        raise ValueError(f"kin must be the iiwa 14 (7 joints), got {kin.n_joints} joints")
    check_int(n_steps, "n_steps", minimum=2)
    check_int(n_demos, "n_demos", minimum=2)
    check_positive(radius, "radius")
    check_positive(bow, "bow", allow_zero=True)
    if robot is None:
        robot = RobotCollision.from_kinematics(kin, self_pairs=())
    like = {"dtype": kin.dtype, "device": kin.home.device}
    start = kin.home.clone()
    goal = kin.home + torch.tensor(BALL_GOAL_OFFSET, **like)
    wrist = kin.link_frames()(((start + goal) / 2)[:, None])[1][-2, :, 0]  # iiwa_link_7
    scene = Scene([Obstacle("ball", "sphere", tuple(wrist.tolist()), size=(radius,))],
                  **like)
    clearance = Clearance(robot, scene, margin=margin, weight=weight, self_collision=False)
    s = torch.linspace(0, 1, n_steps, dtype=torch.float64)[:, None]
    g = torch.Generator().manual_seed(seed)
    start64, goal64 = start.double().cpu(), goal.double().cpu()
    demos = torch.stack([start64 + s * (goal64 - start64) + torch.sin(torch.pi * s) * bow
                         * torch.randn(7, generator=g, dtype=torch.float64)
                         for _ in range(n_demos)]).to(**like)
    promp = ProMP(7, n_basis, **like).fit(demos)
    return BallTask(start, goal, scene, clearance, promp, demos)
