"""Solving the task: the two-stage RWPO of the thesis (5.2) and the one-stage 6D variant.

- :func:`two_stage` is the thesis' solution (5.2): RWPO on the position in 3D; keep the
  weight indices that were relevant for each via point and the phase at which the
  optimised mean passes it; a 6D ProMP from the optimised positions and the demonstrated
  orientations; RWPO on the orientation at those phases, with relevances only on the
  orientation weights at the kept indices (the coupling of position and orientation).
  Two additions (:class:`TwoStageSettings`; docs/experiments.md says what each changes): a
  :class:`~torch_rwpo.tasks.bar_window.objectives.WindowPassage` objective keeps the path
  straight between the window's via points, and the window via points hold the turned
  orientation up to the wall.
- :func:`one_stage` is the variant the thesis found to fail: one 6D ProMP and RWPO with
  the 6D pose via points (and the passage) at once.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_int
from torch_rwpo.diagnostics import UnreachedWarning
from torch_rwpo.objectives import Penalties, ViaPoint
from torch_rwpo.objectives.orientation import OrientationViaPoint, PoseViaPoint
from torch_rwpo.promp import ProMP
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.rwpo import RWPO
from torch_rwpo.tasks.bar_window.evaluation import (
    BarWindowOutcome,
    closest_phases,
    evaluate_trajectory,
)
from torch_rwpo.tasks.bar_window.objectives import WindowPassage, position_objectives
from torch_rwpo.tasks.bar_window.task import BarWindowTask

__all__ = ["TwoStageSettings", "kept_indices", "two_stage", "one_stage"]


@dataclass(frozen=True)
class TwoStageSettings:
    """Hyperparameters of :func:`two_stage` and :func:`one_stage`, tuned on this task with
    ``examples/bar_through_window.py``: docs/experiments.md has what the thesis' values
    gave there, setting by setting.

    Attributes
    ----------
    n_basis : int
        K of the 3D position ProMP and of the one-stage 6D ProMP.
    n_basis_orientation : int
        K of the 6D ProMP of stage 2 (the thesis: 30 and 31 for its T = 400-800). With
        another K than ``n_basis`` the optimised positions are refitted on the new basis
        and the kept indices mapped by phase.
    iterations : (int, int)
        RWPO iterations of stage 1 and stage 2; the one-stage run gets their sum.
    samples : int
        Samples per objective update (the thesis: 120).
    beta : float
        RWPO's (relative) beta of the position stage and of the one-stage run.
    beta_orientation : float, optional
        RWPO's beta of stage 2; ``beta`` when None.
    relevance_samples : int
        Of the PCC relevances (thesis rescaling "threshold").
    n_steps : int
        T of the optimised trajectories.
    length, jerk : float
        beta_1, beta_2 of the length and jerk penalties on the position path (thesis eq.
        4.1; the thesis: 0.1 and 1000 for its T = 80, which pull the path off the window's
        via points here).
    passage : bool
        Add the :class:`~torch_rwpo.tasks.bar_window.objectives.WindowPassage` objective to
        the position stage (and to the one-stage run); False gives the thesis' 4 via
        points alone.
    hold_orientation : bool
        In stage 2 the window via points hold the turned orientation from where the
        optimised path passes them to where it crosses the wall's mid-plane
        (:class:`~torch_rwpo.objectives.orientation.OrientationViaPoint` over a phase
        interval); False measures it at their phases only, and RWR then leaves the
        orientation between them, where the bar passes the wall, free.
    keep_threshold : float
        A basis index k is kept for a via point when its stage-1 relevance on some
        position DoF is at least this.
    orientation_relevance : {"pcc", "indices"}
        Stage-2 relevances on the orientation weights at the kept indices: the
        threshold-rescaled PCC relevances of the orientation objectives, or 1.
    orientation_weight : float
        Metres per radian of the one-stage 6D pose via points (the bar's half-length: both
        errors move its ends alike).
    cov_floor : float
        Of the fitted ProMPs.
    """

    n_basis: int = 15
    n_basis_orientation: int = 15
    iterations: tuple[int, int] = (150, 60)
    samples: int = 200
    beta: float = 4.0
    beta_orientation: float | None = None
    relevance_samples: int = 10_000
    n_steps: int = 100
    length: float = 0.05
    jerk: float = 30.0
    passage: bool = True
    hold_orientation: bool = True
    keep_threshold: float = 0.5
    orientation_relevance: str = "pcc"
    orientation_weight: float = 0.2
    cov_floor: float = 1e-8

    def __post_init__(self):
        check_int(self.n_basis, "n_basis", minimum=2)
        check_int(self.n_basis_orientation, "n_basis_orientation", minimum=2)
        for i in self.iterations:
            check_int(i, "iterations", minimum=1)
        if not 0.0 < self.keep_threshold <= 1.0:
            raise ValueError(f"keep_threshold must lie in (0, 1], got {self.keep_threshold}")
        if self.orientation_relevance not in ("pcc", "indices"):
            raise ValueError(f"orientation_relevance must be 'pcc' or 'indices', got "
                             f"{self.orientation_relevance!r}")


def kept_indices(relevances: torch.Tensor, *, n_dofs: int, threshold: float = 0.5
                 ) -> torch.Tensor:
    """Basis indices relevant for each objective: ``(O, D*K)`` -> bool ``(O, K)``.

    Index k is kept for objective o when ``relevances[o, d*K + k] >= threshold`` for some
    DoF d (DoF-major weights).
    """
    o, n = relevances.shape
    if n % n_dofs:
        raise ValueError(f"relevances (O, D*K) = {tuple(relevances.shape)} is not a multiple "
                         f"of n_dofs = {n_dofs}")
    return (relevances.reshape(o, n_dofs, n // n_dofs) >= threshold).any(1)


def _crossing_phase(traj: torch.Tensor, wall_x: float) -> float | None:
    """Phase at which the centre of ``traj`` ``(T, >=1)`` first crosses ``x = wall_x``."""
    s = traj[:, 0] - wall_x
    cross = ((s[:-1] < 0) != (s[1:] < 0)).nonzero()
    if not len(cross):
        return None
    i = int(cross[0])
    frac = float(s[i] / (s[i] - s[i + 1]))
    return (i + frac) / (traj.shape[0] - 1)


def _resample_indices(keep: torch.Tensor, n_basis: int) -> torch.Tensor:
    """Kept indices ``(O, K1)`` on another basis of K2 centres, by the nearest phase."""
    k1 = keep.shape[-1]
    if k1 == n_basis:
        return keep
    src = torch.linspace(0, 1, k1, dtype=torch.float64)
    dst = torch.linspace(0, 1, n_basis, dtype=torch.float64)
    nearest = (dst[:, None] - src).abs().argmin(-1)
    return keep[:, nearest]


def _infeasible(task: BarWindowTask) -> BarWindowOutcome | None:
    f = task.feasibility()
    return None if f.feasible else BarWindowOutcome(status="infeasible", feasibility=f)


def _outcome(task, promp6, settings, results, seconds, phases=None) -> BarWindowOutcome:
    traj = promp6.mean_trajectory(2 * settings.n_steps)
    ev = evaluate_trajectory(traj, task)
    return BarWindowOutcome(status=ev["status"], feasibility=task.feasibility(),
                            trajectory=traj, promp=promp6, check=ev["check"],
                            window_error_deg=ev["window_error_deg"],
                            position_errors=ev["position_errors"],
                            orientation_errors_deg=ev["orientation_errors_deg"],
                            results=results, phases=tuple(phases or ev["phases"]),
                            seconds=seconds)


def _check_demos(demos) -> list[torch.Tensor]:
    demos = list(demos)
    for i, d in enumerate(demos):
        if not isinstance(d, torch.Tensor) or d.ndim != 2 or d.shape[-1] != 6:
            shape = tuple(d.shape) if isinstance(d, torch.Tensor) else type(d).__name__
            raise ValueError(f"demos[{i}] must be a (T_i, 6) tensor (position, quaternion "
                             f"xyz), got {shape}")
    return demos


def two_stage(task: BarWindowTask, demos: Sequence[torch.Tensor], *,
              settings: TwoStageSettings | None = None,
              generator: torch.Generator | None = None) -> BarWindowOutcome:
    """The thesis' two-stage solution (5.2): position in 3D, then orientation in 6D.

    1. A 3D ProMP on the demonstrations' positions; RWPO (PCC, threshold rescaling,
       length and jerk penalties) towards the 4 via points' positions, and the
       :class:`~torch_rwpo.tasks.bar_window.objectives.WindowPassage`
       (``settings.passage``). For each via point keep the basis indices whose relevance
       reached ``keep_threshold`` (:func:`kept_indices`) and the phase at which the
       optimised mean passes closest.
    2. A 6D ProMP: its position block fitted to trajectories sampled from the optimised 3D
       ProMP (its mean to the optimised mean), its orientation block to the
       demonstrations' orientations, independent of each other. RWPO towards the 4 via
       points' orientations (:class:`~torch_rwpo.objectives.orientation.OrientationViaPoint` at the
       kept phases; the window ones held up to the wall, ``settings.hold_orientation``)
       with a given relevance tensor: 0 on every position weight (the optimised positions
       stay), and on the orientation weights the PCC relevance (or 1) at the kept indices
       only, 0 elsewhere: the kept indices couple position and orientation.

    An infeasible task (:func:`~torch_rwpo.tasks.bar_window.geometry.feasibility`) returns
    status "infeasible" at once.

    Parameters
    ----------
    task : BarWindowTask
    demos : sequence of torch.Tensor
        ``(T_i, 6)`` demonstrations (:func:`~torch_rwpo.tasks.bar_window.task.bar_demos`).
    settings : TwoStageSettings, optional
    generator : torch.Generator, optional
    """
    s = settings or TwoStageSettings()
    bad = _infeasible(task)
    if bad is not None:
        return bad
    demos = _check_demos(demos)
    tic = time.perf_counter()
    dtype = demos[0].dtype
    pos, quat = task.via_points(dtype=dtype)
    # ---- stage 1: the position in 3D
    promp3 = ProMP(3, s.n_basis, cov_floor=s.cov_floor, dtype=dtype).fit(
        [d[:, :3] for d in demos])
    objectives = position_objectives(task, passage=s.passage, dtype=dtype)
    opt = RWPO(promp3, objectives, samples=s.samples, beta=s.beta, n_steps=s.n_steps,
               relevance=PCCRelevance(samples=s.relevance_samples),
               penalties=Penalties(length=s.length, jerk=s.jerk, map=_position),
               generator=generator)
    first = _run(opt, s.iterations[0])
    rows = [i for i, o in enumerate(objectives) if isinstance(o, ViaPoint)]  # the 4 via points
    keep = kept_indices(first.relevances[rows], n_dofs=3, threshold=s.keep_threshold)
    mean3 = first.promp.mean_trajectory(2 * s.n_steps)
    phases = closest_phases(mean3, pos)
    phases[0], phases[-1] = 0.0, 1.0
    # ---- the 6D ProMP: optimised positions, demonstrated orientations
    k2 = s.n_basis_orientation
    samples3 = first.promp.sample(max(len(demos), 10), s.n_steps, generator=generator)
    block_p = ProMP(3, k2, cov_floor=s.cov_floor, dtype=dtype).fit(samples3)
    mean_p = block_p.demo_weights(mean3[None])[0]
    block_q = ProMP(3, k2, cov_floor=s.cov_floor, dtype=dtype).fit([d[:, 3:] for d in demos])
    promp6 = ProMP(6, k2, cov_floor=s.cov_floor, dtype=dtype).with_distribution(
        torch.cat([mean_p, block_q.mean]), torch.block_diag(block_p.cov, block_q.cov))
    # ---- stage 2: the orientation at the kept phases and indices
    crossing = _crossing_phase(mean3, task.wall.x)
    held = list(phases)
    if s.hold_orientation and crossing is not None and phases[1] < crossing < phases[2]:
        # the window via points hold the turned orientation up to the wall's mid-plane
        held[1], held[2] = (phases[1], crossing), (crossing, phases[2])
    objectives = [OrientationViaPoint(q, phase=z, name=f"{name} (orientation)")
                  for q, z, name in zip(quat, held, task.names, strict=True)]
    keep2 = _resample_indices(keep, k2)
    mask = torch.zeros(len(objectives), 6, k2, dtype=dtype)
    mask[:, 3:] = keep2[:, None, :].to(dtype)
    mask = mask.flatten(1)
    if s.orientation_relevance == "pcc":
        probe = RWPO(promp6, objectives, n_steps=s.n_steps,
                     relevance=PCCRelevance(samples=s.relevance_samples), generator=generator)
        var = torch.diagonal(promp6.cov, dim1=-2, dim2=-1)
        mask = mask * probe.compute_relevances(promp6.mean, var)
    opt = RWPO(promp6, objectives, samples=s.samples,
               beta=s.beta if s.beta_orientation is None else s.beta_orientation,
               n_steps=s.n_steps, relevance=mask, generator=generator)
    second = _run(opt, s.iterations[1])
    return _outcome(task, second.promp, s, {"position": first, "orientation": second},
                    time.perf_counter() - tic, phases)


def one_stage(task: BarWindowTask, demos: Sequence[torch.Tensor], *,
              settings: TwoStageSettings | None = None,
              generator: torch.Generator | None = None) -> BarWindowOutcome:
    """The one-stage 6D variant (thesis 5.2, Fig. 5.2): one 6D ProMP (``n_basis``) and
    RWPO with PCC relevances towards 4 :class:`~torch_rwpo.objectives.orientation.PoseViaPoint`
    (``orientation_weight`` m/rad; start and end at phases 0 and 1, the window ones the
    minimum over the trajectory) and the
    :class:`~torch_rwpo.tasks.bar_window.objectives.WindowPassage` (``settings.passage``) at
    once, for the sum of both stages' iterations, with the same length and jerk penalties
    on the position path. An infeasible task returns status "infeasible" at once."""
    s = settings or TwoStageSettings()
    bad = _infeasible(task)
    if bad is not None:
        return bad
    demos = _check_demos(demos)
    tic = time.perf_counter()
    dtype = demos[0].dtype
    pos, quat = task.via_points(dtype=dtype)
    promp6 = ProMP(6, s.n_basis, cov_floor=s.cov_floor, dtype=dtype).fit(demos)
    objectives = [PoseViaPoint(p, q, phase=z, orientation_weight=s.orientation_weight,
                               name=name)
                  for p, q, z, name in zip(pos, quat, task.phases, task.names, strict=True)]
    if s.passage:
        objectives.insert(2, WindowPassage(task))
    opt = RWPO(promp6, objectives, samples=s.samples, beta=s.beta, n_steps=s.n_steps,
               relevance=PCCRelevance(samples=s.relevance_samples),
               penalties=Penalties(length=s.length, jerk=s.jerk, map=_position),
               generator=generator)
    result = _run(opt, sum(s.iterations))
    return _outcome(task, result.promp, s, {"6d": result}, time.perf_counter() - tic)


def _run(opt: RWPO, iterations: int):
    """``opt.run(iterations)`` without its UnreachedWarning: the outcome reports the via
    points' distances (and each stage's report), and the collision check decides."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnreachedWarning)
        return opt.run(iterations)


def _position(traj: torch.Tensor) -> torch.Tensor:
    """The position DoFs ``(..., T, 3)`` of 3D or 6D trajectories (a view)."""
    return traj[..., :3]
