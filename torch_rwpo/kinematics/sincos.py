"""Sine and cosine of the same angles in one evaluation, for compiled kernels.

``torch.sin`` and ``torch.cos`` compile to two independent vectorised library calls, each
with its own range reduction; in a compiled forward-kinematics kernel they are most of the
work. :func:`sincos` reduces the angle once and evaluates both short polynomials on the
reduced argument, in elementwise operations that ``torch.compile`` fuses into the kernel's
loop. Eagerly it is many passes over memory: the eager kernels use ``torch.sin`` and
``torch.cos``.

Accuracy: the argument is reduced by ``k pi/2`` in three parts (Cody and Waite; the
first two parts have few significant bits, so their products with ``k`` are exact while
``|k| <= 2^13``), and the minimax polynomials on ``[-pi/4, pi/4]`` are Cephes'
``sinf``/``cosf`` (S. L. Moshier), whose error is below an ulp there. For ``|x|`` up to
:data:`ACCURATE_BOUND` the results are within ``2^-23`` (one float32 ulp of 1) of the
exact values, and within 2 ulp of them relative to their own size for ``|x| <= pi``
(``tests/test_kinematics_sincos.py``); near the zeros of larger arguments the relative
error grows (the reduced argument keeps its absolute accuracy, not its relative one).
Beyond the bound the reduction loses accuracy in proportion to ``|x|``, and the results
stay within [-1, 1]. NaN and infinities give NaN.
"""

from __future__ import annotations

import math

import torch

__all__ = ["sincos", "ACCURATE_BOUND"]

#: The largest ``|x|`` (rad) for which :func:`sincos` is accurate to float32 rounding
#: (``(2^13 - 1/2) pi/2``, where ``k`` reaches ``2^13``).
ACCURATE_BOUND = 12867.0

_TWO_OVER_PI = 2.0 / math.pi
# pi/2 = _PIO2_1 + _PIO2_2 + _PIO2_3 (to double precision): Cephes' DP1..DP3 for pi/4, doubled
_PIO2_1 = 1.5703125
_PIO2_2 = 4.837512969970703125e-4
_PIO2_3 = 7.54978995489188216e-8
_R_MAX = math.pi / 4 + 0.1  # the largest reduced argument kept (rounding of k: pi/4 + eps)
_SIN = (-1.9515295891e-4, 8.3321608736e-3, -1.6666654611e-1)
_COS = (2.443315711809948e-5, -1.388731625493765e-3, 4.166664568298827e-2)


def sincos(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(sin(x), cos(x))`` of a floating tensor, elementwise, with one range reduction.

    Parameters
    ----------
    x : torch.Tensor
        ``(...)`` angles (rad), float32 or float64 (the polynomials are float32's: in
        float64 the results are only float32-accurate, so float64 kernels do not use it).

    Returns
    -------
    sin, cos : torch.Tensor
        ``(...)`` each.
    """
    k = torch.round(x * _TWO_OVER_PI)  # x = r + k pi/2, |r| <= pi/4
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    r = r.clamp(-_R_MAX, _R_MAX)  # a no-op up to ACCURATE_BOUND; bounds the results beyond
    z = r * r
    s = ((_SIN[0] * z + _SIN[1]) * z + _SIN[2]) * (z * r) + r
    c = ((_COS[0] * z + _COS[1]) * z + _COS[2]) * (z * z) - 0.5 * z + 1.0
    # the quadrant n = k mod 4: (sin x, cos x) = (s, c), (c, -s), (-s, -c), (-c, s)
    n = k - 4.0 * torch.floor(k * 0.25)
    odd = (n == 1.0) | (n == 3.0)
    sin = torch.where(odd, c, s)
    cos = torch.where(odd, s, c)
    sin = torch.where(n >= 2.0, -sin, sin)
    cos = torch.where((n == 1.0) | (n == 2.0), -cos, cos)
    return sin, cos
