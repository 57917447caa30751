"""Forward kinematics kernels of a serial chain: generated (fused) and the pk reference.

The kernels are unchecked: they take joint-major ``(n_joints, M)`` configurations of the
chain's dtype and device as they are; :class:`~torch_rwpo.kinematics.robot.Kinematics`
is the checked way in (its ``backend`` chooses the kernel).

:class:`FusedKernel` is generated from a pytorch-kinematics (``pk``) chain: its static
joint offset transforms and its joint axes, read once as Python numbers. The kernel works
on joint-major input ``(n_joints, M)`` (one row per joint, so every operation is
elementwise over M contiguous values), folds every constant of the chain at build time (a
zero offset or an axis-aligned joint costs nothing) and has no data-dependent branches, so
``torch.compile`` turns it into one vectorised loop. :class:`PkKernel` has the same
interface and evaluates pk's own forward kinematics and Jacobian: the reference.

Mimic joints (a joint whose value is ``multiplier * q_j + offset`` of another joint j of
the chain) are folded into the kernels: their motion is evaluated on that affine value,
and their Jacobian column is added, times the multiplier, to joint j's. ``q`` holds the
independent joints only.

Precision: the kernel uses the offsets and axes stored in the chain. pytorch-kinematics'
own parsers round them to float32 even in a float64 chain; the chains of
:class:`~torch_rwpo.kinematics.robot.Kinematics`' readers hold the description's own float64
numbers instead (:mod:`~torch_rwpo.kinematics.offsets`), so in float64 the kernel and pk's
functions on the same chain agree with an exact evaluation of the file (MuJoCo's, yourdfpy's)
to ~1e-15.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import pytorch_kinematics as pk
import torch

from torch_rwpo.kinematics.folding import (
    Mat3,
    Value,
    buffered,
    lin,
    materialize,
    matvec,
    mode,
    out_of_place,
    prod,
    rotate,
)

__all__ = ["FusedKernel", "PkKernel"]

_Vec = list[Value]  # a 3-vector of kernel values


def _transpose(m: Mat3) -> Mat3:
    return tuple(tuple(m[j][i] for j in range(3)) for i in range(3))


class _Joint(NamedTuple):
    """One movable joint: the static transform before it, and its motion.

    Its value is ``scale * q[index] + shift`` (``1 * q[index] + 0`` unless it is a mimic
    joint). ``rot``/``pos`` are the composed static transforms (link and joint offsets of every
    frame since the previous movable joint, including this joint's own offset).
    ``alpha``, ``beta``, ``gamma`` split its rotation about the unit axis ``k`` as
    ``Rot(q) = alpha + beta cos q + gamma sin q`` with ``alpha = k k^T``,
    ``beta = I - k k^T`` and ``gamma = [k]_x`` (Rodrigues).
    """

    index: int
    scale: float
    shift: float
    prismatic: bool
    rot: Mat3
    pos: tuple[float, float, float]
    axis: tuple[float, float, float]
    alpha: Mat3
    beta: Mat3
    gamma: Mat3


def _rodrigues_terms(k: Sequence[float]) -> tuple[Mat3, Mat3, Mat3]:
    alpha = tuple(tuple(k[i] * k[j] for j in range(3)) for i in range(3))
    beta = tuple(tuple((1.0 if i == j else 0.0) - k[i] * k[j] for j in range(3))
                 for i in range(3))
    kx, ky, kz = k
    gamma = ((0.0, -kz, ky), (kz, 0.0, -kx), (-ky, kx, 0.0))
    return alpha, beta, gamma


class _JointValue:
    """A joint's value ``q`` and, for a revolute joint, ``cos_sin()``: ``(cos q, sin q)``,
    computed when a kernel first asks for them."""

    def __init__(self, q: Value, cos_sin: Callable[[], tuple[Value, Value]] | None = None):
        self.q = q
        self._cos_sin = cos_sin
        self._trig: tuple[Value, Value] | None = None

    def cos_sin(self) -> tuple[Value, Value]:
        if self._trig is None:
            self._trig = self._cos_sin()
        return self._trig


class _Trig:
    """Cosines and sines of rows of ``qT``, computed by one call each for a block of rows.

    ``rows`` is the block (every row by default); :attr:`used` records the rows asked for,
    so that a first trace of a kernel tells which block a second one needs. Traced under
    :func:`~torch_rwpo.kinematics.folding.buffered`, the two calls write into contiguous
    buffers of their own, so that ``qT`` may be a strided view (the transpose of a
    row-major ``(M, n_joints)`` batch): torch's sine and cosine gather a strided input
    into a contiguous buffer chunk by chunk and compute on it with the same vectorised
    code, so the values are the same bits as on a contiguous copy, without the copy.
    """

    def __init__(self, qT: torch.Tensor, rows: range | None):
        self.used: set[int] = set()
        self.start = 0 if rows is None else rows.start
        block = qT if rows is None else qT[rows.start:rows.stop]
        if rows is not None and not len(rows):
            self.c = self.s = ()
        elif mode() == "buffered":
            c, s = block.new_empty(block.shape), block.new_empty(block.shape)
            torch.cos(block, out=c)
            torch.sin(block, out=s)
            self.c, self.s = c.unbind(0), s.unbind(0)
        else:
            self.c, self.s = torch.cos(block).unbind(0), torch.sin(block).unbind(0)

    def __call__(self, j: int) -> tuple[torch.Tensor, torch.Tensor]:
        self.used.add(j)
        return self.c[j - self.start], self.s[j - self.start]


def _writes(node: torch.fx.Node) -> bool:
    """Whether a traced operation must stay although nothing reads its result: it writes
    into a tensor (an in-place method, an ``out=`` argument), or torch.fx says so."""
    return (node.is_impure() or "out" in node.kwargs
            or (node.op == "call_method" and str(node.target).endswith("_")))


def _cos_sin(x: Value) -> tuple[Value, Value]:
    if isinstance(x, float):
        return math.cos(x), math.sin(x)
    x = materialize(x)
    return torch.cos(x), torch.sin(x)


class FusedKernel:
    """Forward kinematics of a serial chain on joint-major input, constants folded.

    The kernels ``position``, ``pose`` and ``position_jacobian`` take ``qT`` of shape
    ``(n_joints, M)``. They are written with Python-side constant folding
    (:mod:`~torch_rwpo.kinematics.folding`: the branches depend only on the chain's
    constants, never on data) and traced once with ``torch.fx`` into straight-line code,
    so an eager call pays for the tensor operations only, and ``torch.compile`` sees the
    same short graph. A kernel computes the cosines and sines of the block of joints it
    uses (the iiwa's position does not depend on its last joint), with one call each.

    :meth:`variant` gives the same kernels for ``torch.func`` transforms (no in-place
    operations, which ``vmap`` cannot batch), for calls that need no gradient
    (``"buffered"``: results written into their output's rows, no stacking; its position
    kernel takes ``qT`` of any strides where :attr:`reads_rows` is false), and for
    ``torch.compile`` on row-major input (``"on_rows"``).
    """

    KINDS = ("position", "pose", "position_jacobian")
    VARIANTS = ("eager", "functional", "buffered", "on_rows")

    def __init__(self, joints: Sequence[_Joint], tail_rot: Mat3,
                 tail_pos: tuple[float, float, float], n_joints: int | None = None):
        self.joints = tuple(joints)
        self.n_joints = len(self.joints) if n_joints is None else n_joints
        self.tail_rot = tail_rot
        self.tail_pos = tail_pos
        #: Whether a kernel reads joint values themselves (a prismatic or mimic joint), not
        #: only their cosines and sines: then the buffered position kernel needs a
        #: contiguous ``qT`` (elementwise operations on strided rows are slow).
        self.reads_rows = any(jt.prismatic or jt.scale != 1.0 or jt.shift != 0.0
                              for jt in self.joints)
        self._variants: dict[tuple[str, str], torch.fx.GraphModule] = {}
        self.position = self.variant("position")
        self.pose = self.variant("pose")
        self.position_jacobian = self.variant("position_jacobian")

    def variant(self, kind: str, variant: str = "eager") -> torch.fx.GraphModule:
        """Kernel ``kind`` (one of :attr:`KINDS`), traced for ``variant``: ``"eager"`` (the
        attributes ``position``, ``pose``, ``position_jacobian``; also what
        ``torch.compile`` compiles), ``"functional"`` (for ``torch.func`` transforms) or
        ``"buffered"`` (the same operations as ``"eager"``, writing into ``out=``
        buffers: for calls that need no gradient) or ``"on_rows"`` (``"eager"`` on a
        row-major ``q`` ``(M, n_joints)``, for ``torch.compile``: it returns the kernel's
        output and ``qT``, the joint-major copy of ``q`` it makes; returning the copy makes
        inductor store it in tiles of the kernel's own loop, which then reads them
        contiguously, where a kernel reading the strided rows compiles to a scalar loop,
        3x slower). Traced on first use; a traced graph is a function of its own, so
        that ``torch.compile`` keeps one compiled graph per chain (a closure of the
        same code would recompile for every chain)."""
        key = (kind, variant)
        if key not in self._variants:
            method = {"position": self._position, "pose": self._pose,
                      "position_jacobian": self._position_jacobian}[kind]
            context = {"eager": contextlib.nullcontext, "functional": out_of_place,
                       "buffered": buffered, "on_rows": contextlib.nullcontext}[variant]
            with context():
                self._variants[key] = self._trace(method, on_rows=variant == "on_rows")
        return self._variants[key]

    def _trace(self, method: Callable, on_rows: bool = False) -> torch.fx.GraphModule:
        """``method(qT, trig)`` traced with ``torch.fx`` (``on_rows``: of ``qT = q.T``
        copied contiguous, returning ``qT`` as well); traced again with the trigonometry
        of just the block of joints it used if that is not all of them."""
        rows: range | None = None
        trig: list[_Trig] = []

        def kernel(q):
            qT = q.T.contiguous() if on_rows else q
            trig.append(_Trig(qT, rows))
            out = method(qT, trig[-1])
            return (out, qT) if on_rows else out

        graph = torch.fx.symbolic_trace(kernel)
        used = trig[-1].used
        if used != set(range(self.n_joints)):
            rows = range(min(used), max(used) + 1) if used else range(0)
            graph = torch.fx.symbolic_trace(kernel)
        # the rows of qT that no operation reads (a revolute joint's value enters through
        # its sine and cosine only): not split off on every call
        graph.graph.eliminate_dead_code(is_impure_node=_writes)
        graph.recompile()
        return graph

    @classmethod
    def from_chain(cls, chain: pk.SerialChain,
                   mimic: Mapping[str, tuple[str, float, float]] | None = None) -> FusedKernel:
        """Read the static transforms and axes that pytorch-kinematics stored.

        ``mimic`` maps each mimic joint of the chain to ``(joint, multiplier, offset)``:
        its value is ``multiplier * q[joint] + offset``, and it is not a column of ``q``.
        """
        mimic = dict(mimic or {})
        names = [n for n in chain.get_joint_parameter_names() if n not in mimic]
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
            leader, scale, shift = mimic.get(frame.joint.name, (frame.joint.name, 1.0, 0.0))
            joints.append(_Joint(names.index(leader), float(scale), float(shift),
                                 frame.joint.joint_type == "prismatic", rot,
                                 tuple(acc[:3, 3].tolist()), axis, *_rodrigues_terms(axis)))
            acc = torch.eye(4, dtype=torch.float64)
        return cls(joints, tuple(tuple(row) for row in acc[:3, :3].tolist()),
                   tuple(acc[:3, 3].tolist()), len(names))

    def _values(self, qT: torch.Tensor, trig: _Trig) -> tuple[list[_JointValue], torch.Tensor]:
        """Each joint's value, cosine and sine (in the order of :attr:`joints`), and a row
        of ``qT`` (the shape of every output row)."""
        q = qT.unbind(0)
        values = []
        for jt in self.joints:
            if jt.scale == 1.0 and jt.shift == 0.0:
                values.append(_JointValue(q[jt.index], lambda j=jt.index: trig(j)))
                continue
            x = lin([(jt.scale, q[jt.index]), (jt.shift, 1.0)])  # a mimic joint
            values.append(_JointValue(x) if jt.prismatic
                          else _JointValue(x, lambda x=x: _cos_sin(x)))
        return values, q[0]

    def _backward(self, values: Sequence[_JointValue],
                  record: bool) -> tuple[_Vec, list[_Vec]]:
        """End-to-root pass: end position, and (``record``) per joint its local end position.

        Only 3-vectors are rotated: ``v <- pos_j + rot_j @ Motion_j(q_j) @ v``; the
        recorded ``v`` of joint j is the end position in joint j's moving frame.
        """
        v: _Vec = list(self.tail_pos)
        local = []
        for jt, x in zip(reversed(self.joints), reversed(values), strict=True):
            if record:
                local.append(v)
            if jt.prismatic:
                v = [lin([(1.0, v[i]), (jt.axis[i], x.q)]) for i in range(3)]
            else:
                v = rotate(jt.alpha, jt.beta, jt.gamma, x.cos_sin, v)
            v = [lin([(1.0, vi), (1.0, pi)]) for vi, pi in zip(matvec(jt.rot, v), jt.pos,
                                                                 strict=True)]
        return v, local[::-1]

    def _forward(self, values: Sequence[_JointValue],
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
            pos = [lin([(1.0, pos[i])] + [(static_pos[k], rot[i][k]) for k in range(3)])
                   for i in range(3)]
            rot = [matvec(_transpose(static_rot), row) for row in rot]

        for jt, x in zip(self.joints, values, strict=True):
            apply_static(jt.rot, jt.pos)
            if record:
                frames.append(rot)
            if jt.prismatic:
                world_axis = [lin([(jt.axis[k], rot[i][k]) for k in range(3)])
                              for i in range(3)]
                pos = [lin([(1.0, pos[i]), (1.0, prod(world_axis[i], x.q))])
                       for i in range(3)]
            else:
                # rot <- rot @ Rot(q): row i of the product is Rot(q)^T @ row i, and
                # Rot(q)^T = alpha + beta cos q - gamma sin q.
                neg_gamma = tuple(tuple(-g for g in row) for row in jt.gamma)
                rot = [rotate(jt.alpha, jt.beta, neg_gamma, x.cos_sin, row) for row in rot]
        apply_static(self.tail_rot, self.tail_pos)
        return pos, rot, frames

    def _position(self, qT: torch.Tensor, trig: _Trig) -> torch.Tensor:
        """End-link position ``(3, M)`` of ``qT`` ``(n_joints, M)``."""
        values, like = self._values(qT, trig)
        v, _ = self._backward(values, record=False)
        if mode() == "buffered":  # each coordinate's last pass writes into its row
            out = qT.new_empty((3, qT.shape[1]))
            for i, vi in enumerate(v):
                materialize(vi, out=out[i])
            return out
        return torch.stack([materialize(vi, like) for vi in v])

    def _pose(self, qT: torch.Tensor, trig: _Trig) -> tuple[torch.Tensor, torch.Tensor]:
        """End-link position ``(3, M)`` and unit quaternion ``(4, M)`` (w, x, y, z), w >= 0."""
        values, like = self._values(qT, trig)
        pos, rot, _ = self._forward(values, record=False)
        m = [[materialize(x, like) for x in row] for row in rot]
        return torch.stack([materialize(p, like) for p in pos]), _matrix_to_quaternion(m)

    def _position_jacobian(self, qT: torch.Tensor,
                           trig: _Trig) -> tuple[torch.Tensor, torch.Tensor]:
        """End-link position ``(3, M)`` and position Jacobian ``(3, n_joints, M)``.

        The exact derivative of :meth:`position`: column j is ``R_j dMotion_j/dq_j v_j``
        with ``R_j`` the world rotation of joint j's frame and ``v_j`` the end position
        in its moving frame; ``dRot/dq = beta (-sin q) + gamma cos q``. (For orthonormal
        offsets and unit axes this is the geometric ``z_j x (p - o_j)``.) A mimic joint's
        column is added to its leader's, times its multiplier.
        """
        values, like = self._values(qT, trig)
        _, _, frames = self._forward(values, record=True)
        pos, local = self._backward(values, record=True)
        zeros = ((0.0,) * 3,) * 3
        cols: list[_Vec] = [[0.0, 0.0, 0.0] for _ in range(self.n_joints)]
        for jt, x, rot, v in zip(self.joints, values, frames, local, strict=True):
            if jt.prismatic:
                w: _Vec = list(jt.axis)
            else:
                neg_beta = tuple(tuple(-b for b in row) for row in jt.beta)
                w = rotate(zeros, jt.gamma, neg_beta, x.cos_sin, v)
            col = [lin([(1.0, prod(rot[i][k], w[k])) for k in range(3)]) for i in range(3)]
            cols[jt.index] = [lin([(1.0, a), (jt.scale, b)])
                              for a, b in zip(cols[jt.index], col, strict=True)]
        jac = torch.stack([torch.stack([materialize(col[i], like) for col in cols])
                           for i in range(3)])
        return torch.stack([materialize(p, like) for p in pos]), jac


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


class PkKernel:
    """The same interface as :class:`FusedKernel`, evaluated by pytorch-kinematics.

    ``mimic`` as in :meth:`FusedKernel.from_chain`: pk's chain has a parameter per
    movable joint, mimic joints included; ``q`` is expanded to them.
    """

    def __init__(self, chain: pk.SerialChain,
                 mimic: Mapping[str, tuple[str, float, float]] | None = None):
        self.chain = chain
        mimic = dict(mimic or {})
        all_names = chain.get_joint_parameter_names()
        names = [n for n in all_names if n not in mimic]
        # pk's parameters = expand @ q + shift; expand (n_pk, n), shift (n_pk, 1)
        expand = torch.zeros(len(all_names), len(names), dtype=torch.float64)
        shift = torch.zeros(len(all_names), 1, dtype=torch.float64)
        for i, name in enumerate(all_names):
            leader, scale, offset = mimic.get(name, (name, 1.0, 0.0))
            expand[i, names.index(leader)] = scale
            shift[i] = offset
        self.expand = None if not mimic else expand
        self.shift = shift

    def _params(self, qT: torch.Tensor) -> torch.Tensor:
        """pk's ``(M, n_pk)`` joint parameters of ``qT`` ``(n_joints, M)``."""
        if self.expand is None:
            return qT.T
        expand, shift = (x.to(qT) for x in (self.expand, self.shift))
        return (expand @ qT + shift).T

    def _matrix(self, qT: torch.Tensor) -> torch.Tensor:
        return self.chain.forward_kinematics(self._params(qT)).get_matrix()  # (M, 4, 4)

    def position(self, qT: torch.Tensor) -> torch.Tensor:
        return self._matrix(qT)[:, :3, 3].T

    def pose(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mat = self._matrix(qT)
        quat = pk.matrix_to_quaternion(mat[:, :3, :3])
        quat = torch.where(quat[:, :1] < 0, -quat, quat)
        return mat[:, :3, 3].T, quat.T

    def position_jacobian(self, qT: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        jac, mat = self.chain.jacobian(self._params(qT), ret_eef_pose=True)  # (M, 6, n_pk)
        jac = jac[:, :3]
        if self.expand is not None:
            jac = jac @ self.expand.to(jac)  # (M, 3, n): d params / d q by the chain rule
        return mat[:, :3, 3].T, jac.permute(1, 2, 0)
