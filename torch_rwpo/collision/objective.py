"""Clearance of the whole arm along joint trajectories: a cost for RWPO and learning code,
and a report of the closest approach.

:class:`Clearance` maps joint trajectories ``(..., T, n_joints)`` to a cost ``(...)``: the
squared shortfall below ``margin`` of every capsule pair's clearance (robot-obstacle and
self-collision pairs), summed over the steps and over the stretches between them. Between
steps the clearance is bounded from below, so that no sample slips through a thin obstacle
(the U-shape's 12 mm bars) between two steps: on the straight joint-space path from
``q_t`` to ``q_{t+1}`` every point of a capsule's segment moves at most
``L = sum_j |q_{t+1,j} - q_{t,j}| reach_j`` (``RobotCollision.reach``), and a pair whose
signed distances are ``d_t`` and ``d_{t+1}`` at the steps stays at least
``(d_t + d_{t+1} - L) / 2`` apart all along (``L`` summed over both capsules of a self
pair). ``substeps`` evaluates the distances at interpolated configurations as well, which
tightens the bound by that factor. The eager cost evaluates exactly only the pairs that
can add to it (a broad phase, :meth:`Clearance.forward`); the others add exactly zero.

Use it in RWPO and :func:`~torch_rwpo.refine.refine_mean` through
``Penalties(costs=[clearance])`` (:class:`~torch_rwpo.objectives.penalties.Penalties`), or
as a differentiable loss. :meth:`Clearance.report` gives the minimum clearance per link and
the colliding pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from torch_rwpo._checks import check_int, check_positive, check_trajectory
from torch_rwpo.collision.distances import capsule_pairs
from torch_rwpo.collision.model import RobotCollision
from torch_rwpo.collision.scene import Scene
from torch_rwpo.collision.sweep import needed, swept_pairs
from torch_rwpo.tables import format_table

__all__ = ["Clearance", "ClearanceReport", "densify"]


def densify(traj: torch.Tensor, substeps: int) -> torch.Tensor:
    """``(..., T, D) -> (..., (T - 1) * substeps + 1, D)``: ``substeps - 1`` linearly
    interpolated steps between each pair of consecutive steps (the straight path between
    them, in the trajectory's own coordinates)."""
    check_int(substeps, "substeps", minimum=1)
    if substeps == 1:
        return traj
    frac = torch.arange(substeps, dtype=traj.dtype, device=traj.device) / substeps
    a, b = traj[..., :-1, None, :], traj[..., 1:, None, :]  # (..., T-1, 1, D)
    mid = a + frac[:, None] * (b - a)  # (..., T-1, substeps, D)
    return torch.cat([mid.flatten(-3, -2), traj[..., -1:, :]], -2)


@dataclass(frozen=True)
class ClearanceReport:
    """The closest approach of each link along one trajectory.

    Attributes
    ----------
    links : tuple of str
        The links with collision geometry.
    clearance : tuple of float
        Per link, its smallest signed distance (m) to any obstacle or self pair at the
        steps.
    path_clearance : tuple of float
        Per link, the lower bound of its clearance on the whole path (between the steps
        too).
    closest : tuple of str
        Per link, what it comes closest to.
    step : tuple of int
        Per link, the step of its closest approach.
    colliding : tuple of (str, str, int, float)
        Every colliding pair: ``(link, obstacle or link, first step, deepest distance)``.
    """

    links: tuple[str, ...]
    clearance: tuple[float, ...]
    path_clearance: tuple[float, ...]
    closest: tuple[str, ...]
    step: tuple[int, ...]
    colliding: tuple[tuple[str, str, int, float], ...]

    @property
    def collision_free(self) -> bool:
        """No pair overlaps at any step."""
        return not self.colliding

    def format(self) -> str:
        """A table: per link its clearance (mm) at the steps and on the path, what it comes
        closest to and when; then the colliding pairs."""
        rows = [[link, 1e3 * c, 1e3 * p, other, s] for link, c, p, other, s in zip(
            self.links, self.clearance, self.path_clearance, self.closest, self.step,
            strict=True)]
        text = format_table(["link", "clearance (mm)", "path bound (mm)", "closest to",
                             "step"], rows)
        if not self.colliding:
            return text + "\nno collisions"
        pairs = "; ".join(f"{a}-{b} from step {s} ({1e3 * d:.1f} mm)"
                          for a, b, s, d in self.colliding)
        return text + f"\ncolliding: {pairs}"


class Clearance(nn.Module):
    """Clearance cost of joint trajectories against a scene and the robot itself.

    Parameters
    ----------
    robot : RobotCollision
        The robot's capsules.
    scene : Scene, optional
        The obstacles; None for self-collision only.
    margin : float
        Clearance (m) below which a pair is penalised.
    weight : float
        Factor of the cost.
    self_collision : bool
        Whether the robot's self pairs count.
    substeps : int
        Configurations evaluated per stretch between two steps (1: the steps only); the
        bound between them tightens with it.
    ignore : sequence of (str, str)
        ``(link, obstacle or link)`` pairs left out. Links that no joint moves (the base)
        are never checked against the scene: they stand where they are mounted.
    broad_phase : int
        From how many robot-obstacle pair evaluations (configurations times pairs) on
        the eager cost (:meth:`forward`) skips the pairs far beyond the margin (0:
        always). Below it, evaluating every pair costs fewer operations than finding the
        near ones.

    Notes
    -----
    Inputs are converted to the dtype and device of ``robot``'s buffers, and results are
    returned in them (as :class:`~torch_rwpo.kinematics.robot.Kinematics` does).
    """

    def __init__(self, robot: RobotCollision, scene: Scene | None = None, *,
                 margin: float = 0.02, weight: float = 1.0, self_collision: bool = True,
                 substeps: int = 1, ignore=(), broad_phase: int = 2 ** 14):
        super().__init__()
        if not isinstance(robot, RobotCollision):
            raise TypeError(f"robot must be a RobotCollision, got {type(robot).__name__}")
        if scene is not None and not isinstance(scene, Scene):
            raise TypeError(f"scene must be a Scene or None, got {type(scene).__name__}")
        self.robot = robot
        self.scene = scene
        self.margin = check_positive(margin, "margin", allow_zero=True)
        self.weight = check_positive(weight, "weight", allow_zero=True)
        self.self_collision = bool(self_collision)
        self.substeps = check_int(substeps, "substeps", minimum=1)
        self.broad_phase = check_int(broad_phase, "broad_phase", minimum=0)
        names = scene.names if scene is not None else ()
        links = robot.links
        ignore = {tuple(pair) for pair in ignore}
        for pair in ignore:
            if len(pair) != 2 or pair[0] not in links or pair[1] not in (*names, *links):
                raise ValueError(f"ignore: {pair} is not a (link, obstacle) pair of the robot "
                                 f"and the scene")
        frames = robot.frames
        first_moving = min((k for k, f in enumerate(frames.specs) if f.kind != "fixed"),
                           default=len(frames.names))
        fixed = {n for k, n in enumerate(frames.names) if k < first_moving}
        scene_pairs = [(p, o) for p in range(len(links)) for o in range(len(names))
                       if links[p] not in fixed and (links[p], names[o]) not in ignore]
        pairs = [(links[p], names[o]) for p, o in scene_pairs]
        first = [p for p, _ in scene_pairs]
        # scene distances (M, P, O) flattened: column p * O + o
        self.register_buffer("_scene_columns", torch.tensor(
            [p * len(names) + o for p, o in scene_pairs], dtype=torch.long,
            device=robot.a.device))
        if self.self_collision:
            idx = [(i, j) for i, j in robot.pair_index.tolist()
                   if (links[i], links[j]) not in ignore and (links[j], links[i]) not in ignore]
            self.register_buffer("_self_columns", torch.tensor(
                [k for k, (i, j) in enumerate(robot.pair_index.tolist())
                 if (i, j) in idx], dtype=torch.long, device=robot.a.device))
            pairs += [(links[i], links[j]) for i, j in idx]
            first += [i for i, _ in idx]
            second = [-1] * (len(pairs) - len(idx)) + [j for _, j in idx]
        else:
            second = [-1] * len(pairs)
        #: ``(K,)`` the pairs ``(link, obstacle or link)``, in the order of :meth:`distances`.
        self.pairs = tuple(pairs)
        device = robot.a.device
        self.register_buffer("_first", torch.tensor(first, dtype=torch.long, device=device))
        self.register_buffer("_second", torch.tensor([max(j, 0) for j in second],
                                                     dtype=torch.long, device=device))
        self.register_buffer("_has_second", torch.tensor([j >= 0 for j in second],
                                                         device=device))
        # the broad phase of forward: each capsule's bounding sphere, and the scene pairs
        # it checks (not the fixed links, not the ignored pairs), (O, P)
        self.register_buffer("_bound_radius", robot.radius + (robot.b - robot.a).norm(dim=-1) / 2)
        allowed = torch.zeros(len(names), len(links), dtype=torch.bool, device=device)
        for p, o in scene_pairs:
            allowed[o, p] = True
        self.register_buffer("_allowed", allowed)
        self._n_scene = len(scene_pairs)

    def _q(self, traj: torch.Tensor) -> torch.Tensor:
        traj = check_trajectory(traj, "traj", min_steps=1)
        n = self.robot.frames.n_joints
        if traj.shape[-1] != n:
            raise ValueError(f"traj must have shape (..., T, n_joints) = (..., T, {n}), got "
                             f"{tuple(traj.shape)}")
        return traj.to(self.robot.a)

    def distances(self, traj: torch.Tensor) -> torch.Tensor:
        """Signed distances ``(..., T, K)`` of every pair of :attr:`pairs` at each step of
        joint trajectories ``traj`` ``(..., T, n_joints)``."""
        q = self._q(traj)
        lead = q.shape[:-1]
        a, b = self.robot.capsules(q.reshape(-1, q.shape[-1]).T)  # (M, P, 3)
        parts = []
        if self.scene is not None and len(self.scene):
            d = self.scene.distances(a, b, self.robot.radius).flatten(-2)
            parts.append(d[..., self._scene_columns])
        if self.self_collision and len(self._self_columns):
            parts.append(self.robot.self_distances(a, b)[..., self._self_columns])
        d = torch.cat(parts, -1) if parts else a.new_zeros(a.shape[0], 0)
        return d.reshape(*lead, d.shape[-1])

    def path_clearance(self, traj: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Signed distances at the (sub)steps ``(..., T', K)`` and their lower bounds between
        consecutive ones ``(..., T' - 1, K)`` (``T' = (T - 1) * substeps + 1``)."""
        return self._clearance_and_bound(densify(self._q(traj), self.substeps))

    def forward(self, traj: torch.Tensor) -> torch.Tensor:
        """The cost ``(...)`` of joint trajectories ``traj`` ``(..., T, n_joints)``:
        ``weight * sum relu(margin - c)^2`` over every pair's clearance ``c`` at the
        (sub)steps and its bound between them.

        Eager and from ``broad_phase`` pair evaluations on, a broad phase keeps the work
        to the pairs near the margin (:func:`~torch_rwpo.collision.sweep.swept_pairs`:
        each capsule's bounding spheres over a trajectory's steps against the obstacles'
        bounding boxes, then step by step; the self pairs by their bounding spheres): a
        pair whose bounds say that neither its step's term nor a neighbouring stretch's
        can be below the margin (:func:`~torch_rwpo.collision.sweep.needed`) contributes
        exactly zero cost and zero gradient at that step, whatever its exact distance, and
        the exact distances are computed for the other pairs only
        (:meth:`Scene.pair_distances`). The cost is the same as from
        :meth:`path_clearance` (up to the order of the sums). Under
        ``torch.compile`` every pair is evaluated (the broad phase's output size depends on
        the data).
        """
        q = densify(self._q(traj), self.substeps)
        if (torch.compiler.is_compiling()
                or q.shape[:-1].numel() * self._n_scene < self.broad_phase):
            return self.weight * self._hinge(*self._clearance_and_bound(q))
        lead, (T, n) = q.shape[:-2], q.shape[-2:]
        q = q.reshape(-1, T, n)
        a, b = self.robot.segments(q.reshape(-1, n).T)  # (3, P, M), M = B * T
        motion = torch.diff(q, dim=-2).abs() @ self.robot.reach  # (B, T - 1, P)
        cost = q.new_zeros(q.shape[0])
        if self._n_scene:
            cost = cost + self._scene_cost(a, b, motion)
        if self.self_collision and len(self._self_columns):
            cost = cost + self._self_cost(a, b, motion)
        return self.weight * cost.reshape(lead)

    def _hinge(self, d: torch.Tensor, bound: torch.Tensor) -> torch.Tensor:
        """``sum relu(margin - x)^2`` over the steps and pairs of ``d`` ``(..., T, K)`` and
        ``bound`` ``(..., T - 1, K)``: ``(...)``."""
        short = (self.margin - d).clamp_min(0.0)
        short_between = (self.margin - bound).clamp_min(0.0)
        return (short * short).sum((-2, -1)) + (short_between * short_between).sum((-2, -1))

    def _scene_cost(self, a: torch.Tensor, b: torch.Tensor,
                    motion: torch.Tensor) -> torch.Tensor:
        """The robot-scene part of the cost ``(B,)`` of capsules ``a``-``b`` ``(3, P, B * T)``
        that move at most ``motion`` ``(B, T - 1, P)`` between steps: exact distances for
        the pairs :meth:`_scene_pairs` keeps (:meth:`_kept_cost`)."""
        (_, P, M), B = a.shape, motion.shape[0]
        move = motion.permute(2, 0, 1)  # (P, B, T - 1)
        obstacle, p, m = self._scene_pairs(a, b, move)
        pm = p * M + m  # ascending in (obstacle, p, b, t)
        ends = (x.reshape(3, P * M).index_select(1, pm).T for x in (a, b))  # (n, 3)
        d = self.scene.pair_distances(*ends, self.robot.radius[p], obstacle)
        return self._kept_cost(d, obstacle * P + p, p, m, move, B)

    def _scene_pairs(self, a: torch.Tensor, b: torch.Tensor,
                     move: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The scene's broad phase: the (obstacle, capsule, configuration) triples ``(n,)``
        each whose exact distance can add to the cost
        (:func:`~torch_rwpo.collision.sweep.swept_pairs`), of capsules ``a``-``b``
        ``(3, P, B * T)`` that move at most ``move`` ``(P, B, T - 1)``."""
        P, B = a.shape[1], move.shape[1]
        scene = self.scene
        with torch.no_grad():
            normal = scene.plane_rotation[:, :, 2]
            return swept_pairs(
                ((a + b) / 2).reshape(3, P, B, -1), self._bound_radius, move, self.margin,
                box_center=scene.bound_center, box_half=scene.bound_half,
                plane_normal=normal, plane_offset=(normal * scene.plane_position).sum(-1),
                allowed=self._allowed)

    def _self_cost(self, a: torch.Tensor, b: torch.Tensor,
                   motion: torch.Tensor) -> torch.Tensor:
        """The self-collision part of the cost ``(B,)``, as :meth:`_scene_cost`: exact
        distances for the pairs :meth:`_self_pairs` keeps."""
        (_, P, M), B = a.shape, motion.shape[0]
        i, j = self.robot.pair_index[self._self_columns].unbind(1)  # (Q,)
        pair, m, move = self._self_pairs(a, b, motion.permute(2, 0, 1), i, j)
        r = self.robot.radius

        def ends(x, k):  # (3, n) of the capsules k (Q,) of the kept pairs
            return x.reshape(3, P * M).index_select(1, k[pair] * M + m)

        d = capsule_pairs(ends(a, i), ends(b, i), r[i][pair], ends(a, j), ends(b, j),
                          r[j][pair])
        return self._kept_cost(d, pair, pair, m, move, B)

    def _self_pairs(self, a: torch.Tensor, b: torch.Tensor, move: torch.Tensor,
                    i: torch.Tensor, j: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The self pairs' broad phase, of capsules ``a``-``b`` ``(3, P, B * T)`` that move
        at most ``move`` ``(P, B, T - 1)``, for the self pairs of capsules ``i``, ``j``
        ``(Q,)``: the (self pair, configuration) pairs ``(n,)`` each, ascending, where the
        two capsules' bounding spheres come near
        (:func:`~torch_rwpo.collision.sweep.needed`), and how far both capsules of each
        self pair move ``(Q, B, T - 1)``."""
        M, B = a.shape[2], move.shape[1]
        move = move[i] + move[j]  # (Q, B, T - 1): both capsules move
        with torch.no_grad():
            c = (a + b) / 2  # (3, P, M)
            gap = ((c[:, i] - c[:, j]).square().sum(0).sqrt()
                   - (self._bound_radius[i] + self._bound_radius[j])[:, None])
            qm = needed(gap.reshape(len(i), B, -1), move, self.margin).flatten()
            qm = qm.nonzero()[:, 0]
        return qm // M, qm % M, move  # ascending in (pair, b, t)

    def _kept_cost(self, d: torch.Tensor, pair: torch.Tensor, row: torch.Tensor,
                   m: torch.Tensor, move: torch.Tensor, B: int) -> torch.Tensor:
        """The cost ``(B,)`` of the pairs a broad phase kept: distances ``d`` ``(n,)`` of
        pairs ``pair`` at configurations ``m = b * T + t`` ``(n,)``, in ascending order of
        ``(pair, m)``, whose capsules move at most ``move[row]`` ``(R, B, T - 1)``.

        A pair is kept where lower bounds ``s`` of its distances say its distance at the
        step can add to the cost (:func:`~torch_rwpo.collision.sweep.needed`): elsewhere
        its step term and both its stretches' terms are exactly zero, and every stretch
        that can add to the cost has both ends kept (consecutive entries).
        """
        T = move.shape[-1] + 1
        short = (self.margin - d).clamp_min(0.0)
        cost = d.new_zeros(B).index_add(0, m // T, short * short)
        with torch.no_grad():
            key = pair * (B * T) + m
            stretch = ((key[1:] == key[:-1] + 1) & (m[:-1] % T != T - 1)).nonzero()[:, 0]
        at = m[stretch]
        moved = move.reshape(-1)[(row[stretch] * B + at // T) * (T - 1) + at % T]
        short = (self.margin - (d[stretch] + d[stretch + 1] - moved) / 2).clamp_min(0.0)
        return cost.index_add(0, at // T, short * short)

    def _clearance_and_bound(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Signed distances ``(..., T, K)`` at every configuration of ``q``
        ``(..., T, n_joints)`` and their bounds between steps ``(..., T - 1, K)``."""
        d = self.distances(q)
        return d, self._bound(d, torch.diff(q, dim=-2).abs() @ self.robot.reach,
                              slice(None))

    def _bound(self, d: torch.Tensor, motion: torch.Tensor, cols: slice) -> torch.Tensor:
        """``(d_t + d_{t+1} - L) / 2`` ``(..., T - 1, K')`` of the pairs ``cols`` of
        :attr:`pairs` with distances ``d`` ``(..., T, K')``, their capsules moving at most
        ``motion`` ``(..., T - 1, P)`` between steps."""
        first, second = self._first[cols], self._second[cols]
        moved = motion[..., first] + torch.where(self._has_second[cols], motion[..., second],
                                                 0.0)
        return (d[..., :-1, :] + d[..., 1:, :] - moved) / 2

    @torch.no_grad()
    def report(self, traj: torch.Tensor) -> ClearanceReport:
        """The closest approach per link and the colliding pairs of one trajectory
        ``(T, n_joints)``."""
        q = self._q(traj)
        if q.ndim != 2:
            raise ValueError(f"traj must be one trajectory (T, n_joints), got "
                             f"{tuple(q.shape)}")
        d, bound = self.path_clearance(q)  # (T', K), (T' - 1, K)
        step_of = torch.arange(d.shape[0], device=d.device) // self.substeps
        links = tuple(dict.fromkeys(self.robot.links))
        clearance, path, closest, steps = [], [], [], []
        for link in links:
            cols = [k for k, (a, b) in enumerate(self.pairs) if link in (a, b)]
            if not cols:
                clearance.append(float("inf"))
                path.append(float("inf"))
                closest.append("")
                steps.append(0)
                continue
            sub = d[:, cols]
            flat = int(sub.argmin())
            t, k = divmod(flat, len(cols))
            a, b = self.pairs[cols[k]]
            clearance.append(float(sub.min()))
            both = torch.cat([sub.min(0).values, bound[:, cols].min(0).values
                              if len(bound) else sub.min(0).values])
            path.append(float(both.min()))
            closest.append(b if a == link else a)
            steps.append(int(step_of[t]))
        colliding: dict[tuple[str, str], tuple[int, float]] = {}
        for k, pair in enumerate(self.pairs):  # per link pair: first step, deepest distance
            hit = (d[:, k] < 0).nonzero()
            if len(hit):
                first, deepest = int(step_of[hit[0, 0]]), float(d[:, k].min())
                if pair in colliding:
                    first, deepest = (min(first, colliding[pair][0]),
                                      min(deepest, colliding[pair][1]))
                colliding[pair] = (first, deepest)
        return ClearanceReport(links, tuple(clearance), tuple(path), tuple(closest),
                               tuple(steps), tuple((a, b, s, x) for (a, b), (s, x)
                                                   in colliding.items()))
