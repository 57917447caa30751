"""Phase variable and normalised Gaussian basis functions (thesis eq. 2.1-2.3).

A trajectory with D degrees of freedom is ``y[t, d] = sum_k psi_k(z_t) w[d*K + k]``:
the weights are flattened DoF-major (indices ``[d*K, (d+1)*K)`` belong to DoF d), and
the block basis of all DoFs is ``kron(I_D, psi)``. The kernels here never build that
block matrix; they reshape the weights to ``(..., D, K)`` instead.
"""

from __future__ import annotations

import math

import torch

from torch_rwpo._checks import (
    as_float,
    check_dtype,
    check_finite,
    check_int,
    check_ndim,
    real_number,
)
from torch_rwpo.numerics import flush_tiny

__all__ = [
    "phase",
    "default_width",
    "gaussian_basis",
    "gaussian_basis_derivative",
    "block_basis",
    "weights_to_trajectory",
    "unchecked_weights_to_trajectory",
]

#: Overlap of neighbouring basis functions used for the default width (as in
#: movement_primitives' ProMP, so both libraries agree on the same basis).
DEFAULT_OVERLAP = 0.7


def phase(n_steps: int, *, dtype: torch.dtype | None = None, device=None) -> torch.Tensor:
    """Phase ``z_t = t / (T - 1)`` of a trajectory with ``T = n_steps`` steps.

    Returns
    -------
    torch.Tensor
        ``(T,)`` phases from 0 to 1.
    """
    if not isinstance(n_steps, int) or isinstance(n_steps, bool) or n_steps < 2:
        raise ValueError(f"n_steps must be an int >= 2 (a trajectory needs a start and an "
                         f"end), got {n_steps!r}")
    check_dtype(dtype)
    return torch.linspace(0.0, 1.0, n_steps, dtype=dtype, device=device)


def default_width(n_basis: int) -> float:
    """Default width ``h`` (the Gaussian's variance in phase units) for ``K`` centres.

    ``h = 1 / (8 K^2 ln(1 / 0.7))``: neighbouring basis functions overlap at about 0.7
    of their peak, the choice of movement_primitives. ``n_basis`` must be an int >= 1.
    """
    check_int(n_basis, "n_basis", minimum=1)
    return 1.0 / (8.0 * n_basis**2 * math.log(1.0 / DEFAULT_OVERLAP))


def gaussian_basis(z: torch.Tensor, n_basis: int, *, width: float | None = None) -> torch.Tensor:
    """Normalised Gaussian basis ``psi_k(z) = b_k(z) / sum_j b_j(z)`` (thesis eq. 2.1).

    ``b_k(z) = exp(-(z - c_k)^2 / (2 h))`` with ``K = n_basis`` centres ``c_k`` evenly spaced
    on [0, 1]. The normalisation is a softmax of the log-activations, so it never divides
    0 by 0 however narrow the basis; denormal tails are flushed to zero. Where ``2 h`` is
    too small for the dtype (``width=1e-300`` in float32 is 0, and every log-activation of
    a row would be -inf or NaN), the row is computed relative to its nearest centre instead,
    with ``1 / (2 h)`` clamped to the dtype's largest number: the nearest centre then gets
    the whole weight (half each between two), never NaN.

    Parameters
    ----------
    z : torch.Tensor
        ``(..., T)`` phases, finite (in [0, 1] for a trajectory; the basis is defined
        everywhere). Integer tensors and array-likes become the default dtype; an empty
        ``z`` gives an empty basis.
    n_basis : int
        Number of basis functions K >= 1.
    width : float, optional
        ``h`` > 0; :func:`default_width` when None.

    Returns
    -------
    torch.Tensor
        ``(..., T, K)`` basis values; each row sums to 1.
    """
    if not isinstance(n_basis, int) or isinstance(n_basis, bool) or n_basis < 1:
        raise ValueError(f"n_basis must be an int >= 1, got {n_basis!r}")
    z = as_float(z, "z")
    if not torch.compiler.is_compiling():
        check_finite(z, "z")
    h = default_width(n_basis) if width is None else real_number(width, "width")
    if not h > 0 or not math.isfinite(h):
        raise ValueError(f"width must be a finite float > 0, got {width!r}")
    centres = torch.linspace(0.0, 1.0, n_basis, dtype=z.dtype, device=z.device)
    squared = (z[..., None] - centres) ** 2  # (..., T, K)
    psi = torch.softmax(-squared / (2.0 * h), dim=-1)
    if not torch.compiler.is_compiling() and bool(torch.isfinite(psi).all()):
        return flush_tiny(psi)  # eager, every row finite: no fallback to compute
    # rows where 2h underflowed the dtype: relative to the nearest centre, whose logit is 0
    scale = min(1.0 / (2.0 * h), torch.finfo(z.dtype).max)
    narrow = torch.softmax(-(squared - squared.amin(-1, keepdim=True)) * scale, dim=-1)
    return flush_tiny(torch.where(torch.isfinite(psi).all(-1, keepdim=True), psi, narrow))


#: Highest phase derivative of the basis that :func:`gaussian_basis_derivative` has.
MAX_DERIVATIVE_ORDER = 4


def gaussian_basis_derivative(z: torch.Tensor, n_basis: int, *, order: int,
                              width: float | None = None) -> torch.Tensor:
    """Derivative ``d^n psi_k / dz^n`` of the normalised Gaussian basis in phase, analytic.

    The basis is a softmax of log-activations that are quadratic in ``z``,
    ``psi_k(z) ∝ exp(z c_k / h - c_k^2 / (2 h))``: an exponential family in the centres
    ``c_k`` with natural parameter ``z / h``. Its derivatives are therefore ``psi_k`` times
    polynomials in ``u_k = (c_k - E[c]) / h`` and the cumulants ``kappa_m`` of ``c / h``
    under ``psi`` (``du_k / dz = -kappa_2``, ``d kappa_m / dz = kappa_{m+1}``):

    - order 1: ``psi_k u_k``
    - order 2: ``psi_k (u_k^2 - kappa_2)``
    - order 3: ``psi_k (u_k^3 - 3 kappa_2 u_k - kappa_3)``
    - order 4: ``psi_k (u_k^4 - 6 kappa_2 u_k^2 - 4 kappa_3 u_k + 3 kappa_2^2 - kappa_4)``

    Each row of a derivative sums to 0 (the basis sums to 1 everywhere). Entries whose
    magnitude is at or below ``sqrt(finfo.tiny)`` are flushed to zero, as in
    :func:`gaussian_basis`. Where the basis is so narrow that ``h^-n`` would overflow the
    dtype (e.g. the one-hot rows of :func:`gaussian_basis`), ``1 / h`` is clamped so that
    the result stays finite: 0 at the centres, large between two of them; such a basis has
    no useful derivative.

    Parameters
    ----------
    z : torch.Tensor
        ``(..., T)`` phases, finite.
    n_basis : int
        Number of basis functions K >= 1.
    order : int
        n in 0..4; 0 is :func:`gaussian_basis` itself.
    width : float, optional
        ``h`` > 0; :func:`default_width` when None.

    Returns
    -------
    torch.Tensor
        ``(..., T, K)`` derivatives in phase units (per unit phase^n). A trajectory's
        n-th derivative in time, for a phase ``z = t / duration``, is
        ``weights_to_trajectory(w, gaussian_basis_derivative(z, K, order=n)) / duration^n``.
    """
    if not isinstance(order, int) or isinstance(order, bool) or not \
            0 <= order <= MAX_DERIVATIVE_ORDER:
        raise ValueError(f"order must be an int in 0..{MAX_DERIVATIVE_ORDER}, got {order!r}")
    psi = gaussian_basis(z, n_basis, width=width)  # checks z, n_basis and width
    if order == 0:
        return psi
    h = default_width(n_basis) if width is None else float(width)
    # 1 / h clamped so that the polynomial (|u| <= 1 / h, coefficients summing to < 32)
    # cannot overflow the dtype, whatever the width
    inv_h = min(1.0 / h, (torch.finfo(psi.dtype).max / 32.0) ** (1.0 / order))
    c = torch.linspace(0.0, 1.0, n_basis, dtype=psi.dtype, device=psi.device)
    u = (c - (psi * c).sum(-1, keepdim=True)) * inv_h  # (..., T, K): centred c / h

    def moment(m: int) -> torch.Tensor:  # m-th central moment of c / h, (..., T, 1)
        return (psi * u**m).sum(-1, keepdim=True)

    if order == 1:
        poly = u
    elif order == 2:
        poly = u**2 - moment(2)
    elif order == 3:
        poly = u**3 - 3.0 * moment(2) * u - moment(3)
    else:
        k2, k3 = moment(2), moment(3)
        k4 = moment(4) - 3.0 * k2**2
        poly = u**4 - 6.0 * k2 * u**2 - 4.0 * k3 * u + 3.0 * k2**2 - k4
    # psi = 0 (a flushed tail) times a huge polynomial is 0, never NaN
    out = torch.where(psi > 0, psi * poly, torch.zeros((), dtype=psi.dtype, device=psi.device))
    bound = math.sqrt(torch.finfo(psi.dtype).tiny)
    return torch.where(out.abs() <= bound, torch.zeros_like(out), out)


def block_basis(psi: torch.Tensor, n_dofs: int) -> torch.Tensor:
    """Block basis ``kron(I_D, psi)`` for D DoFs, rows ordered ``(t, d)``.

    Parameters
    ----------
    psi : torch.Tensor
        ``(..., T, K)`` basis from :func:`gaussian_basis`.
    n_dofs : int
        D >= 1.

    Returns
    -------
    torch.Tensor
        ``(..., T, D, D*K)``: ``Phi[..., t, d, e*K + k] = psi[t, k] * (d == e)``, so that
        ``Phi @ w`` is the ``(T, D)`` trajectory of the DoF-major weights ``w``.
    """
    psi = as_float(psi, "psi")
    check_ndim(psi, "psi", 2, "(..., T, K)")
    check_int(n_dofs, "n_dofs", minimum=1)
    eye = torch.eye(n_dofs, dtype=psi.dtype, device=psi.device)
    # (..., T, 1, 1, K) * (D, D, 1) -> (..., T, D, D, K)
    phi = psi[..., :, None, None, :] * eye[:, :, None]
    return phi.reshape(*psi.shape[:-1], n_dofs, n_dofs * psi.shape[-1])


def weights_to_trajectory(w: torch.Tensor, psi: torch.Tensor) -> torch.Tensor:
    """Trajectories of DoF-major weight vectors.

    Shapes and dtypes are checked (a mismatch is a ValueError/TypeError naming ``w`` or
    ``psi``); values are not, since reading a value would cost a device synchronisation:
    NaN/Inf weights give NaN/Inf trajectories.

    Parameters
    ----------
    w : torch.Tensor
        ``(..., D*K)`` weights, floating, of ``psi``'s dtype.
    psi : torch.Tensor
        ``(T, K)`` basis.

    Returns
    -------
    torch.Tensor
        ``(..., T, D)`` with ``y[..., t, d] = sum_k psi[t, k] w[..., d*K + k]``, a view of a
        contiguous joint-major ``(D, ..., T)`` tensor (``.movedim(-1, 0)`` gives it back
        for free): :meth:`~torch_rwpo.kinematics.Kinematics.position` takes it without a
        copy, and the objectives reduce over D and T in that layout.
    """
    if not isinstance(psi, torch.Tensor) or psi.ndim != 2 or psi.shape[-1] < 1:
        shape = tuple(psi.shape) if isinstance(psi, torch.Tensor) else type(psi).__name__
        raise ValueError(f"psi must have shape (T, K) with K >= 1, got {shape}")
    n_basis = psi.shape[-1]
    if not isinstance(w, torch.Tensor):
        raise TypeError(f"w must be a tensor (..., D*K), got {type(w).__name__}")
    if w.ndim < 1 or w.shape[-1] < n_basis or w.shape[-1] % n_basis:
        raise ValueError(f"w must have shape (..., D*K) with a last dim divisible by the "
                         f"K = {n_basis} basis functions of psi, got {tuple(w.shape)}")
    if not w.is_floating_point() or w.dtype != psi.dtype:
        raise TypeError(f"w ({w.dtype}) and psi ({psi.dtype}) must have the same floating "
                        f"dtype")
    return unchecked_weights_to_trajectory(w, psi)


def unchecked_weights_to_trajectory(w: torch.Tensor, psi: torch.Tensor) -> torch.Tensor:
    """:func:`weights_to_trajectory` without its checks, for hot loops whose shapes were
    checked once (RWPO checks them when it is built)."""
    n_basis = psi.shape[-1]
    n_dofs = w.shape[-1] // n_basis
    lead = w.shape[:-1]
    # the (M, D, K) weights DoF-first (a copy T/K times smaller than the result), then one
    # (D*M, K) @ (K, T) product: its (D, *lead, T) result is joint-major over every
    # trajectory at once, the layout that forward kinematics takes without a copy and in
    # which reductions over D add contiguous rows; returned as its (*lead, T, D) view
    w_dof_major = w.reshape(-1, n_dofs, n_basis).transpose(0, 1).reshape(-1, n_basis)
    joint_major = (w_dof_major @ psi.T).reshape(n_dofs, *lead, psi.shape[0])
    return joint_major.movedim(0, -1)
