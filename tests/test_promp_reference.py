"""torch_rwpo's ProMP against independent references.

The main reference is ``movement_primitives.promp.ProMP`` (numpy, dense block matrices,
``pinv`` regression, ``inv`` conditioning); ``mp_pytorch``'s ProMP (torch, its own basis
generator) is a second one for the operations it has (per-demo regression and the
trajectory standard deviation; it has no conditioning).

Both references use the same basis as ours once configured alike: K centres
``linspace(0, 1, K)`` and ``exp(-(z - c)^2 / (2 h))`` normalised over the centres, with
``h = -1 / (8 K^2 ln 0.7)`` (movement_primitives' ``overlap=0.7``). movement_primitives
normalises each demo's time grid to [0, 1] (``t / max(t)``), which for ``t_i = i * dt`` is
our phase ``i / (T - 1)``. mp_pytorch's width is ``h = spacing^2 / basis_bandwidth_factor``
with ``spacing = 1 / (K - 1)``; we pass the factor that gives our ``h``.

Tolerances. Everything is float64 and every system solved is well conditioned (the
regression Gram matrix has condition number ~5-13 for K <= 30 and T >= 2K; the via-point
innovation covariance is a D x D PD matrix). The libraries evaluate the same closed forms
in a different order (SVD pseudo-inverse vs LU solve, dense ``kron(I_D, Psi)`` products vs
per-DoF einsums, explicit inverse vs solve), so they agree to tens of ulps times the
condition number: the worst error measured over these tests is 6e-15 relative to the
quantity's scale. We assert ``rtol = 1e-12`` (elementwise, plus an absolute term of
1e-12 times the quantity's max), ~200x headroom over round-off, while every modelling
difference we guard against (width, centres, phase grid, weight ordering, biased ``1/n``
vs unbiased ``1/(n-1)`` covariance, the 1e-8 covariance floor) shows up at 1e-8 or more;
even our ridge 1e-11 against movement_primitives' default 1e-12 moves the weights by
5e-12 and fails. Sequential conditioning on three via points gets 10x the tolerance.
Float32 runs (regression solved in float64, results cast) are held to ``1e-5``: measured
worst 2.3e-7, float32 eps 1.2e-7 times short sums.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from movement_primitives.promp import ProMP as RefProMP
from movement_primitives.promp import via_points

from torch_rwpo import ProMP

RIDGE = 1e-11  # ours by default; movement_primitives' default is 1e-12, so we pass it
FLOOR = 1e-8  # ours by default; added to the reference covariance by hand
RTOL64 = 1e-12
RTOL32 = 1e-5


def smooth_demos(n: int, lengths, n_dofs: int, seed: int) -> list[np.ndarray]:
    """``n`` random smooth ``(T_i, D)`` demos: trend + 3 sines, varied per demo.

    ``lengths`` is one int (all demos equally long) or a sequence of ``n`` ints.
    """
    rng = np.random.default_rng(seed)
    if isinstance(lengths, int):
        lengths = [lengths] * n
    base = rng.normal(size=(n_dofs, 5))
    demos = []
    for n_steps in lengths:
        z = np.linspace(0.0, 1.0, n_steps)[:, None]  # (T, 1)
        coef = base + 0.3 * rng.normal(size=base.shape)  # (D, 5) per demo
        freq = np.array([1.0, 2.0, 3.5])
        shift = rng.uniform(0, 2 * np.pi, size=(n_dofs, 3))
        y = coef[:, 0] + coef[:, 1] * z  # (T, D)
        for j in range(3):
            y = y + coef[:, 2 + j] * np.sin(np.pi * freq[j] * z + shift[:, j])
        demos.append(y)
    return demos


def ref_time(n_steps: int, dt: float = 0.01) -> np.ndarray:
    """A time grid in seconds; movement_primitives normalises it to [0, 1] itself.

    A fresh array every call: movement_primitives divides its ``T`` argument in place.
    """
    return np.arange(n_steps) * dt


def ref_fit(demos, n_dofs: int, n_basis: int):
    """movement_primitives' per-demo weights, their mean and unbiased covariance + floor."""
    ref = RefProMP(n_dofs, n_basis)
    w = np.stack([ref.weights(ref_time(len(y)), y, lmbda=RIDGE) for y in demos])  # (n, N)
    mean = w.mean(0)
    cov = np.cov(w, rowvar=False) + FLOOR * np.eye(ref.n_weights)  # np.cov: 1/(n-1)
    ref.from_weight_distribution(mean, cov)
    return ref, w


def assert_close(actual: torch.Tensor, expected: np.ndarray, rtol: float, what: str) -> None:
    """``|a - e| <= rtol * (|e| + scale)`` elementwise, scale = max |e|."""
    expected = np.asarray(expected, dtype=np.float64)
    actual = actual.detach().double().numpy()
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    scale = float(np.abs(expected).max())
    err = np.abs(actual - expected)
    bound = rtol * (np.abs(expected) + scale)
    worst = float((err / (np.abs(expected) + scale)).max())
    assert bool((err <= bound).all()), f"{what}: max relative error {worst:.3g} > {rtol:g}"


# ---------------------------------------------------------------------- basis


@pytest.mark.parametrize("n_basis,n_steps", [(5, 50), (10, 100), (20, 100), (30, 200)])
def test_basis_equals_reference(n_basis, n_steps):
    ref = RefProMP(2, n_basis)
    expected = ref._rbfs_1d_sequence(ref_time(n_steps)).T  # (T, K)
    ours = ProMP(2, n_basis, dtype=torch.float64).basis(n_steps)
    assert_close(ours, expected, RTOL64, "basis")


# ---------------------------------------------------------------------- (a), (b): fit


@pytest.mark.parametrize("n_dofs,n_basis,n_steps,n_demos",
                         [(3, 10, 100, 25), (7, 20, 100, 20), (2, 30, 150, 8)])
def test_demo_weights_and_fit_equal_reference(n_dofs, n_basis, n_steps, n_demos):
    demos = smooth_demos(n_demos, n_steps, n_dofs, seed=n_basis)
    ref, w_ref = ref_fit(demos, n_dofs, n_basis)

    promp = ProMP(n_dofs, n_basis, dtype=torch.float64)
    as_torch = torch.as_tensor(np.stack(demos))
    # (a) per-demo weights, DoF-major on both sides (theirs: Y.T.ravel())
    assert_close(promp.demo_weights(as_torch), w_ref, RTOL64, "demo weights")
    # the list input of equal lengths gives the same
    assert_close(promp.demo_weights([torch.as_tensor(y) for y in demos]), w_ref, RTOL64,
                 "demo weights (list)")
    # (b) mean and unbiased covariance + floor
    promp.fit(as_torch)
    assert_close(promp.mean, ref.weight_mean, RTOL64, "mean")
    assert_close(promp.cov, ref.weight_cov, RTOL64, "cov")


def test_fit_is_not_biased_covariance():
    """Guard the tolerance: the biased covariance would fail the comparison above."""
    demos = smooth_demos(10, 80, 2, seed=3)
    ref, w_ref = ref_fit(demos, 2, 8)
    biased = np.cov(w_ref, rowvar=False, bias=True) + FLOOR * np.eye(16)
    promp = ProMP(2, 8, dtype=torch.float64).fit(torch.as_tensor(np.stack(demos)))
    assert_close(promp.cov, ref.weight_cov, RTOL64, "cov")
    err = np.abs(promp.cov.numpy() - biased).max() / np.abs(biased).max()
    assert err > 1e-3


def test_fit_float32_equals_reference():
    demos = smooth_demos(20, 100, 7, seed=11)
    ref, w_ref = ref_fit(demos, 7, 20)
    promp = ProMP(7, 20, dtype=torch.float32)
    as_torch = torch.as_tensor(np.stack(demos), dtype=torch.float32)
    assert promp.demo_weights(as_torch).dtype == torch.float32
    assert_close(promp.demo_weights(as_torch), w_ref, RTOL32, "demo weights float32")
    promp.fit(as_torch)
    assert promp.mean.dtype == promp.cov.dtype == torch.float32
    assert_close(promp.mean, ref.weight_mean, RTOL32, "mean float32")
    assert_close(promp.cov, ref.weight_cov, RTOL32, "cov float32")
    n_steps = 100
    assert_close(promp.mean_trajectory(n_steps), ref.mean_trajectory(ref_time(n_steps)),
                 RTOL32, "mean trajectory float32")
    assert_close(promp.std_trajectory(n_steps) ** 2, ref.var_trajectory(ref_time(n_steps)),
                 RTOL32, "var trajectory float32")


def test_demos_of_different_lengths_equal_reference_per_demo():
    """Each demo regressed on its own grid, then pooled (theirs: one ``weights()`` each)."""
    n_dofs, n_basis = 3, 12
    lengths = [40, 100, 73, 100, 150, 40, 61, 100, 88, 129, 40, 100]
    demos = smooth_demos(len(lengths), lengths, n_dofs, seed=5)
    ref, w_ref = ref_fit(demos, n_dofs, n_basis)
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64)
    as_list = [torch.as_tensor(y) for y in demos]
    assert_close(promp.demo_weights(as_list), w_ref, RTOL64, "demo weights (mixed lengths)")
    promp.fit(as_list)
    assert_close(promp.mean, ref.weight_mean, RTOL64, "mean (mixed lengths)")
    assert_close(promp.cov, ref.weight_cov, RTOL64, "cov (mixed lengths)")


# ---------------------------------------------------------------------- (c): trajectories


@pytest.mark.parametrize("n_steps", [100, 37, 250])
def test_trajectory_distribution_equals_reference(n_steps):
    """mean/var/cov trajectory of one weight distribution, on grids other than the demos'."""
    n_dofs, n_basis = 4, 15
    demos = smooth_demos(30, 100, n_dofs, seed=7)
    ref, _ = ref_fit(demos, n_dofs, n_basis)
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64).with_distribution(
        torch.as_tensor(ref.weight_mean), torch.as_tensor(ref.weight_cov))

    assert_close(promp.mean_trajectory(n_steps), ref.mean_trajectory(ref_time(n_steps)),
                 RTOL64, "mean trajectory")
    var = ref.var_trajectory(ref_time(n_steps))  # (T, D)
    assert_close(promp.std_trajectory(n_steps) ** 2, var, RTOL64, "var trajectory")
    assert_close(promp.std_trajectory(n_steps), np.sqrt(var), RTOL64, "std trajectory")
    # cross-DoF covariance per step: theirs is the (D*T, D*T) DoF-major matrix
    full = ref.cov_trajectory(ref_time(n_steps)).reshape(n_dofs, n_steps, n_dofs, n_steps)
    steps = np.arange(n_steps)
    per_step = full[:, steps, :, steps]  # advanced indices first: (T, D, D)
    assert_close(promp.cov_trajectory(n_steps), per_step, RTOL64, "cov trajectory")


def test_trajectory_of_weights_equals_reference(generator):
    n_dofs, n_basis, n_steps = 3, 10, 64
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64)
    w = torch.randn(5, n_dofs * n_basis, dtype=torch.float64, generator=generator)
    ref = RefProMP(n_dofs, n_basis)
    expected = np.stack([ref.trajectory_from_weights(ref_time(n_steps), wi) for wi in w.numpy()])
    assert_close(promp.trajectory(w, n_steps), expected, RTOL64, "trajectory of weights")


# ---------------------------------------------------------------------- (d): conditioning


@pytest.mark.parametrize("phase", [0.0, 0.37, 0.5, 1.0])
@pytest.mark.parametrize("noisy", [False, True])
def test_condition_equals_reference(phase, noisy):
    n_dofs, n_basis = 3, 10
    demos = smooth_demos(25, 100, n_dofs, seed=13)
    ref, _ = ref_fit(demos, n_dofs, n_basis)
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64).fit(torch.as_tensor(np.stack(demos)))

    y = np.array([0.3, -1.2, 2.0])
    if noisy:
        a = np.array([[0.2, 0.05, 0.0], [0.0, 0.1, 0.03], [0.01, 0.0, 0.3]])
        y_cov = a @ a.T
    else:
        y_cov = None
    expected = ref.condition_position(y, y_cov, t=phase, t_max=1.0)
    cond = promp.condition(phase, torch.as_tensor(y),
                           None if y_cov is None else torch.as_tensor(y_cov))
    assert_close(cond.mean, expected.weight_mean, RTOL64, "conditioned mean")
    # their cov' = cov - cov H^T S^-1 H cov is not symmetrised; the asymmetry is round-off
    assert_close(cond.cov, expected.weight_cov, RTOL64, "conditioned cov")
    n_steps = 100
    assert_close(cond.mean_trajectory(n_steps), expected.mean_trajectory(ref_time(n_steps)),
                 RTOL64, "conditioned mean trajectory")
    # variances: subtractive cancellation at the via point (V - V S^-1 V ~ 0 when exact)
    # makes the relative error there meaningless, so compare with the prior's scale
    var_ref = expected.var_trajectory(ref_time(n_steps))
    var_ours = cond.std_trajectory(n_steps).numpy() ** 2
    scale = promp.std_trajectory(n_steps).max().item() ** 2
    assert np.abs(var_ours - var_ref).max() <= RTOL64 * scale


def test_condition_several_via_points_equals_sequential_reference():
    """Joint conditioning on M via points == the reference conditioning one after another."""
    n_dofs, n_basis = 2, 12
    demos = smooth_demos(20, 120, n_dofs, seed=17)
    ref, _ = ref_fit(demos, n_dofs, n_basis)
    promp = ProMP(n_dofs, n_basis, dtype=torch.float64).fit(torch.as_tensor(np.stack(demos)))
    phases = np.array([0.1, 0.55, 0.9])
    ys = np.array([[0.5, -0.5], [1.0, 0.2], [-0.3, 0.8]])
    covs = np.stack([0.01 * np.eye(2), np.diag([0.02, 0.005]), 0.03 * np.eye(2)])

    expected = ref
    for p, y, c in zip(phases, ys, covs, strict=True):
        expected = expected.condition_position(y, c, t=p, t_max=1.0)
    cond = promp.condition(torch.as_tensor(phases), torch.as_tensor(ys), torch.as_tensor(covs))
    # sequential updates accumulate round-off of three rank-D updates: 10x the tolerance
    assert_close(cond.mean, expected.weight_mean, 10 * RTOL64, "mean after 3 via points")
    assert_close(cond.cov, expected.weight_cov, 10 * RTOL64, "cov after 3 via points")

    # exact via points through movement_primitives' own helper
    expected_exact = via_points(ref, phases, ys)
    cond_exact = promp.condition(torch.as_tensor(phases), torch.as_tensor(ys))
    assert_close(cond_exact.mean, expected_exact.weight_mean, 10 * RTOL64,
                 "mean after 3 exact via points")
    assert_close(cond_exact.mean_trajectory(101)[[10, 55, 90]], ys, 10 * RTOL64,
                 "exact via points are hit")


# ---------------------------------------------------------------------- mp_pytorch


def _mp_pytorch_promp(n_dofs: int, n_basis: int):
    factory = pytest.importorskip("mp_pytorch.mp").MPFactory
    h = 1.0 / (8.0 * n_basis**2 * math.log(1.0 / 0.7))  # movement_primitives' width
    # mp_pytorch: exp(-(z - c)^2 * bandwidth / 2), bandwidth = factor / spacing^2
    factor = (1.0 / (n_basis - 1)) ** 2 / h
    return factory.init_mp(mp_type="promp", num_dof=n_dofs, tau=1.0, dtype=torch.float64,
                           mp_args={"num_basis": n_basis, "basis_bandwidth_factor": factor,
                                    "num_basis_outside": 0})


def test_mp_pytorch_weights_and_std_equal_ours():
    n_dofs, n_basis, n_steps = 3, 10, 100
    demos = torch.as_tensor(np.stack(smooth_demos(12, n_steps, n_dofs, seed=19)))
    mp = _mp_pytorch_promp(n_dofs, n_basis)
    times = torch.linspace(0, 1, n_steps, dtype=torch.float64)
    w_ref = mp.learn_mp_params_from_trajs(times.expand(len(demos), -1), demos,
                                          reg=RIDGE)["params"]  # (n, N), DoF-major

    promp = ProMP(n_dofs, n_basis, dtype=torch.float64)
    assert_close(promp.basis(n_steps), mp.basis_gn.basis(times).numpy(), RTOL64,
                 "basis vs mp_pytorch")
    assert_close(promp.demo_weights(demos), w_ref.numpy(), RTOL64, "weights vs mp_pytorch")

    promp.fit(demos)
    chol = torch.linalg.cholesky(promp.cov)
    mp.update_inputs(times=times, params=promp.mean, params_L=chol)
    # mp_pytorch adds reg * max variance to the trajectory covariance (reg = 1e-4 by
    # default), and get_traj_pos_std does not pass its own reg on (0.1.4): build the
    # covariance with reg=0 first, which get_traj_pos_std then reuses from its cache
    mp.get_traj_pos_cov(reg=0.0)
    std_ref = mp.get_traj_pos_std()
    assert_close(promp.std_trajectory(n_steps), std_ref.numpy(), RTOL64, "std vs mp_pytorch")
    mean_ref = mp.get_traj_pos()
    assert_close(promp.mean_trajectory(n_steps), mean_ref.numpy(), RTOL64, "mean vs mp_pytorch")
