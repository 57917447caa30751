"""Timed joint trajectories: what a robot controller receives.

A :class:`JointTrajectory` holds S trajectories of a robot's n joints that share their
time stamps: integer nanoseconds from the start (ROS 2's ``time_from_start``, exact in
every file format), positions and, when known, velocities and accelerations.
:func:`from_promp` evaluates a ProMP's mean (and samples) at the time stamps of a duration
and a rate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torch_rwpo._checks import check_finite, check_generator, check_int, check_positive
from torch_rwpo.basis import gaussian_basis, phase, weights_to_trajectory

__all__ = ["JointTrajectory", "even_times", "from_promp"]


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """S trajectories of n named joints at T shared time stamps.

    Parameters
    ----------
    positions : torch.Tensor
        ``(S, T, n)`` or ``(T, n)`` joint positions (rad, m for prismatic joints), finite,
        floating; stored as ``(S, T, n)`` in their dtype, on the CPU.
    joint_names : sequence of str
        The n joints, in the order of the last dimension (e.g. ``Kinematics.joint_names``);
        distinct.
    time_ns : torch.Tensor or sequence of int
        ``(T,)`` integer nanoseconds from the start, ``>= 0`` and strictly increasing,
        T >= 2 (:func:`even_times`).
    velocities, accelerations : torch.Tensor, optional
        Of the shape of ``positions`` (rad/s, rad/s^2), finite.

    Raises
    ------
    ValueError, TypeError
        Naming the argument: a shape that does not match (the joint count of
        ``joint_names``, the T of ``time_ns``), NaN/Inf, time stamps that are not
        increasing integers, joint names that are not distinct strings.

    Examples
    --------
    >>> import torch
    >>> traj = JointTrajectory(torch.zeros(3, 2), joint_names=["a", "b"],
    ...                        time_ns=even_times(1.0, rate=2.0))
    >>> traj.positions.shape, traj.time.tolist(), traj.duration
    (torch.Size([1, 3, 2]), [0.0, 0.5, 1.0], 1.0)
    """

    positions: torch.Tensor
    joint_names: tuple[str, ...]
    time_ns: torch.Tensor
    velocities: torch.Tensor | None = None
    accelerations: torch.Tensor | None = None

    def __init__(self, positions, *, joint_names: Sequence[str], time_ns,
                 velocities=None, accelerations=None):
        names = _joint_names(joint_names)
        time_ns = _time_ns(time_ns)
        pos = _values(positions, "positions", None)
        given = tuple(pos.shape)
        if pos.ndim == 2:
            pos = pos[None]
        expected = f"(S, {len(time_ns)}, {len(names)}) or ({len(time_ns)}, {len(names)})"
        if pos.ndim != 3 or pos.shape[0] < 1 or pos.shape[1:] != (len(time_ns), len(names)):
            raise ValueError(f"positions must have shape {expected} (T = {len(time_ns)} time "
                             f"stamps of time_ns, n = {len(names)} joints of joint_names), "
                             f"got {given}")
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "time_ns", time_ns)
        for name, value in (("velocities", velocities), ("accelerations", accelerations)):
            if value is not None:  # of the shape of the positions as given
                value = _values(value, name, given).reshape(pos.shape)
            object.__setattr__(self, name, value)

    @property
    def n_trajectories(self) -> int:
        """S."""
        return self.positions.shape[0]

    @property
    def time(self) -> torch.Tensor:
        """``(T,)`` float64 seconds from the start."""
        return self.time_ns.to(torch.float64) / 1e9

    @property
    def duration(self) -> float:
        """Seconds from the start to the last time stamp."""
        return int(self.time_ns[-1]) / 1e9

    def evenly_spaced(self, *, tolerance_ns: int = 1) -> bool:
        """Whether the time stamps lie evenly from 0 to :attr:`duration` (each within
        ``tolerance_ns`` of ``k * duration / (T - 1)``), as :func:`even_times` makes them
        and :func:`torch_rwpo.sim.execute` needs them."""
        even = even_times(self.duration, n_intervals=len(self.time_ns) - 1)
        return int(self.time_ns[0]) == 0 and bool(
            ((self.time_ns - even).abs() <= tolerance_ns).all())


def even_times(duration: float, *, rate: float | None = None,
               n_intervals: int | None = None) -> torch.Tensor:
    """``(T,)`` int64 nanoseconds ``round(k duration / (T - 1) * 1e9)``, k = 0 .. T - 1.

    Give either ``rate`` (Hz: ``T - 1 = duration * rate`` steps, which must be a whole
    number) or ``n_intervals`` (``T - 1``).

    Raises
    ------
    ValueError
        Naming ``duration`` or ``rate``: not positive, or ``duration * rate`` not a whole
        number of steps (e.g. 1.25 s at 10 Hz); neither or both of ``rate`` and
        ``n_intervals``.

    Examples
    --------
    >>> even_times(0.3, rate=10.0).tolist()
    [0, 100000000, 200000000, 300000000]
    """
    duration = check_positive(duration, "duration")
    if (rate is None) == (n_intervals is None):
        raise ValueError("give either rate (Hz) or n_intervals, not both or neither")
    if rate is not None:
        rate = check_positive(rate, "rate")
        steps = duration * rate
        n_intervals = round(steps)
        if n_intervals < 1 or abs(steps - n_intervals) > 1e-9 * max(1.0, steps):
            raise ValueError(f"rate: duration * rate must be a whole number >= 1 of steps, "
                             f"got {duration:g} s * {rate:g} Hz = {steps:g}: choose a "
                             f"duration that is a multiple of 1/rate = {1 / rate:g} s")
    n_intervals = check_int(n_intervals, "n_intervals", minimum=1)
    total = round(duration * 1e9)
    k = torch.arange(n_intervals + 1, dtype=torch.int64)
    # round(k * total / n) in exact integers: k * total overflows int64 for long runs
    q, r = divmod(total, n_intervals)
    return k * q + (2 * k * r + n_intervals) // (2 * n_intervals)


def from_promp(promp, *, duration: float, joint_names: Sequence[str],
               rate: float | None = None, n_steps: int | None = None, samples: int = 0,
               mean: bool = True, derivatives: bool = True,
               generator: torch.Generator | None = None) -> JointTrajectory:
    """A ProMP's mean and samples at the time stamps of ``duration`` seconds.

    The time stamps are :func:`even_times` (``rate`` Hz, or ``n_steps`` evenly spaced
    stamps); the trajectories are the ProMP at the phases ``z_k = k / (T - 1)`` of the
    stamps ``t_k = k duration / (T - 1)`` (before their rounding to whole nanoseconds), the
    grid of ``promp.mean_trajectory(T)``: its mean
    first (unless ``mean=False``), then ``samples`` trajectories of weights drawn with
    :meth:`ProMP.sample_weights` (the draws of ``promp.sample(samples, ...)`` for the same
    ``generator``). With ``derivatives`` (default) their velocities and accelerations
    too, in rad/s and rad/s^2: the analytic time derivatives of the basis
    (:meth:`ProMP.derivative_trajectory`), not differences of the positions.

    Parameters
    ----------
    promp : ProMP
        An unbatched ProMP of n DoFs (``batch_shape == ()``).
    duration : float
        Seconds (> 0).
    joint_names : sequence of str
        The n joints (``Kinematics.joint_names``).
    rate, n_steps : float or int
        Exactly one: Hz, or the number T >= 2 of time stamps.
    samples : int
        Sampled trajectories after the mean (>= 0).
    mean : bool
        Whether the mean comes first.
    derivatives : bool
        Whether to give velocities and accelerations (positions only otherwise).
    generator : torch.Generator, optional
        Of the samples.

    Returns
    -------
    JointTrajectory
        ``(S, T, n)`` positions in the ProMP's dtype, ``S = mean + samples`` >= 1.

    Raises
    ------
    ValueError
        Naming the argument: a batched ProMP, joint names that are not one per DoF, no
        trajectory at all, a rate whose steps do not fill the duration.
    """
    from torch_rwpo.promp import ProMP

    if not isinstance(promp, ProMP):
        raise TypeError(f"promp must be a ProMP, got {type(promp).__name__}")
    if promp.batch_shape:
        raise ValueError(f"promp must be unbatched (one task), got batch_shape "
                         f"{tuple(promp.batch_shape)}")
    names = _joint_names(joint_names)
    if len(names) != promp.n_dofs:
        raise ValueError(f"joint_names must name the ProMP's {promp.n_dofs} DoFs, got "
                         f"{len(names)} names")
    samples = check_int(samples, "samples", minimum=0)
    if not mean and not samples:
        raise ValueError("samples must be >= 1 with mean=False: there is nothing to export")
    check_generator(generator)
    if n_steps is not None:
        n_steps = check_int(n_steps, "n_steps", minimum=2) - 1
    time_ns = even_times(duration, rate=rate, n_intervals=n_steps)
    # the phases k / (T - 1) of the ProMP's own grid (time stamps are rounded to ns)
    z = phase(len(time_ns), dtype=promp.dtype, device=promp.device)
    psi = gaussian_basis(z, promp.n_basis, width=promp.width)  # (T, K)
    weights = [promp.mean[None]] if mean else []
    if samples:
        weights.append(promp.sample_weights(samples, generator=generator))
    with torch.no_grad():
        w = torch.cat(weights)  # (S, N)
        positions = weights_to_trajectory(w, psi)  # (S, T, n)
        rates = ([promp.derivative_trajectory(w, len(time_ns), order=k, duration=duration)
                  for k in (1, 2)] if derivatives else [None, None])
    return JointTrajectory(positions, joint_names=names, time_ns=time_ns,
                           velocities=rates[0], accelerations=rates[1])


def _joint_names(joint_names) -> tuple[str, ...]:
    if isinstance(joint_names, str) or not isinstance(joint_names, Sequence):
        raise TypeError(f"joint_names must be a sequence of strings, got "
                        f"{type(joint_names).__name__}")
    names = tuple(joint_names)
    bad = [n for n in names if not isinstance(n, str) or not n]
    if not names or bad:
        raise ValueError(f"joint_names must be non-empty strings, one per joint, got "
                         f"{list(names)!r}")
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"joint_names must be distinct, got {', '.join(twice)} twice")
    return names


def _time_ns(time_ns) -> torch.Tensor:
    t = time_ns if isinstance(time_ns, torch.Tensor) else torch.as_tensor(time_ns)
    if t.dtype.is_floating_point or t.dtype.is_complex or t.dtype == torch.bool:
        raise TypeError(f"time_ns must hold integer nanoseconds, got dtype {t.dtype}")
    t = t.to(torch.int64, copy=True).cpu()
    if t.ndim != 1 or len(t) < 2:
        raise ValueError(f"time_ns must have shape (T,) with T >= 2 time stamps, got "
                         f"{tuple(t.shape)}")
    if int(t[0]) < 0:
        raise ValueError(f"time_ns must start at >= 0, got {int(t[0])}")
    steps = t.diff()
    if not bool((steps > 0).all()):
        k = int((steps <= 0).nonzero()[0, 0])
        raise ValueError(f"time_ns must be strictly increasing, but time stamp {k + 1} "
                         f"({int(t[k + 1])} ns) follows {int(t[k])} ns")
    return t


def _values(value, name: str, shape) -> torch.Tensor:
    """``value`` as a floating CPU tensor (float64 for non-floating input), finite, of
    ``shape`` (when given)."""
    if not isinstance(value, torch.Tensor):
        try:
            value = torch.as_tensor(value, dtype=torch.float64)
        except (TypeError, ValueError, RuntimeError) as err:
            raise TypeError(f"{name} must be a tensor or array-like of numbers, got "
                            f"{type(value).__name__}") from err
    if not value.dtype.is_floating_point:
        raise TypeError(f"{name} must be a floating tensor, got dtype {value.dtype}")
    value = value.detach().cpu()
    if shape is not None and tuple(value.shape) != tuple(shape):
        raise ValueError(f"{name} must have the shape of positions, "
                         f"{tuple(shape)}, got {tuple(value.shape)}")
    check_finite(value, name)
    return value
