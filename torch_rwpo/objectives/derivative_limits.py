"""Joint velocity, acceleration and jerk limits as a smooth penalty of trajectories.

A cost for :class:`~torch_rwpo.objectives.Penalties` ``(costs=[...])``, so that RWPO adds it
to every update and :func:`~torch_rwpo.refine.refine_mean` to its loss. It is evaluated
from the analytic derivatives of the ProMP's basis on a dense phase grid (not from finite
differences of the trajectory's steps), so no peak can slip between two steps.
"""

from __future__ import annotations

import torch

from torch_rwpo._checks import check_fraction, check_int, check_positive, check_trajectory
from torch_rwpo.basis import gaussian_basis, gaussian_basis_derivative, phase
from torch_rwpo.promp import ProMP
from torch_rwpo.timing import (
    DEFAULT_DENSITY,
    DERIVATIVE_NAMES,
    derivative_limits,
    derivative_peaks,
    peak_grid,
)

__all__ = ["AUTO_WEIGHT", "DEFAULT_MARGIN", "DerivativeLimits"]

#: Phase grid points per basis-function width of the penalty (:meth:`grid_ratios`).
PENALTY_DENSITY = 48

#: The default margin: the penalty starts at 90% of each limit.
DEFAULT_MARGIN = 0.1

#: ``c`` of ``weight="auto"``: ``weight[n, d] = c * limit[n, d] * (duration / K)^n``.
AUTO_WEIGHT = 0.3


class DerivativeLimits:
    """Squared excess of the peak velocity, acceleration and jerk over their limits.

    For trajectories ``(..., T, D)`` of ``promp``'s basis run in ``duration`` seconds:
    ``sum_n sum_d weight[n, d] relu(peak[n, d] / limit[n, d] - (1 - margin))^2`` with
    ``peak[n, d]`` the largest ``|d^n y_d / dt^n|`` on a phase grid of ``penalty_density``
    points per basis-function width (:meth:`grid_ratios`: one matrix product, for the hot
    loop; at most ``(n + 1) / (8 penalty_density^2)`` below the continuous peak, 3e-4
    relative for jerk by default: keep ``margin`` above that). The weights of each
    trajectory are recovered from its T steps by least squares (exact for trajectories of
    the basis, which RWPO's and refine_mean's are; T >= K steps). 0 within
    ``(1 - margin)`` of every limit, growing quadratically beyond, differentiable almost
    everywhere. :meth:`ratios`, :meth:`within` and :meth:`report` use the continuous peaks
    (:func:`~torch_rwpo.timing.derivative_peaks`), evaluated exactly.

    Parameters
    ----------
    promp : ProMP
        Gives the basis (K, width).
    duration : float
        Seconds > 0 that the trajectories take.
    velocity, acceleration, jerk : float or torch.Tensor, optional
        Limits, one number or ``(D,)``, each > 0 (inf for none), in trajectory units per
        second^n; None for no limit; at least one. :meth:`of` takes a robot's velocity
        limits.
    margin : float
        In [0, 1): the penalty starts at ``(1 - margin)`` of each limit (default
        :data:`DEFAULT_MARGIN`: RWPO's samples spread around the mean, and the mean settles
        where the samples beyond the onset balance the via points' pull).
    weight : float or "auto"
        > 0, per squared relative excess, in the units of the costs it is added to; or
        ``"auto"`` (default): ``weight[n, d] = c limit[n, d] (duration / K)^n`` with
        ``c =`` :data:`AUTO_WEIGHT`, in the trajectory's units (a change of one weight
        changes ``peak[n, d]`` by about ``(K / duration)^n``, so this balances the
        penalty's pull against a distance's in the trajectory's units, whatever the
        limit, duration and K). With RWPO's relative temperature a much larger weight
        (e.g. 100) dominates the spread of the costs and stops RWPO short of its via
        points; a much smaller one lets the mean exceed the limits
        (``benchmarks/bench_rwpo_derivative_limits.py``; docs/performance.md). For
        task-space objectives (in m) with a trajectory in rad, scale a number instead.
    density : int
        Grid points per standard deviation of a basis function (>= 2) of
        :func:`~torch_rwpo.timing.derivative_peaks` (:meth:`ratios`, :meth:`report`).
    penalty_density : int
        The same for the penalty's grid (>= 2).
    name : str

    Examples
    --------
    >>> import torch
    >>> from torch_rwpo import ProMP
    >>> promp = ProMP(1, 6, dtype=torch.float64)
    >>> limits = DerivativeLimits(promp, duration=2.0, velocity=0.5, margin=0.0, weight=1.0)
    >>> traj = promp.trajectory(torch.linspace(0, 2, 6, dtype=torch.float64), 50)
    >>> print(limits.report(traj))
    velocity: peak 232.0% of its limit (DoF 0)
    >>> round(float(limits(traj)), 3), bool(limits.within(traj))  # (2.320 - 1)^2
    (1.743, False)
    """

    def __init__(self, promp: ProMP, *, duration: float, velocity=None, acceleration=None,
                 jerk=None, margin: float = DEFAULT_MARGIN, weight: float | str = "auto",
                 density: int = DEFAULT_DENSITY, penalty_density: int = PENALTY_DENSITY,
                 name: str = "derivative limits"):
        if not isinstance(promp, ProMP):
            raise TypeError(f"promp must be a ProMP, got {type(promp).__name__}")
        self.promp = promp
        self.duration = check_positive(duration, "duration")
        self.margin = check_fraction(margin, "margin")
        auto = isinstance(weight, str) and weight == "auto"
        self.weight = "auto" if auto else check_positive(weight, "weight")
        self.density = check_int(density, "density", minimum=2)
        self.penalty_density = check_int(penalty_density, "penalty_density", minimum=2)
        self.limits = derivative_limits(promp.n_dofs, velocity=velocity,
                                        acceleration=acceleration, jerk=jerk,
                                        dtype=promp.dtype, device=promp.device)  # (3, D)
        self.orders = tuple(n + 1 for n in range(3)
                            if bool(torch.isfinite(self.limits[n]).any()))
        limited = self.limits[[n - 1 for n in self.orders]]  # (n_orders, D)
        if auto:
            power = torch.tensor(self.orders, dtype=limited.dtype, device=limited.device)
            scaled = AUTO_WEIGHT * limited * (self.duration / promp.n_basis) ** power[:, None]
            self._weights = torch.where(torch.isfinite(limited), scaled, 0.0)
        else:
            self._weights = torch.full_like(limited, self.weight)
        self.name = name
        self._projections: dict[tuple, torch.Tensor] = {}
        self._operators: dict[tuple, tuple[torch.Tensor, torch.Tensor]] = {}

    @classmethod
    def of(cls, kinematics, promp: ProMP, *, duration: float, **kwargs) -> DerivativeLimits:
        """The velocity limits of a :class:`~torch_rwpo.kinematics.Kinematics`
        (:attr:`~torch_rwpo.kinematics.Kinematics.velocity_limits`); ``acceleration`` and
        ``jerk`` as keywords."""
        if not hasattr(kinematics, "velocity_limits"):
            raise TypeError(f"kinematics must have velocity_limits (a Kinematics), got "
                            f"{type(kinematics).__name__}")
        return cls(promp, duration=duration, velocity=kinematics.velocity_limits, **kwargs)

    def __repr__(self) -> str:
        given = ", ".join(DERIVATIVE_NAMES[n - 1] for n in self.orders)
        return (f"DerivativeLimits({given}; D={self.promp.n_dofs}, duration="
                f"{self.duration}, margin={self.margin}, weight={self.weight})")

    def _projection(self, n_steps: int, dtype: torch.dtype, device) -> torch.Tensor:
        """``(K, T)`` least-squares weights of a DoF from its T steps, ``pinv(Psi_T)``
        (float64, then cast)."""
        key = (n_steps, dtype, device)
        if key not in self._projections:
            promp = self.promp
            if n_steps < promp.n_basis:
                raise ValueError(f"{self.name}: trajectories must have at least T = K = "
                                 f"{promp.n_basis} steps to recover their weights, got "
                                 f"{n_steps}")
            psi = gaussian_basis(phase(n_steps, dtype=torch.float64), promp.n_basis,
                                 width=promp.width)
            self._projections[key] = torch.linalg.pinv(psi).to(dtype=dtype, device=device)
        return self._projections[key]

    def _check(self, traj: torch.Tensor) -> torch.Tensor:
        traj = check_trajectory(traj, "traj", min_steps=2)
        if traj.shape[-1] != self.promp.n_dofs:
            raise ValueError(f"{self.name}: the limits are for D = {self.promp.n_dofs} DoFs, "
                             f"the trajectory has shape {tuple(traj.shape)}")
        return traj

    def weights(self, traj: torch.Tensor) -> torch.Tensor:
        """``(..., N)`` DoF-major weights whose trajectories are ``traj`` ``(..., T, D)`` (the
        least-squares ones for a trajectory outside the basis' span)."""
        traj = self._check(traj)
        project = self._projection(traj.shape[-2], traj.dtype, traj.device)
        # (K, T) @ (..., T, D) -> (..., K, D) -> (..., D, K) flattened DoF-major
        return (project @ traj).transpose(-1, -2).flatten(-2)

    def peaks(self, traj: torch.Tensor) -> torch.Tensor:
        """``(..., n_orders, D)`` the largest ``|d^n y / dt^n|`` of each DoF over the whole
        continuous trajectory (:func:`~torch_rwpo.timing.derivative_peaks`), for the
        limited orders (:attr:`orders`), in units per second^n."""
        w = self.weights(traj)
        return derivative_peaks(self.promp, w.to(self.promp.dtype), orders=self.orders,
                                duration=self.duration, density=self.density).to(traj.dtype)

    def grid_ratios(self, traj: torch.Tensor) -> torch.Tensor:
        """``(..., n_orders, D)`` the largest ``|d^n y / dt^n|`` on the dense phase grid of
        the penalty, relative to its limit: one ``(M, T)`` matrix product per order,
        ``dPsi_n pinv(Psi_T) / duration^n``. Below :meth:`ratios` by at most about
        ``(order + 1) / (8 density^2)`` of it (a peak is as wide as a basis function)."""
        traj = self._check(traj)
        key = (traj.shape[-2], traj.dtype, traj.device)
        if key not in self._operators:
            z = peak_grid(self.promp, density=self.penalty_density, dtype=torch.float64,
                          device=torch.device("cpu"))
            project = self._projection(traj.shape[-2], torch.float64, torch.device("cpu"))
            limits = self.limits[[n - 1 for n in self.orders]].to(torch.float64).cpu()
            ops = [gaussian_basis_derivative(z, self.promp.n_basis, order=n,
                                             width=self.promp.width) @ project
                   * self.duration ** -n for n in self.orders]  # each (M, T)
            self._operators[key] = (torch.stack(ops).to(dtype=traj.dtype, device=traj.device),
                                    limits.to(dtype=traj.dtype, device=traj.device))
        ops, limits = self._operators[key]
        # (n, M, T) @ (..., 1, T, D) -> (..., n, M, D), the peak over M
        return (ops @ traj[..., None, :, :]).abs().amax(-2) / limits

    def ratios(self, traj: torch.Tensor) -> torch.Tensor:
        """``(..., n_orders, D)``: :meth:`peaks` relative to their limits (0 where none)."""
        limits = self.limits[[n - 1 for n in self.orders]].to(traj.dtype)
        return self.peaks(traj) / limits.to(traj.device)

    def __call__(self, traj: torch.Tensor) -> torch.Tensor:
        """Penalty ``(...)`` of trajectories ``(..., T, D)``, from :meth:`grid_ratios`."""
        excess = (self.grid_ratios(traj) - (1.0 - self.margin)).clamp_min(0)
        return (self._weights.to(excess.dtype) * excess.square()).sum((-1, -2))

    def within(self, traj: torch.Tensor) -> torch.Tensor:
        """bool ``(...)``: every peak within its limit (the margin not applied)."""
        return (self.ratios(traj) <= 1.0).all(-1).all(-1)

    def report(self, traj: torch.Tensor) -> str:
        """One line per limited quantity: its largest peak over the trajectories and DoFs
        relative to its limit, and the DoF."""
        return self._lines(self.ratios(traj).detach())

    def _lines(self, ratios: torch.Tensor, extra: str = "") -> str:
        """The lines of :meth:`report` for ratios ``(..., n_orders, D)``."""
        ratios = ratios.reshape(-1, len(self.orders), self.promp.n_dofs)
        lines = []
        for j, n in enumerate(self.orders):
            per_dof = ratios[:, j].amax(0)
            dof = int(per_dof.argmax())
            lines.append(f"{DERIVATIVE_NAMES[n - 1]}: peak {float(per_dof[dof]):.1%} of its "
                         f"limit (DoF {dof}){extra}")
        return "\n".join(lines)

    def report_distribution(self, source, *, n_samples: int = 1000,
                            generator: torch.Generator | None = None) -> str:
        """What a ProMP or an RWPO result does at :attr:`duration`: each limited
        quantity's peak relative to its limit for the mean and for the largest of
        ``n_samples`` sampled trajectories, and how many samples are within every limit.

        Parameters
        ----------
        source : ProMP or RWPOResult
            With this one's basis (its ``promp`` for a result); any batch shape.
        n_samples : int
            S >= 1.
        generator : torch.Generator, optional
            For the samples.
        """
        promp = getattr(source, "promp", source)
        if not isinstance(promp, ProMP):
            raise TypeError(f"source must be a ProMP or an RWPOResult, got "
                            f"{type(source).__name__}")
        if (promp.n_dofs, promp.n_basis, promp.width) != \
                (self.promp.n_dofs, self.promp.n_basis, self.promp.width):
            raise ValueError(f"{self.name}: source has D = {promp.n_dofs}, K = "
                             f"{promp.n_basis}, width {promp.width}; the limits were built "
                             f"for D = {self.promp.n_dofs}, K = {self.promp.n_basis}, width "
                             f"{self.promp.width}")
        check_int(n_samples, "n_samples", minimum=1)
        limits = self.limits[[n - 1 for n in self.orders]]

        def ratios(w: torch.Tensor) -> torch.Tensor:
            peaks = derivative_peaks(promp, w.detach(), orders=self.orders,
                                     duration=self.duration, density=self.density)
            return peaks / limits.to(peaks.dtype)

        samples = ratios(promp.sample_weights(n_samples, generator=generator))
        within = int((samples <= 1.0).flatten(-2).all(-1).sum())
        total = samples.flatten(-2).shape[:-1].numel()
        return "\n".join([f"at {self.duration:g} s: {within}/{total} samples within every "
                          f"limit", self._lines(ratios(promp.mean), " for the mean"),
                          self._lines(samples, f" over {n_samples} samples")])
