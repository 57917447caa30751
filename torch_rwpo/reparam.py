"""Reparameterised weight samples: ``w = mean + scale @ eps``, differentiable in both.

The pathwise (``rsample``) form of sampling a Gaussian weight distribution: the noise
``eps ~ N(0, I)`` is drawn once, and the samples are a differentiable function of the
distribution's parameters, so a loss of the sampled trajectories back-propagates into a
mean and a scale that a network produces. :meth:`ProMP.sample_weights
<torch_rwpo.promp.ProMP.sample_weights>` is this with the square root of its covariance.

Two parameterisations, as in ``torch.distributions``:

- ``std`` ``(*batch, N)``: a diagonal covariance ``diag(std^2)``;
- ``scale`` ``(*batch, N, N)``: any factor with ``cov = scale @ scale.mT``, e.g. a lower
  triangular Cholesky factor (``MultivariateNormal``'s ``scale_tril``).

:func:`weights_from_noise` reads no value (shapes only), so it runs under
``torch.func.vmap``/``grad`` and ``torch.compile``; :func:`rsample_weights` draws the noise
from a ``generator`` first.
"""

from __future__ import annotations

import torch

from torch_rwpo._checks import broadcast_shapes, check_generator, check_int

__all__ = ["rsample_weights", "weights_from_noise"]


def _check_parameters(mean, scale, std) -> tuple[torch.Tensor, torch.Tensor, bool]:
    """The mean, the scale and whether it is a diagonal std, shapes checked."""
    if not isinstance(mean, torch.Tensor) or mean.ndim < 1 or not mean.is_floating_point():
        what = tuple(mean.shape) if isinstance(mean, torch.Tensor) else type(mean).__name__
        raise ValueError(f"mean must be a floating tensor of shape (*batch, N), got {what}")
    if (scale is None) == (std is None):
        raise ValueError("give exactly one of scale (*batch, N, N) and std (*batch, N)")
    n = mean.shape[-1]
    diagonal = std is not None
    value = std if diagonal else scale
    name, layout = ("std", "(*batch, N)") if diagonal else ("scale", "(*batch, N, N)")
    event = (n,) if diagonal else (n, n)
    if (not isinstance(value, torch.Tensor) or value.ndim < len(event)
            or tuple(value.shape[value.ndim - len(event):]) != event):
        what = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
        raise ValueError(f"{name} must have shape {layout} = (..., "
                         f"{', '.join(map(str, event))}) for a mean of N = {n} weights, got "
                         f"{what}")
    if value.dtype != mean.dtype or value.device != mean.device:
        raise TypeError(f"{name} ({value.dtype}, {value.device}) must have the dtype and "
                        f"device of mean ({mean.dtype}, {mean.device})")
    try:
        broadcast_shapes(mean.shape[:-1], value.shape[:value.ndim - len(event)])
    except RuntimeError as err:
        raise ValueError(f"the batch shapes of mean {tuple(mean.shape)} and {name} "
                         f"{tuple(value.shape)} do not broadcast") from err
    return mean, value, diagonal


def weights_from_noise(mean: torch.Tensor, eps: torch.Tensor, *,
                       scale: torch.Tensor | None = None,
                       std: torch.Tensor | None = None) -> torch.Tensor:
    """Weights ``mean + scale @ eps`` (or ``mean + std * eps``) of standard normal noise.

    Parameters
    ----------
    mean : torch.Tensor
        ``(*batch, N)`` mean weights.
    eps : torch.Tensor
        ``(S, *batch, N)`` standard normal noise (any leading dims that broadcast).
    scale : torch.Tensor, optional
        ``(*batch, N, N)`` factor of the covariance, ``cov = scale @ scale.mT``.
    std : torch.Tensor, optional
        ``(*batch, N)`` standard deviations of a diagonal covariance. Exactly one of
        ``scale`` and ``std``.

    Returns
    -------
    torch.Tensor
        ``(S, *batch, N)``, differentiable with respect to ``mean``, ``scale``/``std`` and
        ``eps``.

    Raises
    ------
    ValueError, TypeError
        If the shapes do not fit (the message names the argument and both shapes), or the
        dtypes and devices differ.

    Examples
    --------
    >>> import torch
    >>> mean = torch.zeros(3, requires_grad=True)
    >>> std = torch.full((3,), 0.1, requires_grad=True)
    >>> w = weights_from_noise(mean, torch.ones(5, 3), std=std)
    >>> w.shape, bool(w.requires_grad)
    (torch.Size([5, 3]), True)
    """
    mean, value, diagonal = _check_parameters(mean, scale, std)
    if not isinstance(eps, torch.Tensor) or eps.ndim < 1 or eps.shape[-1] != mean.shape[-1]:
        what = tuple(eps.shape) if isinstance(eps, torch.Tensor) else type(eps).__name__
        raise ValueError(f"eps must have shape (S, *batch, N) with N = {mean.shape[-1]}, got "
                         f"{what}")
    if diagonal:
        return torch.addcmul(mean, value, eps)
    # (S, *batch, N) x (*batch, N, N) -> (S, *batch, N): eps @ scale^T
    return mean + torch.einsum("...j,...ij->...i", eps, value)


def rsample_weights(mean: torch.Tensor, n_samples: int, *, scale: torch.Tensor | None = None,
                    std: torch.Tensor | None = None,
                    generator: torch.Generator | None = None) -> torch.Tensor:
    """``(S, *batch, N)`` reparameterised samples of ``N(mean, scale scale^T)``.

    :func:`weights_from_noise` of ``S = n_samples`` standard normal vectors per batch
    entry, drawn from ``generator`` in ``mean``'s dtype and on its device.

    Parameters
    ----------
    mean : torch.Tensor
        ``(*batch, N)``.
    n_samples : int
        S >= 1.
    scale, std : torch.Tensor, optional
        ``(*batch, N, N)`` covariance factor or ``(*batch, N)`` standard deviations; exactly
        one.
    generator : torch.Generator, optional

    Returns
    -------
    torch.Tensor
        ``(S, *batch, N)``, differentiable with respect to ``mean`` and ``scale``/``std``.
    """
    check_int(n_samples, "n_samples", minimum=1)
    check_generator(generator)
    mean, value, diagonal = _check_parameters(mean, scale, std)
    batch = broadcast_shapes(mean.shape[:-1],
                                   value.shape[:value.ndim - (1 if diagonal else 2)])
    eps = torch.randn(n_samples, *batch, mean.shape[-1], dtype=mean.dtype,
                      device=mean.device, generator=generator)
    return weights_from_noise(mean, eps, scale=scale, std=std)
