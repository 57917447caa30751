"""Simulated users executing an intention with haptic guidance (thesis 5.2).

:func:`simulate_user` executes a :class:`~torch_rwpo.guidance.HapticGuidance` with noisy
simulated users (point masses that track a noisy intention with their own arm impedance),
batched over users.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from torch_rwpo._checks import (
    as_tensor,
    broadcast_shapes,
    check_finite,
    check_generator,
    check_positive,
    check_sequence_of_ints,
)
from torch_rwpo.guidance import HapticGuidance

__all__ = ["UserSimulation", "simulate_user", "smooth_noise"]


@dataclass(frozen=True)
class UserSimulation:
    """What :func:`simulate_user` returns.

    Attributes
    ----------
    paths : torch.Tensor
        ``(*batch, T, D)`` executed positions.
    forces : torch.Tensor
        ``(*batch, T, D)`` guidance force at each step (zeros without guidance).
    phases : torch.Tensor
        ``(*batch, T)`` phase of the closest point of the guide (NaN without guidance).
    targets : torch.Tensor
        ``(*batch, T, D)`` what the users aimed at: the intention plus their noise.
    """

    paths: torch.Tensor
    forces: torch.Tensor
    phases: torch.Tensor
    targets: torch.Tensor


def smooth_noise(shape, *, std: float, correlation_steps: float,
                 generator: torch.Generator | None = None, dtype=None,
                 device=None) -> torch.Tensor:
    """Smooth Gaussian noise ``(*batch, T, D)``, std ``std`` at every step.

    White noise along ``T`` convolved with a Gaussian kernel of std ``correlation_steps``
    steps, each row of the kernel normalised to unit 2-norm, so every entry is exactly
    ``N(0, std^2)`` and neighbouring steps are correlated.

    Parameters
    ----------
    shape : sequence of int
        ``(*batch, T, D)``, every size >= 1.
    std : float
        Standard deviation >= 0.
    correlation_steps : float
        Kernel std in steps, >= 0 (0: white noise).
    generator : torch.Generator, optional
    """
    shape = check_sequence_of_ints(shape, "shape", minimum=1)
    if len(shape) < 2:
        raise ValueError(f"shape must be (*batch, T, D), got {shape}")
    check_positive(std, "std", allow_zero=True)
    check_positive(correlation_steps, "correlation_steps", allow_zero=True)
    check_generator(generator)
    *batch, n_steps, d = shape
    white = torch.randn(*batch, n_steps, d, generator=generator, dtype=dtype, device=device)
    if correlation_steps == 0:
        return std * white
    t = torch.arange(n_steps, dtype=white.dtype, device=white.device)
    kernel = torch.exp(-0.5 * ((t[:, None] - t) / correlation_steps) ** 2)  # (T, T)
    kernel = kernel / torch.linalg.vector_norm(kernel, dim=-1, keepdim=True)
    return std * torch.einsum("ts,...sd->...td", kernel, white)


def simulate_user(intention, *, guidance: HapticGuidance | None = None, mass: float = 1.0,
                  dt: float = 0.01, stiffness: float = 200.0, damping: float | None = None,
                  noise: float = 0.02, noise_time: float = 0.25,
                  generator: torch.Generator | None = None) -> UserSimulation:
    """Noisy users, modelled as point masses, executing an intention with haptic guidance.

    Each user aims at ``y = intention + n``, with smooth noise ``n`` of std ``noise`` and
    correlation time ``noise_time`` (:func:`smooth_noise`), and moves a hand of mass ``m``
    with an inverse model of it and the impedance of their arm:

        m a = m ydd + k_u (y - x) + d_u (yd - v) + F_guide(x, v),

    integrated with semi-implicit Euler (``v += dt a``, then ``x += dt v``). The
    derivatives of ``y`` are the differences that make this scheme reproduce ``y``
    exactly without guidance (the users start at rest at ``y[0]``), so every deviation
    from the target is the guide's doing. With guidance, the phase is carried from step to
    step (the guidance's ``window`` then applies). A Python loop over time steps, batched
    over users.

    Parameters
    ----------
    intention : torch.Tensor
        ``(*batch, T, D)`` intended paths, one per user (e.g. ``path.expand(n, T, D)``
        for ``n`` users with one intention), sampled every ``dt`` seconds.
    guidance : HapticGuidance, optional
        The guide; None for unguided users. Its dtype and device are used (without one,
        the intention's).
    mass : float
        ``m`` (kg).
    dt : float
        Time step (s). Semi-implicit Euler is stable for ``dt < 2 sqrt(m / k)`` with the
        total stiffness ``k = k_u + K_max``.
    stiffness : float
        ``k_u``, the arm's stiffness (N/m) with which users hold to their target.
    damping : float, optional
        ``d_u`` (N s/m); None: critical, ``2 sqrt(k_u m)``.
    noise : float
        Std of the users' deviation from the intention (m).
    noise_time : float
        Correlation time of that deviation (s).
    generator : torch.Generator, optional
        Source of the noise.

    Returns
    -------
    UserSimulation
        Paths, guidance forces, phases and targets, each ``(*batch, T, ...)``.
    """
    check_generator(generator)
    if guidance is not None and not isinstance(guidance, HapticGuidance):
        raise TypeError(f"guidance must be a HapticGuidance or None, got "
                        f"{type(guidance).__name__}")
    if guidance is not None:
        dtype, device = guidance.dtype, guidance.device
    elif isinstance(intention, torch.Tensor) and intention.dtype.is_floating_point:
        dtype, device = intention.dtype, intention.device
    else:
        dtype, device = torch.get_default_dtype(), None
    y = as_tensor(intention, "intention", dtype=dtype, device=device)
    if y.ndim < 2 or y.shape[-2] < 2:
        raise ValueError(f"intention must have shape (*batch, T, D) with T >= 2, got "
                         f"{tuple(y.shape)}")
    if guidance is not None and y.shape[-1] != guidance.n_dofs:
        raise ValueError(f"intention must have shape (*batch, T, D) = (*batch, T, "
                         f"{guidance.n_dofs}) to match the guidance, got {tuple(y.shape)}")
    check_finite(y, "intention")
    if guidance is not None:
        try:
            batch = broadcast_shapes(y.shape[:-2], guidance.batch_shape)
        except RuntimeError:
            raise ValueError(f"the batch shape of intention {tuple(y.shape[:-2])} must "
                             f"broadcast with the guidance's {tuple(guidance.batch_shape)}"
                             ) from None
        y = y.expand(*batch, *y.shape[-2:])
    mass = check_positive(mass, "mass")
    dt = check_positive(dt, "dt")
    k_u = check_positive(stiffness, "stiffness", allow_zero=True)
    d_u = (2.0 * math.sqrt(k_u * mass) if damping is None
           else check_positive(damping, "damping", allow_zero=True))
    noise = check_positive(noise, "noise", allow_zero=True)
    noise_time = check_positive(noise_time, "noise_time", allow_zero=True)
    if guidance is not None:
        k_total = k_u + float(guidance.stiffness_max.max())
        if dt >= 2.0 * math.sqrt(mass / k_total):
            raise ValueError(f"dt = {dt:g} s is too large for a mass of {mass:g} kg on a total "
                             f"stiffness of {k_total:g} N/m: semi-implicit Euler needs dt < "
                             f"2 sqrt(m / k) = {2.0 * math.sqrt(mass / k_total):.4g} s")
    target = y + smooth_noise(y.shape, std=noise, correlation_steps=noise_time / dt,
                              generator=generator, dtype=y.dtype, device=y.device)
    # velocities v_t = (y_t - y_{t-1}) / dt with v_0 = 0, accelerations (v_{t+1} - v_t) / dt:
    # the exact discrete derivatives of semi-implicit Euler
    vel = torch.cat([torch.zeros_like(target[..., :1, :]), torch.diff(target, dim=-2) / dt],
                    dim=-2)
    acc = torch.diff(vel, dim=-2) / dt  # (*batch, T - 1, D)
    x, v = target[..., 0, :], vel[..., 0, :]
    n_steps = target.shape[-2]
    paths, forces, phases = [x], [], []
    z = None
    for t in range(n_steps):
        if guidance is not None:
            f, z = guidance.unchecked_force(x, v, z)
        else:
            f, z = torch.zeros_like(x), torch.full(x.shape[:-1], math.nan, dtype=x.dtype,
                                                    device=x.device)
        forces.append(f)
        phases.append(z)
        if t == n_steps - 1:
            break
        user = (mass * acc[..., t, :] + k_u * (target[..., t, :] - x)
                + d_u * (vel[..., t, :] - v))
        v = v + dt * (user + f) / mass
        x = x + dt * v
        paths.append(x)
    return UserSimulation(paths=torch.stack(paths, -2), forces=torch.stack(forces, -2),
                          phases=torch.stack(phases, -1), targets=target)
