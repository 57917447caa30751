"""Haptic guidance from a ProMP: stiff where the distribution is narrow (thesis 2.2.3, 5.2).

In the teleoperation experiments of Ewerton et al. (2018) and the thesis (chapter 5), a
haptic device pulls the user's hand towards the mean trajectory of the optimised ProMP
with a spring-damper whose stiffness depends on the standard deviation of the
distribution there: "If the standard deviation at a certain part of the distribution is
high, the haptic device becomes compliant in that region, while it becomes stiff given a
low standard deviation. The virtual object always lies along the mean trajectory."

:class:`HapticGuidance` computes that force,

    F = -K(sigma(z)) (x - mu(z)) - D v_rel,

per DoF (``K`` and ``D`` are diagonal), for a batch of hand positions ``x`` and
velocities ``v``. The phase ``z`` is the closest point of the mean trajectory to ``x``:
the mean is tabulated on ``n_steps`` phases and read as the polyline through them, and
``x`` is projected onto every segment at once (exact closest point of the polyline, not
only of its vertices), so ``x - mu(z)`` is normal to the path and the force never pulls
the hand back or forth along it. ``mu`` and ``sigma`` are interpolated linearly within a
segment. Given the previous phase, the search can be restricted to a window around it
(``window``), so that a path that crosses or nearly touches itself does not make the
phase jump to the other branch.

The stiffness falls with the standard deviation as

    K(sigma) = K_min + (K_max - K_min) / (1 + (sigma / sigma_ref)^2),

``K_max`` where the distribution is narrow, halfway at ``sigma = sigma_ref``, and
``K_min`` where it is wide; between the two, ``K - K_min`` is proportional to
``1 / sigma^2``, the precision of the distribution.

:func:`~torch_rwpo.user_simulation.simulate_user` executes the guidance with noisy
simulated users.
"""

from __future__ import annotations

import torch
from torch import nn

from torch_rwpo._checks import (
    as_tensor,
    broadcast_shapes,
    check_finite,
    check_int,
    check_phase,
    check_positive,
)
from torch_rwpo.promp import ProMP

__all__ = [
    "HapticGuidance",
    "closest_phase",
    "guidance_force",
    "stiffness_from_std",
]


# ----------------------------------------------------------------------------- kernels
def stiffness_from_std(sigma: torch.Tensor, stiffness_max: torch.Tensor,
                       stiffness_min: torch.Tensor, sigma_ref: torch.Tensor) -> torch.Tensor:
    """``K(sigma) = K_min + (K_max - K_min) / (1 + (sigma / sigma_ref)^2)``, elementwise.

    Monotone decreasing in ``sigma >= 0`` when ``K_max > K_min``: ``K(0) = K_max``,
    ``K(sigma_ref) = (K_max + K_min) / 2``, ``K -> K_min`` as ``sigma -> inf``.

    Parameters
    ----------
    sigma : torch.Tensor
        ``(..., D)`` standard deviations.
    stiffness_max, stiffness_min, sigma_ref : torch.Tensor
        ``(D,)`` (or broadcastable) gains and reference standard deviation.

    Returns
    -------
    torch.Tensor
        ``(..., D)`` stiffness.
    """
    r = sigma / sigma_ref
    return stiffness_min + (stiffness_max - stiffness_min) / (1.0 + r * r)


def _window_bounds(window: float | tuple[float, float]) -> tuple[float, float]:
    if isinstance(window, tuple | list):
        if len(window) != 2:
            raise ValueError(f"window must be a phase width or a (behind, ahead) pair, got "
                             f"{window!r}")
        behind, ahead = window
    else:
        behind = ahead = window
    return (check_positive(behind, "window (behind)", allow_zero=True),
            check_positive(ahead, "window (ahead)", allow_zero=True))


def _project(x: torch.Tensor, mean: torch.Tensor, previous: torch.Tensor | None,
             window: tuple[float, float] | None):
    """Closest point of the polyline ``mean`` to ``x``; no checks (a pure kernel).

    ``x (*B, D)``, ``mean (*P, T, D)`` on the phase grid ``t / (T - 1)``; ``*B`` and
    ``*P`` broadcast to ``*S``. Returns the segment index ``j (*S, 1)``, the fraction
    ``s (*S,)`` along it and the point ``p (*S, D)``.
    """
    n_seg = mean.shape[-2] - 1
    a = mean[..., :-1, :]  # (*P, n_seg, D)
    seg = mean[..., 1:, :] - a
    len2 = (seg * seg).sum(-1)  # (*P, n_seg)
    nonzero = len2 > 0
    safe = torch.where(nonzero, len2, torch.ones_like(len2))
    # unconstrained projection on every segment: (*S, n_seg)
    s = torch.where(nonzero, ((x[..., None, :] - a) * seg).sum(-1) / safe, 0.0)
    valid = None
    if previous is None or window is None:
        s = s.clamp(0.0, 1.0)
    else:
        # the part of segment j inside the phase window [lo, hi], in units of s
        grid = torch.arange(n_seg, dtype=x.dtype, device=x.device)  # (n_seg,)
        lo = (previous[..., None] - window[0]) * n_seg - grid  # (*B, n_seg)
        hi = (previous[..., None] + window[1]) * n_seg - grid
        valid = (lo <= 1.0) & (hi >= 0.0)
        s = torch.clamp(s, lo.clamp(0.0, 1.0), hi.clamp(0.0, 1.0))
    p = torch.lerp(a, mean[..., 1:, :], s[..., None])  # (*S, n_seg, D)
    d2 = ((x[..., None, :] - p) ** 2).sum(-1)  # (*S, n_seg)
    if valid is not None:
        d2 = torch.where(valid, d2, torch.inf)
    j = d2.argmin(-1, keepdim=True)  # (*S, 1)
    s_j = torch.take_along_dim(s, j, dim=-1)[..., 0]
    p_j = torch.take_along_dim(p, j[..., None], dim=-2)[..., 0, :]
    return j, s_j, p_j


def _gather_segment(table: torch.Tensor, j: torch.Tensor, s: torch.Tensor,
                    batch: torch.Size) -> torch.Tensor:
    """``table (*P, T, D)`` linearly interpolated at segment ``j (*S, 1)``, fraction ``s``."""
    d = table.shape[-1]
    a = table[..., :-1, :].expand(*batch, -1, d)
    b = table[..., 1:, :].expand(*batch, -1, d)
    idx = j[..., None]  # (*S, 1, 1)
    a_j = torch.take_along_dim(a, idx, dim=-2)[..., 0, :]
    b_j = torch.take_along_dim(b, idx, dim=-2)[..., 0, :]
    return torch.lerp(a_j, b_j, s[..., None])


def closest_phase(x: torch.Tensor, mean: torch.Tensor, *, phase: torch.Tensor | None = None,
                  window: float | tuple[float, float] | None = None):
    """Phase of the closest point of a trajectory (read as a polyline) to points ``x``.

    A pure kernel (no input checks): projects every ``x`` on every segment of the polyline
    through ``mean``'s ``T`` points at the phases ``t / (T - 1)`` and keeps the closest.

    Parameters
    ----------
    x : torch.Tensor
        ``(*batch, D)`` points.
    mean : torch.Tensor
        ``(*P, T, D)`` trajectory, ``T >= 2``; ``*batch`` and ``*P`` broadcast to ``*S``.
    phase : torch.Tensor, optional
        ``(*batch,)`` previous phases; with ``window``, only the part of the trajectory
        with phases in ``[phase - behind, phase + ahead]`` is searched.
    window : float or (float, float), optional
        Phase half-width, or ``(behind, ahead)``. None: the whole trajectory.

    Returns
    -------
    phase : torch.Tensor
        ``(*S,)`` phases in [0, 1] (differentiable in ``x`` inside a segment).
    point : torch.Tensor
        ``(*S, D)`` the closest points ``mu(phase)``.
    """
    win = None if window is None else _window_bounds(window)
    j, s, p = _project(x, mean, phase, win)
    return (j[..., 0].to(s.dtype) + s) / (mean.shape[-2] - 1), p


def guidance_force(x: torch.Tensor, v: torch.Tensor, mean: torch.Tensor, std: torch.Tensor,
                   stiffness_max: torch.Tensor, stiffness_min: torch.Tensor,
                   sigma_ref: torch.Tensor, damping: torch.Tensor, *,
                   phase: torch.Tensor | None = None,
                   window: tuple[float, float] | None = None,
                   relative_damping: bool = True):
    """``F = -K(sigma(z)) (x - mu(z)) - D v_rel``; a pure kernel (no input checks).

    Parameters
    ----------
    x, v : torch.Tensor
        ``(*batch, D)`` positions and velocities.
    mean, std : torch.Tensor
        ``(*P, T, D)`` mean and standard deviation tables on the phase grid.
    stiffness_max, stiffness_min, sigma_ref, damping : torch.Tensor
        ``(D,)`` gains (see :func:`stiffness_from_std`) and damping.
    phase : torch.Tensor, optional
        ``(*batch,)`` previous phases, used with ``window``.
    window : (float, float), optional
        ``(behind, ahead)`` phase window around ``phase``.
    relative_damping : bool
        Damp ``v_rel = v - (v . u) u``, the velocity relative to a guide that slides along
        the mean path (``u`` the unit tangent of the closest segment); False damps ``v``.

    Returns
    -------
    force : torch.Tensor
        ``(*S, D)``.
    phase : torch.Tensor
        ``(*S,)`` the phase ``z`` of the closest point.
    """
    j, s, mu = _project(x, mean, phase, window)
    batch = mu.shape[:-1]
    sigma = _gather_segment(std, j, s, batch)
    k = stiffness_from_std(sigma, stiffness_max, stiffness_min, sigma_ref)
    if relative_damping:
        seg = mean[..., 1:, :] - mean[..., :-1, :]
        seg_j = torch.take_along_dim(seg.expand(*batch, -1, seg.shape[-1]), j[..., None],
                                     dim=-2)[..., 0, :]
        norm = torch.linalg.vector_norm(seg_j, dim=-1, keepdim=True)
        u = seg_j / torch.where(norm > 0, norm, torch.ones_like(norm))
        v = v - (v * u).sum(-1, keepdim=True) * u
    force = -k * (x - mu) - damping * v
    z = (j[..., 0].to(s.dtype) + s) / (mean.shape[-2] - 1)
    return force, z


# ----------------------------------------------------------------------------- module
class HapticGuidance(nn.Module):
    """Guidance force towards the mean of a ProMP, stiff where its std is small.

    ``F = -K(sigma(z)) (x - mu(z)) - D v_rel`` per DoF, with the stiffness
    ``K(sigma) = K_min + (K_max - K_min) / (1 + (sigma / sigma_ref)^2)`` of
    :func:`stiffness_from_std` and ``z`` the phase of the closest point of the mean
    trajectory (a polyline through ``n_steps`` phases) to ``x``; see the module docstring.
    Mean and standard deviation are tabulated once, as buffers that move with ``.to()``
    (detached from the ProMP: later changes to it do not reach the guidance).

    Parameters
    ----------
    promp : ProMP
        The distribution (e.g. ``RWPOResult.promp``), any ``batch_shape`` ``*P``.
    n_steps : int
        T of the mean and std tables (the resolution of the phase search).
    stiffness_max : float or torch.Tensor
        ``K_max > 0``, scalar or ``(D,)``: the stiffness where the std is 0.
    stiffness_min : float or torch.Tensor
        ``0 <= K_min <= K_max``, scalar or ``(D,)``: the stiffness where the std is large.
    sigma_ref : float or torch.Tensor, optional
        ``> 0``, scalar or ``(D,)``: the std at which ``K`` is halfway. None: per DoF, the
        geometric mean of the std table (over phases and the ProMP's batch), so that ``K``
        is above halfway on the narrower half of the distribution (in the log sense) and
        below it on the wider one.
    damping : float or torch.Tensor
        ``D >= 0``, scalar or ``(D,)``. For a hand of mass ``m``, ``2 sqrt(K_max m)`` damps
        the stiffest spring critically.
    relative_damping : bool
        True (default): damp only the velocity relative to the guide, which slides along
        the mean path with the hand, i.e. ``v`` without its component along the path's
        tangent at ``z``; the guide then resists leaving the path, not moving along it.
        False: damp the full velocity, ``F = -K (x - mu) - D v``.
    window : float or (float, float), optional
        Restrict the phase search to ``[phase - behind, phase + ahead]`` around the
        previous phase passed to :meth:`force` (a float: the same both ways). None: search
        the whole trajectory every time. A window makes the phase continuous on paths
        that cross themselves; it must be wider than the phase advance per call.

    Examples
    --------
    >>> import torch
    >>> from torch_rwpo import ProMP
    >>> from torch_rwpo.guidance import HapticGuidance
    >>> t = torch.linspace(0, 1, 50)[:, None]
    >>> demos = [torch.cat([t, t**2], -1) + 0.01 * i * t for i in range(5)]
    >>> promp = ProMP(n_dofs=2, n_basis=8).fit(demos)
    >>> guide = HapticGuidance(promp, stiffness_max=500.0, stiffness_min=10.0, damping=5.0)
    >>> force, z = guide.force(torch.tensor([[0.5, 0.4]]), torch.zeros(1, 2))
    >>> force.shape, z.shape
    (torch.Size([1, 2]), torch.Size([1]))
    """

    phases: torch.Tensor
    mean: torch.Tensor
    std: torch.Tensor
    stiffness_max: torch.Tensor
    stiffness_min: torch.Tensor
    sigma_ref: torch.Tensor
    damping: torch.Tensor

    def __init__(self, promp: ProMP, *, n_steps: int = 200, stiffness_max,
                 stiffness_min=0.0, sigma_ref=None, damping=0.0,
                 relative_damping: bool = True,
                 window: float | tuple[float, float] | None = None):
        super().__init__()
        if not isinstance(promp, ProMP):
            raise TypeError(f"promp must be a ProMP, got {type(promp).__name__}")
        check_int(n_steps, "n_steps", minimum=2)
        self.n_dofs = promp.n_dofs
        self.relative_damping = bool(relative_damping)
        self.window = None if window is None else _window_bounds(window)
        dtype, device = promp.dtype, promp.device
        with torch.no_grad():
            mean = promp.mean_trajectory(n_steps).detach().clone()
            std = promp.std_trajectory(n_steps).detach().clone()
        check_finite(mean, "promp.mean_trajectory")
        check_finite(std, "promp.std_trajectory")
        self.register_buffer("phases", torch.linspace(0, 1, n_steps, dtype=dtype, device=device))
        self.register_buffer("mean", mean)
        self.register_buffer("std", std)
        k_max = self._gain(stiffness_max, "stiffness_max", allow_zero=False)
        k_min = self._gain(stiffness_min, "stiffness_min", allow_zero=True)
        if bool((k_min > k_max).any()):
            raise ValueError(f"stiffness_min must be <= stiffness_max per DoF, got "
                             f"stiffness_min={k_min.tolist()} and stiffness_max="
                             f"{k_max.tolist()}")
        if sigma_ref is None:
            tiny = torch.finfo(dtype).tiny
            sigma_ref = std.clamp_min(tiny).log().reshape(-1, self.n_dofs).mean(0).exp()
        self.register_buffer("stiffness_max", k_max)
        self.register_buffer("stiffness_min", k_min)
        self.register_buffer("sigma_ref", self._gain(sigma_ref, "sigma_ref", allow_zero=False))
        self.register_buffer("damping", self._gain(damping, "damping", allow_zero=True))

    def _gain(self, value, name: str, *, allow_zero: bool) -> torch.Tensor:
        """A scalar or ``(D,)`` gain as a ``(D,)`` tensor of the tables' dtype, checked."""
        d = self.n_dofs
        g = as_tensor(value, name, dtype=self.mean.dtype, device=self.mean.device)
        if g.ndim == 0:
            g = g.expand(d)
        if g.shape != (d,):
            raise ValueError(f"{name} must be a number or have shape (D,) = ({d},), got "
                             f"{tuple(g.shape)}")
        check_finite(g, name)
        bad = (g < 0) if allow_zero else (g <= 0)
        if bool(bad.any()):
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{name} must be {bound}, got {g.tolist()}")
        return g.detach().clone()

    # ------------------------------------------------------------------ structure
    @property
    def n_steps(self) -> int:
        return self.phases.shape[0]

    @property
    def batch_shape(self) -> torch.Size:
        """``*P``, the batch shape of the ProMP the tables came from."""
        return self.mean.shape[:-2]

    @property
    def dtype(self) -> torch.dtype:
        return self.mean.dtype

    @property
    def device(self) -> torch.device:
        return self.mean.device

    def extra_repr(self) -> str:
        return (f"n_dofs={self.n_dofs}, n_steps={self.n_steps}, batch_shape="
                f"{tuple(self.batch_shape)}, window={self.window}, "
                f"relative_damping={self.relative_damping}")

    def stiffness(self, sigma: torch.Tensor) -> torch.Tensor:
        """``K(sigma)``: ``(..., D)`` standard deviations -> ``(..., D)`` stiffness."""
        sigma = as_tensor(sigma, "sigma", dtype=self.dtype, device=self.device)
        return stiffness_from_std(sigma, self.stiffness_max, self.stiffness_min, self.sigma_ref)

    def stiffness_profile(self) -> torch.Tensor:
        """``(*P, T, D)`` stiffness on the phase grid :attr:`phases`."""
        return self.stiffness(self.std)

    # ------------------------------------------------------------------ validation
    def _check_points(self, x, name: str) -> torch.Tensor:
        x = as_tensor(x, name, dtype=self.dtype, device=self.device)
        if x.ndim < 1 or x.shape[-1] != self.n_dofs:
            raise ValueError(f"{name} must have shape (*batch, D) = (*batch, {self.n_dofs}), "
                             f"got {tuple(x.shape)}")
        check_finite(x, name)
        return x

    def _batch(self, x: torch.Tensor) -> torch.Size:
        """``*S``: the batch shape of ``x (*batch, D)`` broadcast with the ProMP's."""
        try:
            return broadcast_shapes(x.shape[:-1], self.batch_shape)
        except RuntimeError:
            raise ValueError(f"the batch shape of x {tuple(x.shape[:-1])} must broadcast with "
                             f"the ProMP's batch shape {tuple(self.batch_shape)}") from None

    def _check_phase(self, phase, batch: torch.Size) -> torch.Tensor | None:
        if phase is None:
            return None
        z = as_tensor(phase, "phase", dtype=self.dtype, device=self.device)
        try:
            out = broadcast_shapes(z.shape, batch)
        except RuntimeError:
            out = None
        if out != batch:
            raise ValueError(f"phase must have shape (*S,) = {tuple(batch)} (or broadcast to "
                             f"it), got {tuple(z.shape)}")
        check_phase(z)
        return z

    # ------------------------------------------------------------------ evaluation
    def closest_phase(self, x, *, phase=None):
        """Phase and point of the mean trajectory closest to ``x``.

        Parameters
        ----------
        x : torch.Tensor
            ``(*batch, D)`` positions.
        phase : torch.Tensor, optional
            ``(*S,)`` previous phases; used when the guidance has a ``window``.

        Returns
        -------
        phase : torch.Tensor
            ``(*S,)``, ``*S`` the broadcast of ``*batch`` and the ProMP's ``*P``.
        point : torch.Tensor
            ``(*S, D)``, ``mu(phase)``.
        """
        x = self._check_points(x, "x")
        z = self._check_phase(phase, self._batch(x))
        return closest_phase(x, self.mean, phase=z, window=self.window)

    def force(self, x, v, *, phase=None):
        """The guidance force at positions ``x`` and velocities ``v``.

        Parameters
        ----------
        x : torch.Tensor
            ``(*batch, D)`` positions (cast to the guidance's dtype and device).
        v : torch.Tensor
            ``(*batch, D)`` velocities.
        phase : torch.Tensor, optional
            ``(*S,)`` the phases returned by the previous call; with a ``window`` the
            search stays near them. Ignored without a window.

        Returns
        -------
        force : torch.Tensor
            ``(*S, D)``, ``*S`` the broadcast of ``*batch`` and the ProMP's ``*P``.
        phase : torch.Tensor
            ``(*S,)`` the phase ``z`` of the closest point, to pass to the next call.
        """
        x = self._check_points(x, "x")
        v = as_tensor(v, "v", dtype=self.dtype, device=self.device)
        if v.shape != x.shape:
            raise ValueError(f"v must have the shape of x (*batch, D) = {tuple(x.shape)}, got "
                             f"{tuple(v.shape)}")
        check_finite(v, "v")
        z = self._check_phase(phase, self._batch(x))
        return self.unchecked_force(x, v, z)

    forward = force

    def unchecked_force(self, x, v, phase):
        """:meth:`force` without its argument checks, for loops that call it every step.

        ``x``, ``v`` ``(*batch, D)`` must already have the guide's dtype, device and batch
        shape, ``phase`` ``(*batch,)`` or None; returns the force and the phase.
        """
        return guidance_force(x, v, self.mean, self.std, self.stiffness_max, self.stiffness_min,
                              self.sigma_ref, self.damping, phase=phase, window=self.window,
                              relative_damping=self.relative_damping)
