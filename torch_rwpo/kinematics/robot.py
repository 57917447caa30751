"""Batched, differentiable kinematics of a serial robot chain loaded from URDF.

:class:`Kinematics` validates a URDF (see :meth:`Kinematics.from_urdf`), builds its chain
with pytorch-kinematics (``pk``), and evaluates the chain with a *fused kernel* generated
from that chain: its static joint offset transforms and its joint axes, read once as
Python numbers. The kernel works on joint-major input ``(n_joints, M)`` (one row
per joint, so every operation is elementwise over M contiguous values), folds every
constant of the chain at build time (a zero offset or an axis-aligned joint costs
nothing) and has no data-dependent branches, so ``torch.compile`` turns it into one
vectorised loop.

Precision: pytorch-kinematics rounds joint offsets to float32 even in a float64 chain.
The fused kernel uses those stored values, so in float64 it reproduces pk's float64
forward kinematics to ~1e-15 m, and both differ from an exact float64 evaluation of the
URDF numbers by the float32 rounding of the offsets (up to ~1e-7 m).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import pytorch_kinematics as pk
import torch
from lxml import etree
from torch import nn

from torch_rwpo._checks import (
    as_tensor,
    check_finite,
    check_int,
    check_last_dims,
    check_positive,
)
from torch_rwpo.compiling import CompiledOrEager

__all__ = ["IIWA14_HOME", "IIWA14_URDF", "InverseResult", "Kinematics"]

#: The built-in KUKA LBR iiwa 14 R820 description, package data of ``torch_rwpo``
#: (``torch_rwpo/robots/iiwa14/``): found by every install, editable or not.
IIWA14_URDF = Path(__file__).resolve().parents[1] / "robots" / "iiwa14" / "iiwa14.urdf"

#: A bent, non-singular configuration of the iiwa 14 (rad): the default start of
#: :meth:`Kinematics.inverse` for :meth:`Kinematics.iiwa14`.
IIWA14_HOME = (0.0, math.radians(30), 0.0, math.radians(-60), 0.0, math.radians(30), 0.0)

_SUPPORTED_JOINTS = ("revolute", "continuous", "prismatic", "fixed")
_BACKENDS = ("fused", "pk")
_COMPILE_MODES = ("auto", "always", "never")

# --------------------------------------------------------------------------------------
# Constant folding. A kernel value is either a Python float (known when the kernel is
# traced: a constant of the chain) or a tensor. The helpers drop terms with a zero
# coefficient, fold constants, and use subtraction for coefficients of -1, so the traced
# graph holds only the operations the chain actually needs.
# --------------------------------------------------------------------------------------

Value = float | torch.Tensor
_Mat3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
_Vec = list[Value]  # a 3-vector of kernel values
_Rows = Sequence[torch.Tensor]  # the rows of a joint-major (n_joints, M) tensor


def _lin(terms: Sequence[tuple[float, Value]]) -> Value:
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


def _prod(a: Value, b: Value) -> Value:
    """``a * b`` with constant folding."""
    if isinstance(a, float):
        return _lin([(a, b)])
    if isinstance(b, float):
        return _lin([(b, a)])
    return a * b


def _matvec(m: _Mat3, v: Sequence[Value]) -> _Vec:
    """``m @ v`` for a constant 3x3 matrix ``m``."""
    return [_lin([(m[i][j], v[j]) for j in range(3)]) for i in range(3)]


def _transpose(m: _Mat3) -> _Mat3:
    return tuple(tuple(m[j][i] for j in range(3)) for i in range(3))


def _materialize(v: Value, like: torch.Tensor) -> torch.Tensor:
    """``v`` as a tensor of the shape of ``like`` (a constant becomes a filled tensor)."""
    return torch.full_like(like, v) if isinstance(v, float) else v


class _Joint(NamedTuple):
    """One movable joint: the static transform before it, and its motion.

    ``rot``/``pos`` are the composed static transforms (link and joint offsets of every
    frame since the previous movable joint, including this joint's own offset).
    ``alpha``, ``beta``, ``gamma`` split its rotation about the unit axis ``k`` as
    ``Rot(q) = alpha + beta cos q + gamma sin q`` with ``alpha = k k^T``,
    ``beta = I - k k^T`` and ``gamma = [k]_x`` (Rodrigues).
    """

    index: int
    prismatic: bool
    rot: _Mat3
    pos: tuple[float, float, float]
    axis: tuple[float, float, float]
    alpha: _Mat3
    beta: _Mat3
    gamma: _Mat3


def _rodrigues_terms(k: Sequence[float]) -> tuple[_Mat3, _Mat3, _Mat3]:
    alpha = tuple(tuple(k[i] * k[j] for j in range(3)) for i in range(3))
    beta = tuple(tuple((1.0 if i == j else 0.0) - k[i] * k[j] for j in range(3))
                 for i in range(3))
    kx, ky, kz = k
    gamma = ((0.0, -kz, ky), (kz, 0.0, -kx), (-ky, kx, 0.0))
    return alpha, beta, gamma


def _rotate(alpha: _Mat3, beta: _Mat3, gamma: _Mat3, c: torch.Tensor, s: torch.Tensor,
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
        out.append(_lin(terms))
    return out


def _rows(qT: torch.Tensor) -> tuple[_Rows, _Rows, _Rows]:
    """Rows of ``qT``, ``cos(qT)`` and ``sin(qT)`` (one unbind each, not one view per use)."""
    return qT.unbind(0), torch.cos(qT).unbind(0), torch.sin(qT).unbind(0)


class _FusedKernel:
    """Forward kinematics of a serial chain on joint-major input, constants folded.

    The kernels ``position``, ``pose`` and ``position_jacobian`` take ``qT`` of shape
    ``(n_joints, M)``. They are written with Python-side constant folding (the branches
    depend only on the chain's constants, never on data) and traced once with
    ``torch.fx`` into straight-line code, so an eager call pays for the tensor operations
    only, and ``torch.compile`` sees the same short graph.
    """

    def __init__(self, joints: Sequence[_Joint], tail_rot: _Mat3,
                 tail_pos: tuple[float, float, float]):
        self.joints = tuple(joints)
        self.n_joints = len(self.joints)
        self.tail_rot = tail_rot
        self.tail_pos = tail_pos
        self.position = torch.fx.symbolic_trace(lambda qT: self._position(qT))
        self.pose = torch.fx.symbolic_trace(lambda qT: self._pose(qT))
        self.position_jacobian = torch.fx.symbolic_trace(
            lambda qT: self._position_jacobian(qT))

    @classmethod
    def from_chain(cls, chain: pk.SerialChain) -> _FusedKernel:
        """Read the static transforms and axes that pytorch-kinematics stored."""
        names = chain.get_joint_parameter_names()
        acc = torch.eye(4, dtype=torch.float64)
        joints = []
        for frame_name in chain.get_frame_names(exclude_fixed=False):
            frame = chain.find_frame(frame_name)
            for offset in (frame.link.offset, frame.joint.offset):
                if offset is not None:
                    acc = acc @ offset.get_matrix()[0].to(device="cpu", dtype=torch.float64)
            if frame.joint.joint_type == "fixed":
                continue
            axis = tuple(frame.joint.axis.to(device="cpu", dtype=torch.float64).tolist())
            rot = tuple(tuple(row) for row in acc[:3, :3].tolist())
            joints.append(_Joint(names.index(frame.joint.name),
                                 frame.joint.joint_type == "prismatic", rot,
                                 tuple(acc[:3, 3].tolist()), axis, *_rodrigues_terms(axis)))
            acc = torch.eye(4, dtype=torch.float64)
        return cls(joints, tuple(tuple(row) for row in acc[:3, :3].tolist()),
                   tuple(acc[:3, 3].tolist()))

    def _backward(self, q: _Rows, c: _Rows, s: _Rows,
                  record: bool) -> tuple[_Vec, list[_Vec]]:
        """End-to-root pass: end position, and (``record``) per joint its local end position.

        Only 3-vectors are rotated: ``v <- pos_j + rot_j @ Motion_j(q_j) @ v``; the
        recorded ``v`` of joint j is the end position in joint j's moving frame.
        """
        v: _Vec = list(self.tail_pos)
        local = []
        for jt in reversed(self.joints):
            if record:
                local.append(v)
            if jt.prismatic:
                v = [_lin([(1.0, v[i]), (jt.axis[i], q[jt.index])]) for i in range(3)]
            else:
                v = _rotate(jt.alpha, jt.beta, jt.gamma, c[jt.index], s[jt.index], v)
            v = [_lin([(1.0, vi), (1.0, pi)]) for vi, pi in zip(_matvec(jt.rot, v), jt.pos,
                                                                   strict=True)]
        return v, local[::-1]

    def _forward(self, q: _Rows, c: _Rows, s: _Rows,
                 record: bool) -> tuple[_Vec, list[_Vec], list[list[_Vec]]]:
        """Root-to-end pass: end position and rotation, and (``record``) joint frames.

        A recorded frame is the world rotation (3 rows of 3 values) of joint j's frame
        before its motion.
        """
        rot: list[_Vec] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        pos: _Vec = [0.0, 0.0, 0.0]
        frames = []

        def apply_static(static_rot, static_pos):
            nonlocal rot, pos
            # pos <- pos + rot @ static_pos; rot <- rot @ static_rot (row-wise)
            pos = [_lin([(1.0, pos[i])] + [(static_pos[k], rot[i][k]) for k in range(3)])
                   for i in range(3)]
            rot = [_matvec(_transpose(static_rot), row) for row in rot]

        for jt in self.joints:
            apply_static(jt.rot, jt.pos)
            if record:
                frames.append(rot)
            if jt.prismatic:
                world_axis = [_lin([(jt.axis[k], rot[i][k]) for k in range(3)])
                              for i in range(3)]
                pos = [_lin([(1.0, pos[i]), (1.0, _prod(world_axis[i], q[jt.index]))])
                       for i in range(3)]
            else:
                # rot <- rot @ Rot(q): row i of the product is Rot(q)^T @ row i, and
                # Rot(q)^T = alpha + beta cos q - gamma sin q.
                neg_gamma = tuple(tuple(-g for g in row) for row in jt.gamma)
                rot = [_rotate(jt.alpha, jt.beta, neg_gamma, c[jt.index], s[jt.index], row)
                       for row in rot]
        apply_static(self.tail_rot, self.tail_pos)
        return pos, rot, frames

    def _position(self, qT: torch.Tensor) -> torch.Tensor:
        """End-link position ``(3, M)`` of ``qT`` ``(n_joints, M)``."""
        q, c, s = _rows(qT)
        v, _ = self._backward(q, c, s, record=False)
        return torch.stack([_materialize(vi, q[0]) for vi in v])

    def _pose(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """End-link position ``(3, M)`` and unit quaternion ``(4, M)`` (w, x, y, z), w >= 0."""
        q, c, s = _rows(qT)
        pos, rot, _ = self._forward(q, c, s, record=False)
        like = q[0]
        m = [[_materialize(x, like) for x in row] for row in rot]
        return torch.stack([_materialize(p, like) for p in pos]), _matrix_to_quaternion(m)

    def _position_jacobian(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """End-link position ``(3, M)`` and position Jacobian ``(3, n_joints, M)``.

        The exact derivative of :meth:`position`: column j is ``R_j dMotion_j/dq_j v_j``
        with ``R_j`` the world rotation of joint j's frame and ``v_j`` the end position
        in its moving frame; ``dRot/dq = beta (-sin q) + gamma cos q``. (For orthonormal
        offsets and unit axes this is the geometric ``z_j x (p - o_j)``.)
        """
        q, c, s = _rows(qT)
        _, _, frames = self._forward(q, c, s, record=True)
        pos, local = self._backward(q, c, s, record=True)
        zeros = ((0.0,) * 3,) * 3
        like = q[0]
        cols: list[_Vec] = [[]] * self.n_joints
        for jt, rot, v in zip(self.joints, frames, local, strict=True):
            if jt.prismatic:
                w: _Vec = list(jt.axis)
            else:
                neg_beta = tuple(tuple(-b for b in row) for row in jt.beta)
                w = _rotate(zeros, jt.gamma, neg_beta, c[jt.index], s[jt.index], v)
            cols[jt.index] = [_lin([(1.0, _prod(rot[i][k], w[k])) for k in range(3)])
                              for i in range(3)]
        jac = torch.stack([torch.stack([_materialize(col[i], like) for col in cols])
                           for i in range(3)])
        return torch.stack([_materialize(p, like) for p in pos]), jac


def _matrix_to_quaternion(m: Sequence[Sequence[torch.Tensor]]) -> torch.Tensor:
    """Unit quaternions ``(4, M)`` (w, x, y, z), w >= 0, of rotation matrices ``m[i][j]``.

    Branch-free: the four candidate formulas are evaluated and, per element, the one with
    the largest (best conditioned) divisor is selected with ``torch.where``.
    """
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    t = [1.0 + m00 + m11 + m22, 1.0 + m00 - m11 - m22,
         1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22]
    numerators = [
        [t[0], m21 - m12, m02 - m20, m10 - m01],
        [m21 - m12, t[1], m10 + m01, m02 + m20],
        [m02 - m20, m10 + m01, t[2], m12 + m21],
        [m10 - m01, m20 + m02, m21 + m12, t[3]],
    ]
    best_t, best = t[0], numerators[0]
    for ti, num in zip(t[1:], numerators[1:], strict=True):
        pick = ti > best_t
        best_t = torch.where(pick, ti, best_t)
        best = [torch.where(pick, a, b) for a, b in zip(num, best, strict=True)]
    # the selected t is >= 1 for a rotation matrix (the four sum to 4), so no clamping
    scale = 0.5 * torch.rsqrt(best_t)
    scale = torch.where(best[0] < 0, -scale, scale)
    return torch.stack([b * scale for b in best])


class _PkKernel:
    """The same interface as :class:`_FusedKernel`, evaluated by pytorch-kinematics."""

    def __init__(self, chain: pk.SerialChain):
        self.chain = chain

    def _matrix(self, qT: torch.Tensor) -> torch.Tensor:
        return self.chain.forward_kinematics(qT.T).get_matrix()  # (M, 4, 4)

    def position(self, qT: torch.Tensor) -> torch.Tensor:
        return self._matrix(qT)[:, :3, 3].T

    def pose(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mat = self._matrix(qT)
        quat = pk.matrix_to_quaternion(mat[:, :3, :3])
        quat = torch.where(quat[:, :1] < 0, -quat, quat)
        return mat[:, :3, 3].T, quat.T

    def position_jacobian(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        jac, mat = self.chain.jacobian(qT.T, ret_eef_pose=True)  # (M, 6, n), (M, 4, 4)
        return mat[:, :3, 3].T, jac[:, :3].permute(1, 2, 0)


def _dls_step(jac: torch.Tensor, err: torch.Tensor, lam: torch.Tensor,
              eye: torch.Tensor) -> torch.Tensor:
    """Damped least-squares step ``J^T (J J^T + lam^2 I)^-1 e``, joint-major.

    ``jac`` ``(3, n, M)``, ``err`` ``(3, M)``, ``lam`` ``(M,)`` -> ``(n, M)``.
    """
    jb = jac.permute(2, 0, 1)  # (M, 3, n)
    a = jb @ jb.mT + (lam * lam)[:, None, None] * eye
    return (jb.mT @ torch.linalg.solve(a, err.T[:, :, None]))[..., 0].T


class InverseResult(NamedTuple):
    """Result of :meth:`Kinematics.inverse`.

    Attributes
    ----------
    q : torch.Tensor
        ``(*batch, n_joints)`` joint configurations, within the joint limits.
    error : torch.Tensor
        ``(*batch,)`` remaining distance ``|position(q) - target|`` (m).
    """

    q: torch.Tensor
    error: torch.Tensor


# --------------------------------------------------------------------------------------
# URDF loading and validation
#
# The file is parsed once with lxml (the parser pytorch-kinematics uses, with entity
# resolution and network access off), checked element by element against what pk reads
# (every number it parses, every element it requires), then as a graph (references, one
# parent per link, no cycles, one root). pk builds the chain from the checked tree,
# normalised to the URDF specification where pk departs from it. Every problem becomes a
# one-line ValueError that names the file and, where there is one, the line.
# --------------------------------------------------------------------------------------

#: Joint types of the URDF specification; Kinematics supports ``_SUPPORTED_JOINTS``.
_URDF_JOINTS = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_MOVABLE_JOINTS = ("revolute", "continuous", "prismatic")
_MAX_PROBLEMS = 6  # problems listed in one message
_MAX_NAMES = 12  # names listed in one problem
_LINE_SUFFIX = re.compile(r",? line \d+, column \d+\s*$")


class _Attr(NamedTuple):
    """An attribute rule: ``count`` numbers, or a non-empty string if ``count == 0``."""

    count: int
    required: bool = False
    sign: str = ""  # "", "nonneg" or "positive"


class _Elem(NamedTuple):
    """An element rule: its attributes and child elements (tag -> rule, required, repeated).

    ``one_of``: the element holds exactly one child element, one of ``children``
    (``<geometry>``).
    """

    attrs: dict[str, _Attr]
    children: dict[str, tuple[_Elem, bool, bool]]
    one_of: bool = False


def _geometry(sign: str) -> _Elem:
    shapes = {
        "box": _Elem({"size": _Attr(3, True, sign)}, {}),
        "cylinder": _Elem({"radius": _Attr(1, True, sign), "length": _Attr(1, True, sign)}, {}),
        "capsule": _Elem({"radius": _Attr(1, True, sign), "length": _Attr(1, True, sign)}, {}),
        "sphere": _Elem({"radius": _Attr(1, True, sign)}, {}),
        "mesh": _Elem({"filename": _Attr(0, True), "scale": _Attr(3)}, {}),
    }
    return _Elem({}, {tag: (rule, False, False) for tag, rule in shapes.items()}, one_of=True)


_ORIGIN = _Elem({"xyz": _Attr(3), "rpy": _Attr(3)}, {})
_MATERIAL = _Elem({"name": _Attr(0, True)}, {
    "color": (_Elem({"rgba": _Attr(4, True)}, {}), False, False),
    "texture": (_Elem({"filename": _Attr(0, True)}, {}), False, False),
})
_INERTIA = _Elem({key: _Attr(1, True) for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}, {})
_LINK = _Elem({}, {
    "origin": (_ORIGIN, False, False),  # not in the URDF specification, but pk applies it
    "inertial": (_Elem({}, {
        "origin": (_ORIGIN, False, False),
        "mass": (_Elem({"value": _Attr(1, True, "nonneg")}, {}), True, False),
        "inertia": (_INERTIA, False, False),
    }), False, False),
    "visual": (_Elem({}, {
        "origin": (_ORIGIN, False, False),
        "geometry": (_geometry("nonneg"), True, False),
        "material": (_MATERIAL, False, False),
    }), False, True),
    "collision": (_Elem({}, {
        "origin": (_ORIGIN, False, False),
        "geometry": (_geometry("positive"), True, False),
    }), False, True),
})
_LINK_REF = _Elem({"link": _Attr(0, True)}, {})
_JOINT = _Elem({}, {
    "origin": (_ORIGIN, False, False),
    "axis": (_Elem({"xyz": _Attr(3, True)}, {}), False, False),
    "parent": (_LINK_REF, True, False),
    "child": (_LINK_REF, True, False),
    "limit": (_Elem({"lower": _Attr(1), "upper": _Attr(1), "effort": _Attr(1, True, "nonneg"),
                     "velocity": _Attr(1, True, "nonneg")}, {}), False, False),
    "dynamics": (_Elem({"damping": _Attr(1), "friction": _Attr(1)}, {}), False, False),
    "safety_controller": (_Elem({"k_velocity": _Attr(1, True), "k_position": _Attr(1),
                                 "soft_lower_limit": _Attr(1), "soft_upper_limit": _Attr(1)},
                                {}), False, False),
    "calibration": (_Elem({"rising": _Attr(1), "falling": _Attr(1)}, {}), False, False),
    "mimic": (_Elem({"joint": _Attr(0, True), "multiplier": _Attr(1), "offset": _Attr(1)}, {}),
              False, False),
})


class _Problems:
    """Problems found in one URDF document, each with the line it refers to."""

    def __init__(self):
        self.items: list[str] = []

    def add(self, elem, text: str) -> None:
        line = getattr(elem, "sourceline", None)
        self.items.append(f"line {line}: {text}" if line else text)

    def raise_if_any(self, name: str) -> None:
        if not self.items:
            return
        shown = self.items[:_MAX_PROBLEMS]
        more = len(self.items) - len(shown)
        raise ValueError(f"{name}: " + "; ".join(shown)
                         + (f"; and {more} more problem{'s' * (more > 1)}" if more else ""))


def _short(text: str, limit: int = 40) -> str:
    """``repr`` of ``text``, shortened to about ``limit`` characters."""
    return repr(text if len(text) <= limit else text[:limit] + "...")


def _names(names: Sequence[str]) -> str:
    shown = ", ".join(names[:_MAX_NAMES])
    return shown + (f", ... ({len(names)} in all)" if len(names) > _MAX_NAMES else "")


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text[:300]}" if text else type(err).__name__


def _elements(elem, tag: str | None = None) -> list:
    """Child elements of ``elem`` (no comments or processing instructions), by ``tag``."""
    return [c for c in elem if isinstance(c.tag, str) and (tag is None or c.tag == tag)]


def _floats(raw: str | None, count: int) -> list[float] | None:
    """``count`` finite numbers from ``raw``, or None."""
    if raw is None:
        return None
    try:
        values = [float(t) for t in raw.split()]
    except ValueError:
        return None
    return values if len(values) == count and all(map(math.isfinite, values)) else None


def _check_attr(elem, attr: str, rule: _Attr, where: str, problems: _Problems) -> None:
    raw = elem.get(attr)
    if raw is None:
        if rule.required:
            problems.add(elem, f"{where} has no {attr!r} attribute")
        return
    if rule.count == 0:
        if not raw.strip():
            problems.add(elem, f"{where} has an empty {attr!r} attribute")
        return
    tokens = raw.split()
    if len(tokens) != rule.count:
        need = "1 number" if rule.count == 1 else f"{rule.count} numbers"
        problems.add(elem, f"{where} {attr}={_short(raw)} needs {need}, got {len(tokens)}")
        return
    for token in tokens:
        try:
            value = float(token)
        except ValueError:
            problems.add(elem, f"{where} {attr}={_short(raw)}: {_short(token)} is not a number")
            return
        if not math.isfinite(value):
            problems.add(elem, f"{where} {attr}={_short(raw)} is not finite")
            return
        if (rule.sign == "positive" and value <= 0) or (rule.sign == "nonneg" and value < 0):
            problems.add(elem, f"{where} {attr}={_short(raw)} must be "
                               f"{'positive' if rule.sign == 'positive' else 'non-negative'}")
            return


def _check_element(elem, rule: _Elem, where: str, problems: _Problems) -> None:
    """Check ``elem`` and its children recursively against ``rule``."""
    for attr, attr_rule in rule.attrs.items():
        _check_attr(elem, attr, attr_rule, where, problems)
    children = _elements(elem)
    if rule.one_of:
        tags = [c.tag for c in children]
        if len(tags) != 1 or tags[0] not in rule.children:
            found = ", ".join(f"<{t}>" for t in tags) or "nothing"
            problems.add(elem, f"{where} must hold exactly one of "
                               f"{', '.join(f'<{t}>' for t in rule.children)}, found {found}")
    for tag, (sub, required, repeated) in rule.children.items():
        found = [c for c in children if c.tag == tag]
        if required and not found:
            problems.add(elem, f"{where} has no <{tag}> element")
        elif len(found) > 1 and not repeated:
            problems.add(found[1], f"{where} has {len(found)} <{tag}> elements, at most one "
                                   f"is allowed")
        sep = "/" if where.endswith(">") or where.endswith("]") else " "
        for i, child in enumerate(found[:None if repeated else 1]):
            index = f"[{i + 1}]" if repeated and len(found) > 1 else ""
            _check_element(child, sub, f"{where}{sep}<{tag}>{index}", problems)


def _named(elems: Sequence, kind: str, problems: _Problems) -> dict[str, object]:
    """``{name: element}`` of the named ``elems``; missing, empty and duplicate names."""
    named: dict[str, object] = {}
    duplicates: dict[str, list[int]] = {}
    for i, elem in enumerate(elems):
        name = elem.get("name")
        if name is None or not name.strip():
            problems.add(elem, f"<{kind}> number {i + 1} has "
                               f"{'no name attribute' if name is None else 'an empty name'}")
        elif name in named:
            duplicates.setdefault(name, [named[name].sourceline]).append(elem.sourceline)
        else:
            named[name] = elem
    if duplicates:
        lines = "; ".join(f"{n!r} at lines {', '.join(map(str, ls))}"
                          for n, ls in list(duplicates.items())[:_MAX_NAMES])
        problems.add(None, f"duplicate {kind} names {sorted(duplicates)[:_MAX_NAMES]} ({lines})")
    return named


class _Urdf(NamedTuple):
    """A validated URDF: its tree as far as a chain needs it, and the document pk builds."""

    links: list[str]  # in document order
    parent: dict[str, tuple[str, str]]  # child link -> (joint, parent link)
    joint_type: dict[str, str]  # joint -> type
    root: str
    document: bytes


def _parse_urdf(data: bytes, name: str) -> _Urdf:
    """Parse and validate URDF ``data``; ValueError naming ``name`` on any problem."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as err:
        line, column = err.position if err.position else (err.lineno, 0)
        msg = _LINE_SUFFIX.sub("", " ".join((err.msg or str(err)).split()))
        hint = " (truncated file?)" if line >= data.count(b"\n") + 1 and data.strip() else ""
        raise ValueError(f"{name}: not a well-formed URDF (XML) file: error at line {line}, "
                         f"column {column}: {msg}{hint}") from err
    except (etree.LxmlError, ValueError) as err:
        raise ValueError(f"{name}: not a well-formed URDF (XML) file: {_one_line(err)}") from err
    if root.tag != "robot":
        raise ValueError(f"{name}: not a URDF file: its root element is <{root.tag}>, "
                         f"expected <robot>")
    problems = _Problems()
    dtd = root.getroottree().docinfo.internalDTD
    if dtd is not None and list(dtd.iterentities()):
        problems.add(root, "the document declares XML entities, which are not supported")
    links = _named(_elements(root, "link"), "link", problems)
    joints = _named(_elements(root, "joint"), "joint", problems)
    for link_name, elem in links.items():
        _check_element(elem, _LINK, f"link {link_name!r}", problems)
    for elem in _elements(root, "material"):
        _check_element(elem, _MATERIAL, "<material>", problems)
    if not links:
        problems.add(root, "the URDF has no <link> elements")
    elif not joints and not problems.items:
        problems.add(root, "the URDF has no <joint> elements")

    joint_type: dict[str, str] = {}
    edges = []  # (joint, parent link, child link, element) with both links defined
    for joint_name, elem in joints.items():
        where = f"joint {joint_name!r}"
        _check_element(elem, _JOINT, where, problems)
        kind = elem.get("type")
        joint_type[joint_name] = kind
        supported = ", ".join(_SUPPORTED_JOINTS)
        if kind is None:
            problems.add(elem, f"{where} has no 'type' attribute (expected {supported})")
        elif kind not in _URDF_JOINTS:
            problems.add(elem, f"{where} has unknown type {_short(kind)} (expected {supported})")
        elif kind not in _SUPPORTED_JOINTS:
            problems.add(elem, f"{where} has type {kind!r}, which Kinematics does not support "
                               f"(supported types: {supported})")
        if _elements(elem, "mimic"):
            problems.add(elem, f"{where} is a mimic joint, which is not supported")
        if kind in ("revolute", "prismatic"):
            limit = _elements(elem, "limit")
            if not limit:
                problems.add(elem, f"{where} is {kind} but has no <limit> element (a {kind} "
                                   f"joint needs one, with effort and velocity)")
            else:
                lo, hi = (_floats(limit[0].get(a, "0"), 1) for a in ("lower", "upper"))
                if lo is not None and hi is not None and lo[0] > hi[0]:
                    problems.add(limit[0], f"{where} has invalid limits: lower {lo[0]:g} > "
                                           f"upper {hi[0]:g}")
        axis = _elements(elem, "axis")
        xyz = _floats(axis[0].get("xyz"), 3) if axis else None
        if kind in _MOVABLE_JOINTS and xyz is not None and not any(xyz):
            problems.add(axis[0], f"{where} has a zero <axis> xyz='0 0 0'")
        ends = []
        for tag in ("parent", "child"):
            ref = _elements(elem, tag)
            link = ref[0].get("link") if ref else None
            if link is not None and link.strip() and link not in links:
                problems.add(ref[0], f"{where} names {tag} link {_short(link)} that does not "
                                     f"exist (links: {_names(list(links))})")
                link = None
            ends.append(link if link and link.strip() else None)
        if None not in ends and ends[0] == ends[1]:
            problems.add(ref[0], f"{where} connects link {ends[0]!r} to itself (a kinematic "
                                 f"cycle through links {ends[0]} -> {ends[0]})")
        elif None not in ends:
            edges.append((joint_name, *ends, elem))

    # the graph: one parent per link, no cycles, one root
    parents: dict[str, list[tuple[str, str]]] = {}
    for joint_name, parent, child, _ in edges:
        parents.setdefault(child, []).append((joint_name, parent))
    several = sorted(child for child, ps in parents.items() if len(ps) > 1)
    if several:
        which = "; ".join(f"{c!r} by joints " + ", ".join(repr(j) for j, _ in parents[c])
                          for c in several[:_MAX_NAMES])
        problems.add(None, f"duplicate child link (a link with several parent joints) names "
                           f"{several}: {which}")
    parent = {child: ps[0] for child, ps in parents.items()}
    state: dict[str, int] = {}  # 1: on the current walk, 2: done
    cycles = []
    for link in links:
        walk = []
        while link not in state:
            state[link] = 1
            walk.append(link)
            if link not in parent:
                break
            link = parent[link][1]
        if state.get(link) == 1 and link in parent and walk and link in walk:
            loop = walk[walk.index(link):][::-1]  # parent -> child order
            cycles.append(" -> ".join(loop + [loop[0]]))
        for visited in walk:
            state[visited] = 2
    for cycle in cycles:
        problems.add(None, f"kinematic cycle through links {cycle}")
    roots = [link for link in links if link not in parent]
    if links and (len(roots) > 1 or (not roots and not cycles)):
        problems.add(None, f"a URDF needs exactly one root link (one that is no joint's "
                           f"child), found {len(roots)}: {roots[:_MAX_NAMES]}")
    problems.raise_if_any(name)

    # normalise what pk reads differently from the URDF specification: a missing <axis>
    # is (1, 0, 0), not pk's (0, 0, 1); a continuous joint has no position limits, where
    # pk would read the defaults lower = upper = 0 from its <limit>
    for joint_name, elem in joints.items():
        if joint_type[joint_name] in _MOVABLE_JOINTS and not _elements(elem, "axis"):
            etree.SubElement(elem, "axis", xyz="1 0 0")
        if joint_type[joint_name] == "continuous":
            for limit in _elements(elem, "limit"):
                limit.set("lower", "-inf")
                limit.set("upper", "inf")
    return _Urdf(list(links), parent, joint_type, roots[0], etree.tostring(root))


def _check_chain_ends(urdf: _Urdf, end_link: str, root_link: str | None, name: str) -> None:
    """ValueError unless ``end_link`` and ``root_link`` (one of its ancestors) make a chain
    with at least one movable joint."""
    for arg, value in (("end_link", end_link), ("root_link", root_link)):
        if value is not None and value not in urdf.links:
            raise ValueError(f"{name}: {arg} {value!r} is not a link of the URDF; available "
                             f"links: {', '.join(urdf.links)}")
    path = [end_link]  # from end_link up to the URDF root
    while path[-1] in urdf.parent:
        path.append(urdf.parent[path[-1]][1])
    base = urdf.root if root_link is None else root_link
    if base not in path:
        raise ValueError(f"{name}: no path from root_link {base!r} to end_link {end_link!r}: "
                         f"root_link {base!r} is not on the path from the URDF root to "
                         f"end_link; links on that path: {', '.join(reversed(path))}")
    chain = path[:path.index(base)]  # the links whose parent joint is in the chain
    if not any(urdf.joint_type[urdf.parent[link][0]] in _MOVABLE_JOINTS for link in chain):
        raise ValueError(f"{name}: the chain from {base!r} to {end_link!r} has no movable "
                         f"joints")


def _check_chain_values(chain: pk.SerialChain, name: str) -> None:
    """ValueError unless the chain's offsets and axes are finite and its offsets small enough
    that forward kinematics cannot overflow the chain's dtype."""
    bound = math.sqrt(torch.finfo(chain.dtype).max)
    for frame_name in chain.get_frame_names(exclude_fixed=False):
        frame = chain.find_frame(frame_name)
        for kind, owner, offset in (("link", frame.link.name, frame.link.offset),
                                    ("joint", frame.joint.name, frame.joint.offset)):
            if offset is None:
                continue
            mat = offset.get_matrix()
            if not bool(torch.isfinite(mat).all()):
                raise ValueError(f"{name}: {kind} {owner!r} has an <origin> that is not finite "
                                 f"in {chain.dtype}")
            size = float(mat[..., :3, 3].abs().max())
            if size > bound:
                raise ValueError(f"{name}: {kind} {owner!r} has an <origin> xyz of {size:.3g} "
                                 f"m, too large for {chain.dtype} (at most {bound:.3g})")
        if frame.joint.joint_type != "fixed" and not bool(torch.isfinite(frame.joint.axis).all()):
            raise ValueError(f"{name}: joint {frame.joint.name!r} has an <axis> that is not "
                             f"finite in {chain.dtype}")


class Kinematics(nn.Module):
    """Batched forward and inverse kinematics of a serial chain.

    Build it with :meth:`from_urdf` (or :meth:`iiwa14`); the constructor takes a chain
    that pytorch-kinematics already built. Every method accepts any leading batch dims.

    Inputs are converted to the module's dtype and device (those of its buffers, set at
    construction and changed with ``.to()``), and results are returned in them: a float64
    ``q`` on a float32 chain is evaluated in float32. The public methods check their
    inputs' values (finiteness), so ``torch.func.vmap`` cannot trace them; gradients flow
    through :meth:`position`, :meth:`pose` and :meth:`jacobian` as usual.

    Parameters
    ----------
    chain : pytorch_kinematics.SerialChain
        The chain; its static transforms and axes are read once into the fused kernel.
    backend : {"fused", "pk"}
        ``"fused"``: the fused kernel of this module (the fast path). ``"pk"``:
        pytorch-kinematics' own ``forward_kinematics`` and ``jacobian`` (a reference).
    compile_mode : {"auto", "always", "never"}
        When the fused kernel runs under ``torch.compile``: ``"auto"`` for float32 batches
        of at least ``compile_min_batch`` configurations whose ``q`` needs no gradient (a
        first compile costs seconds, so small and one-off batches run eagerly; in float64
        the compiled position kernel was no faster than the eager one on a 2-core CPU),
        ``"always"`` for every batch that needs no gradient, ``"never"``. Calls that need
        gradients always run eagerly. If compiling fails, a warning is issued and the
        eager kernel is used from then on.
    compile_min_batch : int
        Smallest batch that ``"auto"`` compiles.
    home : sequence of float, optional
        ``(n_joints,)`` default start of :meth:`inverse`; the middle of the joint limits
        (0 where a joint is unlimited) by default.

    Attributes
    ----------
    lower, upper : torch.Tensor
        ``(n_joints,)`` buffers, joint position limits (-inf/inf where unlimited).
    home : torch.Tensor
        ``(n_joints,)`` buffer, the default start of :meth:`inverse`.

    Examples
    --------
    >>> import torch
    >>> from torch_rwpo import Kinematics
    >>> kin = Kinematics.iiwa14()
    >>> kin.n_joints
    7
    >>> kin.position(torch.zeros(7))
    tensor([0.0000, 0.0000, 1.3060])
    >>> kin.position(torch.zeros(10, 50, 7)).shape
    torch.Size([10, 50, 3])
    """

    def __init__(self, chain: pk.SerialChain, *, backend: str = "fused",
                 compile_mode: str = "auto", compile_min_batch: int = 4096,
                 home: Sequence[float] | None = None):
        super().__init__()
        if not isinstance(chain, pk.SerialChain):
            raise TypeError(f"chain must be a pytorch_kinematics SerialChain (or use "
                            f"Kinematics.from_urdf), got {type(chain).__name__}")
        if backend not in _BACKENDS:
            raise ValueError(f"backend must be one of {list(_BACKENDS)}, got {backend!r}")
        if compile_mode not in _COMPILE_MODES:
            raise ValueError(f"compile_mode must be one of {list(_COMPILE_MODES)}, got "
                             f"{compile_mode!r}")
        self.backend = backend
        self.compile_mode = compile_mode
        self.compile_min_batch = check_int(compile_min_batch, "compile_min_batch", minimum=1)
        self._chain = chain
        self._joint_names = tuple(chain.get_joint_parameter_names())
        if not self._joint_names:
            raise ValueError("the chain has no movable joints")
        lower, upper = (torch.as_tensor(v, dtype=chain.dtype, device=chain.device)
                        for v in chain.get_joint_limits())
        self.register_buffer("lower", lower)
        self.register_buffer("upper", upper)
        if home is None:
            mid = torch.where(lower.isfinite() & upper.isfinite(), (lower + upper) / 2, 0.0)
        else:
            mid = as_tensor(home, "home", dtype=chain.dtype, device=chain.device)
            if mid.shape != (self.n_joints,):
                raise ValueError(f"home must have shape (n_joints,) = ({self.n_joints},), "
                                 f"got {tuple(mid.shape)}")
            check_finite(mid, "home")
        self.register_buffer("home", torch.clamp(mid, lower, upper))
        self._kernel = _FusedKernel.from_chain(chain) if backend == "fused" else _PkKernel(chain)
        self._compiled: dict[str, CompiledOrEager] = {}
        self.end_link = chain.get_frame_names(exclude_fixed=False)[-1]
        self.root_link = chain.get_frame_names(exclude_fixed=False)[0]

    # ---------------------------------------------------------------- construction

    @classmethod
    def from_urdf(cls, path: str | Path, end_link: str, *, root_link: str | None = None,
                  dtype: torch.dtype = torch.float32, device: torch.device | str | None = None,
                  backend: str = "fused", **kwargs) -> Kinematics:
        """Load the serial chain from ``root_link`` to ``end_link`` of a URDF file.

        The file is validated first, against everything pytorch-kinematics reads:
        well-formed XML; names (present, unique); joint types; every number it parses
        (``<origin>``, ``<axis>``, ``<limit>``, inertial and geometry values: the right
        count of finite numbers, sizes and masses not negative, ``lower <= upper``); the
        elements it requires; and the tree (every joint names existing links, one parent
        per link, no kinematic cycle, one root). pytorch-kinematics then builds the chain
        from the validated tree, with two departures of pk from the URDF specification
        corrected: a movable joint without ``<axis>`` turns about (1, 0, 0), not pk's
        (0, 0, 1), and a continuous joint is unlimited even if it has a ``<limit>`` (pk
        would read lower = upper = 0). Mesh files are not loaded.

        Parameters
        ----------
        path : str or Path
            The URDF file.
        end_link : str
            The link whose pose the chain computes (the tool or flange frame).
        root_link : str, optional
            The base of the chain (results are in its frame); the URDF root by default.
        dtype : torch.dtype
            Floating dtype of the chain and of every result.
        device : torch.device or str, optional
            Device of the chain and of every result (CPU by default).
        backend : {"fused", "pk"}
            See :class:`Kinematics`.
        **kwargs
            ``compile_mode``, ``compile_min_batch``, ``home``: see :class:`Kinematics`.

        Returns
        -------
        Kinematics

        Raises
        ------
        FileNotFoundError
            If ``path`` does not exist.
        ValueError
            If the file is not a valid URDF, has unsupported joints, ``end_link`` or
            ``root_link`` is not one of its links (the message lists the links), or the
            chain between them has no movable joint, or an offset is too large for
            ``dtype``. The message is one line; it names the file, and the line and
            element of each problem found (up to six).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"URDF file not found: {path}")
        if not (isinstance(dtype, torch.dtype) and dtype.is_floating_point):
            raise TypeError(f"dtype must be a floating torch.dtype, got {dtype!r}")
        name = str(path)
        urdf = _parse_urdf(path.read_bytes(), name)
        _check_chain_ends(urdf, end_link, root_link, name)
        try:
            chain = pk.build_serial_chain_from_urdf(urdf.document, end_link, root_link or "")
        except Exception as err:  # a problem the validation above does not know about
            raise ValueError(f"{name}: pytorch-kinematics could not build the chain: "
                             f"{_one_line(err)}") from err
        chain = chain.to(dtype=dtype, device=torch.device(device or "cpu"))
        _check_chain_values(chain, name)
        try:
            return cls(chain, backend=backend, **kwargs)
        except (TypeError, ValueError):  # the options' own errors
            raise
        except Exception as err:
            raise ValueError(f"{name}: could not build the kinematics of the chain from "
                             f"pytorch-kinematics: {_one_line(err)}") from err

    @classmethod
    def iiwa14(cls, **kwargs) -> Kinematics:
        """The built-in KUKA LBR iiwa 14 R820, from ``iiwa_link_0`` to ``iiwa_link_ee``.

        ``torch_rwpo/robots/iiwa14/iiwa14.urdf`` (:data:`IIWA14_URDF`); ``iiwa_link_ee`` is the
        flange, 0.045 m beyond joint 7. The default ``home`` is :data:`IIWA14_HOME`.

        Parameters
        ----------
        **kwargs
            Keyword arguments of :meth:`from_urdf` (``dtype``, ``device``, ``backend``,
            ``compile_mode``, ...).

        Returns
        -------
        Kinematics
        """
        kwargs.setdefault("home", IIWA14_HOME)
        return cls.from_urdf(IIWA14_URDF, "iiwa_link_ee", **kwargs)

    def _apply(self, fn, recurse=True):
        # keep the pytorch-kinematics chain on the buffers' dtype and device
        super()._apply(fn, recurse)
        self._chain.to(dtype=self.lower.dtype, device=self.lower.device)
        return self

    def extra_repr(self) -> str:
        return (f"n_joints={self.n_joints}, root_link={self.root_link!r}, "
                f"end_link={self.end_link!r}, backend={self.backend!r}, "
                f"compile_mode={self.compile_mode!r}, dtype={self.dtype}")

    # ---------------------------------------------------------------- properties

    @property
    def chain(self) -> pk.SerialChain:
        """The pytorch-kinematics chain."""
        return self._chain

    @property
    def n_joints(self) -> int:
        """Number of movable joints."""
        return len(self._joint_names)

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in the order of the last dim of ``q``."""
        return list(self._joint_names)

    @property
    def joint_limits(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(lower, upper)``, each ``(n_joints,)``: joint position limits."""
        return self.lower, self.upper

    @property
    def dtype(self) -> torch.dtype:
        """dtype of the chain and of every result."""
        return self.lower.dtype

    @property
    def device(self) -> torch.device:
        """Device of the chain and of every result."""
        return self.lower.device

    # ---------------------------------------------------------------- kernels

    def _as_q(self, q, name: str, joint_major: bool) -> torch.Tensor:
        """``q`` converted to the chain's dtype/device, shape- and finiteness-checked."""
        q = as_tensor(q, name, dtype=self.dtype, device=self.device)
        n = self.n_joints
        if joint_major:
            if q.ndim < 1 or q.shape[0] != n:
                raise ValueError(f"{name} must have shape (n_joints, ...) = ({n}, ...), "
                                 f"got {tuple(q.shape)}")
        else:
            check_last_dims(q, name, (n,), "(..., n_joints)")
        # one cheap reduction; the elementwise check (and its message) only if it fails,
        # which includes the harmless case of a sum that overflows. Skipped inside a
        # torch.compile-d caller (RWPO(compile=True)), where it would break the graph.
        if not torch.compiler.is_compiling() and not bool(torch.isfinite(q.detach().sum())):
            check_finite(q, name)
        return q

    def _run(self, kind: str, qT: torch.Tensor, *, auto: bool = True):
        """Evaluate kernel method ``kind`` on joint-major ``qT`` ``(n_joints, M)``.

        ``auto=False`` marks a one-off computation: ``compile_mode="auto"`` runs it eagerly.
        """
        fn = getattr(self._kernel, kind)
        if self.backend == "fused" and self._wants_compile(qT, auto):
            compiled = self._compiled.get(kind)
            if compiled is None:
                # the warning points at the user of the public method that called _run
                compiled = self._compiled[kind] = CompiledOrEager(
                    fn, what="the kinematics kernel", fullgraph=True, dynamic=True,
                    stacklevel=3)
            return compiled(qT)
        return fn(qT)

    @property
    def _compile_failed(self) -> bool:
        """Whether a kernel failed to compile: then every kernel runs eagerly."""
        return any(compiled.failed for compiled in self._compiled.values())

    def _wants_compile(self, qT: torch.Tensor, auto: bool) -> bool:
        if self.compile_mode == "never" or self._compile_failed:
            return False
        if qT.requires_grad and torch.is_grad_enabled():
            return False
        if self.compile_mode == "always":
            return True
        return auto and qT.dtype != torch.float64 and qT.shape[1] >= self.compile_min_batch

    def _joint_major(self, q: torch.Tensor) -> torch.Tensor:
        """``(..., n_joints)`` -> contiguous ``(n_joints, M)``."""
        return q.reshape(-1, self.n_joints).T.contiguous()

    # ---------------------------------------------------------------- public API

    def clamp(self, q) -> torch.Tensor:
        """Clamp joint configurations to the joint limits.

        Parameters
        ----------
        q : torch.Tensor
            ``(..., n_joints)`` joint configurations.

        Returns
        -------
        torch.Tensor
            ``(..., n_joints)``, ``lower <= q <= upper``.

        Raises
        ------
        ValueError
            If the last dim of ``q`` is not ``n_joints`` or ``q`` is not finite.
        """
        q = self._as_q(q, "q", joint_major=False)
        return torch.clamp(q, self.lower, self.upper)

    def position(self, q) -> torch.Tensor:
        """Position of the end link in the root-link frame.

        Parameters
        ----------
        q : torch.Tensor
            ``(..., n_joints)`` joint configurations (rad for revolute, m for prismatic
            joints), in the order of :attr:`joint_names`.

        Returns
        -------
        torch.Tensor
            ``(..., 3)`` positions (m); differentiable with respect to ``q``. A
            transposed view of the kernel's ``(3, M)`` output (not contiguous; copying it
            would cost about as much as the kernel).

        Raises
        ------
        ValueError
            If the last dim of ``q`` is not ``n_joints`` or ``q`` is not finite.
        """
        q = self._as_q(q, "q", joint_major=False)
        return self._run("position", self._joint_major(q)).T.reshape(*q.shape[:-1], 3)

    def forward(self, q) -> torch.Tensor:
        """Same as :meth:`position`: ``(..., n_joints) -> (..., 3)``.

        Parameters
        ----------
        q : torch.Tensor
            ``(..., n_joints)`` joint configurations.

        Returns
        -------
        torch.Tensor
            ``(..., 3)`` end-link positions.
        """
        return self.position(q)

    def position_joint_major(self, qT) -> torch.Tensor:
        """:meth:`position` on joint-major input, the fastest layout.

        One row per joint makes every kernel operation contiguous over the batch, which
        is what lets the compiled kernel vectorise (no transposes on the way in or out).

        Parameters
        ----------
        qT : torch.Tensor
            ``(n_joints, *batch)`` joint configurations.

        Returns
        -------
        torch.Tensor
            ``(3, *batch)`` end-link positions.
        """
        qT = self._as_q(qT, "qT", joint_major=True)
        flat = qT.reshape(self.n_joints, -1).contiguous()
        return self._run("position", flat).reshape(3, *qT.shape[1:])

    def pose(self, q) -> tuple[torch.Tensor, torch.Tensor]:
        """Position and orientation of the end link in the root-link frame.

        Parameters
        ----------
        q : torch.Tensor
            ``(..., n_joints)`` joint configurations.

        Returns
        -------
        position : torch.Tensor
            ``(..., 3)`` (m).
        quaternion : torch.Tensor
            ``(..., 4)`` unit quaternions (w, x, y, z) with ``w >= 0``.
        """
        q = self._as_q(q, "q", joint_major=False)
        pos, quat = self._run("pose", self._joint_major(q))
        batch = q.shape[:-1]
        return pos.T.reshape(*batch, 3), quat.T.reshape(*batch, 4)

    def pose_joint_major(self, qT) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`pose` on joint-major input.

        Parameters
        ----------
        qT : torch.Tensor
            ``(n_joints, *batch)`` joint configurations.

        Returns
        -------
        position : torch.Tensor
            ``(3, *batch)`` (m).
        quaternion : torch.Tensor
            ``(4, *batch)`` unit quaternions (w, x, y, z) with ``w >= 0``.
        """
        qT = self._as_q(qT, "qT", joint_major=True)
        pos, quat = self._run("pose", qT.reshape(self.n_joints, -1).contiguous())
        batch = qT.shape[1:]
        return pos.reshape(3, *batch), quat.reshape(4, *batch)

    def jacobian(self, q) -> torch.Tensor:
        """Position Jacobian ``d position / d q`` of the end link (analytic).

        The fused backend evaluates the exact derivative of its position kernel in one
        pass; ``backend="pk"`` returns the position rows of pytorch-kinematics' geometric
        Jacobian (the two agree to ~1e-8 where pk's float32-rounded offsets and axes are
        not exactly orthonormal/unit, to rounding for the axis-aligned iiwa).

        Parameters
        ----------
        q : torch.Tensor
            ``(..., n_joints)`` joint configurations.

        Returns
        -------
        torch.Tensor
            ``(..., 3, n_joints)``; entry ``[..., i, j]`` is ``d p_i / d q_j``.
        """
        q = self._as_q(q, "q", joint_major=False)
        _, jac = self._run("position_jacobian", self._joint_major(q))  # (3, n, M)
        return jac.permute(2, 0, 1).reshape(*q.shape[:-1], 3, self.n_joints)

    def inverse(self, position, q0=None, *, iterations: int = 100, damping: float = 0.05,
                tol: float = 1e-6) -> InverseResult:
        """Joint configurations that put the end link at target positions (batched IK).

        Damped least squares (Levenberg-Marquardt) on the position error, per target:
        ``dq = J^T (J J^T + lambda^2 I)^-1 e``; the step is clamped to the joint limits
        and kept only if it reduces the error, after which ``lambda`` is halved
        (otherwise it is quadrupled and the step discarded). Joints at a limit that a step
        pushes outward are held, and the step is solved again without them. Not
        differentiable. A one-off computation: with ``compile_mode="auto"`` it runs
        eagerly whatever the batch (compiling the Jacobian kernel takes longer than most
        IK runs); ``"always"`` compiles it.

        Parameters
        ----------
        position : torch.Tensor
            ``(*batch, 3)`` target positions (m) in the root-link frame.
        q0 : torch.Tensor, optional
            Start configurations, broadcastable to ``(*batch, n_joints)``; :attr:`home`
            by default. Clamped to the limits.
        iterations : int
            Maximum number of iterations.
        damping : float
            Initial ``lambda`` (m).
        tol : float
            Stop once every target is within ``tol`` (m).

        Returns
        -------
        InverseResult
            ``q`` ``(*batch, n_joints)`` within the limits and ``error`` ``(*batch,)``,
            the remaining distance to the target (m). Unreachable targets end at a local
            minimum of the distance; check ``error``.
        """
        target = as_tensor(position, "position", dtype=self.dtype, device=self.device)
        check_last_dims(target, "position", (3,), "(..., 3)")
        check_int(iterations, "iterations", minimum=0)
        lam0 = check_positive(damping, "damping")
        tol = check_positive(tol, "tol", allow_zero=True)
        if not bool(torch.isfinite(target).all()):
            raise ValueError("position must be finite")
        batch = target.shape[:-1]
        n = self.n_joints
        q_start = self.home if q0 is None else self._as_q(q0, "q0", joint_major=False)
        try:
            q_start = torch.broadcast_to(q_start, (*batch, n))
        except RuntimeError as err:
            raise ValueError(f"q0 must broadcast to (*batch, n_joints) = {(*batch, n)}, got "
                             f"{tuple(q_start.shape)}") from err
        lam_min = math.sqrt(torch.finfo(self.dtype).eps)
        with torch.no_grad():
            x = target.reshape(-1, 3).T  # (3, M)
            qT = self._joint_major(self.clamp(q_start))  # (n, M)
            lo, hi = self.lower[:, None], self.upper[:, None]
            p, jac = self._run("position_jacobian", qT, auto=False)
            err = x - p
            dist = torch.linalg.vector_norm(err, dim=0)
            lam = torch.full_like(dist, lam0)
            eye = torch.eye(3, dtype=self.dtype, device=self.device)
            for _ in range(iterations):
                if bool((dist <= tol).all()):
                    break
                dq = _dls_step(jac, err, lam, eye)
                # joints at a limit that the step pushes outward are held: drop their
                # columns and solve again, so the others make up for them
                held = ((qT <= lo) & (dq < 0)) | ((qT >= hi) & (dq > 0))  # (n, M)
                dq = _dls_step(jac * ~held, err, lam, eye)
                q_new = torch.clamp(qT + dq, lo, hi)
                p_new, jac_new = self._run("position_jacobian", q_new, auto=False)
                err_new = x - p_new
                dist_new = torch.linalg.vector_norm(err_new, dim=0)
                better = dist_new < dist
                qT = torch.where(better, q_new, qT)
                jac = torch.where(better, jac_new, jac)
                err = torch.where(better, err_new, err)
                dist = torch.where(better, dist_new, dist)
                lam = torch.where(better, (lam * 0.5).clamp_min(lam_min),
                                  (lam * 4.0).clamp_max(1e3))
        return InverseResult(qT.T.reshape(*batch, n), dist.reshape(batch))
