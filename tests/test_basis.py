"""The phase and the normalised Gaussian basis: closed forms, denormals, the block basis."""

import math

import pytest
import torch

from torch_rwpo import ProMP
from torch_rwpo.basis import (
    block_basis,
    default_width,
    gaussian_basis,
    gaussian_basis_derivative,
    phase,
)


def test_basis_closed_form_and_normalised():
    z = torch.linspace(0, 1, 37, dtype=torch.float64)
    k, h = 7, 0.01
    psi = gaussian_basis(z, k, width=h)
    centres = torch.linspace(0, 1, k, dtype=torch.float64)
    b = torch.exp(-((z[:, None] - centres) ** 2) / (2 * h))
    torch.testing.assert_close(psi, b / b.sum(-1, keepdim=True), rtol=1e-12, atol=1e-15)
    torch.testing.assert_close(psi.sum(-1), torch.ones(37, dtype=torch.float64))


def test_basis_has_no_denormals_and_no_nan_when_narrow():
    z = phase(500, dtype=torch.float32)
    psi = gaussian_basis(z, 50)
    tiny = torch.finfo(torch.float32).tiny
    assert not ((psi > 0) & (psi < tiny)).any(), "denormal entries left in the basis"
    # a very narrow basis underflows every b_k far from its centre; the softmax still
    # normalises without 0/0
    psi = gaussian_basis(z, 5, width=1e-6)
    assert torch.isfinite(psi).all()
    torch.testing.assert_close(psi.sum(-1), torch.ones(500))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("width", [1e-300, 5e-324, 1e-40])
def test_basis_narrower_than_the_dtype_is_one_hot_not_nan(dtype, width):
    # 2 * width is 0 in float32 (and 5e-324 is a float64 denormal): every log-activation
    # was -inf or -0/0 and the basis all-NaN; now each row goes to its nearest centre
    z = phase(41, dtype=dtype)
    psi = gaussian_basis(z, 5, width=width)
    assert torch.isfinite(psi).all()
    torch.testing.assert_close(psi.sum(-1), torch.ones(41, dtype=dtype))
    nearest = (z[:, None] - torch.linspace(0, 1, 5, dtype=dtype)).abs().argmin(-1)
    unique = ((z * 4).frac() - 0.5).abs() > 1e-3  # away from midpoints between centres
    assert torch.equal(psi[unique].argmax(-1), nearest[unique])
    assert torch.equal(psi[unique].amax(-1), torch.ones(int(unique.sum()), dtype=dtype))


def test_promp_with_a_basis_narrower_than_float32_has_a_finite_mean():
    t = torch.linspace(0, 1, 30)[:, None]
    demos = [torch.cat([t, t**2], -1) + 0.01 * i for i in range(4)]
    promp = ProMP(2, 5, width=1e-300, dtype=torch.float32).fit(demos)
    mean = promp.mean_trajectory(30)
    assert torch.isfinite(mean).all() and torch.isfinite(promp.cov).all()
    # a one-hot basis: each step is the weight of its nearest centre, the mean of the demo
    # samples nearest to it
    assert float((mean - torch.stack(demos).mean(0)).abs().max()) < 0.2


def test_block_basis_matches_kron():
    psi = gaussian_basis(phase(9, dtype=torch.float64), 4)
    phi = block_basis(psi, 3)
    for t in range(9):
        torch.testing.assert_close(phi[t], torch.kron(torch.eye(3, dtype=torch.float64),
                                                      psi[t][None]))


def test_default_width_overlap():
    k = 10
    h = default_width(k)
    # neighbouring Gaussians meet at exp(-(dc/2)^2 / (2h)) of their peak
    dc = 1 / (k - 1)
    assert 0.5 < math.exp(-((dc / 2) ** 2) / (2 * h)) < 1.0


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("lead", [(), (5,), (4, 3)])
def test_weights_to_trajectory_is_a_view_of_joint_major_memory(dtype, lead):
    from torch_rwpo.basis import weights_to_trajectory

    psi = gaussian_basis(phase(11, dtype=dtype), 4)  # (T, K)
    w = torch.randn(*lead, 3 * 4, dtype=dtype, generator=torch.Generator().manual_seed(0))
    traj = weights_to_trajectory(w, psi)
    assert traj.shape == (*lead, 11, 3) and traj.movedim(-1, 0).is_contiguous()
    # y[..., t, d] = sum_k psi[t, k] w[..., d*K + k]
    expected = torch.einsum("tk,...dk->...td", psi, w.reshape(*lead, 3, 4))
    torch.testing.assert_close(traj, expected)
    if lead:  # a batch equals the loop over its items
        for i in range(lead[0]):
            torch.testing.assert_close(traj[i], weights_to_trajectory(w[i], psi))


# ----------------------------------------------------------------------------- derivatives
@pytest.mark.parametrize("order", [1, 2, 3, 4])
@pytest.mark.parametrize("n_basis,width", [(7, None), (12, 0.003), (1, None)])
def test_basis_derivative_equals_finite_differences(order, n_basis, width):
    # central differences of the next lower order on a fine float64 grid (error ~ step^2)
    z = torch.linspace(0, 1, 41, dtype=torch.float64)
    step = 1e-5
    lower = [gaussian_basis_derivative(z + s * step, n_basis, order=order - 1, width=width)
             for s in (1, -1)]
    fd = (lower[0] - lower[1]) / (2 * step)
    d = gaussian_basis_derivative(z, n_basis, order=order, width=width)
    scale = float(d.abs().max()) if n_basis > 1 else 1.0
    assert float((d - fd).abs().max()) <= 1e-6 * scale
    # the basis sums to 1 everywhere, so every derivative row sums to 0
    assert float(d.sum(-1).abs().max()) <= 1e-12 * scale


def test_basis_first_derivative_equals_the_quotient_rule():
    # an independent closed form: (b' sum b - b sum b') / (sum b)^2 of the raw Gaussians
    z = torch.linspace(0, 1, 53, dtype=torch.float64)
    k, h = 9, 0.004
    c = torch.linspace(0, 1, k, dtype=torch.float64)
    b = torch.exp(-((z[:, None] - c) ** 2) / (2 * h))
    db = b * (c - z[:, None]) / h
    ref = (db * b.sum(-1, keepdim=True) - b * db.sum(-1, keepdim=True)) / b.sum(-1,
                                                                           keepdim=True) ** 2
    torch.testing.assert_close(gaussian_basis_derivative(z, k, order=1, width=h), ref,
                               rtol=1e-10, atol=1e-10 * float(ref.abs().max()))


def test_basis_derivative_float32_and_order_zero_and_batch():
    z = torch.rand(3, 17, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    for order in range(5):
        d64 = gaussian_basis_derivative(z, 8, order=order)
        d32 = gaussian_basis_derivative(z.float(), 8, order=order)
        assert d32.dtype == torch.float32 and d64.shape == (3, 17, 8)
        torch.testing.assert_close(d32.double(), d64, rtol=1e-4,
                                   atol=1e-5 * float(d64.abs().max()))
        for i in range(3):  # batch == loop
            torch.testing.assert_close(d64[i], gaussian_basis_derivative(z[i], 8, order=order))
    torch.testing.assert_close(gaussian_basis_derivative(z, 8, order=0), gaussian_basis(z, 8))


def test_basis_derivative_gradcheck_and_narrow_basis_is_finite():
    z = torch.linspace(0.05, 0.95, 6, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: gaussian_basis_derivative(x, 5, order=2), (z,))
    for dtype in (torch.float32, torch.float64):
        d = gaussian_basis_derivative(phase(41, dtype=dtype), 5, order=3, width=1e-300)
        assert not torch.isnan(d).any()


@pytest.mark.parametrize("order", [-1, 5, 1.0, True])
def test_basis_derivative_bad_order(order):
    with pytest.raises(ValueError, match="order must be an int in 0..4"):
        gaussian_basis_derivative(torch.zeros(3), 4, order=order)
