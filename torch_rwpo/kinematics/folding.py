"""Constant folding for the fused kinematics kernels (:mod:`~torch_rwpo.kinematics.fused`).

A kernel value is either a Python float (known when the kernel is traced: a constant of
the chain) or a tensor. The helpers drop terms with a zero coefficient, fold constants,
and use subtraction for coefficients of -1, so the traced graph holds only the operations
the chain actually needs.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["Mat3", "Value", "lin", "prod", "matvec", "rotate", "materialize"]

Value = float | torch.Tensor
Mat3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
_Vec = list[Value]  # a 3-vector of kernel values


def lin(terms: Sequence[tuple[float, Value]]) -> Value:
    """``sum(coef * x for coef, x in terms)`` with constant folding."""
    const = 0.0
    parts = []
    for coef, x in terms:
        if coef == 0.0:
            continue
        if isinstance(x, float):
            const += coef * x
        else:
            parts.append((coef, x))
    if not parts:
        return const
    # start from a term with coefficient 1 where there is one: no negation needed
    coef, acc = parts.pop(next((i for i, (c, _) in enumerate(parts) if c == 1.0), 0))
    if coef != 1.0:
        acc = -acc if coef == -1.0 else coef * acc
    for coef, x in parts:
        if coef == 1.0:
            acc = acc + x
        elif coef == -1.0:
            acc = acc - x
        else:
            acc = torch.add(acc, x, alpha=coef)
    return acc + const if const != 0.0 else acc


def prod(a: Value, b: Value) -> Value:
    """``a * b`` with constant folding."""
    if isinstance(a, float):
        return lin([(a, b)])
    if isinstance(b, float):
        return lin([(b, a)])
    return a * b


def matvec(m: Mat3, v: Sequence[Value]) -> _Vec:
    """``m @ v`` for a constant 3x3 matrix ``m``."""
    return [lin([(m[i][j], v[j]) for j in range(3)]) for i in range(3)]


def materialize(v: Value, like: torch.Tensor) -> torch.Tensor:
    """``v`` as a tensor of the shape of ``like`` (a constant becomes a filled tensor)."""
    return torch.full_like(like, v) if isinstance(v, float) else v


def rotate(alpha: Mat3, beta: Mat3, gamma: Mat3, c: torch.Tensor, s: torch.Tensor,
            v: Sequence[Value]) -> _Vec:
    """``(alpha + beta c + gamma s) @ v`` with the products ``c v_j``, ``s v_j`` shared."""
    cv: dict[int, Value] = {}
    sv: dict[int, Value] = {}
    out = []
    for i in range(3):
        terms: list[tuple[float, Value]] = []
        for j in range(3):
            terms.append((alpha[i][j], v[j]))
            for coef, trig, cache in ((beta[i][j], c, cv), (gamma[i][j], s, sv)):
                if coef == 0.0:
                    continue
                if isinstance(v[j], float):
                    terms.append((coef * v[j], trig))
                else:
                    if j not in cache:
                        cache[j] = trig * v[j]
                    terms.append((coef, cache[j]))
        out.append(lin(terms))
    return out
