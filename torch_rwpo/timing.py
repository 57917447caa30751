"""Time scaling: the shortest duration at which a ProMP's trajectories respect velocity,
acceleration and jerk limits.

A ProMP lives in phase; run in ``duration`` seconds (``z = t / duration``), its n-th time
derivative is its n-th phase derivative times ``duration^-n``. Velocities scale as
``1 / duration``, accelerations as ``1 / duration^2`` and jerks as ``1 / duration^3``, so
a trajectory whose peak n-th phase derivative of DoF d is ``P[n, d]`` respects the limits
``L[n, d]`` exactly when ``duration >= max_{n, d} (P[n, d] / L[n, d])^(1/n)``: a closed form
once the peaks are known.

The peaks are those of the continuous trajectory, not of a time grid: each derivative is
evaluated analytically (:func:`~torch_rwpo.basis.gaussian_basis_derivative`) on a phase
grid of ``density`` points per standard deviation of the basis functions (so that no
peak, which is as wide as a basis function, can fall between two points), and the largest
value of each DoF is refined twice by the vertex of the parabola through it and its
neighbours, evaluated exactly (:func:`derivative_peaks`).

:func:`phase_warp` times a trajectory non-uniformly instead: a monotone phase map that
slows only where a velocity limit binds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torch_rwpo._checks import (
    as_tensor,
    check_fraction,
    check_generator,
    check_int,
    check_last_dims,
    check_positive,
)
from torch_rwpo.basis import (
    default_width,
    gaussian_basis_derivative,
    unchecked_weights_to_trajectory,
)
from torch_rwpo.promp import ProMP

__all__ = ["PhaseWarp", "TimeScaling", "derivative_limits", "derivative_peaks", "peak_grid",
           "phase_warp", "shortest_duration", "DERIVATIVE_NAMES"]

#: Names of the derivative orders 1, 2, 3 that the limits are given for.
DERIVATIVE_NAMES = ("velocity", "acceleration", "jerk")

#: Phase grid points per standard deviation ``sqrt(h)`` of a basis function: with the
#: refinement, peaks are exact to ~1e-8 relative (tests/test_timing.py holds them to 1e-6
#: of a 25x finer grid, which itself misses ~1e-7).
DEFAULT_DENSITY = 16

#: Local maxima of each trajectory and DoF refined (the largest on the grid).
CANDIDATES = 3

#: Trajectories whose peaks are evaluated at once (bounds the memory of the dense grid).
CHUNK = 256


def peak_grid(promp: ProMP, *, density: int = DEFAULT_DENSITY, dtype=None,
              device=None) -> torch.Tensor:
    """``(M,)`` the even phase grid of ``M = ceil(density / sqrt(h)) + 1`` points on which
    peaks are sought: ``density`` points per standard deviation ``sqrt(h)`` of a basis
    function, so that no peak (as wide as a basis function) falls between two of them."""
    density = check_int(density, "density", minimum=2)
    h = default_width(promp.n_basis) if promp.width is None else promp.width
    return torch.linspace(0.0, 1.0, math.ceil(density / math.sqrt(h)) + 1,
                          dtype=dtype or promp.dtype, device=device or promp.device)


def derivative_peaks(promp: ProMP, w: torch.Tensor, *, orders: Sequence[int] = (1, 2, 3),
                     duration: float = 1.0, density: int = DEFAULT_DENSITY) -> torch.Tensor:
    """Peak ``max_t |d^n y_d / dt^n|`` of each DoF over the whole continuous trajectory.

    Parameters
    ----------
    promp : ProMP
        Gives the basis (K, width) and the dtype.
    w : torch.Tensor
        ``(..., N)`` weights.
    orders : sequence of int
        Derivative orders in 0..3 (0: the largest absolute position).
    duration : float
        Seconds > 0 the trajectory takes; 1 gives the peaks in phase units.
    density : int
        Phase grid points per standard deviation of a basis function (>= 2); the grid
        has ``ceil(density / sqrt(h)) + 1`` points.

    Returns
    -------
    torch.Tensor
        ``(..., len(orders), D)`` peaks >= 0, in trajectory units per second^n.
    """
    duration = check_positive(duration, "duration")
    orders = tuple(orders)
    if not orders or any(not isinstance(n, int) or isinstance(n, bool) or not 0 <= n <= 3
                         for n in orders):
        raise ValueError(f"orders must be a non-empty sequence of ints in 0..3, got {orders!r}")
    w = as_tensor(w, "w", dtype=promp.dtype, device=promp.device)
    check_last_dims(w, "w", (promp.n_weights,), "(..., N)")
    z = peak_grid(promp, density=density, dtype=w.dtype, device=w.device)
    flat = w.reshape(-1, promp.n_weights)
    peaks = flat.new_zeros(flat.shape[0], len(orders), promp.n_dofs)
    for j, n in enumerate(orders):
        psi = gaussian_basis_derivative(z, promp.n_basis, order=n, width=promp.width)  # (M, K)
        for start in range(0, flat.shape[0], CHUNK):
            part = flat[start:start + CHUNK]
            peaks[start:start + CHUNK, j] = _refined_peak(promp, part, n, z, psi)
    scale = torch.tensor([duration ** -n for n in orders], dtype=w.dtype, device=w.device)
    return (peaks * scale[:, None]).reshape(*w.shape[:-1], len(orders), promp.n_dofs)


def _refined_peak(promp: ProMP, w: torch.Tensor, order: int, z: torch.Tensor,
                  psi: torch.Tensor) -> torch.Tensor:
    """``(B, D)`` peak of ``|d^n y_d / dz^n|`` for weights ``w`` ``(B, N)``.

    On the even grid ``z`` (``psi`` ``(M, K)``: the derivative basis there), every local
    maximum gets the value of the parabola through it and its neighbours; the
    :data:`CANDIDATES` largest (nearly equal maxima elsewhere on the trajectory are
    common) are refined twice: the vertex of the parabola through the current phase and
    its neighbours at the current spacing (a quarter of the previous one), evaluated
    exactly. The result is the largest value evaluated exactly (the endpoints included),
    so it never exceeds the true peak.
    """
    vals = unchecked_weights_to_trajectory(w, psi).abs()  # (B, M, D)
    top = torch.maximum(vals[:, 0], vals[:, -1])  # (B, D): the endpoints
    y0, y1, y2 = vals[:, :-2], vals[:, 1:-1], vals[:, 2:]
    curvature = y0 - 2.0 * y1 + y2
    local = (y1 >= y0) & (y1 >= y2) & (curvature < 0)
    safe = torch.where(local, curvature, -torch.ones_like(curvature))
    estimate = torch.where(local, y1 + 0.125 * (y0 - y2) ** 2 / -safe, -torch.inf)
    n_top = min(CANDIDATES, estimate.shape[-2])
    idx = estimate.topk(n_top, dim=-2).indices.movedim(-2, -1) + 1  # (B, D, C) grid index
    coeff = w.unflatten(-1, (promp.n_dofs, promp.n_basis))  # (B, D, K)

    def value(phases: torch.Tensor) -> torch.Tensor:  # |derivative| at (B, D, ...) phases
        basis = gaussian_basis_derivative(phases.flatten(2), promp.n_basis, order=order,
                                          width=promp.width)  # (B, D, P, K)
        return torch.einsum("bdpk,bdk->bdp", basis, coeff).abs().reshape(phases.shape)

    centre, step = z[idx], float(z[1] - z[0])  # (B, D, C)
    best = torch.maximum(top, value(centre).amax(-1))
    offsets = torch.tensor([-1.0, 0.0, 1.0], dtype=w.dtype, device=w.device)
    for _ in range(2):
        middle = centre.clamp(step, 1.0 - step)
        y0, y1, y2 = value(middle[..., None] + step * offsets).unbind(-1)
        curvature = y0 - 2.0 * y1 + y2  # < 0 around an interior maximum
        concave = curvature < 0
        safe = torch.where(concave, curvature, -torch.ones_like(curvature))
        shift = torch.where(concave, (0.5 * (y0 - y2) / safe).clamp(-1.0, 1.0), 0.0)
        centre = torch.where(concave, (middle + shift * step).clamp(0.0, 1.0), centre)
        best = torch.maximum(best, value(centre).amax(-1))
        step = step / 4.0
    return best


def derivative_limits(n_dofs: int, *, velocity=None, acceleration=None, jerk=None,
                      dtype: torch.dtype | None = None, device=None) -> torch.Tensor:
    """``(3, D)`` velocity, acceleration and jerk limits, checked.

    Each is one number or ``(D,)``, every value > 0 (inf for none), or None (inf for every
    DoF); at least one must be finite somewhere. A ValueError names the argument otherwise.
    """
    check_int(n_dofs, "n_dofs", minimum=1)
    dtype = dtype or torch.get_default_dtype()
    rows = []
    for value, name in zip((velocity, acceleration, jerk), DERIVATIVE_NAMES, strict=True):
        if value is None:
            rows.append(torch.full((n_dofs,), math.inf, dtype=dtype, device=device))
            continue
        limit = as_tensor(value, name, dtype=dtype, device=device)
        if limit.ndim == 0:
            limit = limit.expand(n_dofs)
        if limit.shape != (n_dofs,):
            raise ValueError(f"{name} must be a number or have shape (D,) = ({n_dofs},), got "
                             f"{tuple(limit.shape)}")
        if bool(torch.isnan(limit).any()) or not bool((limit > 0).all()):
            raise ValueError(f"{name} must be > 0 (inf for no limit), got {limit.tolist()}")
        rows.append(limit)
    limits = torch.stack(rows)
    if not bool(torch.isfinite(limits).any()):
        raise ValueError("at least one finite limit is needed: velocity, acceleration or jerk")
    return limits


@dataclass(frozen=True)
class TimeScaling:
    """The shortest duration that keeps trajectories within their limits.

    Attributes
    ----------
    duration : torch.Tensor
        ``(*batch)`` seconds (a 0-dim tensor for an unbatched ProMP: ``float(duration)``).
    durations : torch.Tensor
        ``(S, *batch)`` the shortest duration of each sampled trajectory, or ``(*batch)``
        that of the mean when no samples were drawn.
    peaks : torch.Tensor
        ``(S, *batch, 3, D)`` (or ``(*batch, 3, D)`` for the mean): the peak velocity,
        acceleration and jerk of each DoF at :attr:`duration`, in units per second^n.
    limits : torch.Tensor
        ``(3, D)`` velocity, acceleration and jerk limits (inf where none was given).
    fraction : float or None
        The fraction of samples that :attr:`duration` keeps within limits (at least); None
        for the mean.
    """

    duration: torch.Tensor
    durations: torch.Tensor
    peaks: torch.Tensor
    limits: torch.Tensor
    fraction: float | None

    @property
    def ratios(self) -> torch.Tensor:
        """``peaks / limits``, the same shape as :attr:`peaks` (<= 1 within limits, 0 for a
        DoF without a limit)."""
        return self.peaks / self.limits

    @property
    def within(self) -> torch.Tensor:
        """``(S, *batch)`` (or ``(*batch)``) whether each trajectory is within all limits at
        :attr:`duration` (to a relative ``1e-9`` of rounding)."""
        return (self.ratios <= 1.0 + 1e-9).flatten(-2).all(-1)

    def report(self) -> str:
        """A few lines: the duration and each limited quantity's peak relative to its limit
        (the largest over samples and DoFs, with the DoF)."""
        what = ("the mean" if self.fraction is None else
                f"at least {self.fraction:.0%} of {self.durations.shape[0]} samples")
        lines = [f"shortest duration for {what}: "
                 + ", ".join(f"{float(d):.4g}" for d in self.duration.reshape(-1)) + " s"]
        ratios = self.ratios.reshape(-1, *self.ratios.shape[-2:])
        if self.fraction is not None:  # the peaks of the samples kept within limits
            ratios = ratios[self.within.reshape(-1)]
        for n, name in enumerate(DERIVATIVE_NAMES):
            if not bool(torch.isfinite(self.limits[n]).any()) or ratios.shape[0] == 0:
                continue
            per_dof = ratios[:, n].amax(0)
            dof = int(per_dof.argmax())
            lines.append(f"  {name}: peak {float(per_dof[dof]):.1%} of its limit (DoF {dof})")
        return "\n".join(lines)


def shortest_duration(promp: ProMP, *, velocity=None, acceleration=None, jerk=None,
                      fraction: float | None = None, n_samples: int = 1000,
                      generator: torch.Generator | None = None, weights=None,
                      density: int = DEFAULT_DENSITY) -> TimeScaling:
    """The shortest duration at which the mean (or a fraction of the samples) of ``promp``
    respects velocity, acceleration and jerk limits.

    With uniform time scaling a trajectory of peak phase derivatives ``P[n, d]``
    (:func:`derivative_peaks`) respects the limits ``L[n, d]`` for every duration of at
    least ``max_{n, d} (P[n, d] / L[n, d])^(1/n)``. For ``fraction = q`` this is computed
    for each of ``n_samples`` sampled trajectories and the result is the smallest duration
    that at least ``ceil(q S)`` of them respect (their ``ceil(q S)``-th smallest). Given
    ``weights``, it is computed for those trajectories instead of drawn ones (e.g. the
    mean and samples a file exports, so that every one of them is within the limits).

    Parameters
    ----------
    promp : ProMP
        Any batch shape.
    velocity, acceleration, jerk : float or torch.Tensor, optional
        Limits of ``|dy/dt|``, ``|d^2y/dt^2|``, ``|d^3y/dt^3|`` in trajectory units per
        second^n: one number or ``(D,)`` per DoF, each > 0 (inf for none); None for no
        limit. At least one must be given.
    fraction : float, optional
        In (0, 1]: scale for this fraction of the samples (1: all of them); None (the
        default): for the mean trajectory.
    n_samples : int
        S >= 1 samples drawn for ``fraction``.
    generator : torch.Generator, optional
        For the samples.
    weights : torch.Tensor, optional
        ``(S, *batch, N)`` the S trajectories to scale for instead of samples drawn
        (``n_samples`` and ``generator`` are then unused); ``fraction`` applies to them and
        is 1 (all of them) by default.
    density : int
        Of the phase grid (:func:`derivative_peaks`).

    Returns
    -------
    TimeScaling
        The duration, the per-trajectory durations, and the peaks at that duration.

    Examples
    --------
    >>> import torch
    >>> from torch_rwpo import ProMP
    >>> t = torch.linspace(0, 1, 50, dtype=torch.float64)[:, None]
    >>> promp = ProMP(1, 8, dtype=torch.float64).fit([t, 1.1 * t])
    >>> timing = shortest_duration(promp, velocity=0.5)  # a 1.05 rad ramp, 0.5 rad/s
    >>> print(timing.report())  # longer than 1.05 / 0.5: the fitted ramp is not uniform
    shortest duration for the mean: 2.41 s
      velocity: peak 100.0% of its limit (DoF 0)
    >>> v = promp.mean_derivative(2001, order=1, duration=float(timing.duration))
    >>> round(float(v.abs().max()), 6)
    0.5
    """
    if weights is not None:
        weights = as_tensor(weights, "weights", dtype=promp.dtype, device=promp.device)
        layout = (*promp.batch_shape, promp.n_weights)
        if weights.ndim != 1 + len(layout) or weights.shape[0] < 1 \
                or tuple(weights.shape[1:]) != layout:
            raise ValueError(f"weights must have shape (S, *batch, N) = (S, "
                             f"{', '.join(map(str, layout))}) with S >= 1, got "
                             f"{tuple(weights.shape)}")
        fraction = 1.0 if fraction is None else fraction
        n_samples = weights.shape[0]
    if fraction is not None:
        fraction = check_fraction(fraction, "fraction", closed=True)
        if fraction == 0:
            raise ValueError("fraction must lie in (0, 1], got 0")
        check_int(n_samples, "n_samples", minimum=1)
        check_generator(generator)
    limits = derivative_limits(promp.n_dofs, velocity=velocity, acceleration=acceleration,
                               jerk=jerk, dtype=promp.dtype, device=promp.device)  # (3, D)
    if weights is not None:
        w = weights
    elif fraction is None:
        w = promp.mean
    else:
        w = promp.sample_weights(n_samples, generator=generator)
    w = w.detach()
    peaks = derivative_peaks(promp, w, orders=(1, 2, 3), density=density)  # (..., 3, D)
    power = torch.tensor([1.0, 0.5, 1.0 / 3.0], dtype=peaks.dtype, device=peaks.device)
    needed = (peaks / limits) ** power[:, None]  # (..., 3, D): 0 where no limit
    durations = needed.flatten(-2).amax(-1)  # (...)
    if fraction is None:
        duration = durations
    else:
        k = max(1, math.ceil(fraction * n_samples - 1e-9))
        duration = durations.sort(dim=0).values[k - 1]
    if not bool((duration > 0).all()):
        raise ValueError("shortest_duration: the limited derivatives are 0 everywhere (a "
                         "constant trajectory), so every duration > 0 respects the limits")
    scale = duration[..., None, None] ** -torch.arange(1, 4, dtype=peaks.dtype,
                                                      device=peaks.device)[:, None]
    return TimeScaling(duration=duration, durations=durations, peaks=peaks * scale,
                       limits=limits, fraction=fraction)


#: Relative headroom of :func:`phase_warp`'s rates over the peaks sampled in each interval.
WARP_SAFETY = 1e-3


@dataclass(frozen=True)
class PhaseWarp:
    """A monotone phase map ``z(t)``: piecewise linear through ``(times[i], phases[i])``.

    Attributes
    ----------
    phases : torch.Tensor
        ``(M + 1,)`` phases from 0 to 1, evenly spaced.
    times : torch.Tensor
        ``(M + 1,)`` seconds at those phases, from 0, strictly increasing.
    """

    phases: torch.Tensor
    times: torch.Tensor

    @property
    def duration(self) -> float:
        """Seconds from phase 0 to phase 1."""
        return float(self.times[-1])

    def phase(self, t: torch.Tensor) -> torch.Tensor:
        """Phases ``z(t)`` at seconds ``t`` (any shape; clamped to [0, duration])."""
        t = torch.as_tensor(t, dtype=self.times.dtype, device=self.times.device)
        t = t.clamp(0.0, self.duration)
        i = (torch.searchsorted(self.times, t, right=True) - 1).clamp(0, len(self.times) - 2)
        t0, t1 = self.times[i], self.times[i + 1]
        return self.phases[i] + (t - t0) / (t1 - t0) * (self.phases[i + 1] - self.phases[i])


def phase_warp(promp: ProMP, w: torch.Tensor, *, velocity, duration: float = 0.0,
               intervals: int = 256, density: int = 8) -> PhaseWarp:
    """A monotone phase map that runs a trajectory as fast as its velocity limits allow.

    The phase advances at ``dz/dt = 1 / max(duration, max_d |y_d'(z)| / L_d)`` (``y'``:
    the phase derivative), constant on each of ``intervals`` even phase intervals (at the
    largest value sampled at ``density + 1`` points in it, plus :data:`WARP_SAFETY`):
    every joint speed ``|y_d'(z) dz/dt|`` stays within ``L_d``, and the trajectory slows
    only where a limit binds. With ``duration = 0`` (default) this is the time-optimal
    timing for velocity limits alone, never longer than uniform time scaling's
    (:func:`shortest_duration`), which runs the whole path at the pace of its fastest
    part; with a ``duration``, the trajectory keeps that uniform pace where it is within
    the limits. The rate jumps between intervals: accelerations and jerks are not limited.

    Parameters
    ----------
    promp : ProMP
        Gives the basis (K, width).
    w : torch.Tensor
        ``(N,)`` the weights of one trajectory.
    velocity : float or torch.Tensor
        ``(D,)`` or one limit > 0 of ``|dy/dt|`` (inf for none; at least one finite).
    duration : float
        >= 0: the slowest pace, in seconds per unit phase (0: none).
    intervals, density : int
        Phase intervals (>= 1) and sampled points per interval (>= 2).

    Returns
    -------
    PhaseWarp
        ``z(t)``; :attr:`PhaseWarp.duration` its seconds.
    """
    duration = check_positive(duration, "duration", allow_zero=True)
    intervals = check_int(intervals, "intervals", minimum=1)
    density = check_int(density, "density", minimum=2)
    limit = derivative_limits(promp.n_dofs, velocity=velocity, dtype=promp.dtype,
                              device=promp.device)[0]  # (D,)
    w = as_tensor(w, "w", dtype=promp.dtype, device=promp.device).detach()
    if tuple(w.shape) != (promp.n_weights,):
        raise ValueError(f"w must have shape (N,) = ({promp.n_weights},), got "
                         f"{tuple(w.shape)}")
    z = torch.linspace(0.0, 1.0, intervals * density + 1, dtype=w.dtype, device=w.device)
    psi = gaussian_basis_derivative(z, promp.n_basis, order=1, width=promp.width)  # (P, K)
    need = (unchecked_weights_to_trajectory(w, psi).abs() / limit).amax(-1)  # (P,) s/phase
    pace = need.unfold(0, density + 1, density).amax(-1) * (1.0 + WARP_SAFETY)  # (M,)
    pace = pace.clamp_min(duration)
    if not bool((pace > 0).all()):
        raise ValueError("phase_warp: the trajectory stands still over a phase interval, "
                         "which duration = 0 would pass in no time: give a duration > 0")
    times = torch.cat([pace.new_zeros(1), torch.cumsum(pace / intervals, 0)])
    return PhaseWarp(phases=z[::density], times=times)
