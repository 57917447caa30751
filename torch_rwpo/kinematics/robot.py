"""Batched, differentiable kinematics of a serial robot chain loaded from URDF or MJCF.

:class:`Kinematics` validates a URDF (:mod:`~torch_rwpo.kinematics.description`, see
:meth:`Kinematics.from_urdf`) or an MJCF file (:mod:`~torch_rwpo.kinematics.mjcf`, see
:meth:`Kinematics.from_mjcf`; :meth:`Kinematics.from_file` tells them apart; the loading
itself is in :mod:`~torch_rwpo.kinematics.loading`), builds its chain with
pytorch-kinematics (``pk``), and
evaluates the chain with a *fused kernel* generated from that chain
(:mod:`~torch_rwpo.kinematics.fused`, which also says how precise it is) or with pk's own
functions. Its inverse kinematics is damped least squares (:mod:`~torch_rwpo.kinematics.ik`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import pytorch_kinematics as pk
import torch
from torch import nn

from torch_rwpo._checks import (
    as_tensor,
    check_finite,
    check_int,
    check_last_dims,
    check_positive,
    check_to_arguments,
    in_functorch_transform,
)
from torch_rwpo.compiling import CompiledOrEager
from torch_rwpo.kinematics.description import Mimic
from torch_rwpo.kinematics.frames import LinkFrames
from torch_rwpo.kinematics.fused import FusedKernel, PkKernel
from torch_rwpo.kinematics.ik import InverseResult, damped_least_squares
from torch_rwpo.kinematics.loading import load_file, load_mjcf, load_urdf
from torch_rwpo.kinematics.source import RobotSource

__all__ = ["IIWA14_HOME", "IIWA14_URDF", "Kinematics"]

#: The built-in KUKA LBR iiwa 14 R820 description, package data of ``torch_rwpo``
#: (``torch_rwpo/robots/iiwa14/``): found by every install, editable or not.
#:
#: :meta hide-value:
IIWA14_URDF = Path(__file__).resolve().parents[1] / "robots" / "iiwa14" / "iiwa14.urdf"

#: A bent, non-singular configuration of the iiwa 14 (rad): the default start of
#: :meth:`Kinematics.inverse` for :meth:`Kinematics.iiwa14`.
IIWA14_HOME = (0.0, math.radians(30), 0.0, math.radians(-60), 0.0, math.radians(30), 0.0)

_BACKENDS = ("fused", "pk")
_COMPILE_MODES = ("auto", "always", "never")


def _mimic_limits(chain: pk.SerialChain, names: Sequence[str],
                  mimic: Mapping[str, Mimic]) -> tuple[list[float], list[float]]:
    """``(lower, upper)`` of the independent joints ``names``: their own limits, narrowed
    so that every mimic joint stays within its own."""
    all_names = chain.get_joint_parameter_names()
    lo_all, hi_all = (dict(zip(all_names, v, strict=True)) for v in chain.get_joint_limits())
    lower, upper = [lo_all[n] for n in names], [hi_all[n] for n in names]
    for joint, (leader, scale, offset) in mimic.items():
        if scale == 0.0:
            continue
        bounds = sorted(((lo_all[joint] - offset) / scale, (hi_all[joint] - offset) / scale))
        i = list(names).index(leader)
        lower[i], upper[i] = max(lower[i], bounds[0]), min(upper[i], bounds[1])
    return lower, upper


class Kinematics(nn.Module):
    """Batched forward and inverse kinematics of a serial chain.

    Build it with :meth:`from_file` (:meth:`from_urdf`, :meth:`from_mjcf`) or
    :meth:`iiwa14`; the constructor takes a chain that pytorch-kinematics already built.
    Every method accepts any leading batch dims.

    Inputs are converted to the module's dtype and device (those of its buffers, set at
    construction and changed with ``.to()``), and results are returned in them: a float64
    ``q`` on a float32 chain is evaluated in float32. Gradients flow through
    :meth:`position`, :meth:`pose` and :meth:`jacobian`, always through the eager kernel
    (``compile_mode`` compiles only calls that need no gradient; a ``torch.compile``-d
    caller traces the eager kernel into its own graph, backward included).
    :meth:`position` and :meth:`pose` also run under ``torch.func`` transforms (``vmap``,
    ``grad``, ``jacrev``), eagerly and without the finiteness check of their input
    (``vmap`` refuses the data-dependent branch it needs); :meth:`inverse` does not.

    Parameters
    ----------
    chain : pytorch_kinematics.SerialChain
        The chain; its static transforms and axes are read once into the fused kernel.
    backend : {"fused", "pk"}
        ``"fused"``: the fused kernel of this module (the fast path). ``"pk"``:
        pytorch-kinematics' own ``forward_kinematics`` and ``jacobian`` (a reference).
    compile_mode : {"auto", "always", "never"}
        When the fused kernel runs under ``torch.compile``: ``"auto"`` once it pays off,
        ``"always"`` for every batch that needs no gradient, ``"never"``. ``"auto"``
        compiles a kernel for float32 batches of at least ``compile_min_batch``
        configurations whose ``q`` needs no gradient, after that kernel has evaluated
        ``compile_after`` configurations of such batches eagerly: a compilation costs
        seconds, about what the eager kernel spends on that many configurations, so a
        single run (the iiwa recipe maps about 10^7) never waits for one, and a long
        process spends at most twice what compiling from the start would have. Float64
        batches run eagerly, where compiling does not pay (docs/performance.md). Calls
        that need gradients always run eagerly. If compiling fails, a warning is issued
        and the eager kernel is used from then on.
    compile_min_batch : int
        Smallest batch that ``"auto"`` compiles.
    compile_after : int
        Configurations that ``"auto"`` evaluates eagerly (per kernel, in batches it would
        compile) before it compiles; 0 compiles the first such batch.
    home : sequence of float, optional
        ``(n_joints,)`` default start of :meth:`inverse`; the middle of the joint limits
        (0 where a joint is unlimited) by default.
    mimic : mapping, optional
        Mimic joints of the chain: ``{joint: (leader, multiplier, offset)}``, the joint's
        value is ``multiplier * q[leader] + offset`` with ``leader`` a chain joint that is
        no mimic. Mimic joints are not coordinates of ``q``; the leader's limits are
        narrowed to keep each mimic joint within its own.
    source : RobotSource, optional
        The description file the chain comes from (set by :meth:`from_file`); the MuJoCo
        check (:mod:`torch_rwpo.sim`) builds its model from it.

    Attributes
    ----------
    lower, upper : torch.Tensor
        ``(n_joints,)`` buffers, joint position limits (-inf/inf where unlimited).
    home : torch.Tensor
        ``(n_joints,)`` buffer, the default start of :meth:`inverse`.
    source : RobotSource or None
        The description file and chain ends it was loaded from.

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
                 compile_after: int = 200_000_000, home: Sequence[float] | None = None,
                 mimic: Mapping[str, tuple[str, float, float]] | None = None,
                 source: RobotSource | None = None):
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
        self.compile_after = check_int(compile_after, "compile_after", minimum=0)
        self._eager_work: dict[str, int] = {}  # configurations "auto" ran eagerly, per kernel
        if source is not None and not isinstance(source, RobotSource):
            raise TypeError(f"source must be a RobotSource or None, got "
                            f"{type(source).__name__}")
        self.source = source
        self._chain = chain
        self._mimic = self._check_mimic(chain, mimic)
        self._joint_names = tuple(n for n in chain.get_joint_parameter_names()
                                  if n not in self._mimic)
        if not self._joint_names:
            raise ValueError("the chain has no movable joints")
        lower, upper = (torch.as_tensor(v, dtype=chain.dtype, device=chain.device)
                        for v in _mimic_limits(chain, self._joint_names, self._mimic))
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
        self._kernel = (FusedKernel.from_chain(chain, self._mimic) if backend == "fused"
                        else PkKernel(chain, self._mimic))
        self._compiled: dict[tuple[str, bool], CompiledOrEager] = {}  # (kind, on rows)
        self.end_link = chain.get_frame_names(exclude_fixed=False)[-1]
        self.root_link = chain.get_frame_names(exclude_fixed=False)[0]

    @staticmethod
    def _check_mimic(chain: pk.SerialChain, mimic) -> dict[str, Mimic]:
        if mimic is None:
            return {}
        if not isinstance(mimic, Mapping):
            raise TypeError(f"mimic must be a mapping {{joint: (leader, multiplier, offset)}}, "
                            f"got {type(mimic).__name__}")
        names = chain.get_joint_parameter_names()
        checked = {}
        for joint, rule in mimic.items():
            try:
                leader, scale, offset = rule
                rule = Mimic(str(leader), float(scale), float(offset))
            except (TypeError, ValueError) as err:
                raise TypeError(f"mimic[{joint!r}] must be (leader, multiplier, offset), got "
                                f"{rule!r}") from err
            if joint not in names or rule.joint not in names or rule.joint in mimic:
                raise ValueError(f"mimic[{joint!r}] = {tuple(rule)}: the joint and its leader "
                                 f"must be movable joints of the chain, the leader no mimic "
                                 f"(chain joints: {', '.join(names)})")
            if not (math.isfinite(rule.multiplier) and math.isfinite(rule.offset)):
                raise ValueError(f"mimic[{joint!r}] must have a finite multiplier and "
                                 f"offset, got {tuple(rule)}")
            checked[joint] = rule
        return checked

    # ---------------------------------------------------------------- construction

    @classmethod
    def from_file(cls, path: str | Path, end_link: str, *, root_link: str | None = None,
                  **kwargs) -> Kinematics:
        """Load the serial chain from ``root_link`` to ``end_link`` of a URDF or MJCF file.

        The format is the file's root element (``<robot>``: :meth:`from_urdf`,
        ``<mujoco>``: :meth:`from_mjcf`; see
        :func:`~torch_rwpo.kinematics.source.description_format`).

        Parameters
        ----------
        path : str or Path
            The description file.
        end_link, root_link : str
            See :meth:`from_urdf` and :meth:`from_mjcf`.
        **kwargs
            Their keyword arguments (``dtype``, ``device``, ``backend``, ...).

        Returns
        -------
        Kinematics
        """
        return load_file(cls, path, end_link, root_link=root_link, **kwargs)

    @classmethod
    def from_urdf(cls, path: str | Path, end_link: str, *, root_link: str | None = None,
                  dtype: torch.dtype = torch.float32, device: torch.device | str | None = None,
                  backend: str = "fused", **kwargs) -> Kinematics:
        """Load the serial chain from ``root_link`` to ``end_link`` of a URDF file.

        The file is validated first: well-formed XML; names (present, unique); joint
        types; every number of its links, joints and materials (``<origin>``, ``<axis>``,
        ``<limit>``, ``<mimic>``, inertial and geometry values: the right count of finite
        numbers, sizes and masses not negative, ``lower <= upper``); the elements they
        require; the tree (every joint names existing links, one parent per link, no
        kinematic cycle, one root); and the mimic joints (each follows an existing movable
        joint, no cycles). Everything else a URDF may carry (``<transmission>``,
        ``<gazebo>``, ``<ros2_control>``, other extensions) is ignored, and mesh files are
        not loaded (``package://`` paths need no ROS). pytorch-kinematics then builds the
        chain from the links and joints alone (its offsets and axes then set to the
        file's numbers in float64, :mod:`~torch_rwpo.kinematics.offsets`), with two
        departures of pk from the URDF
        specification corrected: a movable joint without ``<axis>`` turns about
        (1, 0, 0), not pk's (0, 0, 1), and a continuous joint is unlimited even if it
        has a ``<limit>`` (pk would read lower = upper = 0).

        Mimic joints off the chain are ignored. A mimic joint on the chain follows its
        leader, ``q = multiplier * q_leader + offset`` (``mimic`` of :class:`Kinematics`),
        if the leader is on the chain too; otherwise the chain is refused (its pose would
        depend on a joint it does not have).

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
            Device of the chain and of every result (CPU by default); one this machine or
            this torch does not have is a ValueError listing the available devices (also
            in :meth:`to`).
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
            If ``path`` is not a regular file (a named pipe, a directory, ...), the file
            is not a valid URDF, has unsupported joints, ``end_link`` or
            ``root_link`` is not one of its links (the message lists the links), or the
            chain between them has no movable joint or a mimic joint whose leader is off
            the chain, or an offset is too large for ``dtype``. The message is one line;
            it names the file, and the line and element of each problem found (up to
            six).
        """
        return load_urdf(cls, path, end_link, root_link=root_link, dtype=dtype, device=device,
                         backend=backend, **kwargs)

    @classmethod
    def from_mjcf(cls, path: str | Path, end_link: str, *, root_link: str | None = None,
                  dtype: torch.dtype = torch.float32, device: torch.device | str | None = None,
                  backend: str = "fused", **kwargs) -> Kinematics:
        """Load the serial chain from ``root_link`` to ``end_link`` of an MJCF file.

        MuJoCo reads the file (includes, defaults, frames, compiler options as MuJoCo
        resolves them); pytorch-kinematics' MJCF chain builder builds the chain from
        MuJoCo's compiled kinematic tree, so the chain has the numbers MuJoCo simulates
        (:mod:`~torch_rwpo.kinematics.mjcf` says what is checked and what is left out),
        in float64 (:mod:`~torch_rwpo.kinematics.offsets`). ``q`` is MuJoCo's ``qpos``: a
        joint with ``ref`` is in the pose the file writes at ``q = ref``. Mesh and texture
        files need not exist; a primitive geom that fits its size to an absent mesh and
        gives none of its own is left out, with a warning naming it. Joints that MuJoCo
        leaves unlimited are unlimited. Needs MuJoCo (the optional extra ``sim``).

        Parameters
        ----------
        path : str or Path
            The MJCF file.
        end_link : str
            The body, or site, whose pose the chain computes.
        root_link : str, optional
            The body at the base of the chain (results are in its frame); the world body by
            default.
        dtype, device, backend, **kwargs
            As for :meth:`from_urdf`.

        Returns
        -------
        Kinematics

        Raises
        ------
        FileNotFoundError
            If ``path`` does not exist.
        ValueError
            If the file, or a file it includes, is not a regular file (a named pipe, ...;
            refused before it is read), MuJoCo cannot read the file, ``end_link`` or
            ``root_link`` is not one of its bodies (or sites; the message lists them), the
            chain has no movable joint, or a chain body has what pytorch-kinematics cannot
            represent (several joints, a ball or free joint, a joint off the body's
            origin). The message is one line; it names the file, the line and the element.
        ImportError
            If MuJoCo is not installed.
        """
        return load_mjcf(cls, path, end_link, root_link=root_link, dtype=dtype, device=device,
                         backend=backend, **kwargs)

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

    def to(self, *args, **kwargs) -> Kinematics:
        """``nn.Module.to``, with the device checked first (``check_device``)."""
        check_to_arguments(args, kwargs, "Kinematics")
        return super().to(*args, **kwargs)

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

    def link_frames(self) -> LinkFrames:
        """Forward kinematics of every link of the chain, on joint-major ``(n_joints, M)``
        configurations (:class:`~torch_rwpo.kinematics.frames.LinkFrames`), in the chain's
        float64 numbers and with this module's mimic joints."""
        return LinkFrames(self._chain, self._mimic)

    @property
    def n_joints(self) -> int:
        """Number of movable joints (mimic joints excluded): the last dim of ``q``."""
        return len(self._joint_names)

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in the order of the last dim of ``q``."""
        return list(self._joint_names)

    @property
    def mimic(self) -> dict[str, Mimic]:
        """The chain's mimic joints: ``{joint: Mimic(leader, multiplier, offset)}``."""
        return dict(self._mimic)

    @property
    def joint_limits(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(lower, upper)``, each ``(n_joints,)``: joint position limits."""
        return self.lower, self.upper

    @property
    def velocity_limits(self) -> torch.Tensor:
        """``(n_joints,)`` the largest joint speed ``|dq/dt|`` the robot file allows.

        From a URDF's ``<limit velocity=...>`` (rad/s, or m/s for a prismatic joint),
        narrowed so that every mimic joint stays within its own (``|multiplier| *
        |dq_leader/dt|``). inf where the file gives none: a continuous joint without a
        ``<limit>``, a ``velocity="0"`` (which files write for "unspecified"), and every
        joint of an MJCF file, which has no velocity limits (give your own values to
        :func:`torch_rwpo.timing.shortest_duration` or
        :class:`torch_rwpo.objectives.DerivativeLimits` then).
        """
        return self._rate_limits(self._chain.get_joint_velocity_limits(), narrow=True)

    @property
    def effort_limits(self) -> torch.Tensor:
        """``(n_joints,)`` the largest joint effort (N m, or N for a prismatic joint) of a
        URDF's ``<limit effort=...>``; inf where the file gives none (as
        :attr:`velocity_limits`). Not checked by torch_rwpo, which has no dynamics."""
        return self._rate_limits(self._chain.get_joint_effort_limits(), narrow=False)

    def _rate_limits(self, bounds: tuple[list[float], list[float]], *, narrow: bool
                     ) -> torch.Tensor:
        """Symmetric limits ``(n_joints,)`` of the chain's ``(low, high)`` per joint; 0 and
        missing as inf; with ``narrow``, leaders narrowed by their mimic joints."""
        every = {name: abs(high) if high != 0 else math.inf for name, high in
                 zip(self._chain.get_joint_parameter_names(), bounds[1], strict=True)}
        limits = [every[name] for name in self._joint_names]
        for joint, (leader, scale, _) in self._mimic.items():
            if narrow and scale != 0.0:
                i = self._joint_names.index(leader)
                limits[i] = min(limits[i], every[joint] / abs(scale))
        return torch.tensor(limits, dtype=self.dtype, device=self.device)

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
        # one cheap reduction, read as a Python number (torch.isfinite of the sum costs
        # four more operations); the elementwise check (and its message) only if it fails,
        # which includes the harmless case of a sum that overflows. Skipped inside a
        # torch.compile-d caller (RWPO(compile=True)), where it would break the graph, and
        # under torch.func transforms, where vmap refuses data-dependent control flow.
        if (not torch.compiler.is_compiling() and not in_functorch_transform()
                and not math.isfinite(float(q.detach().sum()))):
            check_finite(q, name)
        return q

    def _run(self, kind: str, qT: torch.Tensor, *, auto: bool = True):
        """Evaluate kernel method ``kind`` on joint-major ``qT`` ``(n_joints, M)`` of any
        strides (a view of the caller's batch: the transpose of a row-major ``(M,
        n_joints)`` one costs no copy where the kernel reads it as it is).

        ``auto=False`` marks a one-off computation: ``compile_mode="auto"`` runs it eagerly.
        """
        if self.backend != "fused":
            return getattr(self._kernel, kind)(qT.contiguous())
        if in_functorch_transform():  # vmap cannot batch the eager kernel's in-place ops
            return self._kernel.variant(kind, "functional")(qT.contiguous())
        if torch.compiler.is_compiling():
            # traced into a compiled caller (RWPO(compile=True)): the kernel becomes part
            # of that graph, and the eager-work counter stays untouched (dynamo would guard
            # on its value and recompile the caller on every call)
            return getattr(self._kernel, kind)(qT.contiguous())
        if self._wants_compile(kind, qT, auto):
            return self._compiled_kernel(kind, qT)
        if (kind == "position" and not qT.is_contiguous() and not self._kernel.reads_rows
                and not (qT.requires_grad and torch.is_grad_enabled())):
            # the same operations, written into buffers, on the rows of qT as they are:
            # its trigonometry gathers them (no copy of the batch)
            return self._kernel.variant(kind, "buffered").forward(qT)
        # the traced graph's forward itself, without the Module call around it (hooks, the
        # wrapper that formats errors in generated code): a fixed cost per call
        # (docs/performance.md)
        return getattr(self._kernel, kind).forward(qT.contiguous())

    def _compiled_kernel(self, kind: str, qT: torch.Tensor):
        """Kernel ``kind`` through ``torch.compile``, compiled on first use: one graph
        for contiguous ``qT``, one for the transpose of a row-major batch, which
        transposes it inside the graph (in tiles of the kernel's own loop; the kernel's
        ``"on_rows"`` variant)."""
        rows = qT.shape[1] > 1 and qT.stride() == (1, self.n_joints)
        key = (kind, rows)
        compiled = self._compiled.get(key)
        if compiled is None:
            kernel = self._kernel.variant(kind, "on_rows" if rows else "eager")
            # the warning points at the user of the public method that called _run
            compiled = self._compiled[key] = CompiledOrEager(
                kernel, what="the kinematics kernel", fullgraph=True, dynamic=True,
                stacklevel=4)
        # one graph per kernel and layout in every context: dynamo guards on the grad
        # mode, on the dispatch keys (inference mode, and a copy made in it is an
        # inference tensor), on requires_grad and on whether an input is a view (its
        # base), so the call runs under one grad mode outside inference mode on a tensor
        # that is no view. Only calls that need no gradient get here (_wants_compile), so
        # the bits are those of a call in the caller's context; an inference tensor the
        # caller made (RWPO's updates) still differs in its dispatch keys and gets a
        # graph of its own.
        with torch.inference_mode(False), torch.no_grad():
            out = compiled((qT.T if rows else qT.contiguous()).detach())
        return out[0] if rows else out

    @property
    def _compile_failed(self) -> bool:
        """Whether a kernel failed to compile: then every kernel runs eagerly."""
        return any(compiled.failed for compiled in self._compiled.values())

    def _wants_compile(self, kind: str, qT: torch.Tensor, auto: bool) -> bool:
        if self.compile_mode == "never" or self._compile_failed:
            return False
        if qT.requires_grad and torch.is_grad_enabled():
            return False
        if self.compile_mode == "always" or any(k == kind for k, _ in self._compiled):
            return True
        if not (auto and qT.dtype != torch.float64 and qT.shape[1] >= self.compile_min_batch):
            return False
        done = self._eager_work.get(kind, 0)
        if done >= self.compile_after:
            return True
        self._eager_work[kind] = done + qT.shape[1]
        return False

    def _joint_major(self, q: torch.Tensor) -> torch.Tensor:
        """``(..., n_joints)`` -> ``(n_joints, M)``, a view: contiguous where ``q`` is
        joint-major (the trajectories of :func:`~torch_rwpo.basis.weights_to_trajectory`),
        the transpose of a row-major ``(M, n_joints)`` where ``q`` is contiguous (a copy
        only where ``q`` is neither); :meth:`_run` reads either."""
        return q.reshape(-1, self.n_joints).T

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
            ``(..., 3)`` positions (m); differentiable with respect to ``q``. A view of
            the kernel's ``(3, M)`` output, coordinate-major (``.movedim(-1, 0)`` is
            contiguous; copying it would cost about as much as the kernel). ``q`` costs no
            copy on the way in if it is joint-major (``q.movedim(-1, 0)`` contiguous), as
            the trajectories of :func:`~torch_rwpo.basis.weights_to_trajectory` are, or
            contiguous (row-major: the kernel reads it through its transpose, eagerly
            where no gradient is needed and compiled); other layouts are copied once.

        Raises
        ------
        ValueError
            If the last dim of ``q`` is not ``n_joints`` or ``q`` is not finite.
        """
        q = self._as_q(q, "q", joint_major=False)
        out = self._run("position", self._joint_major(q))  # (3, M)
        return out.reshape(3, *q.shape[:-1]).movedim(0, -1)

    #: Positions are in metres (URDF and MJCF lengths): a via point through this map prints
    #: its distances in mm (:mod:`torch_rwpo.units`).
    position.unit = "m"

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
        flat = qT.reshape(self.n_joints, -1)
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
        return pos.reshape(3, *batch).movedim(0, -1), quat.reshape(4, *batch).movedim(0, -1)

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
        pos, quat = self._run("pose", qT.reshape(self.n_joints, -1))
        batch = qT.shape[1:]
        return pos.reshape(3, *batch), quat.reshape(4, *batch)

    def jacobian(self, q) -> torch.Tensor:
        """Position Jacobian ``d position / d q`` of the end link (analytic).

        The fused backend evaluates the exact derivative of its position kernel in one
        pass; ``backend="pk"`` returns the position rows of pytorch-kinematics' geometric
        Jacobian (the two agree to rounding for chains read from files, whose float64
        offsets are orthonormal and axes unit to rounding; to ~1e-8 for a chain of pk's own
        parsers, whose float32-rounded ones are not exactly).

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
        with torch.no_grad():
            qT, dist = damped_least_squares(
                lambda qT: self._run("position_jacobian", qT, auto=False),
                target.reshape(-1, 3).T, self._joint_major(self.clamp(q_start)).contiguous(),
                self.lower[:, None], self.upper[:, None], iterations=iterations,
                damping=lam0, tol=tol)
        return InverseResult(qT.T.reshape(*batch, n), dist.reshape(batch))
