"""Bad input at the public boundary: one row per (entry point, bad input).

Every row expects a ValueError / TypeError / FileNotFoundError whose message names the
argument (and, for shapes, the expected and the received shape), never an IndexError, a
KeyError, a ZeroDivisionError or a raw torch message. docs/errors.md lists these rows.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from optional_deps import require

import torch_rwpo
from torch_rwpo import RWPO, ProMP, SigmoidRelevance, ViaPoint, sim
from torch_rwpo import basis as B
from torch_rwpo import demos as D
from torch_rwpo import objectives as O
from torch_rwpo import plotting as P
from torch_rwpo import relevance as R
from torch_rwpo import rwr as W
from torch_rwpo import tables as TB
from torch_rwpo.kinematics import conditioning as TS
from torch_rwpo.promp import cov_sqrt
from torch_rwpo.runs import files as F
from torch_rwpo.runs import results as RS
from torch_rwpo.tasks import scenarios as SC
from torch_rwpo.tasks.iiwa import iiwa_ik_rwpo, iiwa_promp, iiwa_table_scenario

PACKAGE = Path(torch_rwpo.__file__).resolve().parent  # where every error is raised

NAN = float("nan")


def _demos(n=4, steps=20, dtype=torch.float32):
    t = torch.linspace(0, 1, steps, dtype=dtype)[:, None]
    return [torch.cat([t, t**2], -1) + 0.01 * i for i in range(n)]


@functools.cache
def fx() -> SimpleNamespace:
    """Small shared objects, built once (lazily, so collecting the tests costs nothing)."""
    from torch_rwpo.kinematics import Kinematics
    from torch_rwpo.rwpo import RWPO

    promp = ProMP(2, 3).fit(_demos())
    promp64 = ProMP(2, 3, dtype=torch.float64).fit(_demos(dtype=torch.float64))
    opt = RWPO(promp64, [ViaPoint(torch.tensor([0.5, 0.25], dtype=torch.float64))],
               samples=8, n_steps=20, relevance="uniform",
               generator=torch.Generator().manual_seed(0))
    kin = Kinematics.iiwa14(dtype=torch.float64)
    joint_promp = ProMP(7, 3, cov_floor=1e-2, dtype=torch.float64).fit(
        [torch.zeros(10, 7, dtype=torch.float64) + 0.01 * i for i in range(3)])
    return SimpleNamespace(promp=promp, promp64=promp64, result=opt.run(2), kin=kin, opt=opt,
                           vp64=ViaPoint(torch.tensor([0.5, 0.25], dtype=torch.float64)),
                           joint_promp=joint_promp,
                           psi=B.gaussian_basis(torch.linspace(0, 1, 10), 4),
                           vp=ViaPoint(torch.tensor([1.0, 0.0])),
                           scenario=SC.cartesian_scenario(3, n_demos=3))


def _far_iiwa_scenario():
    f = fx()
    demos = [torch.zeros(20, 7) + 0.01 * i for i in range(3)]
    return SC.Scenario("far", demos, torch.tensor([[100.0, 0.0, 0.5]] * 3), (0.0, None, 1.0),
                       f.kin.position)


def _ev(w):  # an evaluate of two objectives: (R, N) -> (2, R)
    return torch.stack([w.sum(-1), w[..., 0]])


def _file(tmp_path, name, data):
    path = tmp_path / name
    if isinstance(data, bytes):
        path.write_bytes(data)
    elif isinstance(data, str):
        path.write_text(data)
    elif name.endswith(".npz"):
        np.savez(path, **data)
    else:
        np.save(path, data)
    return path


# (id, call(tmp_path), exception, message regex). The comment after a row says what the
# call raised before the boundary checks (where it was not already clean).
CASES = [
    # ------------------------------------------------------------------ basis
    ("default_width-zero", lambda _: B.default_width(0), ValueError,
     r"n_basis must be >= 1, got 0"),  # ZeroDivisionError
    ("default_width-float", lambda _: B.default_width(2.5), TypeError,
     r"n_basis must be an int, got float 2.5"),  # silently a width
    ("phase-int-dtype", lambda _: B.phase(5, dtype=torch.int64), TypeError,
     r"dtype must be a floating torch.dtype"),
    ("gaussian_basis-nan", lambda _: B.gaussian_basis(torch.tensor([NAN, 0.5]), 3), ValueError,
     r"z must be finite, but 1 entries"),  # NaN basis
    ("gaussian_basis-complex",
     lambda _: B.gaussian_basis(torch.zeros(3, dtype=torch.complex64), 3), TypeError,
     r"z must be a real floating tensor"),  # NotImplementedError
    ("gaussian_basis-width-str", lambda _: B.gaussian_basis(torch.zeros(3), 3, width="a"),
     TypeError, r"width must be a number, got str 'a'"),
    ("gaussian_basis-width-bool", lambda _: B.gaussian_basis(torch.zeros(3), 3, width=True),
     TypeError, r"width must be a number, got bool True"),  # a width of 1
    ("block_basis-1d", lambda _: B.block_basis(torch.zeros(4), 2), ValueError,
     r"psi must have shape \(\.\.\., T, K\) \(at least 2 dims\), got \(4,\)"),  # IndexError
    ("block_basis-n_dofs", lambda _: B.block_basis(fx().psi, -1), ValueError,
     r"n_dofs must be >= 1, got -1"),  # RuntimeError
    ("weights_to_trajectory-last-dim", lambda _: B.weights_to_trajectory(torch.zeros(7), fx().psi),
     ValueError, r"w must have shape \(\.\.\., D\*K\) .* K = 4 .* got \(7,\)"),  # RuntimeError
    ("weights_to_trajectory-0d", lambda _: B.weights_to_trajectory(torch.tensor(1.0), fx().psi),
     ValueError, r"w must have shape \(\.\.\., D\*K\).*got \(\)"),  # IndexError
    ("weights_to_trajectory-psi-1d",
     lambda _: B.weights_to_trajectory(torch.zeros(8), torch.zeros(4)), ValueError,
     r"psi must have shape \(T, K\)"),
    ("weights_to_trajectory-mixed-dtype",
     lambda _: B.weights_to_trajectory(torch.zeros(8, dtype=torch.float64), fx().psi), TypeError,
     r"w \(torch.float64\) and psi \(torch.float32\) must have the same"),  # RuntimeError
    # ------------------------------------------------------------------ ProMP
    ("cov_sqrt-1d", lambda _: cov_sqrt(torch.ones(3)), ValueError,
     r"cov must have shape \(\.\.\., N, N\), got \(3,\)"),  # RuntimeError
    ("cov_sqrt-nan", lambda _: cov_sqrt(torch.full((2, 2), NAN)), ValueError,
     r"cov must be finite"),  # NaN result
    ("cov_sqrt-asymmetric", lambda _: cov_sqrt(torch.tensor([[2.0, 1.0], [0.0, 2.0]])),
     ValueError, r"cov must be symmetric, its largest asymmetry is 1 \(largest entry 2\)"),
    # accepted: L L^T was off by 1
    ("cov_sqrt-indefinite", lambda _: cov_sqrt(torch.diag(torch.tensor([1.0, -1.0]))),
     ValueError, r"cov must be positive semi-definite, but its smallest eigenvalue is -1"),
    ("ProMP-batch_shape-negative", lambda _: ProMP(2, 3, batch_shape=(-1,)), ValueError,
     r"batch_shape\[0\] must be >= 1, got -1"),  # RuntimeError
    ("ProMP-batch_shape-int", lambda _: ProMP(2, 3, batch_shape=3), TypeError,
     r"batch_shape must be a sequence of ints"),
    ("ProMP-int-dtype", lambda _: ProMP(2, 3, dtype=torch.int64), TypeError,
     r"dtype must be a floating torch.dtype"),  # integer buffers
    ("ProMP.fit-empty", lambda _: ProMP(2, 3).fit([]), ValueError,
     r"demos must hold at least one demonstration"),
    ("ProMP.fit-empty-tensor", lambda _: ProMP(2, 3).fit(torch.zeros(0, 10, 2)), ValueError,
     r"demos must hold at least one demonstration"),
    ("ProMP.fit-zero-length", lambda _: ProMP(2, 3).fit([_demos()[0], torch.zeros(0, 2)]),
     ValueError, r"demos\[1\] must have at least T_i = 2 time steps, got 0"),
    ("ProMP.fit-wrong-D", lambda _: ProMP(2, 3).fit([torch.zeros(10, 3)] * 2), ValueError,
     r"demos\[0\] must have shape \(T_i, D\) = \(T_i, 2\), got \(10, 3\)"),
    ("ProMP.fit-complex",
     lambda _: ProMP(2, 3).fit([torch.zeros(10, 2, dtype=torch.complex64)] * 2), TypeError,
     r"demos\[0\] must be a real floating tensor"),
    ("ProMP.fit-overflow-float32",
     lambda _: ProMP(2, 3, dtype=torch.float32).fit([d.double() * 1e30 for d in _demos()]),
     ValueError, r"overflow torch.float32; fit a float64 ProMP"),  # inf covariance
    ("ProMP.trajectory-nan", lambda _: fx().promp.trajectory(torch.full((6,), NAN), 10),
     ValueError, r"w must be finite"),  # NaN trajectory
    ("ProMP.trajectory-list-wrong-N", lambda _: fx().promp.trajectory([0.0] * 5, 10),
     ValueError, r"w must have shape \(\.\.\., N\) = \(\.\.\., 6\), got \(5,\)"),
    ("ProMP.sample_weights-generator", lambda _: fx().promp.sample_weights(2, generator="x"),
     TypeError, r"generator must be a torch.Generator or None, got str"),
    ("ProMP.log_prob-nan", lambda _: fx().promp.log_prob(torch.full((10, 2), NAN)), ValueError,
     r"y must be finite"),  # a torch.distributions support message
    ("ProMP.condition-duplicate-exact",
     lambda _: fx().promp64.condition([0.5, 0.5], torch.tensor([[0.0, 0.0], [1.0, 1.0]])),
     ValueError, r"exact via points cannot all be met: via point 0 \(phase 0.5, target \[0, 0\]"
     r"\) missed by 0.707 .*; via point 1 \(phase 0.5, target \[1, 1\]\) missed by 0.707 .*"
     r"conflict.*observation cov"),  # LinAlgError; the same target twice is met now
    ("ProMP.condition-no-variance",
     lambda _: fx().promp64.with_distribution(fx().promp64.mean, torch.zeros(6, 6)).condition(
         0.5, torch.ones(2)), ValueError,
     r"exact via points cannot all be met: via point 0 .* prior std there \[0, 0\]"),
    ("ProMP.with_distribution-asymmetric",
     lambda _: fx().promp.with_distribution(fx().promp.mean,
                                            torch.eye(6) + torch.diag(torch.ones(5), 1)),
     ValueError, r"cov must be symmetric, its largest asymmetry is 1"),  # accepted
    ("ProMP.with_distribution-negative",
     lambda _: fx().promp.with_distribution(fx().promp.mean, -torch.eye(6)), ValueError,
     r"cov must be positive semi-definite, but its diagonal has the negative variance -1"),
    ("ProMP.expand-negative", lambda _: fx().promp.expand(-1), ValueError,
     r"batch_shape\[0\] must be >= 1, got -1"),  # RuntimeError
    # sizes beyond any machine's memory (the n_basis = 100,000 needs 360 GB)
    ("ProMP-too-large", lambda _: ProMP(3, 1_000_000), ValueError,
     r"n_basis = 1000000: ProMP\(n_dofs=3, n_basis=1000000\)'s covariance of N = 3000000 "
     r"weights \(3000000 x 3000000, torch.float32\) would need 36 TB, more than the"),
    # RuntimeError: DefaultCPUAllocator: can't allocate memory
    ("ProMP-batch-too-large", lambda _: ProMP(3, 10, batch_shape=(10**10,)), ValueError,
     r"n_basis = 10: ProMP\(n_dofs=3, n_basis=10, batch_shape=\(10000000000,\)\)'s "
     r"covariance .* would need 37.2 TB"),
    ("ProMP-device-name", lambda _: ProMP(2, 3, device="gpu"), ValueError,
     r"device = 'gpu' is not a device name \(such as 'cpu', 'cuda'.*available: cpu"),
    # RuntimeError: Expected one of cpu, cuda, ipu, xpu, ... (30 names)
    ("ProMP-device-missing", lambda _: ProMP(2, 3, device="cuda:99"), ValueError,
     r"device = 'cuda:99': cuda:99 is not available here .*available: cpu"),  # AssertionError
    ("ProMP-device-index", lambda _: ProMP(2, 3, device=42), ValueError,
     r"device = 42.* not available.*available: cpu"),  # RuntimeError
    ("ProMP-device-type", lambda _: ProMP(2, 3, device=1.5), TypeError,
     r"device must be a torch.device or a str such as 'cpu' or 'cuda:0', got float 1.5"),
    ("ProMP.to-device", lambda _: ProMP(2, 3).to("tpu"), ValueError,
     r"ProMP.to: device = 'tpu' is not a device name"),  # RuntimeError
    ("ProMP.to-device-missing", lambda _: ProMP(2, 3).to(device="cuda:99"), ValueError,
     r"ProMP.to: device = 'cuda:99': cuda:99 is not available"),  # AssertionError
    # ------------------------------------------------------------------ demos
    ("synthetic_demos-lengths-int", lambda _: D.synthetic_demos(torch.eye(2), lengths=5),
     TypeError, r"lengths must be a pair \(min, max\) of ints >= 2, got 5"),
    ("synthetic_demos-overlap-str", lambda _: D.synthetic_demos(torch.eye(2), overlap="a"),
     TypeError, r"overlap must be a number, got str 'a'"),
    ("synthetic_demos-int-dtype", lambda _: D.synthetic_demos(torch.eye(2), dtype=torch.int64),
     TypeError, r"dtype must be a floating torch.dtype"),  # NotImplementedError
    ("synthetic_demos-no-dofs", lambda _: D.synthetic_demos(torch.zeros(2, 0)), ValueError,
     r"waypoints must have shape \(M, D\) with M >= 2, D >= 1, got \(2, 0\)"),
    ("synthetic_demos-generator", lambda _: D.synthetic_demos(torch.eye(2), generator=0),
     TypeError, r"generator must be a torch.Generator"),
    ("cut_demos-target-2d", lambda _: D.cut_demos(_demos(), torch.zeros(1, 2)), ValueError,
     r"target must have shape \(P,\) with P >= 1, got \(1, 2\)"),
    ("cut_demos-target-nan", lambda _: D.cut_demos(_demos(), torch.tensor([NAN, 0.0])),
     ValueError, r"target must be finite"),  # silently cut at step 0
    ("cut_demos-one-step", lambda _: D.cut_demos([torch.zeros(1, 2)], torch.zeros(2)),
     ValueError, r"demos\[0\] must have shape \(T_i, D\) with T_i >= 2, got \(1, 2\)"),
    ("cut_demos-nan-demo", lambda _: D.cut_demos([torch.full((5, 2), NAN)], torch.zeros(2)),
     ValueError, r"demos\[0\] must be finite"),  # NaN demonstration returned
    ("cut_demos-list-target", lambda _: D.cut_demos([[[0.0, 0.0], [1.0, 1.0]]], [0.5]),
     ValueError, r"demos\[0\] mapped to \(2, 2\), expected \(T_i, 1\) like target"),
    ("load_demos-path-none", lambda _: D.load_demos(None), TypeError,
     r"path must be a str or Path, got NoneType"),
    ("load_demos-zero-steps", lambda t: D.load_demos(_file(t, "a.npy", np.zeros((3, 0, 2)))),
     ValueError, r"a.npy: demo 0 must have shape \(T, D\) with T >= 2 steps and D >= 1, got "
     r"\(0, 2\)"),  # accepted
    ("load_demos-mixed-D",
     lambda t: D.load_demos(_file(t, "b.npz", {"a": np.zeros((5, 2)), "b": np.zeros((5, 3))})),
     ValueError, r"b.npz: demo 1 has D = 3 columns, but demo 0 has 2"),  # accepted
    ("load_demos-complex", lambda t: D.load_demos(_file(t, "c.npy", np.zeros((2, 5, 2), complex))),
     ValueError, r"c.npy: demo 0 must hold real numbers, got numpy dtype complex128"),
    ("load_demos-strings", lambda t: D.load_demos(_file(t, "d.npy", np.array([["a", "b"]]))),
     ValueError, r"d.npy: demo 0 must hold real numbers"),
    ("load_demos-corrupt", lambda t: D.load_demos(_file(t, "e.npy", b"garbage")), ValueError,
     r"e.npy: not a readable .npy demonstrations file"),
    ("load_demos-ragged-csv", lambda t: D.load_demos(_file(t, "f.csv", "x,y\n1,2\n3\n")),
     ValueError, r"f.csv: row 3 has 1 values, the header has 2 columns"),
    ("load_demos-binary-csv", lambda t: D.load_demos(_file(t, "g.csv", b"\xff\xfe\x00x")),
     ValueError, r"g.csv: not a text CSV file \(UnicodeDecodeError: 'utf-8' codec"),
    ("load_demos-one-row-csv", lambda t: D.load_demos(_file(t, "h.csv", "x,y\n1,2\n")),
     ValueError, r"h.csv: demo 0 must have shape \(T, D\) with T >= 2"),
    # ------------------------------------------------------------------ objectives
    ("at_phase-out-of-range", lambda _: O.at_phase(torch.zeros(5, 2), 1.5), ValueError,
     r"z must lie in \[0, 1\], got 1.5"),  # silently extrapolated
    ("at_phase-one-step", lambda _: O.at_phase(torch.zeros(1, 2), 0.5), ValueError,
     r"traj must have shape \(\.\.\., T, D\) with T >= 2, got \(1, 2\)"),
    ("at_phase-1d", lambda _: O.at_phase(torch.zeros(5), 0.5), ValueError,
     r"traj must have shape \(\.\.\., T, D\) with T >= 2, got \(5,\)"),  # IndexError
    ("ViaPoint-empty-target", lambda _: ViaPoint(torch.zeros(0)), ValueError,
     r"target must be a floating tensor of shape \(\*batch, P\) with P >= 1"),
    ("ViaPoint-phase-str", lambda _: ViaPoint([1.0], phase="a"), TypeError,
     r"phase must be a number, got str 'a'"),
    ("ViaPoint-phase-numeric-str", lambda _: ViaPoint([1.0], phase="0.5"), TypeError,
     r"phase must be a number, got str '0.5'"),  # accepted as 0.5
    ("ViaPoint-phase-bool", lambda _: ViaPoint([1.0], phase=True), TypeError,
     r"phase must be a number, got bool True"),
    ("ViaPoint-map-not-callable", lambda _: ViaPoint([1.0], map=3), TypeError,
     r"map must be callable"),
    ("ViaPoint-call-zero-steps", lambda _: fx().vp(torch.zeros(0, 2)), ValueError,
     r"traj must have shape \(\.\.\., T, D\) with T >= 1, got \(0, 2\)"),  # IndexError
    ("ViaPoint-call-1d", lambda _: fx().vp(torch.zeros(2)), ValueError,
     r"traj must have shape \(\.\.\., T, D\) with T >= 1, got \(2,\)"),  # a wrong distance
    ("ViaPoint-call-bool", lambda _: fx().vp(torch.zeros(5, 2, dtype=torch.bool)), TypeError,
     r"traj must be a real floating tensor, got dtype torch.bool"),  # target cast to bool
    ("ViaPoint-call-batch-mismatch", lambda _: ViaPoint(torch.zeros(3, 2))(torch.zeros(4, 5, 2)),
     ValueError, r"target's batch shape \(3,\) does not broadcast with the trajectories' batch "
     r"shape \(4,\)"),  # RuntimeError
    ("Penalties-map-not-callable", lambda _: O.Penalties(map=3), TypeError,
     r"map must be callable"),
    ("Penalties-call-1d", lambda _: O.Penalties(length=1.0)(torch.zeros(5)), ValueError,
     r"traj must have shape \(\.\.\., T, D\), got \(5,\)"),  # IndexError
    ("trajectory_jerk-1d", lambda _: O.trajectory_jerk(torch.zeros(5)), ValueError,
     r"traj must have shape \(\.\.\., T, D\), got \(5,\)"),  # IndexError
    # ------------------------------------------------------------------ rwr
    ("reward_weights-empty", lambda _: W.reward_weights(torch.zeros(0), 1.0), ValueError,
     r"costs must hold at least one sample along dim 0"),  # IndexError
    ("reward_weights-beta", lambda _: W.reward_weights(torch.zeros(3), -1.0), ValueError,
     r"beta must be a finite number > 0, got -1.0"),  # silently inverted
    ("reward_weights-dim", lambda _: W.reward_weights(torch.zeros(3), 1.0, dim=3), ValueError,
     r"dim must be an int in \[-1, 1\)"),  # IndexError
    ("weighted_moments-shapes", lambda _: W.weighted_moments(torch.zeros(5, 3), torch.ones(4)),
     ValueError, r"weights must have shape \(S, \*batch\) = \(5,\) like samples"),
    ("weighted_moments-no-samples",
     lambda _: W.weighted_moments(torch.zeros(0, 3), torch.zeros(0)), ValueError,
     r"samples must have shape \(S, \*batch, N\) with S >= 1"),  # zeros
    ("rwr_update-var-shape",
     lambda _: W.rwr_update(torch.ones(3), torch.ones(4), torch.zeros(5, 3), torch.zeros(5),
                            torch.ones(3), beta=1.0, var_floor=0.0), ValueError,
     r"var must have shape \(\*batch, N\) = \(3,\)"),  # RuntimeError
    ("rwr_update-mean-shape",
     lambda _: W.rwr_update(torch.ones(2), torch.ones(3), torch.zeros(5, 3), torch.zeros(5),
                            torch.ones(3), beta=1.0, var_floor=0.0), ValueError,
     r"mean must have shape \(\*batch, N\) = \(3,\)"),  # RuntimeError
    ("rwr_update-var_floor",
     lambda _: W.rwr_update(torch.ones(3), torch.ones(3), torch.zeros(5, 3), torch.zeros(5),
                            torch.ones(3), beta=1.0, var_floor=-1.0), ValueError,
     r"var_floor must be a finite number >= 0"),
    ("rwr_update-relevance-shape",
     lambda _: W.rwr_update(torch.ones(3), torch.ones(3), torch.zeros(5, 3), torch.zeros(5),
                            torch.ones(2), beta=1.0, var_floor=0.0), ValueError,
     r"relevance must have shape \(\*batch, N\) = \(3,\) or \(N,\)"),
    ("rwr_update-variance_update",
     lambda _: W.rwr_update(torch.ones(3), torch.ones(3), torch.zeros(5, 3), torch.zeros(5),
                            torch.ones(3), beta=1.0, var_floor=0.0, variance_update="new"),
     ValueError, r"variance_update must be one of \('sampling_mean', 'weighted_mean'\)"),
    ("rwr_update-bool-relevance",
     lambda _: W.rwr_update(torch.ones(3), torch.ones(3), torch.zeros(5, 3), torch.zeros(5),
                            torch.ones(3, dtype=torch.bool), beta=1.0, var_floor=0.0),
     TypeError, r"relevance must have the floating dtype of samples \(torch.float32\), got "
     r"torch.bool"),  # RuntimeError: expected dtype float for `weight`
    ("rwr_update-complex-relevance",
     lambda _: W.rwr_update(torch.ones(3), torch.ones(3), torch.zeros(5, 3), torch.zeros(5),
                            torch.ones(3, dtype=torch.complex64), beta=1.0, var_floor=0.0),
     TypeError, r"relevance must have the floating dtype of samples"),  # RuntimeError
    ("rwr_update-float64-var",
     lambda _: W.rwr_update(torch.ones(3), torch.ones(3, dtype=torch.float64), torch.zeros(5, 3),
                            torch.zeros(5), torch.ones(3), beta=1.0, var_floor=0.0),
     TypeError, r"var must have the floating dtype of samples \(torch.float32\), got "
     r"torch.float64"),  # RuntimeError
    ("reward_weights-beta-str", lambda _: W.reward_weights(torch.zeros(3), "200"), TypeError,
     r"beta must be a number, got str '200'"),  # accepted as 200
    ("reward_weights-temperature",
     lambda _: W.reward_weights(torch.zeros(3), 1.0, temperature="hot"), ValueError,
     r"temperature must be one of \('relative', 'absolute'\)"),
    # ------------------------------------------------------------------ relevance
    ("pcc_relevance-nan-mean", lambda _: R.pcc_relevance(torch.full((4,), NAN), _ev, samples=8),
     ValueError, r"mean must be finite"),  # silently relevance 0
    ("pcc_relevance-nan-distances",
     lambda _: R.pcc_relevance(torch.zeros(4), lambda w: w.sum(-1)[None] * NAN, samples=8),
     ValueError, r"evaluate returned NaN/Inf distances for objective\(s\) \[0\]"),  # zeros
    ("pcc_relevance-evaluate-shape",
     lambda _: R.pcc_relevance(torch.zeros(4), lambda w: w.sum(-1), samples=8), ValueError,
     r"evaluate must return distances \(O, R, \*batch\) = \(O, 8\), got \(8,\)"),  # IndexError
    ("pcc_relevance-0d-mean", lambda _: R.pcc_relevance(torch.tensor(0.0), _ev, samples=8),
     ValueError, r"mean must have shape \(\*batch, N\)"),  # IndexError
    ("pcc_relevance-variance",
     lambda _: R.pcc_relevance(torch.zeros(4), _ev, samples=8, variance=-1.0),
     ValueError, r"relevance_variance must be a finite number > 0"),
    ("pcc_relevance-complex-variance",
     lambda _: R.pcc_relevance(torch.zeros(4), _ev, samples=8,
                               variance=torch.tensor(1e-4 + 1j)), TypeError,
     r"relevance_variance must be a real tensor, got dtype torch.complex64"),  # imaginary
    # part dropped
    ("pcc_relevance-bool-variance",
     lambda _: R.pcc_relevance(torch.zeros(4), _ev, samples=8, variance=torch.tensor(True)),
     TypeError, r"relevance_variance must be a real tensor, got dtype torch.bool"),  # 1.0
    ("PCCRelevance-variance-bool", lambda _: R.PCCRelevance(variance=True), TypeError,
     r"variance must be a number, got bool True"),  # accepted as 1.0
    ("pcc_relevance-evaluate-not-callable",
     lambda _: R.pcc_relevance(torch.zeros(4), None, samples=8), TypeError,
     r"evaluate must be callable \(R, \*batch, N\) -> \(O, R, \*batch\)"),
    ("rescale_relevance-1d", lambda _: R.rescale_relevance(torch.zeros(4)), ValueError,
     r"relevance must have shape \(O, \*batch, N\)"),  # silently s = 2 N
    ("uniform_relevance-negative", lambda _: R.uniform_relevance(-1, torch.zeros(4)), ValueError,
     r"n_objectives must be >= 1, got -1"),  # RuntimeError
    ("sigmoid_features-negative",
     lambda _: R.sigmoid_features(3, -1, 1.0, dtype=torch.float32), ValueError,
     r"n_features must be >= 1, got -1"),  # RuntimeError
    ("SigmoidRelevance-normalise", lambda _: SigmoidRelevance(normalise="x"), TypeError,
     r"normalise must be True or False"),
    ("SigmoidRelevance-call-n_basis",
     lambda _: SigmoidRelevance(iterations=1, samples=2, inner_samples=2)(
         torch.zeros(6), torch.ones(6), _ev, n_objectives=2, n_basis=4), ValueError,
     r"N must be a multiple of n_basis = 4"),  # RuntimeError
    ("SigmoidRelevance-call-objectives",
     lambda _: SigmoidRelevance(iterations=1, samples=2, inner_samples=2)(
         torch.zeros(6), torch.ones(6), _ev, n_objectives=3, n_basis=3), ValueError,
     r"evaluate must return distances \(O, R, \*batch\) = \(3, 12\), got \(2, 12\)"),
    ("SigmoidRelevance-call-negative-var",
     lambda _: SigmoidRelevance(iterations=1, samples=2, inner_samples=2)(
         torch.zeros(6), -torch.ones(6), _ev, n_objectives=2, n_basis=3), ValueError,
     r"var must be >= 0"),  # NaN relevances
    # ------------------------------------------------------------------ RWPO
    ("RWPO-beta-bool", lambda _: RWPO(fx().promp64, [fx().vp64], beta=True, n_steps=20),
     TypeError, r"beta must be a number, got bool True"),  # accepted as beta = 1
    ("RWPO-beta-str", lambda _: RWPO(fx().promp64, [fx().vp64], beta="200", n_steps=20),
     TypeError, r"beta must be a number, got str '200'"),  # accepted as beta = 200
    ("RWPO-beta-complex", lambda _: RWPO(fx().promp64, [fx().vp64], beta=2j, n_steps=20),
     TypeError, r"beta must be a number, got complex 2j"),
    ("RWPO-generator", lambda _: RWPO(fx().promp64, [fx().vp64], generator="x", n_steps=20),
     TypeError, r"generator must be a torch.Generator, a sequence of them \(one per task\) "
     r"or None, got str"),  # at iteration 1
    ("RWPO-compile-str", lambda _: RWPO(fx().promp64, [fx().vp64], compile="no", n_steps=20),
     TypeError, r"compile must be True, False or 'package', got str 'no'"),  # compiled
    ("RWPO-samples-too-large",
     lambda _: RWPO(fx().promp64, [fx().vp64], samples=10**9, n_steps=20), ValueError,
     r"samples = 1000000000: an RWPO iteration and its relevances \(S = 1000000000, O = 1, "
     r"N = 6, T = 20, batch \(\), torch.float64\) would need [\d.]+ TB"),  # out of memory
    ("RWPO-relevance-samples-too-large",
     lambda _: RWPO(fx().promp64, [fx().vp64], relevance=R.PCCRelevance(samples=10**11),
                    n_steps=20), ValueError, r"relevance_samples = 100000000000: .* would need"),
    ("RWPO.run-iterations-too-large", lambda _: fx().opt.run(10**14), ValueError,
     r"iterations = 100000000000000: the history of the run would need 9.6 PB"),
    ("RWPO.run-callback", lambda _: fx().opt.run(2, callback=3), TypeError,
     r"callback must be callable \(IterationInfo\) -> bool \| None, got int"),  # after an
    # iteration: 'int' object is not callable
    ("RWPO.run-checkpoint-type", lambda _: fx().opt.run(2, checkpoint=3), TypeError,
     r"checkpoint must be a file path \(str or Path\), got int"),  # after the whole run
    ("RWPO.run-resume-str", lambda t: fx().opt.run(2, checkpoint=t / "c.pt", resume="yes"),
     TypeError, r"resume must be True or False, got str 'yes'"),
    # ------------------------------------------------------------------ task space, recipes
    ("condition_on_positions-kinematics",
     lambda _: TS.condition_on_positions(fx().joint_promp, None, torch.zeros(1, 3)), TypeError,
     r"kinematics must be a Kinematics"),  # AttributeError
    ("condition_on_positions-no-targets",
     lambda _: TS.condition_on_positions(fx().joint_promp, fx().kin, torch.zeros(0, 3)),
     ValueError, r"targets must hold at least one position"),  # RuntimeError
    ("condition_on_positions-phase-nan",
     lambda _: TS.condition_on_positions(fx().joint_promp, fx().kin, torch.ones(1, 3), [NAN]),
     ValueError, r"phases\[0\] must lie in \[0, 1\], got nan"),
    ("Scenario-no-demos", lambda _: SC.Scenario("x", [], torch.zeros(2, 3)), ValueError,
     r"demos must hold at least one demonstration"),  # IndexError later
    ("Scenario-phases-length",
     lambda _: SC.Scenario("x", _demos(), torch.zeros(2, 2), phases=(0.5,)), ValueError,
     r"phases must have one entry per via point \(2\), got 1"),
    ("Scenario.promp-zero-basis", lambda _: fx().scenario.promp(0), ValueError,
     r"n_basis must be >= 1, got 0"),  # silently the default K
    ("cartesian_scenario-seed", lambda _: SC.cartesian_scenario(seed=1.5), TypeError,
     r"seed must be an int, got float 1.5"),  # RuntimeError
    ("cartesian_scenario-n_demos", lambda _: SC.cartesian_scenario(n_demos=0), ValueError,
     r"n_demos must be >= 1, got 0"),  # named "n"
    ("iiwa_table_scenario-kinematics", lambda _: iiwa_table_scenario(None), TypeError,
     r"kinematics must be a Kinematics"),  # AttributeError
    ("iiwa_promp-scenario", lambda _: iiwa_promp(None), TypeError,
     r"scenario must be a Scenario"),  # AttributeError
    ("iiwa_ik_rwpo-unreachable",
     lambda _: iiwa_ik_rwpo(fx().kin, _far_iiwa_scenario(), iterations=1, samples=4),
     ValueError, r"IK did not reach the via points within 1 mm: errors \[9\d\.\d+"),
    # ------------------------------------------------------------------ kinematics
    ("Kinematics-chain", lambda _: __import__("torch_rwpo").Kinematics(None), TypeError,
     r"chain must be a pytorch_kinematics SerialChain"),  # AttributeError
    ("Kinematics.clamp-nan", lambda _: fx().kin.clamp(torch.full((7,), NAN)), ValueError,
     r"q must be finite"),  # NaN result
    ("Kinematics.iiwa14-device", lambda _: __import__("torch_rwpo").Kinematics.iiwa14(
        device="cuda:99"), ValueError, r"device = 'cuda:99': cuda:99 is not available here"),
    # AssertionError: Torch not compiled with CUDA enabled
    ("Kinematics.to-device", lambda _: fx().kin.to("gpu"), ValueError,
     r"Kinematics.to: device = 'gpu' is not a device name"),  # RuntimeError
    ("Kinematics.iiwa14-home-nan",
     lambda _: __import__("torch_rwpo").Kinematics.iiwa14(home=[NAN] * 7), ValueError,
     r"home must be finite"),
    # ------------------------------------------------------------------ results, plots, tables
    ("save_result-not-a-result", lambda t: RS.save_result({}, t / "r.pt"), TypeError,
     r"result must be an RWPOResult, got dict"),  # AttributeError
    ("save_result-config-object",
     lambda t: RS.save_result(fx().result, t / "r.pt", config={"a": [1, object()]}), TypeError,
     r"config\['a'\]\[1\] must be a plain value"),  # saved, then unloadable
    ("save_result-missing-directory",
     lambda t: RS.save_result(fx().result, t / "nodir" / "r.pt"), FileNotFoundError,
     r"cannot write the result to .*r.pt: its folder .*nodir does not exist"),
    ("save_result-to-a-folder", lambda t: RS.save_result(fx().result, t), ValueError,
     r"cannot write the result to .*: it is a folder"),  # IsADirectoryError after pickling
    ("load_result-incomplete",
     lambda t: (F.save_checked({"format": RS.FORMAT}, t / "p.pt"), RS.load_result(t / "p.pt")),
     ValueError, r"p.pt is an incomplete torch_rwpo result file: it has no entry 'promp'"),
    ("load_result-no-checksum",
     lambda t: (torch.save({"format": RS.FORMAT}, t / "q.pt"), RS.load_result(t / "q.pt")),
     ValueError, r"q.pt: this torch_rwpo result file has no checksum"),
    ("load_result-device", lambda t: RS.load_result(t / "r.pt", device="gpu"), ValueError,
     r"device = 'gpu' is not a device name"),  # RuntimeError after loading
    ("format_table-short-row", lambda _: TB.format_table(["a", "b"], [[1]]), ValueError,
     r"rows\[0\] has 1 cells, but there are 2 headers"),  # IndexError
    ("format_table-str-headers", lambda _: TB.format_table("ab", [[1, 2]]), TypeError,
     r"headers must be a sequence of strings, got str"),
    ("plot_relevances-n_dofs", lambda _: P.plot_relevances(torch.zeros(2, 6), n_dofs=0),
     ValueError, r"n_dofs must be >= 1, got 0"),  # ZeroDivisionError
    ("plot_relevances-names", lambda _: P.plot_relevances(torch.zeros(2, 6), n_dofs=2,
                                                          names=["a"]), ValueError,
     r"names must have one entry per objective \(2\), got 1"),
    ("plot_trajectories_3d-2d", lambda _: P.plot_trajectories_3d(torch.zeros(5, 3)), ValueError,
     r"trajectories must have shape \(S, T, 3\), got \(5, 3\)"),  # IndexError
    ("plot_trajectories_3d-via", lambda _: P.plot_trajectories_3d(torch.zeros(2, 5, 3),
                                                                  via_points=torch.zeros(4)),
     ValueError, r"via_points must have shape \(M, 3\) or \(3,\), got \(4,\)"),  # RuntimeError
    ("plot_learning_curves-history", lambda _: P.plot_learning_curves({}), TypeError,
     r"result must be an RWPOResult or a History"),  # AttributeError
    ("plot_learning_curves-names",
     lambda _: P.plot_learning_curves(fx().result.history, names=["a", "b"]), ValueError,
     r"names must have one entry per objective \(1\), got 2"),  # IndexError
    ("plot_mean_std-demo-D",
     lambda _: P.plot_mean_std(fx().promp, 10, demos=[torch.zeros(5, 1)]), ValueError,
     r"demos\[0\] must have shape \(T_i, D\) = \(T_i, 2\), got \(5, 1\)"),  # IndexError
    ("plot_mean_std-promp", lambda _: P.plot_mean_std(None, 10), TypeError,
     r"promp must be a ProMP, got NoneType"),  # AttributeError
    ("plot_robot_paths-shape",
     lambda _: P.plot_robot_paths(fx().kin, torch.zeros(5, 7)), ValueError,
     r"trajectories must have shape \(S, T, n_joints\) = \(S, T, 7\)"),
]


def raised_by_the_library(err):
    """Raised by torch_rwpo itself, never from inside torch, pytorch-kinematics, MuJoCo or
    numpy (docs/guarantees.md): the innermost frame is a raise statement of the package."""
    frame = err.traceback[-1]
    assert PACKAGE in Path(str(frame.path)).resolve().parents, (frame.path, err.value)
    assert str(frame.statement).lstrip().startswith("raise"), (frame, err.value)


@pytest.mark.parametrize(("call", "exception", "match"),
                         [pytest.param(c, e, m, id=i) for i, c, e, m in CASES])
def test_bad_input_names_the_argument(call, exception, match, tmp_path):
    with pytest.raises(exception, match=match) as err:
        call(tmp_path)
    raised_by_the_library(err)


def test_case_ids_are_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids))


# ---------------------------------------------------------------------- MuJoCo
# torch_rwpo.sim imports without MuJoCo (it imports MuJoCo when a function runs): it is
# imported at the top, so that its failure is an error, never a skip of this whole module
# (issue 32); the cases that need MuJoCo require it test by test


@functools.cache
def _report():
    return sim.execute(torch.zeros(5, 7), duration=0.02, scene="empty")


SIM_CASES = [
    ("execute-no-trajectories", lambda: sim.execute(torch.zeros(0, 10, 7), duration=1.0),
     ValueError, r"trajectories must have shape \(T, 7\) or \(S, T, 7\) with S >= 1"),  # SIGSEGV
    ("execute-duration-str", lambda: sim.execute(torch.zeros(5, 7), duration="2"), TypeError,
     r"duration must be a number, got str '2'"),  # accepted as 2 s
    ("execute-duration-too-large", lambda: sim.execute(torch.zeros(5, 7), duration=1e6),
     ValueError, r"duration = 1e\+06 s: 1 trajectories of 500,000,001 MuJoCo steps of 0.002 s "
     r"would need [\d.]+ GB, more than the"),  # allocated until out of memory
    ("execute-threads-too-large",
     lambda: sim.execute(torch.zeros(5, 7), duration=0.1, threads=10**6), ValueError,
     r"threads = 1,000,000: one MjData of [\d.]+ MB per thread would need [\d.]+ TB"),
    ("Thresholds-bool", lambda: sim.Thresholds(allow_contacts="x"), TypeError,
     r"allow_contacts must be True or False"),
    ("format_reports-none", lambda: sim.format_reports(None), TypeError,
     r"reports must be an ExecutionReport or a sequence of them"),
    ("format_reports-not-a-report", lambda: sim.format_reports([1]), TypeError,
     r"reports\[0\] must be an ExecutionReport, got int"),  # AttributeError
    ("render_frames-times-nan", lambda: sim.render_frames(_report(), [NAN]), ValueError,
     r"times must lie in \[0, duration\]"),  # a numpy cast warning, frame 0
    ("render_frames-times-empty", lambda: sim.render_frames(_report(), []), ValueError,
     r"times must have shape \(F,\) with F >= 1"),
    ("render_frames-camera", lambda: sim.render_frames(_report(), camera={"zoom": 1}),
     ValueError, r"camera has unknown keys \['zoom'\]"),  # AttributeError
    ("load_model-unparsable", lambda: sim.load_model(_junk_scene()), ValueError,
     r"junk.xml': MuJoCo could not load it: XML parse error"),
]


@functools.cache
def _junk_scene():
    import tempfile
    from pathlib import Path

    path = Path(tempfile.mkdtemp()) / "junk.xml"
    path.write_text("<mujoco><bad")
    return path


@pytest.mark.parametrize(("call", "exception", "match"),
                         [pytest.param(c, e, m, id=i) for i, c, e, m in SIM_CASES])
def test_sim_bad_input_names_the_argument(call, exception, match):
    require("mujoco", "sim")
    with pytest.raises(exception, match=match) as err:
        call()
    raised_by_the_library(err)


# ---------------------------------------------------------------------- command line
def test_cli_reports_a_bad_demonstrations_file_in_one_line(tmp_path, capsys):
    from torch_rwpo.app.cli import main

    np.save(tmp_path / "demos.npy", np.full((3, 10, 2), math.nan))
    (tmp_path / "run.toml").write_text('[demos]\npath = "demos.npy"\n[[via_points]]\n'
                                       'target = [1.0, 2.0]\n')
    assert main(["run", str(tmp_path / "run.toml"), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "demos.npy: demo 0 must be finite" in err
    (tmp_path / "demos.npy").write_bytes(b"not numpy")
    assert main(["run", str(tmp_path / "run.toml"), "--out", str(tmp_path / "out")]) == 1
    assert "demos.npy: not a readable .npy demonstrations file" in capsys.readouterr().err
