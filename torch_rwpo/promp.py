"""Probabilistic Movement Primitives (thesis 2.1, Algorithm 1)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import torch
from torch import nn

from torch_rwpo._checks import (
    as_float,
    as_tensor,
    broadcast_shapes,
    check_device,
    check_dtype,
    check_finite,
    check_generator,
    check_int,
    check_last_dims,
    check_phase,
    check_positive,
    check_psd,
    check_sequence_of_ints,
    check_to_arguments,
)
from torch_rwpo._memory import check_memory
from torch_rwpo._psd import psd_in_dtype
from torch_rwpo.basis import (
    block_basis,
    gaussian_basis,
    gaussian_basis_derivative,
    phase,
    weights_to_trajectory,
)
from torch_rwpo.conditioning import (
    DEFAULT_REACH_TOLERANCE,
    NOISE_STDS,
    ConditioningReport,
    UnreachableViaPointWarning,
    condition_weights,
)
from torch_rwpo.reparam import weights_from_noise

__all__ = ["ProMP", "cov_sqrt"]


def cov_sqrt(cov: torch.Tensor) -> torch.Tensor:
    """A matrix ``L`` with ``L @ L.mT == cov`` for symmetric PSD ``cov`` ``(..., N, N)``.

    Cholesky in float64; where a matrix is only semi-definite (a conditioned or a
    rank-deficient covariance, e.g. one fitted to fewer demonstrations than weights with
    ``cov_floor = 0``), the symmetric square root of its eigen-decomposition with negative
    round-off eigenvalues clipped to 0. ``cov`` is symmetrised first (its asymmetry must be
    round-off). Returned in ``cov``'s dtype.

    Raises
    ------
    ValueError
        If ``cov`` is not ``(..., N, N)``, holds NaN/Inf, is not symmetric (an asymmetry
        above ``max(1e-6, sqrt(eps)) * |cov|``, ``eps`` of its dtype: the tolerance of
        :meth:`ProMP.with_distribution` or more, so that every covariance a ProMP accepts
        can be sampled; a Cholesky factor would silently ignore the upper triangle), or
        has an eigenvalue below ``-sqrt(eps) * |cov|``: negative beyond round-off, so not
        a covariance.
    """
    cov = as_float(cov, "cov")
    if cov.ndim < 2 or cov.shape[-1] != cov.shape[-2]:
        raise ValueError(f"cov must have shape (..., N, N), got {tuple(cov.shape)}")
    check_finite(cov, "cov")
    c64 = cov.double()
    if c64.numel():
        scale = float(c64.detach().abs().amax())
        asym = float((c64.detach() - c64.detach().mT).abs().amax())
        if asym > max(1e-6, math.sqrt(torch.finfo(cov.dtype).eps)) * scale:
            raise ValueError(f"cov must be symmetric, its largest asymmetry is {asym:.3g} "
                             f"(largest entry {scale:.3g}): L @ L.mT would differ from it "
                             f"by that much")
    c64 = 0.5 * (c64 + c64.mT)
    chol, info = torch.linalg.cholesky_ex(c64)
    if bool((info != 0).any()):
        vals, vecs = torch.linalg.eigh(c64)
        scale = vals.abs().amax(-1, keepdim=True)
        tol = math.sqrt(torch.finfo(cov.dtype).eps) * scale
        if bool((vals < -tol).any()):
            raise ValueError(f"cov must be positive semi-definite, but its smallest eigenvalue "
                             f"is {float(vals.amin()):.3g} (largest "
                             f"{float(scale.amax()):.3g})")
        sym = vecs * vals.clamp_min(0).sqrt()[..., None, :]
        chol = torch.where((info != 0)[..., None, None], sym, chol)
    return chol.to(cov.dtype)


class ProMP(nn.Module):
    """A Gaussian distribution ``N(mean, cov)`` over the weights of a D-DoF trajectory.

    A trajectory is ``y[t, d] = sum_k psi_k(z_t) w[d*K + k]`` with the normalised Gaussian
    basis ``psi`` of :func:`torch_rwpo.basis.gaussian_basis` on the phase ``z``; the
    ``N = D*K`` weights are DoF-major.

    Parameters
    ----------
    n_dofs : int
        D, degrees of freedom of the trajectory.
    n_basis : int
        K, basis functions per DoF.
    width : float, optional
        Basis width ``h`` (variance in phase units); :func:`~torch_rwpo.basis.default_width`.
    ridge : float
        ``lambda`` of the per-demonstration ridge regression (thesis: 1e-11).
    cov_floor : float
        Added to the diagonal of the fitted covariance (default 1e-8, in squared trajectory
        units), so that a covariance estimated from fewer demonstrations than weights is
        positive definite in float64. In float32 a floor this small is lost to rounding;
        :meth:`fit` then lifts the diagonal by what rounding took, so that the covariance
        stays positive semi-definite as stored. A larger floor also widens the exploration
        of RWPO, which starts from the diagonal, and lets conditioning move the mean where
        the demonstrations never vary. Fitted to a
        single demonstration or to identical ones, the covariance is only this floor, so
        it sets RWPO's whole exploration (:meth:`fit` warns).
    batch_shape : tuple of int
        Batch shape of the distribution (e.g. ``(B,)`` tasks optimised at once), sizes >= 1.
        Sizes whose covariance ``(*batch, N, N)`` cannot fit in the machine's memory are
        refused before allocating, with the size they would need.
    dtype, device
        Of the buffers; ``torch.get_default_dtype()`` and CPU by default. ``dtype`` must
        be a floating dtype; a device that this machine or this build of torch does not
        have (``"cuda"`` on a CPU-only torch, ``"gpu"``) is a ValueError listing the
        available ones, here and in :meth:`to`.

    Attributes
    ----------
    mean : torch.Tensor
        ``(*batch, N)`` buffer, zeros until :meth:`fit`.
    cov : torch.Tensor
        ``(*batch, N, N)`` buffer, identity until :meth:`fit`.

    Examples
    --------
    >>> import torch
    >>> from torch_rwpo import ProMP
    >>> t = torch.linspace(0, 1, 50)[:, None]
    >>> demos = [torch.cat([t, t**2], -1) + 0.01 * i for i in range(5)]
    >>> promp = ProMP(n_dofs=2, n_basis=8).fit(demos)
    >>> promp.mean_trajectory(50).shape
    torch.Size([50, 2])
    """

    mean: torch.Tensor
    cov: torch.Tensor

    def __init__(self, n_dofs: int, n_basis: int, *, width: float | None = None,
                 ridge: float = 1e-11, cov_floor: float = 1e-8,
                 batch_shape: Sequence[int] = (), dtype: torch.dtype | None = None,
                 device=None):
        super().__init__()
        self.n_dofs = check_int(n_dofs, "n_dofs", minimum=1)
        self.n_basis = check_int(n_basis, "n_basis", minimum=1)
        self.width = None if width is None else check_positive(width, "width")
        self.ridge = check_positive(ridge, "ridge", allow_zero=True)
        self.cov_floor = check_positive(cov_floor, "cov_floor", allow_zero=True)
        batch_shape = check_sequence_of_ints(batch_shape, "batch_shape", minimum=1)
        dtype = check_dtype(dtype) or torch.get_default_dtype()
        device = check_device(device)
        n = self.n_weights
        batch = f", batch_shape={batch_shape}" if batch_shape else ""
        check_memory(math.prod(batch_shape) * n * (n + 1) * dtype.itemsize, "n_basis",
                     f"n_basis = {n_basis}: ProMP(n_dofs={n_dofs}, n_basis={n_basis}{batch})'s "
                     f"covariance of N = {n} weights ({n} x {n}, {dtype})", device)
        self.register_buffer("mean", torch.zeros(*batch_shape, n, dtype=dtype, device=device))
        self.register_buffer("cov", torch.eye(n, dtype=dtype, device=device)
                             .expand(*batch_shape, n, n).clone())

    # ------------------------------------------------------------------ structure
    @property
    def n_weights(self) -> int:
        """N = D*K."""
        return self.n_dofs * self.n_basis

    @property
    def batch_shape(self) -> torch.Size:
        return self.mean.shape[:-1]

    @property
    def dtype(self) -> torch.dtype:
        return self.mean.dtype

    @property
    def device(self) -> torch.device:
        return self.mean.device

    def extra_repr(self) -> str:
        return (f"n_dofs={self.n_dofs}, n_basis={self.n_basis}, width={self.width}, "
                f"batch_shape={tuple(self.batch_shape)}, dtype={self.dtype}, "
                f"device={self.device}")

    def to(self, *args, **kwargs) -> ProMP:
        """``nn.Module.to``, with the device checked first (:func:`check_device`)."""
        check_to_arguments(args, kwargs, "ProMP")
        return super().to(*args, **kwargs)

    def _check_size(self, argument: str, value: int, elements: float, what: str) -> None:
        """Refuse (:class:`~torch_rwpo._memory.TooLarge`, naming ``argument = value``) a
        call whose buffers of ``elements`` numbers of the ProMP's dtype cannot fit."""
        batch = f", batch {tuple(self.batch_shape)}" if self.batch_shape else ""
        check_memory(elements * self.dtype.itemsize, argument,
                     f"{argument} = {value}: {what} ({self.dtype}{batch})", self.device)

    def basis(self, n_steps: int) -> torch.Tensor:
        """``(T, K)`` basis on the phase grid of ``T = n_steps`` steps."""
        if isinstance(n_steps, int) and not isinstance(n_steps, bool):  # phase checks the rest
            self._check_size("n_steps", n_steps, 3 * n_steps * (self.n_basis + 1),
                             f"the ({n_steps}, {self.n_basis}) basis")
        z = phase(n_steps, dtype=self.dtype, device=self.device)
        return gaussian_basis(z, self.n_basis, width=self.width)

    def basis_at(self, z) -> torch.Tensor:
        """``(M, K)`` basis at the phases ``z`` ``(M,)`` (checked to lie in [0, 1])."""
        z = as_tensor(z, "phase", dtype=self.dtype, device=self.device).reshape(-1)
        check_phase(z)
        return gaussian_basis(z, self.n_basis, width=self.width)

    def with_distribution(self, mean: torch.Tensor, cov: torch.Tensor) -> ProMP:
        """A ProMP with this one's basis and the weight distribution ``N(mean, cov)``.

        Parameters
        ----------
        mean : torch.Tensor
            ``(*batch, N)``.
        cov : torch.Tensor
            ``(*batch, N, N)``, symmetric positive semi-definite. Checked to be finite,
            symmetric (to ``1e-6`` of its largest entry) and to have a non-negative
            diagonal; an indefinite matrix that passes these is refused when sampled
            (:func:`cov_sqrt`).

        Returns
        -------
        ProMP
            In this ProMP's dtype and on its device; ``mean`` and ``cov`` are converted
            (differentiably: tensors that require grad stay in their autograd graph).
            :meth:`from_distribution` keeps the inputs' dtype and device instead.
        """
        mean = as_tensor(mean, "mean", dtype=self.dtype, device=self.device)
        cov = as_tensor(cov, "cov", dtype=self.dtype, device=self.device)
        n = self.n_weights
        check_last_dims(mean, "mean", (n,), "(*batch, N)")
        check_last_dims(cov, "cov", (n, n), "(*batch, N, N)")
        if mean.shape[:-1] != cov.shape[:-2]:
            raise ValueError(f"mean (*batch, N) and cov (*batch, N, N) must share the batch "
                             f"shape, got {tuple(mean.shape)} and {tuple(cov.shape)}")
        check_finite(mean, "mean")
        check_finite(cov, "cov")
        _check_cov(cov, "cov")
        out = ProMP(self.n_dofs, self.n_basis, width=self.width, ridge=self.ridge,
                    cov_floor=self.cov_floor, batch_shape=mean.shape[:-1], dtype=self.dtype,
                    device=self.device)
        out.mean = mean.clone()
        out.cov = cov.clone()
        return out

    @classmethod
    def from_distribution(cls, mean: torch.Tensor, cov: torch.Tensor, *, n_dofs: int,
                          width: float | None = None, ridge: float = 1e-11,
                          cov_floor: float = 1e-8) -> ProMP:
        """A ProMP ``N(mean, cov)`` whose dtype, device and autograd graph are the inputs'.

        The ProMP as a layer: ``mean`` and ``cov`` may be functions of a network's output
        (tensors that require grad); they become the ProMP's buffers without a detach, so
        :meth:`mean_trajectory`, :meth:`sample` (reparameterised) and :meth:`log_prob`
        back-propagate into the network. ``state_dict()`` holds detached copies (as for
        every buffer), so a round trip through :meth:`load_state_dict` restores the
        values. Values are checked as in :meth:`with_distribution` (a device
        synchronisation): in a hot training loop, the check-free
        :func:`~torch_rwpo.reparam.rsample_weights` and
        :func:`~torch_rwpo.basis.weights_to_trajectory` give the same numbers.

        Parameters
        ----------
        mean : torch.Tensor
            ``(*batch, N)`` mean weights, DoF-major, ``N = n_dofs * K``; floating.
        cov : torch.Tensor
            ``(*batch, N, N)`` covariance of the mean's dtype and device, symmetric
            positive semi-definite (e.g. ``scale @ scale.mT`` or ``torch.diag_embed(std**2)``).
        n_dofs : int
            D; the number of basis functions per DoF is ``K = N // D``.
        width, ridge, cov_floor
            As for :class:`ProMP`.

        Returns
        -------
        ProMP
            With ``batch_shape = mean.shape[:-1]``, ``mean.dtype`` and ``mean.device``.

        Examples
        --------
        >>> import torch
        >>> head = torch.nn.Linear(3, 2 * 5)
        >>> mean = head(torch.ones(4, 3))  # (B, N): four tasks
        >>> promp = ProMP.from_distribution(mean, 0.01 * torch.eye(10).expand(4, 10, 10),
        ...                                 n_dofs=2)
        >>> promp.mean_trajectory(20).square().sum().backward()
        >>> bool(head.weight.grad.abs().sum() > 0)
        True
        """
        if not isinstance(mean, torch.Tensor) or not mean.is_floating_point() or mean.ndim < 1:
            what = tuple(mean.shape) if isinstance(mean, torch.Tensor) else type(mean).__name__
            raise ValueError(f"mean must be a floating tensor of shape (*batch, N), got {what}")
        n_dofs = check_int(n_dofs, "n_dofs", minimum=1)
        n = mean.shape[-1]
        if n < n_dofs or n % n_dofs:
            raise ValueError(f"mean must have shape (*batch, N) with N = n_dofs * K, a "
                             f"multiple of n_dofs = {n_dofs}, got {tuple(mean.shape)}")
        if not isinstance(cov, torch.Tensor):
            raise TypeError(f"cov must be a tensor (*batch, N, N), got {type(cov).__name__}")
        if cov.dtype != mean.dtype or cov.device != mean.device:
            raise TypeError(f"cov ({cov.dtype}, {cov.device}) must have the dtype and device "
                            f"of mean ({mean.dtype}, {mean.device})")
        template = cls(n_dofs, n // n_dofs, width=width, ridge=ridge, cov_floor=cov_floor,
                       dtype=mean.dtype, device=mean.device)
        return template.with_distribution(mean, cov)

    def expand(self, *batch_shape: int) -> ProMP:
        """This distribution repeated over a new leading ``batch_shape`` (e.g. B tasks)."""
        batch_shape = check_sequence_of_ints(batch_shape, "batch_shape", minimum=1)
        shape = (*batch_shape, *self.batch_shape)
        n = self.n_weights
        return self.with_distribution(self.mean.expand(*shape, n), self.cov.expand(*shape, n, n))

    # ------------------------------------------------------------------ learning
    def _demo_list(self, demos) -> list[torch.Tensor]:
        if isinstance(demos, torch.Tensor) and demos.ndim == 3:
            y = as_tensor(demos, "demos", dtype=torch.float64, device=self.device)
            if y.shape[2] != self.n_dofs or y.shape[1] < 2:
                raise ValueError(f"demos must have shape (n, T, D) = (n, T >= 2, "
                                 f"{self.n_dofs}), got {tuple(y.shape)}")
            ys = list(y.unbind(0))
            if not bool(torch.isfinite(y).all()):
                for i, demo in enumerate(ys):
                    _check_demo_rows(demo, f"demos[{i}]", "demos")
            return ys
        if isinstance(demos, torch.Tensor) or not isinstance(demos, Sequence):
            shape = tuple(demos.shape) if hasattr(demos, "shape") else type(demos).__name__
            raise TypeError(f"demos must be a list of (T_i, D) tensors or an (n, T, D) "
                            f"tensor, got {shape}")
        out = []
        for i, demo in enumerate(demos):
            name = f"demos[{i}]"
            y = as_tensor(demo, name, dtype=torch.float64, device=self.device)
            if y.ndim != 2 or y.shape[1] != self.n_dofs:
                raise ValueError(f"{name} must have shape (T_i, D) = (T_i, {self.n_dofs}), got "
                                 f"{tuple(y.shape)}")
            if y.shape[0] < 2:
                raise ValueError(f"{name} must have at least T_i = 2 time steps, got "
                                 f"{y.shape[0]}")
            _check_demo_rows(y, name)
            out.append(y)
        return out

    def demo_weights(self, demos, *, phases=None) -> torch.Tensor:
        """Ridge-regression weights of each demonstration on its own phase grid.

        ``w_i = (Psi_i^T Psi_i + lambda I)^-1 Psi_i^T y_i`` per DoF (Algorithm 1), solved in
        float64. Where ``Psi_i^T Psi_i + lambda I`` is singular to round-off (its smallest
        eigenvalue at most ``K * eps`` of its largest: more basis functions than time steps
        with a ridge too small to matter, e.g. ``ridge=0``), the solve would amplify
        round-off into huge weights; the minimum-norm least-squares weights of
        ``Psi_i w = y_i`` are returned instead (the limit of the ridge solution as
        ``lambda -> 0``), which reproduce the demonstration wherever it can be.

        Parameters
        ----------
        demos : list of torch.Tensor or torch.Tensor
            ``(T_i, D)`` demonstrations of any lengths ``T_i >= 2``, or ``(n, T, D)``;
            finite. A demonstration with NaN/Inf rows is a ValueError naming it and the
            rows: drop them first (``y[torch.isfinite(y).all(-1)]``), which puts the
            remaining samples on an evenly spaced phase grid again.
        phases : list of torch.Tensor, optional
            The phase of every step, ``(T_i,)`` per demonstration, non-decreasing in
            [0, 1] (from timestamps, arc length or an alignment:
            :mod:`torch_rwpo.fitting.phases`); by default ``z = t / (T_i - 1)``.

        Returns
        -------
        torch.Tensor
            ``(n, N)`` weights, DoF-major, in the module's dtype.
        """
        ys = self._demo_list(demos)
        if phases is not None:
            return self._weights_at(ys, self._demo_phases(phases, ys))
        eye = torch.eye(self.n_basis, dtype=torch.float64, device=self.device)
        weights = torch.empty(len(ys), self.n_weights, dtype=torch.float64, device=self.device)
        by_length: dict[int, list[int]] = {}
        for i, y in enumerate(ys):
            by_length.setdefault(y.shape[0], []).append(i)
        for n_steps, idx in by_length.items():  # one batched solve per distinct length
            z = phase(n_steps, dtype=torch.float64, device=self.device)
            psi = gaussian_basis(z, self.n_basis, width=self.width)  # (T, K)
            gram = psi.T @ psi + self.ridge * eye
            y = torch.stack([ys[i] for i in idx])  # (n_T, T, D)
            w, info = torch.linalg.solve_ex(gram, psi.T @ y)  # (n_T, K, D)
            if bool(info.any()) or _singular_to_round_off(gram):
                # e.g. fewer steps than basis functions and no ridge: minimum norm
                w = torch.linalg.lstsq(psi.expand(len(idx), -1, -1), y, driver="gelsd").solution
            weights[idx] = w.transpose(-1, -2).reshape(len(idx), -1)
        return weights.to(self.dtype)

    def _demo_phases(self, phases, ys) -> list[torch.Tensor]:
        """``phases`` checked against the demonstrations ``ys``: one ``(T_i,)`` each,
        finite, non-decreasing, in [0, 1]."""
        if isinstance(phases, torch.Tensor) or not isinstance(phases, Sequence) or \
                len(phases) != len(ys):
            n = len(phases) if isinstance(phases, Sequence) else type(phases).__name__
            raise ValueError(f"phases must be a list of one (T_i,) tensor per demonstration "
                             f"({len(ys)}), got {n}")
        out = []
        for i, (z, y) in enumerate(zip(phases, ys, strict=True)):
            z = as_tensor(z, f"phases[{i}]", dtype=torch.float64, device=self.device)
            if z.shape != (y.shape[0],):
                raise ValueError(f"phases[{i}] must have shape (T_i,) = ({y.shape[0]},), got "
                                 f"{tuple(z.shape)}")
            if not bool(((z >= 0) & (z <= 1)).all()) or bool((z.diff() < 0).any()):
                raise ValueError(f"phases[{i}] must be non-decreasing in [0, 1], got values "
                                 f"from {float(z.min()):.3g} to {float(z.max()):.3g}"
                                 + (" out of order" if bool((z.diff() < 0).any()) else ""))
            out.append(z)
        return out

    def _weights_at(self, ys, phases) -> torch.Tensor:
        """Ridge weights ``(n, N)`` of the demonstrations ``ys`` at their ``phases``."""
        eye = torch.eye(self.n_basis, dtype=torch.float64, device=self.device)
        weights = []
        for y, z in zip(ys, phases, strict=True):
            psi = gaussian_basis(z, self.n_basis, width=self.width)  # (T, K)
            gram = psi.T @ psi + self.ridge * eye
            w, info = torch.linalg.solve_ex(gram, psi.T @ y)  # (K, D)
            if bool(info.any()) or _singular_to_round_off(gram):
                w = torch.linalg.lstsq(psi, y, driver="gelsd").solution
            weights.append(w.T.reshape(-1))
        return torch.stack(weights).to(self.dtype)

    def fit(self, demos, *, phases=None) -> ProMP:
        """Fit mean and covariance of the weights to demonstrations (Algorithm 1).

        The covariance is the unbiased sample covariance ``1/(n-1) sum (w_i - mu)(w_i - mu)^T``
        plus ``cov_floor * I``. A batched ProMP gets the same fit in every batch entry.

        The covariance is positive semi-definite as stored in the module's dtype. With fewer
        demonstrations than weights (``n <= N``) the sample covariance is rank-deficient;
        computed in float64 and rounded to float32 it would get negative eigenvalues (of
        ``~1e-8`` of its largest; on the LASA handwriting data ``-2.4e-7`` to ``-6.1e-5``
        against ``~180``), enough for conditioning to produce negative variances. It is
        computed in float64 as ``F F^T`` from its factor ``F = (W - mu)^T / sqrt(n - 1)``,
        rounded once, and its diagonal is then lifted by exactly what the rounded matrix's
        smallest eigenvalue lacks (:func:`torch_rwpo._psd.psd_in_dtype`; the lift is rounded
        upwards, so the stored matrix provably has no negative eigenvalue). Not an
        eigen-clipping in float64, which rounding undoes; not a floor proportional to the
        trace (``eps32 * trace`` provably survives the cast, but is 10-30x larger than what
        rounding takes, and lets a float32 prior vary where the demonstrations never do);
        not a stored factor, because :attr:`cov` is the module's state. In float64 the lift
        is ``~1e-15`` of the largest eigenvalue, below the default ``cov_floor``.

        Degenerate demonstrations give a finite, documented result, never NaN:

        - **a single demonstration**: the sample covariance is undefined (``n - 1 = 0``);
          the mean is that demonstration's weights and the covariance is ``cov_floor * I``
          alone, with a :class:`UserWarning`. RWPO's exploration then is exactly
          ``cov_floor``: choose it (e.g. ``cov_floor=1e-2``, a std of 0.1 trajectory units).
        - **identical demonstrations** (zero sample covariance, to round-off): the same
          covariance ``cov_floor * I``, and the same warning.
        - **NaN/Inf rows**: a ValueError naming the demonstration and its rows
          (:meth:`demo_weights` says how to drop them).
        - weights that overflow the module's dtype (e.g. float32 demonstrations of
          ``1e30``): a ValueError; fit in float64 or rescale the data.

        Parameters
        ----------
        demos : list of torch.Tensor or torch.Tensor
            At least one demonstration ``(T_i, D)`` of any lengths, or ``(n, T, D)``.
        phases : list of torch.Tensor, optional
            The phase of every step of each demonstration (:meth:`demo_weights`).

        Returns
        -------
        ProMP
            ``self``.

        Warns
        -----
        UserWarning
            With a single demonstration or identical ones: the covariance is only the floor.
        """
        return self._fit(self.demo_weights(demos, phases=phases))

    def fit_weights(self, weights: torch.Tensor) -> ProMP:
        """:meth:`fit` from the demonstrations' weights ``(n, N)`` (:meth:`demo_weights`):
        the same mean and covariance, for fitting subsets of demonstrations whose weights
        are computed once (e.g. leave-one-out, :mod:`torch_rwpo.fitting.held_out`).

        Returns
        -------
        ProMP
            ``self``.
        """
        return self._fit(weights)

    def _fit(self, weights) -> ProMP:
        """The fit of :meth:`fit` and :meth:`fit_weights`; warnings point at their caller."""
        w = as_tensor(weights, "weights", dtype=torch.float64, device=self.device)
        if w.ndim != 2 or w.shape[1] != self.n_weights:
            raise ValueError(f"weights must have shape (n, N) = (n, {self.n_weights}), got "
                             f"{tuple(w.shape)}")
        n = w.shape[0]
        if n < 1:
            raise ValueError("demos must hold at least one demonstration, got none")
        mean = w.mean(0)
        centred = w - mean
        if n == 1:
            factor = centred[:0].T  # (N, 0): no sample covariance
            reason = "a single demonstration has no sample covariance (n - 1 = 0)"
        else:
            factor = centred.T / math.sqrt(n - 1)  # sample cov = factor @ factor.T
            spread = float(centred.abs().amax())
            reason = ("the demonstrations are identical (zero sample covariance)"
                      if spread <= 1e-12 * max(float(w.abs().amax()), 1e-300) else None)
        if reason is not None:
            warnings.warn(f"ProMP.fit: {reason}, so the covariance is only cov_floor * I = "
                          f"{self.cov_floor:g} * I: RWPO explores with a std of "
                          f"{math.sqrt(self.cov_floor):.3g} around the mean. Set cov_floor "
                          f"to the exploration variance you want.", UserWarning, stacklevel=3)
        cov = factor @ factor.T  # (N, N) float64
        cov = 0.5 * (cov + cov.T) + self.cov_floor * torch.eye(
            self.n_weights, dtype=w.dtype, device=w.device)
        cov = psd_in_dtype(cov, self.dtype)  # PSD as stored (_psd.psd_in_dtype)
        mean_out, cov_out = mean.to(self.dtype), cov
        if not (bool(torch.isfinite(mean_out).all()) and bool(torch.isfinite(cov_out).all())):
            remedy = ("rescale the demonstrations" if self.dtype == torch.float64
                      else "fit a float64 ProMP or rescale the demonstrations")
            raise ValueError(f"demos: their weights (largest {float(w.abs().amax()):.3g}) or "
                             f"covariance overflow {self.dtype}; {remedy}")
        mean, cov = mean_out, cov_out
        shape = self.batch_shape
        self.mean = mean.to(self.dtype).expand(*shape, -1).clone()
        self.cov = cov.to(self.dtype).expand(*shape, -1, -1).clone()
        return self

    # ------------------------------------------------------------------ trajectories
    def _checked_weights(self, w, n_steps=None) -> torch.Tensor:
        """``w`` as floating ``(..., N)`` weights, finite; with ``n_steps``, their
        trajectories ``(..., n_steps, D)`` checked to fit in memory first."""
        w = as_float(w, "w", dtype=self.dtype, device=self.device)
        check_last_dims(w, "w", (self.n_weights,), "(..., N)")
        if isinstance(n_steps, int) and not isinstance(n_steps, bool):
            self._check_size("n_steps", n_steps, math.prod(w.shape[:-1]) * n_steps * self.n_dofs,
                             f"trajectories {(*w.shape[:-1], n_steps, self.n_dofs)}")
        check_finite(w, "w")
        return w

    def trajectory(self, w: torch.Tensor, n_steps: int) -> torch.Tensor:
        """Trajectories of weight vectors: ``(..., N) -> (..., T, D)``.

        ``w`` is a floating tensor (computed in its dtype) or an integer tensor/array-like
        (converted to the module's dtype); it must be finite.
        """
        w = self._checked_weights(w, n_steps)
        return weights_to_trajectory(w, self.basis(n_steps).to(w.dtype))

    def sample_weights(self, n_samples: int, *,
                       generator: torch.Generator | None = None) -> torch.Tensor:
        """``(S, *batch, N)`` weight vectors drawn from ``N(mean, cov)``.

        A covariance that is only positive semi-definite (rank-deficient, e.g. fitted to
        fewer demonstrations than weights with ``cov_floor = 0``) is sampled through its
        symmetric square root (:func:`cov_sqrt`): the samples stay in its range.

        The samples are reparameterised (``torch.distributions``' ``rsample``): ``mean +
        L eps`` with ``L`` the Cholesky factor of ``cov``, differentiable with respect to
        :attr:`mean` and :attr:`cov` when they carry gradients (a ProMP built by
        :meth:`from_distribution` or :meth:`with_distribution` from a network's output).
        The gradient of a semi-definite covariance's symmetric square root is not finite
        where eigenvalues repeat: give a positive definite one, or sample with
        :func:`~torch_rwpo.reparam.rsample_weights` from your own factor.
        """
        check_int(n_samples, "n_samples", minimum=1)
        check_generator(generator)
        self._check_size("n_samples", n_samples, 2 * n_samples * self.mean.numel(),
                         f"{n_samples} samples of N = {self.n_weights} weights and their noise")
        eps = torch.randn(n_samples, *self.mean.shape, dtype=self.dtype, device=self.device,
                          generator=generator)
        return weights_from_noise(self.mean, eps, scale=cov_sqrt(self.cov))

    def sample(self, n_samples: int, n_steps: int, *,
               generator: torch.Generator | None = None) -> torch.Tensor:
        """``(S, *batch, T, D)`` trajectories of weights drawn from the distribution."""
        return self.trajectory(self.sample_weights(n_samples, generator=generator), n_steps)

    def mean_trajectory(self, n_steps: int) -> torch.Tensor:
        """``(*batch, T, D)`` trajectory of the mean weights."""
        return self.trajectory(self.mean, n_steps)

    def cov_trajectory(self, n_steps: int) -> torch.Tensor:
        """``(*batch, T, D, D)`` covariance between the DoFs at each time step."""
        if isinstance(n_steps, int) and not isinstance(n_steps, bool):
            d, k = self.n_dofs, self.n_basis
            self._check_size("n_steps", n_steps,
                             math.prod(self.batch_shape) * n_steps * d * d * (k + 1),
                             f"the covariances ({n_steps}, {d}, {d}) and the products they "
                             f"are computed from")
        return self._cov_through(self.basis(n_steps))

    def _cov_through(self, psi: torch.Tensor) -> torch.Tensor:
        """``(*batch, T, D, D)`` covariance of ``y[t, d] = sum_k psi[t, k] w[d*K + k]`` for
        a ``(T, K)`` basis (or a derivative of it)."""
        blocks = self.cov.unflatten(-1, (self.n_dofs, self.n_basis)).unflatten(
            -3, (self.n_dofs, self.n_basis))  # (*batch, D, K, D, K)
        # psi (T, K), blocks (*batch, D, K, E, L) -> (*batch, T, D, E)
        return torch.einsum("tk,...dkel,tl->...tde", psi, blocks, psi)

    def std_trajectory(self, n_steps: int) -> torch.Tensor:
        """``(*batch, T, D)`` standard deviation of each DoF at each time step."""
        var = torch.diagonal(self.cov_trajectory(n_steps), dim1=-2, dim2=-1)
        return var.clamp_min(0).sqrt()

    # ------------------------------------------------------------------ derivatives
    def basis_derivative(self, n_steps: int, *, order: int) -> torch.Tensor:
        """``(T, K)`` n-th phase derivative of the basis on the phase grid of ``T = n_steps``
        steps (:func:`~torch_rwpo.basis.gaussian_basis_derivative`; ``order`` in 0..4)."""
        if isinstance(n_steps, int) and not isinstance(n_steps, bool):
            self._check_size("n_steps", n_steps, 4 * n_steps * (self.n_basis + 1),
                             f"the ({n_steps}, {self.n_basis}) basis derivative")
        z = phase(n_steps, dtype=self.dtype, device=self.device)
        return gaussian_basis_derivative(z, self.n_basis, order=order, width=self.width)

    def derivative_trajectory(self, w: torch.Tensor, n_steps: int, *, order: int,
                              duration: float = 1.0) -> torch.Tensor:
        """Time derivatives of the trajectories of weight vectors: ``(..., N) -> (..., T, D)``.

        The trajectory runs through its phase in ``duration`` seconds (``z = t / duration``,
        sampled at ``t = i * duration / (T - 1)``), so its n-th time derivative is the
        analytic n-th phase derivative of the basis
        (:func:`~torch_rwpo.basis.gaussian_basis_derivative`) times ``duration^-n``.

        Parameters
        ----------
        w : torch.Tensor
            ``(..., N)`` weights, as for :meth:`trajectory`.
        n_steps : int
            T >= 2 steps from ``t = 0`` to ``t = duration``.
        order : int
            0 (positions), 1 (velocities), 2 (accelerations), 3 (jerks) or 4.
        duration : float
            Seconds > 0; 1 gives derivatives in phase units.

        Returns
        -------
        torch.Tensor
            ``(..., T, D)`` in trajectory units per second^order.
        """
        duration = check_positive(duration, "duration")
        w = self._checked_weights(w, n_steps)
        dpsi = self.basis_derivative(n_steps, order=order).to(w.dtype)
        return weights_to_trajectory(w, dpsi) * duration ** -order

    def derivative_at(self, w: torch.Tensor, phase, *, order: int, duration: float = 1.0
                      ) -> torch.Tensor:
        """Time derivatives of the trajectories of weights at given phases:
        ``(..., N) -> (..., M, D)``.

        For time stamps ``t`` (e.g. ``torch.arange(0, duration, 1 / rate)`` of an export at
        ``rate`` Hz) the phases are ``t / duration``. Otherwise as
        :meth:`derivative_trajectory`.

        Parameters
        ----------
        w : torch.Tensor
            ``(..., N)`` weights.
        phase : float or sequence of float or torch.Tensor
            ``(M,)`` phases in [0, 1].
        order : int
            0 (positions), 1 (velocities), 2 (accelerations), 3 (jerks) or 4.
        duration : float
            Seconds > 0 that the whole trajectory takes.

        Returns
        -------
        torch.Tensor
            ``(..., M, D)`` in trajectory units per second^order.
        """
        duration = check_positive(duration, "duration")
        w = self._checked_weights(w)
        z = as_tensor(phase, "phase", dtype=w.dtype, device=w.device).reshape(-1)
        check_phase(z)
        dpsi = gaussian_basis_derivative(z, self.n_basis, order=order, width=self.width)
        return weights_to_trajectory(w, dpsi) * duration ** -order

    def mean_derivative(self, n_steps: int, *, order: int, duration: float = 1.0
                        ) -> torch.Tensor:
        """``(*batch, T, D)`` n-th time derivative of the mean trajectory (the mean of the
        derivatives of the distribution's trajectories): :meth:`derivative_trajectory` of
        the mean weights."""
        return self.derivative_trajectory(self.mean, n_steps, order=order, duration=duration)

    def derivative_cov_trajectory(self, n_steps: int, *, order: int, duration: float = 1.0
                                  ) -> torch.Tensor:
        """``(*batch, T, D, D)`` covariance between the DoFs' n-th time derivatives.

        Closed form: with ``dPsi`` the n-th phase derivative of the basis (``(T, K)``), the
        derivative at step t is ``kron(I_D, dPsi_t) w / duration^n``, so its covariance is
        ``kron(I_D, dPsi_t) cov kron(I_D, dPsi_t)^T / duration^(2n)``, as
        :meth:`cov_trajectory` is for the positions (``order=0``).
        """
        duration = check_positive(duration, "duration")
        if isinstance(n_steps, int) and not isinstance(n_steps, bool):
            d, k = self.n_dofs, self.n_basis
            self._check_size("n_steps", n_steps,
                             math.prod(self.batch_shape) * n_steps * d * d * (k + 1),
                             f"the covariances ({n_steps}, {d}, {d}) and the products they "
                             f"are computed from")
        return self._cov_through(self.basis_derivative(n_steps, order=order)) \
            * duration ** (-2 * order)

    def log_prob(self, y: torch.Tensor, *, noise: float = 1e-6) -> torch.Tensor:
        """Log density of trajectories ``(..., T, D) -> (...)``.

        Under the ProMP's trajectory distribution ``N(Phi mean, Phi cov Phi^T + noise I)``
        on the phase grid of the trajectory's T steps; ``noise`` is the variance of the
        i.i.d. observation noise (thesis eq. 2.2), needed because ``Phi cov Phi^T`` has rank
        at most N.
        """
        noise = check_positive(noise, "noise")
        y = as_tensor(y, "y", dtype=self.dtype, device=self.device)
        if y.ndim < 2 or y.shape[-1] != self.n_dofs or y.shape[-2] < 2:
            raise ValueError(f"y must have shape (..., T, D) = (..., T >= 2, {self.n_dofs}), got "
                             f"{tuple(y.shape)}")
        n_steps = y.shape[-2]
        td = n_steps * self.n_dofs
        check_memory(8 * (3 * math.prod(self.batch_shape) * td * td + td * self.n_weights), "y",
                     f"y of T = {n_steps} steps: the ({td}, {td}) float64 covariance of its "
                     f"T * D values and its Cholesky factor", self.device)
        check_finite(y, "y")
        # in float64: Phi cov Phi^T has rank <= N, and in float32 the small noise on its
        # diagonal is lost to rounding, so the matrix would not be positive definite
        phi = block_basis(self.basis(n_steps).double(), self.n_dofs).flatten(0, 1)  # (T*D, N)
        loc = self.mean.double() @ phi.T  # (*batch, T*D)
        cov = phi @ self.cov.double() @ phi.T
        cov = cov + noise * torch.eye(cov.shape[-1], dtype=cov.dtype, device=self.device)
        dist = torch.distributions.MultivariateNormal(loc, covariance_matrix=cov)
        return dist.log_prob(y.double().flatten(-2)).to(self.dtype)

    # ------------------------------------------------------------------ conditioning
    def condition(self, phase, y: torch.Tensor, cov: torch.Tensor | None = None, *,
                  reach_tolerance: float = DEFAULT_REACH_TOLERANCE, report: bool = False
                  ) -> ProMP | tuple[ProMP, ConditioningReport]:
        """Condition on passing through joint-space via points (Gaussian conditioning).

        With the observation matrix ``H`` (the block basis at the via point phases) and
        ``S = H cov H^T + R``: ``mean' = mean + K (y - H mean)`` with the gain
        ``K = cov H^T S^-1``, and ``cov' = cov - K H cov``. The trajectory variance at a via
        point becomes ``V - V (V + R)^-1 V`` (V its prior variance there): 0 for an exact
        via point.

        Numerically (:mod:`torch_rwpo.conditioning`): computed in float64 whatever the
        dtype and cast once; ``cov'`` in the Joseph form
        ``(I - K H) cov (I - K H)^T + K R K^T`` from factors, so it is symmetric and
        positive semi-definite as stored (its diagonal never negative, in float32 too) and
        can be conditioned, sampled and checked again. Conditioning on the via points one
        after another equals conditioning on all at once (to rounding; in float32, a via
        point that only the directions float32 rounding gives variance can move the mean
        to is met differently, by up to ~3e-3 of the task's scale on the LASA data; a
        step's warning names only its own via points). Where ``S`` is singular
        to float64 (exact via points where the prior has no variance, or at the same
        phase), the pseudo-inverse replaces ``S^-1``: the limit of the conditioning as the
        observation noise vanishes, which meets what can be met and leaves the rest.

        How well the result meets each via point: its mean trajectory counts as passing
        through via point ``i`` within ``max(3 sigma_i, reach_tolerance * scale)``, with
        ``sigma_i`` the largest standard deviation of its observation ``cov`` (a mean
        farther away means that the prior, not the observation, decided: it is surer than
        the observation there) and ``scale`` the extent of the task (the diagonal of the
        bounding box of the prior's mean trajectory and the via points). A via point
        missed by more lies where the demonstrations never vary (alone or jointly with the
        other via points): Gaussian conditioning only re-weights what the prior can do and
        cannot get there (RWPO can, or a prior with a larger ``cov_floor``).

        Parameters
        ----------
        phase : float or sequence of float or torch.Tensor
            ``(M,)`` via point phases in [0, 1].
        y : torch.Tensor
            ``(*batch, M, D)`` via points (``(D,)`` for one).
        cov : torch.Tensor, optional
            Observation covariance, ``(D, D)`` shared or ``(M, D, D)`` per via point,
            symmetric positive semi-definite. None: exact via points.
        reach_tolerance : float
            Fraction of the task's scale within which a via point counts as met, whatever
            its observation cov (default ``1e-5``: 0.5 um on a 50 mm task, ~100x float32's
            rounding; raised to ``100 * eps`` of the dtype where that is more). The
            tolerance of exact via points.
        report : bool
            Also return a :class:`~torch_rwpo.conditioning.ConditioningReport` (the
            residual, tolerance and prior std of each via point), instead of warning.

        Returns
        -------
        ProMP or (ProMP, ConditioningReport)
            A new conditioned ProMP; this one is unchanged. With ``report=True``, and the
            report.

        Warns
        -----
        UnreachableViaPointWarning
            Naming each via point (index, phase, target) that the conditioned mean misses
            by more than its tolerance, with the residual and the prior's std at its phase
            (not with ``report=True``: ``report.message()`` is its text).

        Raises
        ------
        ValueError
            If exact via points (``cov=None``, or a zero ``cov``) cannot all be met: the
            prior has no variance there, or two of them at the same phase (to the basis'
            resolution) ask for different positions. The message names them; give them an
            observation ``cov`` (e.g. ``cov=1e-6 * torch.eye(D)``) to get the closest
            conditioning and a warning instead.
        """
        reach_tolerance = check_positive(reach_tolerance, "reach_tolerance", allow_zero=True)
        if not isinstance(report, bool):
            raise TypeError(f"report must be True or False, got {type(report).__name__} "
                            f"{report!r}")
        z = as_tensor(phase, "phase", dtype=self.dtype, device=self.device).reshape(-1)
        psi = self.basis_at(z)  # (M, K)
        m, d = psi.shape[0], self.n_dofs
        y = as_tensor(y, "y", dtype=self.dtype, device=self.device)
        if y.ndim == 1:
            y = y[None]
        check_last_dims(y, "y", (m, d), "(*batch, M, D)")
        try:
            broadcast_shapes(y.shape[:-2], self.batch_shape)
        except RuntimeError:
            raise ValueError(f"y must have shape (*batch, M, D) with batch dims that broadcast "
                             f"with the ProMP's batch_shape {tuple(self.batch_shape)}, got "
                             f"{tuple(y.shape)} (batch dims {tuple(y.shape[:-2])})") from None
        check_finite(y, "y")
        if cov is None:
            obs = torch.zeros(m, d, d, dtype=self.dtype, device=self.device)
        else:
            obs = as_tensor(cov, "cov", dtype=self.dtype, device=self.device)
            if obs.shape == (d, d):
                obs = obs.expand(m, d, d)
            if obs.shape != (m, d, d):
                raise ValueError(f"cov must have shape (D, D) = ({d}, {d}) or (M, D, D) = "
                                 f"({m}, {d}, {d}), got {tuple(obs.shape)}")
            check_psd(obs, "cov")
        h = block_basis(psi, d).flatten(0, 1)  # (M*D, N)
        mean, cov_new, g = condition_weights(self.mean, self.cov, h, obs, y.flatten(-2),
                                             self.dtype)
        out = self.with_distribution(mean, cov_new)
        rep = self._conditioning_report(z, y, obs, out.mean, h, g, reach_tolerance)
        missed = rep.unreached
        exact = [i for i in missed if bool(rep.exact[i])]
        if exact:
            frozen = bool((rep.prior_std[..., exact, :].amax(-1)
                           <= rep.tolerance[..., exact]).all())
            why = ("the prior has no variance there, so conditioning cannot move its mean"
                   if frozen else
                   "no trajectory of the prior passes through all of them: exact via points "
                   "at (nearly) the same phase that ask for different positions conflict, "
                   "and the demonstrations may never vary in the combination they need")
            raise ValueError(
                "condition: the exact via points cannot all be met: " +
                "; ".join(rep.describe(exact)) + f". {why[0].upper()}{why[1:]}. Give them "
                "an observation cov with positive variances (e.g. cov=1e-6 * torch.eye(D)): "
                "conditioning then meets them as closely as the prior allows and warns "
                "(UnreachableViaPointWarning) about the rest; or drop a conflicting one.")
        if report:
            return out, rep
        message = rep.message()
        if message is not None:
            warnings.warn(message, UnreachableViaPointWarning, stacklevel=2)
        return out

    def _conditioning_report(self, z: torch.Tensor, y: torch.Tensor, obs: torch.Tensor,
                             mean: torch.Tensor, h: torch.Tensor, g: torch.Tensor,
                             reach_tolerance: float) -> ConditioningReport:
        """The :class:`ConditioningReport` of a conditioned mean ``(*batch, N)``; ``y``
        ``(*batch, M, D)``, ``obs`` ``(M, D, D)``, ``h`` ``(M*D, N)``, ``g = H L``."""
        m, d = obs.shape[0], self.n_dofs
        with torch.no_grad():
            f64 = torch.float64
            target = y.detach().to(f64)
            at = (mean.detach().to(f64) @ h.to(f64).T).unflatten(-1, (m, d))  # (*b, M, D)
            residual = torch.linalg.vector_norm(target - at, dim=-1)  # (*b, M)
            prior_std = g.detach().square().sum(-1).sqrt().unflatten(-1, (m, d))
            sigma = torch.linalg.eigvalsh(obs.detach().to(f64))[..., -1].clamp_min(0).sqrt()
            prior_traj = self.mean_trajectory(101).detach().to(f64)  # (*b0, T, D)
            shape = residual.shape[:-1]
            points = torch.cat([prior_traj.expand(*shape, *prior_traj.shape[-2:]),
                                target.expand(*shape, m, d)], dim=-2)
            scale = torch.linalg.vector_norm(points.amax(-2) - points.amin(-2), dim=-1)
            rel = max(reach_tolerance, 100 * torch.finfo(self.dtype).eps)
            tolerance = torch.maximum(NOISE_STDS * sigma, rel * scale[..., None])
            reached = residual <= tolerance
            exact = (obs.detach() == 0).flatten(-2).all(-1)
        return ConditioningReport(phase=z.detach().to(f64), target=target.expand(*shape, m, d),
                                  exact=exact, residual=residual, tolerance=tolerance,
                                  prior_std=prior_std.expand(*shape, m, d), reached=reached)


def _singular_to_round_off(gram: torch.Tensor) -> bool:
    """Whether the symmetric PSD ``(K, K)`` ``gram`` has an eigenvalue at most ``K * eps``
    of its largest: a solve with it then returns round-off amplified by ``1 / eps``."""
    eig = torch.linalg.eigvalsh(gram)
    return bool(eig[0] <= gram.shape[-1] * torch.finfo(gram.dtype).eps * eig[-1].clamp_min(0))


def _check_demo_rows(y: torch.Tensor, name: str, argument: str | None = None) -> None:
    """ValueError naming the rows of a ``(T, D)`` demonstration ``name`` that hold NaN/Inf.

    ``argument`` is what the message says must be finite (``name`` by default).
    """
    bad = ~torch.isfinite(y).all(-1)
    if bool(bad.any()):
        rows = bad.nonzero()[:, 0].tolist()
        shown = ", ".join(map(str, rows[:5])) + (", ..." if len(rows) > 5 else "")
        raise ValueError(f"{argument or name} must be finite, but {len(rows)} of the "
                         f"{y.shape[0]} rows of {name} hold NaN/Inf (rows {shown}); drop "
                         f"them first, e.g. y[torch.isfinite(y).all(-1)]")


def _check_cov(cov: torch.Tensor, name: str) -> None:
    """ValueError unless ``cov`` is symmetric (to 1e-6 relative) with a non-negative diagonal."""
    if cov.numel() == 0:
        return
    cov = cov.detach()  # values only: no autograd warning for a cov that requires grad
    scale = float(cov.abs().amax())
    tol = 1e-6 * scale + 1e-30
    asym = float((cov - cov.transpose(-1, -2)).abs().amax())
    if asym > tol:
        raise ValueError(f"{name} must be symmetric, its largest asymmetry is {asym:.3g} "
                         f"(largest entry {scale:.3g})")
    lowest = float(torch.diagonal(cov, dim1=-2, dim2=-1).amin())
    if lowest < -tol:
        raise ValueError(f"{name} must be positive semi-definite, but its diagonal has the "
                         f"negative variance {lowest:.3g}")
