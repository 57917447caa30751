"""Kinematics: fused kernel vs pytorch-kinematics and yourdfpy (its own parser of the same file),
closed-form iiwa geometry, IK, errors."""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import pytorch_kinematics as pk
import torch
import yourdfpy
from compile_checks import compiled
from optional_deps import require
from torch._dynamo.utils import counters
from urdf_reference import yourdfpy_poses

from torch_rwpo import Kinematics
from torch_rwpo.kinematics import IIWA14_HOME, IIWA14_URDF

TOL = {torch.float32: 1e-5, torch.float64: 1e-10}
DTYPES = [torch.float32, torch.float64]

# Offsets along the chain at zero configuration: base->J1 ... J6->J7, then the flange.
IIWA_OFFSETS = (0.1575, 0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081)
IIWA_FLANGE = 0.045


@pytest.fixture(scope="module")
def iiwa():
    """Eager float32 and float64 iiwa models (compiling is tested separately)."""
    return {dt: Kinematics.iiwa14(dtype=dt, compile_mode="never") for dt in DTYPES}


def random_q(kin, n, generator, scale=1.0):
    """``(n, n_joints)`` uniform within ``scale`` times the limits (+-pi if unlimited)."""
    lower, upper = kin.joint_limits
    lo = torch.where(lower.isfinite(), lower, -math.pi)
    hi = torch.where(upper.isfinite(), upper, math.pi)
    mid, half = (lo + hi) / 2, scale * (hi - lo) / 2
    u = torch.rand(n, kin.n_joints, generator=generator, dtype=torch.float64).to(kin.dtype)
    return mid + half * (2 * u - 1)


def assert_same_quaternion(a, b, tol):
    """Quaternions ``(..., 4)`` equal up to sign."""
    err = torch.minimum((a - b).abs().amax(-1), (a + b).abs().amax(-1))
    assert float(err.max()) < tol


def pk_pose(chain, q):
    mat = chain.forward_kinematics(q).get_matrix()
    return mat[:, :3, 3], pk.matrix_to_quaternion(mat[:, :3, :3])


# ------------------------------------------------------------------ vs pytorch-kinematics


@pytest.mark.parametrize("dtype", DTYPES)
def test_fused_matches_pytorch_kinematics(iiwa, dtype, generator):
    kin = iiwa[dtype]
    q = random_q(kin, 256, generator)
    ref_pos, ref_quat = pk_pose(kin.chain, q)
    assert torch.allclose(kin.position(q), ref_pos, rtol=0, atol=TOL[dtype])
    pos, quat = kin.pose(q)
    assert pos.dtype == quat.dtype == dtype
    assert torch.allclose(pos, ref_pos, rtol=0, atol=TOL[dtype])
    assert_same_quaternion(quat, ref_quat, TOL[dtype])
    assert bool((quat[:, 0] >= 0).all())
    ref_jac = kin.chain.jacobian(q)[:, :3]
    assert torch.allclose(kin.jacobian(q), ref_jac, rtol=0, atol=TOL[dtype])


@pytest.mark.parametrize("root_link", [None, "b"])
def test_generic_chain_matches_pytorch_kinematics(generic_urdf, root_link, generator):
    kin = Kinematics.from_urdf(generic_urdf, "tool", root_link=root_link,
                               dtype=torch.float64, compile_mode="never")
    assert kin.joint_names == (["j1", "j2", "j3"] if root_link is None else ["j2", "j3"])
    assert kin.root_link == (root_link or "base") and kin.end_link == "tool"
    q = random_q(kin, 200, generator)
    ref_pos, ref_quat = pk_pose(kin.chain, q)
    pos, quat = kin.pose(q)
    assert torch.allclose(kin.position(q), ref_pos, rtol=0, atol=1e-10)
    assert torch.allclose(pos, ref_pos, rtol=0, atol=1e-10)
    assert_same_quaternion(quat, ref_quat, 1e-10)
    # the Jacobian is the exact derivative of the kernel; pk's geometric Jacobian assumes
    # unit axes and orthonormal offsets, which its float32-rounded values are to ~1e-8
    jac = kin.jacobian(q)
    # rows are independent: d(sum_b p_b)/dq_b is the Jacobian of configuration b
    auto = torch.autograd.functional.jacobian(lambda x: kin.position(x).sum(0), q)
    auto = auto.permute(1, 0, 2)  # (3, B, n) -> (B, 3, n)
    assert torch.allclose(jac, auto, rtol=0, atol=1e-12)
    assert torch.allclose(jac, kin.chain.jacobian(q)[:, :3], rtol=0, atol=1e-6)


# ------------------------------------------------------------------ vs yourdfpy (own parser)
# pytorch-kinematics above runs on the chain our loader built: a misread file would be
# wrong on both sides. yourdfpy parses the same file itself and evaluates it in float64.


@pytest.mark.parametrize("dtype", DTYPES)
def test_fused_matches_yourdfpy_on_the_same_file(iiwa, dtype, generator):
    kin = iiwa[dtype]
    q = random_q(kin, 64, generator)
    ref_pos, ref_quat = yourdfpy_poses(IIWA14_URDF, kin.end_link, kin.joint_names,
                                       q.double().numpy(), kin.root_link)
    pos, quat = kin.pose(q)
    # measured (m and quaternion components): float64 2.2e-16, float32 1.5e-7
    tol = {torch.float32: 1e-6, torch.float64: 1e-14}[dtype]
    np.testing.assert_allclose(pos.double().numpy(), ref_pos, rtol=0, atol=tol)
    np.testing.assert_allclose(quat.double().numpy(), ref_quat, rtol=0, atol=tol)


@pytest.mark.parametrize("root_link", [None, "b"])
def test_generic_chain_matches_yourdfpy_on_the_same_file(generic_urdf, root_link, generator):
    # a general axis, rpy offsets, fixed joints inside the chain, a side branch, a
    # prismatic and a continuous joint, and a root link inside the tree
    kin = Kinematics.from_urdf(generic_urdf, "tool", root_link=root_link,
                               dtype=torch.float64, compile_mode="never")
    q = random_q(kin, 64, generator)
    ref_pos, ref_quat = yourdfpy_poses(generic_urdf, "tool", kin.joint_names, q.numpy(),
                                       root_link)
    pos, quat = kin.pose(q)  # measured 1.7e-16 m, 3.3e-16
    np.testing.assert_allclose(pos.numpy(), ref_pos, rtol=0, atol=1e-14)
    np.testing.assert_allclose(quat.numpy(), ref_quat, rtol=0, atol=1e-14)


@pytest.mark.parametrize("dtype", DTYPES)
def test_pk_backend_is_equivalent(iiwa, dtype, generator):
    ref = Kinematics.iiwa14(dtype=dtype, backend="pk")
    kin = iiwa[dtype]
    q = random_q(kin, 64, generator).reshape(8, 8, 7)
    assert torch.allclose(ref.position(q), kin.position(q), rtol=0, atol=TOL[dtype])
    (p1, q1), (p2, q2) = ref.pose(q), kin.pose(q)
    assert torch.allclose(p1, p2, rtol=0, atol=TOL[dtype])
    assert torch.allclose(q1, q2, rtol=0, atol=TOL[dtype])  # both use w >= 0
    assert torch.allclose(ref.jacobian(q), kin.jacobian(q), rtol=0, atol=TOL[dtype])
    assert ref.jacobian(q).shape == (8, 8, 3, 7)


# ------------------------------------------------------------------ closed-form geometry


def test_iiwa_description():
    assert IIWA14_URDF.is_file()
    kin = Kinematics.iiwa14()
    assert kin.joint_names == [f"iiwa_joint_{i}" for i in range(1, 8)]
    assert (kin.root_link, kin.end_link) == ("iiwa_link_0", "iiwa_link_ee")
    deg = torch.tensor([170, 120, 170, 120, 170, 120, 175], dtype=torch.float64)
    lower, upper = kin.joint_limits
    assert torch.allclose(upper.double(), torch.deg2rad(deg), atol=1e-6)
    assert torch.equal(lower, -upper)
    urdf = yourdfpy.URDF.load(str(IIWA14_URDF), build_scene_graph=False, load_meshes=False)
    joints = [urdf.joint_map[n] for n in kin.joint_names]
    vel = torch.tensor([j.limit.velocity for j in joints], dtype=torch.float64)
    assert torch.allclose(vel, torch.deg2rad(torch.tensor([85.0, 85, 100, 75, 130, 135, 135],
                                                          dtype=torch.float64)), atol=1e-6)
    assert [j.limit.effort for j in joints] == [320, 320, 176, 176, 110, 40, 40]
    assert [tuple(j.axis) for j in joints] == [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0),
                                               (0, 0, 1), (0, 1, 0), (0, 0, 1)]
    for i in range(8):
        link = urdf.link_map[f"iiwa_link_{i}"]
        assert link.inertial.mass > 0
        inertia = torch.as_tensor(link.inertial.inertia)
        assert float(torch.linalg.eigvalsh(inertia).min()) > 0
        d = torch.diagonal(inertia)
        assert bool((d.sum() - d >= d).all())  # triangle inequality, checked by MuJoCo
        assert link.collisions and link.visuals
        for geom in link.collisions + link.visuals:
            assert geom.geometry.mesh is None and geom.geometry.box is None


def test_iiwa_compiles_in_mujoco():
    mujoco = require("mujoco", "sim")
    model = mujoco.MjModel.from_xml_path(str(IIWA14_URDF))
    assert model.njnt == 7
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # MuJoCo fuses the fixed flange into link 7: that body sits 0.045 m below the flange
    assert abs(data.xpos[-1][2] - (sum(IIWA_OFFSETS))) < 1e-9


@pytest.mark.parametrize("dtype", DTYPES)
def test_iiwa_closed_form(iiwa, dtype):
    kin = iiwa[dtype]
    d1 = IIWA_OFFSETS[0] + IIWA_OFFSETS[1]  # base to the shoulder (J2)
    d3 = IIWA_OFFSETS[2] + IIWA_OFFSETS[3]  # shoulder to elbow (J4)
    d5 = IIWA_OFFSETS[4] + IIWA_OFFSETS[5]  # elbow to wrist (J6)
    d7 = IIWA_OFFSETS[6] + IIWA_FLANGE  # wrist to flange
    assert d1 + d3 + d5 + d7 == pytest.approx(1.306)
    deg = math.pi / 2

    def at(**joints):
        q = torch.zeros(7, dtype=dtype)
        for name, value in joints.items():
            q[int(name[1]) - 1] = value
        return kin.pose(q)

    # zero configuration: straight up, identity orientation. pk rounds the offsets to
    # float32, so float64 matches the exact numbers only to ~1e-7 m.
    tol = max(TOL[dtype], 1e-7)
    pos, quat = at()
    assert torch.allclose(pos, torch.tensor([0, 0, 1.306], dtype=dtype), atol=tol)
    assert torch.allclose(quat, torch.tensor([1.0, 0, 0, 0], dtype=dtype), atol=tol)
    # J2 = +90 deg about y: the arm lies horizontal along +x at shoulder height
    pos, quat = at(j2=deg)
    assert torch.allclose(pos, torch.tensor([d3 + d5 + d7, 0, d1], dtype=dtype), atol=tol)
    h = math.sqrt(0.5)
    assert torch.allclose(quat, torch.tensor([h, 0, h, 0], dtype=dtype), atol=tol)
    # ... and J1 = +90 deg about z turns it to +y
    pos, _ = at(j1=deg, j2=deg)
    assert torch.allclose(pos, torch.tensor([0, d3 + d5 + d7, d1], dtype=dtype), atol=tol)
    # J4 = +90 deg about -y: the forearm points along -x at elbow height
    pos, _ = at(j4=deg)
    assert torch.allclose(pos, torch.tensor([-(d5 + d7), 0, d1 + d3], dtype=dtype), atol=tol)
    # J6 = +90 deg about y: only the flange segment turns, to +x
    pos, _ = at(j6=deg)
    assert torch.allclose(pos, torch.tensor([d7, 0, d1 + d3 + d5], dtype=dtype), atol=tol)
    # J7 turns the flange about its own (vertical) axis
    pos, quat = at(j7=deg)
    assert torch.allclose(pos, torch.tensor([0, 0, 1.306], dtype=dtype), atol=tol)
    assert torch.allclose(quat, torch.tensor([h, 0, 0, h], dtype=dtype), atol=tol)
    # J3, J5, J7 spin about the vertical line of the straight arm: no effect on position
    pos, _ = at(j3=1.0, j5=-0.7, j7=2.0)
    assert torch.allclose(pos, torch.tensor([0, 0, 1.306], dtype=dtype), atol=tol)


# ------------------------------------------------------------------ shapes and layouts


@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_batch_shapes_and_batch_equals_loop(iiwa, batch, generator):
    kin = iiwa[torch.float64]
    q = random_q(kin, max(math.prod(batch), 1), generator).reshape(*batch, 7)
    pos, (p2, quat), jac = kin.position(q), kin.pose(q), kin.jacobian(q)
    assert pos.shape == p2.shape == (*batch, 3)
    assert quat.shape == (*batch, 4) and jac.shape == (*batch, 3, 7)
    flat = q.reshape(-1, 7)
    loop = torch.stack([kin.position(qi) for qi in flat]).reshape(*batch, 3)
    assert torch.allclose(pos, loop, rtol=0, atol=1e-12)
    loop = torch.stack([kin.jacobian(qi) for qi in flat]).reshape(*batch, 3, 7)
    assert torch.allclose(jac, loop, rtol=0, atol=1e-12)
    assert torch.equal(kin(q), pos)


def test_joint_major_layout(iiwa, generator):
    kin = iiwa[torch.float32]
    q = random_q(kin, 24, generator).reshape(4, 6, 7)
    qT = q.permute(2, 0, 1)  # (7, 4, 6)
    pos = kin.position_joint_major(qT)
    assert pos.shape == (3, 4, 6)
    assert torch.allclose(pos.permute(1, 2, 0), kin.position(q), atol=1e-6)
    p, quat = kin.pose_joint_major(qT)
    p_ref, quat_ref = kin.pose(q)
    assert quat.shape == (4, 4, 6)
    assert torch.allclose(p.permute(1, 2, 0), p_ref, atol=1e-6)
    assert torch.allclose(quat.permute(1, 2, 0), quat_ref, atol=1e-6)


def test_compiled_matches_eager(generator):
    kin = Kinematics.iiwa14(compile_mode="always")
    eager = Kinematics.iiwa14(compile_mode="never")
    qT = random_q(kin, 512, generator).T.contiguous()
    with compiled():
        pos = kin.position_joint_major(qT)
    assert ("position", False) in kin._compiled and not kin._compile_failed
    assert torch.allclose(pos, eager.position_joint_major(qT), rtol=0, atol=1e-6)
    # a row-major batch: its own graph, which transposes it inside (no copy outside)
    q = random_q(kin, 300, generator)
    with compiled():
        pos = kin.position(q)
    assert ("position", True) in kin._compiled and not kin._compile_failed
    assert torch.equal(pos, kin.position_joint_major(q.T.contiguous()).T)
    # those two graphs serve every call that needs no gradient, whatever the grad mode
    # or inference mode it comes in, or whether its input is a view or requires grad
    # (dynamo guards on all of them: each made a graph of its own, 9 for these calls);
    # only a contiguous inference tensor gets one more (its dispatch keys)
    pos_jm = kin.position_joint_major(qT)
    wide = torch.cat([qT, qT[:, :7]], dim=1)
    grads = qT.clone().requires_grad_()
    made = counters["stats"]["unique_graphs"]
    for context in (torch.enable_grad, torch.no_grad, torch.inference_mode):
        with context():
            assert torch.equal(kin.position(q), pos)
            assert torch.equal(kin.position_joint_major(qT), pos_jm)
            assert torch.equal(kin.position_joint_major(qT.reshape(7, 512)), pos_jm)
            assert torch.equal(kin.position_joint_major(wide[:, :512]), pos_jm)
            if not torch.is_grad_enabled():
                assert torch.equal(kin.position_joint_major(grads), pos_jm)
    assert counters["stats"]["unique_graphs"] == made
    with torch.inference_mode():  # a contiguous inference tensor: one more graph
        assert torch.equal(kin.position_joint_major(qT.clone()), pos_jm)
        assert torch.equal(kin.position_joint_major(qT.clone() + 0.0), pos_jm)
        # one that is no view of its own layout is copied outside inference mode
        assert torch.equal(kin.position_joint_major(wide.clone()[:, :512]), pos_jm)
    assert counters["stats"]["unique_graphs"] == made + 1


def test_each_chain_compiles_a_function_of_its_own(compile_calls, generic_urdf, generator):
    # dynamo caches compiled code per code object: kernels of different chains sharing
    # one (a closure) would recompile for every chain and, with more than its recompile
    # limit (8) of chains in a process, fail and run eagerly
    kins = [Kinematics.iiwa14(compile_mode="always"),
            Kinematics.from_urdf(generic_urdf, "tool", compile_mode="always")]
    for kin in kins:
        q = random_q(kin, 8, generator)
        kin.position(q)
        kin.position_joint_major(q.T.contiguous())
    codes = {fn.forward.__code__ for fn in compile_calls}
    assert len(compile_calls) == 4 and len(codes) == 4


def test_auto_compiles_only_large_batches_without_grad(compile_calls):
    calls = compile_calls
    kin = Kinematics.iiwa14(compile_mode="auto", compile_min_batch=100, compile_after=0)
    kin.position(torch.zeros(99, 7))
    assert calls == []
    kin.position(torch.zeros(10, 10, 7, requires_grad=True))
    assert calls == []
    kin.inverse(torch.zeros(100, 3), iterations=1)  # one-off: eager under "auto"
    assert calls == []
    kin64 = Kinematics.iiwa14(dtype=torch.float64, compile_mode="auto", compile_min_batch=100)
    kin64.position(torch.zeros(100, 7))  # float64: eager under "auto"
    assert calls == []
    kin.position(torch.zeros(10, 10, 7))
    assert len(calls) == 1


def test_auto_compiles_after_compile_after_configurations_ran_eagerly(compile_calls,
                                                                      generator):
    calls = compile_calls
    kin = Kinematics.iiwa14(compile_mode="auto", compile_min_batch=100, compile_after=250)
    eager = Kinematics.iiwa14(compile_mode="never")
    q = random_q(kin, 100, generator)
    kin.position(q[:50])  # below compile_min_batch: not counted
    for _ in range(3):  # 100, 200, 300 configurations of compilable batches run eagerly
        assert torch.equal(kin.position(q), eager.position(q))
        assert calls == []
    kin.pose(q)  # counted per kernel
    assert calls == []
    assert torch.allclose(kin.position(q), eager.position(q), rtol=0, atol=1e-6)
    assert len(calls) == 1
    kin.position(q[:50])  # a compiled kernel serves every batch from then on
    assert len(calls) == 1


def test_a_compiled_caller_traces_the_kernel_once(generator):
    # RWPO(compile=True) traces Kinematics.position into its own graph: the eager-work
    # count of compile_mode="auto" must stay out of it (dynamo guarded on the count and
    # compiled the caller again on every call, up to its recompile limit, then ran eagerly)
    kin = Kinematics.iiwa14(compile_mode="auto", compile_min_batch=1, compile_after=10**9)
    eager = Kinematics.iiwa14(compile_mode="never")
    caller = torch.compile(lambda q: kin.position(q) * 2.0, fullgraph=True)
    q = random_q(kin, 8, generator)
    with compiled():
        caller(q)
    compiled_before = counters["stats"]["unique_graphs"]
    for _ in range(3):
        assert torch.allclose(caller(q), 2.0 * eager.position(q), rtol=0, atol=1e-6)
    assert counters["stats"]["unique_graphs"] == compiled_before  # no recompilation
    assert kin._eager_work.get("position", 0) == 0 and not kin._compiled


def test_compile_failure_falls_back_to_eager(monkeypatch, generator):
    def broken(*args):
        raise RuntimeError("no compiler here")

    monkeypatch.setattr(torch, "compile", lambda fn, **kwargs: broken)
    kin = Kinematics.iiwa14(compile_mode="always")
    q = random_q(kin, 4, generator)
    with pytest.warns(RuntimeWarning, match="no compiler here"):
        pos = kin.position(q)
    assert torch.allclose(pos, Kinematics.iiwa14(compile_mode="never").position(q))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        kin.position(q)  # no second warning: eager from now on


# ------------------------------------------------------------------ gradients


def test_gradcheck_position(iiwa, generator):
    kin = iiwa[torch.float64]
    q = random_q(kin, 3, generator).requires_grad_(True)
    assert torch.autograd.gradcheck(kin.position, (q,))
    always = Kinematics.iiwa14(dtype=torch.float64, compile_mode="always")  # grads run eagerly
    assert torch.autograd.gradcheck(always.position, (q,))
    assert always._compiled == {}


def test_gradcheck_pose(iiwa, generator):
    kin = iiwa[torch.float64]
    q = random_q(kin, 4, generator, scale=0.5)
    _, quat = kin.pose(q)
    assert bool((quat[:, 0] > 0.05).all())  # away from the w = 0 sign flip of the quaternion
    assert torch.autograd.gradcheck(lambda q: kin.pose(q), (q.requires_grad_(True),))


def test_position_and_pose_run_under_vmap(iiwa, generator):
    kin = iiwa[torch.float64]
    q = random_q(kin, 5, generator)
    torch.testing.assert_close(torch.func.vmap(kin.position)(q), kin.position(q))
    for a, b in zip(torch.func.vmap(kin.pose)(q), kin.pose(q), strict=True):
        torch.testing.assert_close(a, b)


def test_position_runs_under_vmap_on_joint_major_trajectories(iiwa, generator):
    # the (T, D) views of joint-major (D, ..., T) memory that weights_to_trajectory returns
    from torch_rwpo.basis import gaussian_basis, phase, weights_to_trajectory

    kin = iiwa[torch.float64]
    psi = gaussian_basis(phase(6, dtype=torch.float64), 4)
    w = torch.randn(3, 5, 7 * 4, generator=generator, dtype=torch.float64)
    traj = weights_to_trajectory(w, psi)  # (3, 5, 6, 7)
    assert traj.movedim(-1, 0).is_contiguous()
    torch.testing.assert_close(torch.func.vmap(kin.position)(traj), kin.position(traj))
    torch.testing.assert_close(kin.position(traj), kin.position(traj.contiguous()))


@pytest.mark.parametrize("kind", ["position", "pose", "position_jacobian"])
def test_kernel_variants_equal_the_eager_kernel(iiwa, generator, kind):
    for dtype in DTYPES:
        kernel = iiwa[dtype]._kernel
        qT = random_q(iiwa[dtype], 64, generator).T.contiguous()
        want = getattr(kernel, kind)(qT)
        # out of place (for torch.func): the same operations
        for a, b in zip(kernel.variant(kind, "functional")(qT), want, strict=True):
            torch.testing.assert_close(a, b, rtol=0, atol=1e-14 if dtype == torch.float64
                                       else 1e-6)
        # into buffers (no gradient): the same operations in the same order, the same bits
        for a, b in zip(kernel.variant(kind, "buffered")(qT), want, strict=True):
            assert torch.equal(a, b)


@pytest.mark.parametrize("dtype", DTYPES)
def test_position_of_any_layout_is_the_same_bits(iiwa, dtype, generator):
    # (M, 7) row-major (read through its transpose, no copy), joint-major, and strided
    # views (copied) all give the bits of the kernel on a contiguous joint-major copy, and
    # match pytorch-kinematics (an independent evaluation)
    kin = iiwa[dtype]
    q = random_q(kin, 300, generator)  # 300: not a multiple of the vector width
    want = kin._kernel.position(q.T.contiguous()).T
    assert kin._kernel.reads_rows is False  # the iiwa's position reads sines and cosines
    layouts = {"row-major": q, "joint-major": q.T.contiguous().T,
               "every other row": torch.stack([q, q], 1)[:, 0],
               "expanded": q[:, None].expand(300, 2, 7)}
    for name, x in layouts.items():
        got = kin.position(x)
        assert torch.equal(got.reshape(-1, 2, 3)[:, 0] if name == "expanded" else got,
                           want), name
    assert torch.allclose(want, pk_pose(kin.chain, q)[0], rtol=0, atol=TOL[dtype])
    assert torch.equal(kin.position_joint_major(q.T), want.T)  # a strided qT as well


def test_position_of_a_chain_that_reads_joint_values_on_rows(generic_urdf, generator):
    # a prismatic joint: its value enters the kernel itself, which then gets a copy
    kin = Kinematics.from_urdf(generic_urdf, "tool", dtype=torch.float64, compile_mode="never")
    assert kin._kernel.reads_rows
    q = random_q(kin, 50, generator)
    assert torch.equal(kin.position(q), kin._kernel.position(q.T.contiguous()).T)
    torch.testing.assert_close(kin.position(q), pk_pose(kin.chain, q)[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("mode", ["never", "always"])
def test_non_finite_q_raises_also_in_the_joint_position_does_not_use(compile_calls, mode):
    # the iiwa's end position does not depend on its last joint: the check is on the input
    kin = Kinematics.iiwa14(compile_mode=mode, compile_min_batch=1)
    for bad in (math.nan, math.inf, -math.inf):
        q = torch.zeros(5, 7)
        q[3, 6] = bad
        with pytest.raises(ValueError, match=r"q must be finite, but 1 entries.*\(3, 6\)"):
            kin.position(q)
        with pytest.raises(ValueError, match="qT must be finite"):
            kin.position_joint_major(q.T)
        with pytest.raises(ValueError, match="q must be finite"):
            kin.position(q.requires_grad_(True))


def test_compiled_float64_keeps_float64_trigonometry(compile_calls, iiwa, generator):
    kin = Kinematics.iiwa14(dtype=torch.float64, compile_mode="always")
    q = random_q(kin, 20, generator)
    assert torch.allclose(kin.position(q), iiwa[torch.float64].position(q), rtol=0, atol=1e-14)
    assert len(compile_calls) == 1  # it went the compiled way


def test_position_kernel_computes_no_trigonometry_of_joints_it_does_not_use(iiwa, generator):
    # the iiwa's end position does not depend on its last joint (the flange's axis)
    kin = iiwa[torch.float64]
    qT = random_q(kin, 8, generator).T.contiguous()
    want = kin._kernel.position(qT)
    qT[6] = math.nan
    for variant in ("eager", "functional", "buffered"):
        got = kin._kernel.variant("position", variant)(qT)
        assert torch.allclose(got, want, rtol=0, atol=1e-6)
    got, copy = kin._kernel.variant("position", "on_rows")(qT.T)  # row-major input
    assert torch.allclose(got, want, rtol=0, atol=1e-6) and copy[6].isnan().all()
    assert kin._kernel.pose(qT)[1].isnan().all()  # the orientation does


def test_jacobian_matches_finite_differences(iiwa, generator):
    kin = iiwa[torch.float64]
    q = random_q(kin, 4, generator)
    h = 1e-6
    eye = torch.eye(7, dtype=torch.float64)
    fd = torch.stack([(kin.position(q + h * e) - kin.position(q - h * e)) / (2 * h)
                      for e in eye], dim=-1)  # (4, 3, 7)
    assert torch.allclose(kin.jacobian(q), fd, rtol=0, atol=1e-8)


# ------------------------------------------------------------------ inverse kinematics


@pytest.mark.parametrize("dtype", DTYPES)
def test_inverse_reaches_reachable_targets(iiwa, dtype, generator):
    kin = iiwa[dtype]
    q_true = random_q(kin, 64, generator, scale=0.8).reshape(2, 32, 7)
    target = kin.position(q_true)
    q, error = kin.inverse(target)
    assert q.shape == (2, 32, 7) and error.shape == (2, 32)
    lower, upper = kin.joint_limits
    assert bool(((q >= lower) & (q <= upper)).all())
    reached = torch.linalg.vector_norm(kin.position(q) - target, dim=-1)
    assert float(reached.max()) < 1e-4
    assert torch.allclose(error, reached, atol=1e-6)


def test_inverse_respects_limits_and_start(iiwa):
    kin = iiwa[torch.float64]
    lower, upper = kin.joint_limits
    # out of reach: the best it can do is stretch towards it, within the limits
    q, error = kin.inverse(torch.tensor([2.0, 0.0, 0.4], dtype=torch.float64))
    assert q.shape == (7,) and float(error) > 2.0 - 1.306
    assert bool(((q >= lower) & (q <= upper)).all())
    # a start configuration, broadcast over targets; zero iterations return it clamped
    q0 = torch.full((7,), 10.0, dtype=torch.float64)
    q, _ = kin.inverse(torch.zeros(3, 3), q0, iterations=0)
    assert torch.equal(q, upper.expand(3, 7))
    assert torch.allclose(kin.home, torch.tensor(IIWA14_HOME, dtype=torch.float64))


# ------------------------------------------------------------------ bad input


def test_bad_q_raises(iiwa):
    kin = iiwa[torch.float32]
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., n_joints\) = "
                                         r"\(\.\.\., 7\), got \(5, 6\)"):
        kin.position(torch.zeros(5, 6))
    for method in (kin.pose, kin.jacobian, kin.clamp):
        with pytest.raises(ValueError, match="got \\(6,\\)"):
            method(torch.zeros(6))
    with pytest.raises(ValueError, match=r"qT must have shape \(n_joints, \.\.\.\) = \(7"):
        kin.position_joint_major(torch.zeros(5, 7))
    bad = torch.zeros(4, 7)
    bad[2, 3] = float("nan")
    with pytest.raises(ValueError, match=r"q must be finite, but 1 entries.*\(2, 3\)"):
        kin.position(bad)
    bad[2, 3] = float("inf")
    with pytest.raises(ValueError, match="q must be finite"):
        kin.jacobian(bad)
    huge = torch.full((2, 7), 3e38)  # finite, but its sum overflows: still accepted
    assert bool(torch.isfinite(kin.position(huge)).all())
    with pytest.raises(ValueError, match="position must be finite"):
        kin.inverse(torch.tensor([float("nan"), 0, 1]))
    with pytest.raises(ValueError, match="position must have shape"):
        kin.inverse(torch.zeros(2))
    with pytest.raises(TypeError, match="q must be a real floating tensor"):
        kin.position(torch.zeros(7, dtype=torch.complex64))


def test_dtype_and_device_are_converted(iiwa, generator):
    kin = iiwa[torch.float32]
    q64 = random_q(iiwa[torch.float64], 5, generator)
    pos = kin.position(q64)
    assert pos.dtype == torch.float32
    assert torch.allclose(pos, kin.position(q64.float()))
    assert kin.position([0.0] * 7).dtype == torch.float32  # array-likes too
    assert kin.position(torch.zeros(7, dtype=torch.int64)).shape == (3,)
    moved = Kinematics.iiwa14(compile_mode="never").to(torch.float64)
    assert moved.dtype == torch.float64 and moved.chain.dtype == torch.float64
    assert torch.allclose(moved.position(q64), pk_pose(moved.chain, q64)[0], atol=1e-10)
    assert set(moved.state_dict()) == {"lower", "upper", "home"}


# ------------------------------------------------------------------ loading errors


def test_missing_file():
    with pytest.raises(FileNotFoundError, match="URDF file not found"):
        Kinematics.from_urdf("/nonexistent/robot.urdf", "tool")


def test_bad_options(generic_urdf):
    with pytest.raises(ValueError, match="backend must be one of"):
        Kinematics.from_urdf(generic_urdf, "tool", backend="mujoco")
    with pytest.raises(ValueError, match="compile_mode must be one of"):
        Kinematics.from_urdf(generic_urdf, "tool", compile_mode=True)
    with pytest.raises(TypeError, match="dtype must be a floating"):
        Kinematics.from_urdf(generic_urdf, "tool", dtype=torch.int32)
    with pytest.raises(ValueError, match="home must have shape"):
        Kinematics.from_urdf(generic_urdf, "tool", home=[0.0, 0.0])
    with pytest.raises(ValueError, match="no movable joints"):
        Kinematics.from_urdf(generic_urdf, "a", root_link="a")


def test_urdf_path_is_relative_to_the_package():
    import torch_rwpo

    assert IIWA14_URDF == Path(torch_rwpo.__file__).resolve().parent / "robots" / \
        "iiwa14" / "iiwa14.urdf"


def test_an_unknown_device_is_named_for_urdf_and_mjcf_robots():
    from pathlib import Path

    robots = Path(__file__).parent / "data" / "robots"
    with pytest.raises(ValueError, match=r"device = 'gpu' is not a device name .* available: cpu"):
        Kinematics.from_urdf(robots / "ur5e_like.urdf", "tool0", device="gpu")
    with pytest.raises(ValueError, match=r"device = 'gpu' is not a device name .* available: cpu"):
        Kinematics.from_mjcf(robots / "gen3_like.xml", "pinch", device="gpu")
