"""A task-space task for any robot: via points inside its workspace, demonstrations in its
joint space.

:func:`workspace_scenario` does for any :class:`~torch_rwpo.kinematics.robot.Kinematics`
what :func:`~torch_rwpo.tasks.iiwa.iiwa_table_scenario` does for the iiwa: M joint-space
waypoints around the robot's home, demonstrations through them
(:func:`~torch_rwpo.demos.synthetic_demos`), and M end-effector via points a few
centimetres off the demonstrations, each the forward kinematics of a configuration near a
waypoint, so every via point is reachable. ``torch-rwpo demo --robot FILE`` runs it.
"""

from __future__ import annotations

import math

import torch

from torch_rwpo._checks import check_int, check_positive
from torch_rwpo.demos import synthetic_demos
from torch_rwpo.tasks.scenarios import Scenario

__all__ = ["workspace_scenario", "via_point_names"]

#: The via points' distances from the demonstrations' waypoints (m): far enough that RWPO
#: has to move the ProMP, near enough that IK conditioning stays near the demonstrations.
_OFFSET_RANGE = (0.02, 0.10)
_MIN_SEPARATION = 0.15  #: between via points, m
_MIN_SINGULAR_VALUE = 0.05  #: of the position Jacobian at every waypoint, m/rad
_MIN_HEIGHT = 0.05  #: of a via point above the root link's xy plane, m
_TRIES = 2000


def workspace_scenario(kinematics, *, n_via_points: int = 3, n_demos: int = 10,
                       noise: float = 0.05, lengths: tuple[int, int] = (90, 110),
                       spread: float = 0.4, seed: int = 0) -> Scenario:
    """Demonstrations and via points inside the workspace of ``kinematics``.

    Waypoints ``q_i`` (M of them) are drawn around ``kinematics.home``: each joint within
    ``spread`` times half its range (half of 2 pi for an unlimited joint), inside its
    limits. The via point configurations ``q_i'`` are drawn within 0.15 rad of them. A
    draw is kept when the via points ``x_i = FK(q_i')`` are at least 0.15 m apart and
    0.05 m above the root link's xy plane, each is 2 to 10 cm from ``FK(q_i)``, and the
    position Jacobian is well conditioned (smallest singular value >= 0.05 m/rad) at every
    ``q_i`` and ``q_i'``. The demonstrations are smooth joint-space paths through the
    ``q_i`` (joint noise ``noise``); the via points are at phase 0 (the first), at the
    closest approach (the middle ones) and at phase 1 (the last), as in the iiwa task.

    Parameters
    ----------
    kinematics : Kinematics
        The robot.
    n_via_points : int
        M >= 2.
    n_demos, noise, lengths
        Number of demonstrations (>= 1), their joint noise (rad, >= 0), the range of their
        lengths.
    spread : float
        In (0, 1]: how far from home the waypoints may lie, as a fraction of each joint's
        half range.
    seed : int
        Seeds every draw (>= 0).

    Returns
    -------
    Scenario
        Demonstrations ``(T_i, n_joints)`` and via points ``(M, 3)`` (m, root-link frame)
        with ``map = kinematics.position``.

    Raises
    ------
    ValueError
        If no draw of 2000 satisfies the criteria (a robot too small for via points 0.15 m
        apart, or with too little range).
    """
    if not all(hasattr(kinematics, a) for a in ("position", "jacobian", "joint_limits",
                                                "home", "clamp")):
        raise TypeError(f"kinematics must be a Kinematics, got {type(kinematics).__name__}")
    check_int(n_via_points, "n_via_points", minimum=2)
    check_int(n_demos, "n_demos", minimum=1)
    check_positive(noise, "noise", allow_zero=True)
    spread = check_positive(spread, "spread")
    if spread > 1:
        raise ValueError(f"spread must be in (0, 1], got {spread}")
    check_int(seed, "seed", minimum=0)
    g = torch.Generator().manual_seed(seed)
    dtype = torch.float64
    lower, upper = (x.to(dtype) for x in kinematics.joint_limits)
    home = kinematics.home.to(dtype)
    half = torch.where(lower.isfinite() & upper.isfinite(), (upper - lower) / 2,
                       torch.full_like(lower, math.pi)).clamp(max=math.pi)
    lo = torch.maximum(home - spread * half, lower)
    hi = torch.minimum(home + spread * half, upper)
    m, n = n_via_points, kinematics.n_joints
    for _ in range(_TRIES):
        q = lo + (hi - lo) * torch.rand(m, n, generator=g, dtype=dtype)
        q_via = torch.clamp(q + 0.15 * (2 * torch.rand(m, n, generator=g, dtype=dtype) - 1),
                            lower, upper)
        if _acceptable(kinematics, q, q_via):
            break
    else:
        raise ValueError(f"no task found in the workspace of the robot ({n} joints, end link "
                         f"{getattr(kinematics, 'end_link', '?')!r}) in {_TRIES} draws: via "
                         f"points {_MIN_SEPARATION} m apart, {_MIN_HEIGHT} m above its base, "
                         f"at well-conditioned configurations within {spread:g} of each "
                         f"joint's half range around home")
    with torch.no_grad():
        targets = kinematics.position(q_via).to(torch.get_default_dtype())
    demos = [kinematics.clamp(d) for d in
             synthetic_demos(q.to(torch.get_default_dtype()), n=n_demos, noise=noise,
                             lengths=lengths, generator=g)]
    phases = (0.0, *(None,) * (m - 2), 1.0)
    name = getattr(kinematics, "end_link", "end link")
    return Scenario(name=f"{n}-joint robot to {name}, {m} task-space via points", demos=demos,
                    via_points=targets, phases=phases, map=kinematics.position,
                    names=via_point_names(m))


def via_point_names(m: int) -> tuple[str, ...]:
    """Names of the workspace task's ``m`` via points, in the order of their phases:
    "start" and "end", and between them "middle" (one) or "waypoint 1", ... (more).

    >>> via_point_names(3), via_point_names(4)
    (('start', 'middle', 'end'), ('start', 'waypoint 1', 'waypoint 2', 'end'))
    """
    inner = ["middle"] if m == 3 else [f"waypoint {i}" for i in range(1, m - 1)]
    return ("start", *inner, "end")


def _acceptable(kinematics, q: torch.Tensor, q_via: torch.Tensor) -> bool:
    """Whether the draw meets :func:`workspace_scenario`'s criteria."""
    with torch.no_grad():
        x, x_demo = kinematics.position(q_via).double(), kinematics.position(q).double()
        if (x[:, 2] < _MIN_HEIGHT).any():
            return False
        apart = torch.cdist(x, x) + 1e9 * torch.eye(len(x), dtype=x.dtype)
        if float(apart.min()) < _MIN_SEPARATION:
            return False
        offset = torch.linalg.vector_norm(x - x_demo, dim=-1)
        if not bool(((offset >= _OFFSET_RANGE[0]) & (offset <= _OFFSET_RANGE[1])).all()):
            return False
        jac = kinematics.jacobian(torch.cat([q, q_via])).double()  # (2M, 3, n)
        return float(torch.linalg.svdvals(jac)[:, -1].min()) >= _MIN_SINGULAR_VALUE
