"""Did every via point arrive? How each objective of an RWPO run ended.

:class:`~torch_rwpo.rwpo.RWPO` samples the optimised distribution once more at the end of
a run and reports, per objective and task, the mean distance of those trajectories, their
spread, and whether the via point was reached: within ``reach_tolerance`` (1% by default)
of the task's scale, the extent of the initial mean trajectory in the via point's space
(its target included) - 1 cm on a 1 m task, in any units. A via point that was not
reached is named in one :class:`UnreachedWarning`, which says whether more iterations
could help (the samples still explore) or not (they have collapsed around a trajectory
short of the target). Distances are printed in the unit of each via point's task
(:mod:`torch_rwpo.units`: millimetres for task-space metres).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torch_rwpo.numerics import ordered_mean_std, ordered_sum
from torch_rwpo.units import format_distance

__all__ = ["ObjectiveReport", "UnreachedWarning", "PrecisionWarning", "REPORT_SAMPLES",
           "COLLAPSE_RATIO", "RESOLUTION_RATIO", "task_scale", "unresolved_message",
           "unreached_message"]

#: Trajectories sampled from the optimised distribution for the report.
REPORT_SAMPLES = 1000
#: A via point that was not reached has collapsed when the spread (std) of its distances
#: is below this fraction of their mean: the samples no longer explore towards it.
COLLAPSE_RATIO = 0.1
#: A via point that was not reached, and still explores, has stalled when its mean distance
#: over the last quarter of the run improved by less than this fraction on the quarter
#: before: a local optimum, which more iterations do not leave.
STALL_RATIO = 0.1
#: A via point's distances must be resolved to this fraction of its tolerance: the
#: dtype's spacing at the magnitude of its coordinates may be at most that large.
RESOLUTION_RATIO = 0.1


class UnreachedWarning(UserWarning):
    """An RWPO run ended with a via point farther from its target than its tolerance."""


class PrecisionWarning(UserWarning):
    """A via point whose coordinates are so large that the dtype cannot resolve distances
    of its tolerance there (float32 data offset by 1e7): its reported distances and
    ``reached`` are rounding, not measurements."""


def unresolved_message(name: str, mapped: torch.Tensor, target: torch.Tensor,
                       tolerance: torch.Tensor) -> str | None:
    """What to say when ``mapped``'s dtype cannot resolve a via point's ``tolerance``.

    A distance between coordinates of magnitude ``M`` is rounded to about ``eps * M``
    (``eps`` the dtype's machine epsilon): at an offset of 1e7 in float32 that is 1.2,
    and a via point 0.22 away was reported at distance 0. Returns None when ``eps * M``,
    ``M`` the largest magnitude of ``mapped`` ``(*batch, T, P)`` and ``target``, is at most
    :data:`RESOLUTION_RATIO` times the smallest ``tolerance`` ``(*batch)`` (or that is 0:
    a task of extent 0); otherwise a message naming the via point, the dtype, both numbers
    and the remedies (float64, or centring the data).
    """
    dtype = mapped.dtype
    magnitude = max(float(mapped.detach().abs().amax()) if mapped.numel() else 0.0,
                    float(target.detach().abs().amax()) if target.numel() else 0.0)
    resolution = torch.finfo(dtype).eps * magnitude
    smallest = float(tolerance.amin()) if tolerance.numel() else float("inf")
    if not 0 < smallest < float("inf") or not resolution > RESOLUTION_RATIO * smallest:
        return None  # a task of extent 0 has no tolerance to resolve
    return (f"{dtype} cannot resolve the distances of {name!r}: its coordinates reach "
            f"{magnitude:.3g}, where {dtype} rounds them to about {resolution:.3g}, more "
            f"than {RESOLUTION_RATIO:g} times its tolerance {smallest:.3g}, so the report's "
            f"distances and 'reached' would be rounding, not measurements; use a float64 "
            f"ProMP (ProMP(..., dtype=torch.float64)), or centre the demonstrations and "
            f"targets (subtract a point near them, e.g. the first demonstration's start)")


def task_scale(mapped: torch.Tensor, target: torch.Tensor, *, ordered: bool = False
               ) -> torch.Tensor:
    """The extent of a trajectory in a via point's space, its target included.

    Parameters
    ----------
    mapped : torch.Tensor
        ``(*batch, T, P)`` trajectory in the via point's space (e.g. the initial mean
        trajectory through the via point's map).
    target : torch.Tensor
        ``(*batch, P)`` or ``(P,)``.
    ordered : bool
        The sum of squares in :func:`~torch_rwpo.numerics.ordered_sum`'s order: the same
        bits alone and in a batch.

    Returns
    -------
    torch.Tensor
        ``(*batch)``: the diagonal of the bounding box of the trajectory and the target.
    """
    target = target.to(mapped.dtype).expand(*mapped.shape[:-2], mapped.shape[-1])
    points = torch.cat([mapped, target[..., None, :]], dim=-2)
    extent = points.amax(-2) - points.amin(-2)
    if not ordered:
        return torch.linalg.vector_norm(extent, dim=-1)
    return ordered_sum(extent.square(), -1).squeeze(-1).sqrt()


@dataclass(frozen=True)
class ObjectiveReport:
    """How each objective of a run ended; every field is ``(O, *batch)``.

    Attributes
    ----------
    distance : torch.Tensor
        Mean distance (cost, for objectives that are not via points) of
        :data:`REPORT_SAMPLES` trajectories sampled from the optimised distribution.
    spread : torch.Tensor
        Their standard deviation.
    tolerance : torch.Tensor
        The distance that counts as reached: ``reach_tolerance`` times the task's scale
        (:func:`task_scale`); NaN for objectives that are not via points.
    reached : torch.Tensor
        bool: ``distance <= tolerance``; True for objectives that are not via points.
    collapsed : torch.Tensor
        bool: not reached, and ``spread < COLLAPSE_RATIO * distance``: the distribution has
        narrowed around trajectories short of the target, so more iterations will not help.
    stalled : torch.Tensor
        bool: not reached and not collapsed, but its distance stopped improving
        (:func:`stalled`): a local optimum, which more iterations do not leave either.
    """

    distance: torch.Tensor
    spread: torch.Tensor
    tolerance: torch.Tensor
    reached: torch.Tensor
    collapsed: torch.Tensor
    stalled: torch.Tensor

    @classmethod
    def from_distances(cls, distances: torch.Tensor, tolerance: torch.Tensor,
                       history: torch.Tensor | None = None, *,
                       ordered: bool = False) -> ObjectiveReport:
        """The report of distances ``(O, S, *batch)`` against tolerances ``(O, *batch)``;
        ``history``: the run's mean distances per iteration ``(iterations, O, *batch)``,
        for :attr:`stalled` (False without). With ``ordered`` the mean and spread sum in
        :func:`~torch_rwpo.numerics.ordered_sum`'s order: a task's report does not depend
        on its batch."""
        distance, spread = (ordered_mean_std(distances, 1) if ordered
                            else (distances.mean(1), distances.std(1)))
        reached = ~(distance > tolerance)  # NaN tolerance (no target): reached
        collapsed = ~reached & (spread < COLLAPSE_RATIO * distance)
        still = torch.zeros_like(reached) if history is None else stalled(history)
        return cls(distance=distance, spread=spread, tolerance=tolerance, reached=reached,
                   collapsed=collapsed, stalled=~reached & ~collapsed & still)

    def summary(self, names: Sequence[str],
                units: Sequence[str | None] | None = None) -> list[str]:
        """One line per objective: its final distance, the tolerance and whether it was
        reached (over a batch: the mean and the worst distance, and in how many tasks);
        ``units``: one per objective (:mod:`torch_rwpo.units`), None for bare numbers."""
        out = []
        for i, (name, unit) in enumerate(zip(names, _units(units, len(names)), strict=True)):
            distance, reached = self.distance[i].reshape(-1), self.reached[i].reshape(-1)
            tolerance = float(self.tolerance[i].reshape(-1).amax())
            if tolerance != tolerance:  # NaN: not a via point, a cost without a unit
                unit = None
            if distance.numel() == 1:
                line = f"{name}: distance {format_distance(distance[0], unit)}"
            else:
                line = (f"{name}: distance mean {format_distance(distance.mean(), unit)}, "
                        f"worst {format_distance(distance.amax(), unit)}")
            if tolerance != tolerance:
                out.append(line)
                continue
            line += f" (tolerance {format_distance(tolerance, unit)}), "
            if reached.numel() == 1:
                verdict = "reached" if bool(reached[0]) else f"NOT reached, {self.state(i)}"
            else:
                verdict = f"reached in {int(reached.sum())}/{reached.numel()} tasks"
            out.append(line + verdict)
        return out

    def messages(self, names: Sequence[str],
                 units: Sequence[str | None] | None = None) -> list[str]:
        """One sentence per objective that was not reached in some task: how far it ended,
        in how many tasks, and whether more iterations could help; ``units`` as for
        :meth:`summary`."""
        out = []
        for i, (name, unit) in enumerate(zip(names, _units(units, len(names)), strict=True)):
            missed = ~self.reached[i]
            n_missed, n_tasks = int(missed.sum()), missed.numel()
            if not n_missed:
                continue
            worst = int(torch.where(missed, self.distance[i], -1.0).reshape(-1).argmax())
            distance = float(self.distance[i].reshape(-1)[worst])
            tolerance = float(self.tolerance[i].reshape(-1)[worst])
            spread = float(self.spread[i].reshape(-1)[worst])
            where = "" if n_tasks == 1 else f" in {n_missed} of {n_tasks} tasks, at worst"
            if bool(self.collapsed[i].reshape(-1)[worst]):
                why = (f"its samples no longer explore (spread {format_distance(spread, unit)}"
                       f"): more iterations will not help")
            elif bool(self.stalled[i].reshape(-1)[worst]):
                why = (f"its samples still explore (spread {format_distance(spread, unit)}) "
                       f"but its distance stopped improving: a local optimum, which more "
                       f"iterations will not leave")
            else:
                why = (f"its samples still explore (spread {format_distance(spread, unit)}): "
                       f"run more iterations")
            out.append(f"{name!r} ended{where} {format_distance(distance, unit)} from its "
                       f"target (tolerance {format_distance(tolerance, unit)}); {why}")
        return out

    def state(self, i: int) -> str:
        """How an unbatched objective ``i`` that was not reached ended: "collapsed",
        "stalled" or "still exploring"."""
        if bool(self.collapsed[i].reshape(-1)[0]):
            return "collapsed"
        return "stalled" if bool(self.stalled[i].reshape(-1)[0]) else "still exploring"


def stalled(history: torch.Tensor) -> torch.Tensor:
    """Whether each objective's mean distance stopped improving: ``(iterations, O, *batch)``
    -> ``(O, *batch)`` bool, True where the mean over the last quarter of the iterations
    is more than ``(1 - STALL_RATIO)`` times the mean over the quarter before (False for
    runs of fewer than 8 iterations)."""
    n = history.shape[0] // 4
    if n < 2:
        return torch.zeros(history.shape[1:], dtype=torch.bool, device=history.device)
    last, before = history[-n:].mean(0), history[-2 * n:-n].mean(0)
    return last > (1.0 - STALL_RATIO) * before


def _units(units: Sequence[str | None] | None, n: int) -> list[str | None]:
    """``units`` as a list of ``n`` (all None when not given)."""
    if units is None:
        return [None] * n
    units = list(units)
    if len(units) != n:
        raise ValueError(f"units must have one entry per objective ({n}), got {len(units)}")
    return units


def unreached_message(report: ObjectiveReport, names: Sequence[str],
                      units: Sequence[str | None] | None = None) -> str | None:
    """The text of the :class:`UnreachedWarning` of a run, or None when every via point
    was reached; ``units``: one per objective (:mod:`torch_rwpo.units`), None for bare
    numbers."""
    lines = report.messages(names, units)
    if not lines:
        return None
    stuck = bool((report.stalled | report.collapsed).any())
    more = "more iterations (where it still improves) or samples" if stuck else (
        "more iterations or samples")
    phase = (" a phase for a via point without one, near where the path should meet it, or "
             "a smaller phase_gap (torch_rwpo.restarts.run_restarting runs a stalled task "
             "again at phase_gap=0);" if bool(report.stalled.any()) else "")
    return ("RWPO left via points short of their targets: " + "; ".join(lines) + ". To get "
            f"closer:{phase} {more}, more exploration (a larger cov_floor of "
            "the ProMP), a smaller beta, relevances recomputed every few iterations "
            "(relevance_every) or rescale='max', weaker penalties; or check that the target "
            "can be reached (e.g. inside the robot's workspace).")
