"""Straight-line tensor arithmetic with the constants of a chain folded at trace time.

The fused kernels (:mod:`~torch_rwpo.kinematics.fused`) are written as Python arithmetic
on *values*: a value is a Python float (a constant of the chain, known when the kernel is
traced), a tensor, or a :class:`Lin`, a linear combination of tensors and of products of
two tensors that is not computed yet. Combining values costs nothing; a :class:`Lin` is
computed (:func:`materialize`) only where a kernel needs its tensor, with one elementwise
pass per term: the first term allocates the result, every later one is added in place
(``add_``, ``addcmul_``, which fuses a product with its sum), and constants are folded
into one addition. Terms with a zero coefficient are dropped, repeated terms merged.

So a kernel traced with ``torch.fx`` holds only the passes over memory the chain needs and
allocates one tensor per computed value; ``torch.compile`` fuses the same graph into one
loop. Every operation is differentiable (the in-place ones act on tensors that nothing
else holds). ``torch.func.vmap`` has no batching rule for ``addcmul_``: under
:func:`out_of_place` the same values are computed without in-place operations. Under
:func:`buffered` (calls that need no gradient: ``out=`` arguments are not differentiable) a
kernel writes its results straight into the rows of one output tensor (``materialize(x,
out=row)``) instead of stacking them afterwards, and its trigonometry into buffers of its
own, whatever the strides of its input.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator, Sequence

import torch

__all__ = ["Lin", "Mat3", "Value", "buffered", "lin", "materialize", "matvec", "mode",
           "out_of_place", "prod", "rotate"]

#: How :func:`materialize` computes: "in_place" (the default), "out_of_place" or "buffered".
_MODE = contextvars.ContextVar("mode", default="in_place")


@contextlib.contextmanager
def _mode(name: str) -> Iterator[None]:
    token = _MODE.set(name)
    try:
        yield
    finally:
        _MODE.reset(token)


def out_of_place() -> contextlib.AbstractContextManager[None]:
    """Within it, :func:`materialize` allocates a tensor per operation (for kernels traced
    for ``torch.func`` transforms)."""
    return _mode("out_of_place")


def buffered() -> contextlib.AbstractContextManager[None]:
    """Within it, :func:`mode` is ``"buffered"``: kernels traced in it write into ``out=``
    buffers (not differentiable), as :func:`materialize` does with ``out``."""
    return _mode("buffered")


def mode() -> str:
    """``"in_place"`` (the default), ``"out_of_place"`` (:func:`out_of_place`) or
    ``"buffered"`` (:func:`buffered`)."""
    return _MODE.get()

Mat3 = tuple[tuple[float, float, float], tuple[float, float, float],
             tuple[float, float, float]]
_Term = tuple[float, torch.Tensor, torch.Tensor | None]  # coef * a (* b)


class Lin:
    """``const + sum(coef * a * b)`` over its terms (``b`` None: ``coef * a``), lazily.

    :func:`materialize` computes it once and keeps the tensor, so a value used several
    times is computed once.
    """

    __slots__ = ("const", "terms", "tensor", "unit")

    def __init__(self, const: float, terms: tuple[_Term, ...]):
        self.const = const
        self.terms = terms
        self.tensor: torch.Tensor | None = None
        self.unit: torch.Tensor | None = None  # a * b of a single term coef * a * b


Value = float | torch.Tensor | Lin


def _expand(coef: float, x: Value, inline: bool = False) -> tuple[float, list[_Term]]:
    """``coef * x`` as a constant and terms. A :class:`Lin` of one term is inlined (its term
    costs one pass wherever it is used, as its tensor would); a longer one is computed
    once and used as a tensor, unless ``inline`` (a value used once)."""
    if isinstance(x, float):
        return coef * x, []
    if isinstance(x, Lin):
        if x.tensor is None and (inline or len(x.terms) <= 1):
            return coef * x.const, [(coef * c, a, b) for c, a, b in x.terms]
        x = materialize(x)
    return 0.0, [(coef, x, None)]


def _factor(x: Value) -> tuple[float, torch.Tensor, float]:
    """``x = coef * t + const`` with one tensor ``t``: a :class:`Lin` of one term keeps its
    coefficient outside ``t`` (for a product term, ``t = a * b`` is computed once), a
    longer one is computed."""
    if isinstance(x, Lin) and x.tensor is None and len(x.terms) == 1:
        coef, a, b = x.terms[0]
        if b is not None:
            if x.unit is None:
                x.unit = a * b
            a = x.unit
        return coef, a, x.const
    return 1.0, materialize(x), 0.0


def _combine(const: float, terms: Sequence[_Term]) -> Value:
    """The value ``const + sum(terms)``: repeated terms merged, zero terms dropped."""
    merged: dict[tuple[int, int], list] = {}
    for coef, a, b in terms:
        if coef == 0.0:
            continue
        key = (id(a), 0) if b is None else tuple(sorted((id(a), id(b))))
        if key in merged:
            merged[key][0] += coef
        else:
            merged[key] = [coef, a, b]
    kept = tuple((c, a, b) for c, a, b in merged.values() if c != 0.0)
    if not kept:
        return const
    if const == 0.0 and len(kept) == 1 and kept[0][0] == 1.0 and kept[0][2] is None:
        return kept[0][1]
    return Lin(const, kept)


def lin(terms: Sequence[tuple[float, Value]]) -> Value:
    """``sum(coef * x for coef, x in terms)``, not computed yet (``1 * x + 0`` is ``x``
    itself, computed where it is used: a kernel's result straight into its output)."""
    kept = [(coef, x) for coef, x in terms if coef != 0.0 and not (
        isinstance(x, float) and x == 0.0)]
    if len(kept) == 1 and kept[0][0] == 1.0:
        return kept[0][1]
    const, out = 0.0, []
    for coef, x in terms:
        if coef == 0.0:
            continue
        c, t = _expand(coef, x)
        const += c
        out += t
    return _combine(const, out)


def prod(a: Value, b: Value) -> Value:
    """``a * b``, not computed yet: ``(ca x + ka)(cb y + kb)`` expands to a product term,
    two scaled terms and a constant."""
    if isinstance(a, float):
        return lin([(a, b)])
    if isinstance(b, float):
        return lin([(b, a)])
    ca, x, ka = _factor(a)
    cb, y, kb = _factor(b)
    return _combine(ka * kb, [(ca * cb, x, y), (ca * kb, x, None), (ka * cb, y, None)])


def matvec(m: Mat3, v: Sequence[Value]) -> list[Value]:
    """``m @ v`` for a constant 3x3 matrix ``m``."""
    return [lin([(m[i][j], v[j]) for j in range(3)]) for i in range(3)]


def rotate(alpha: Mat3, beta: Mat3, gamma: Mat3, cos_sin: Callable[[], tuple[Value, Value]],
           v: Sequence[Value]) -> list[Value]:
    """``(alpha + beta c + gamma s) @ v`` for constant ``alpha``, ``beta``, ``gamma``: each
    product of ``c`` or ``s`` with a coordinate of ``v`` becomes one fused term.

    ``cos_sin()`` gives ``(c, s)``; it is called only if a product is not zero (a
    constant ``v`` on the rotation axis needs neither), so that a kernel computes only the
    cosines and sines it uses.
    """
    trig: tuple[Value, Value] | None = None
    out = []
    for i in range(3):
        const, terms = 0.0, []
        for j in range(3):
            const_j, terms_j = _expand(alpha[i][j], v[j])
            const, terms = const + const_j, terms + terms_j
            for coef, which in ((beta[i][j], 0), (gamma[i][j], 1)):
                if coef == 0.0 or (isinstance(v[j], float) and v[j] == 0.0):
                    continue
                if trig is None:
                    trig = cos_sin()
                const_j, terms_j = _expand(coef, prod(trig[which], v[j]), inline=True)
                const, terms = const + const_j, terms + terms_j
        out.append(_combine(const, terms))
    return out


def _priority(term: _Term) -> int:
    """Which term starts the computation: ``+x`` (no pass of its own), then ``-x``, then a
    product, then a scaled one."""
    coef, _, b = term
    if b is None:
        return 0 if coef == 1.0 else 1 if coef == -1.0 else 4
    return 2 if coef == 1.0 else 3


def materialize(x: Value, like: torch.Tensor | None = None, *,
                out: torch.Tensor | None = None) -> torch.Tensor:
    """The tensor of value ``x``; a constant needs ``like``, a tensor of the output's shape,
    or ``out``.

    A :class:`Lin` is computed once: its first term (and its constant, where that term is
    ``+-x``) allocates the result, the others are added to it in place. With ``out`` (a
    tensor of the result's shape, not differentiable) the first pass writes into ``out``
    instead of allocating, and a value computed before is copied into it.
    """
    if isinstance(x, float):
        if out is not None:
            return out.fill_(x)
        if like is None:
            raise ValueError("a constant needs `like` to become a tensor")
        return torch.full_like(like, x)
    if not isinstance(x, Lin) or x.tensor is not None:  # a tensor (or its torch.fx proxy)
        tensor = x if not isinstance(x, Lin) else x.tensor
        return tensor if out is None else out.copy_(tensor)
    terms = sorted(x.terms, key=_priority)
    const = x.const
    in_place = _MODE.get() != "out_of_place"
    pending = [out] if out is not None else []  # `out`, until a pass has written into it

    def dest() -> dict:
        """Keyword arguments of a pass that allocates: the first writes into `out`."""
        return {"out": pending.pop()} if pending else {}

    coef, a, b = terms[0]
    owned = in_place  # whether acc is a tensor of our own, which may be updated in place
    if b is not None:
        acc = torch.mul(a, b, **dest())
        if coef != 1.0:
            acc = acc.mul_(coef) if owned else acc * coef
    elif coef == 1.0:
        if const != 0.0:
            acc, const = torch.add(a, const, **dest()), 0.0
        else:
            acc, owned = a, False
    elif coef == -1.0:
        acc, const = const - a, 0.0  # rsub has no out=: copied into `out` below
    else:
        acc = torch.mul(a, coef, **dest())
    for coef, a, b in terms[1:]:
        if b is None:
            if coef == 1.0:
                acc = acc.add_(a) if owned else torch.add(acc, a, **dest())
            elif coef == -1.0:
                acc = acc.sub_(a) if owned else torch.sub(acc, a, **dest())
            else:
                acc = (acc.add_(a, alpha=coef) if owned
                       else torch.add(acc, a, alpha=coef, **dest()))
        else:
            acc = (acc.addcmul_(a, b, value=coef) if owned
                   else torch.addcmul(acc, a, b, value=coef, **dest()))
        owned = in_place
    if const != 0.0:
        acc = acc.add_(const) if owned else acc + const
    if pending:  # no pass wrote into `out`
        acc = pending.pop().copy_(acc)
    x.tensor = acc
    return acc
