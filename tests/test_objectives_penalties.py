"""Length and jerk penalties: closed forms, weights and maps, gradients."""

import numpy as np
import pytest
import torch

from torch_rwpo.objectives import Penalties, trajectory_jerk, trajectory_length


def test_length_and_jerk_closed_form(line):
    torch.testing.assert_close(trajectory_length(line()), torch.tensor(1.0, dtype=torch.float64))
    # a straight line at constant speed has no jerk; y = t^3 has a constant third
    # difference of 6 dt^3 = 6 for unit steps: 7 of them, squared
    assert float(trajectory_jerk(line())) < 1e-12
    t = torch.arange(10, dtype=torch.float64)
    cubic = torch.stack([t**3, torch.zeros_like(t)], -1)
    torch.testing.assert_close(trajectory_jerk(cubic), torch.tensor(36.0 * 7, dtype=torch.float64))
    assert trajectory_jerk(line(3)).shape == ()


def test_penalties_weights_and_map(line):
    p = Penalties(length=0.5, jerk=2.0)
    t = torch.arange(10, dtype=torch.float64)
    cubic = torch.stack([t**3, torch.zeros_like(t)], -1)
    expected = 0.5 * trajectory_length(cubic) + 2.0 * trajectory_jerk(cubic)
    torch.testing.assert_close(p(cubic), expected)
    scaled = Penalties(length=1.0, map=lambda y: 3 * y)
    torch.testing.assert_close(scaled(line()), torch.tensor(3.0, dtype=torch.float64))
    assert Penalties()(line()).item() == 0.0
    with pytest.raises(ValueError, match="jerk must be a finite number >= 0"):
        Penalties(jerk=-1.0)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("n_steps", [0, 1, 3, 4, 5, 30])
def test_penalties_with_both_weights_match_numpy_on_short_and_long_paths(dtype, n_steps):
    # length and jerk share one first difference (the jerk is the steps' second
    # difference): both against NumPy's float64 differences, batched, with fewer steps than
    # a jerk needs (no jerk then) and with enough
    y = torch.randn(3, 2, n_steps, 3, generator=torch.Generator().manual_seed(n_steps),
                    dtype=dtype)
    x = y.double().numpy()
    length = np.linalg.norm(np.diff(x, axis=-2), axis=-1).sum(-1)
    jerk = ((np.diff(x, n=3, axis=-2) ** 2).sum((-1, -2)) if n_steps >= 4
            else np.zeros(x.shape[:-2]))
    got = Penalties(length=0.3, jerk=20.0)(y)
    assert got.dtype == dtype and got.shape == (3, 2)
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    torch.testing.assert_close(got.double(), torch.from_numpy(0.3 * length + 20.0 * jerk),
                               rtol=tol, atol=tol)
    for i in range(3):  # a batch is the loop over its trajectories
        torch.testing.assert_close(Penalties(length=0.3, jerk=20.0)(y[i]), got[i], rtol=0,
                                   atol=0)


def test_trajectory_length_equals_vector_norm_and_has_finite_gradients():
    y = torch.randn(4, 10, 3, dtype=torch.float64, requires_grad=True)
    reference = torch.linalg.vector_norm(torch.diff(y, dim=-2), dim=-1).sum(-1)
    torch.testing.assert_close(trajectory_length(y), reference)
    assert torch.autograd.gradcheck(trajectory_length, (y,))
    still = torch.zeros(6, 3, dtype=torch.float64, requires_grad=True)  # zero-length steps
    trajectory_length(still).backward()
    assert torch.equal(still.grad, torch.zeros_like(still))


def test_gradcheck_of_the_penalties_through_a_map(iiwa_kin64):
    y = (0.3 * torch.randn(2, 9, 7, dtype=torch.float64,
                           generator=torch.Generator().manual_seed(0))).requires_grad_()
    penalties = Penalties(length=0.15, jerk=100.0, map=iiwa_kin64.position)
    assert torch.autograd.gradcheck(penalties, (y,))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_penalties_are_the_same_in_either_layout(dtype):
    from torch_rwpo.basis import gaussian_basis, phase, weights_to_trajectory

    psi = gaussian_basis(phase(30, dtype=dtype), 6)
    w = torch.randn(5, 2, 7 * 6, dtype=dtype, generator=torch.Generator().manual_seed(2))
    traj = weights_to_trajectory(w, psi)  # a (..., T, D) view of joint-major memory
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    for penalty in (trajectory_length, trajectory_jerk):
        got = penalty(traj)
        assert got.shape == (5, 2)
        torch.testing.assert_close(got, penalty(traj.contiguous()), rtol=tol, atol=0)
    reference = torch.linalg.vector_norm(torch.diff(traj.double(), dim=-2), dim=-1).sum(-1)
    torch.testing.assert_close(trajectory_length(traj).double(), reference, rtol=tol, atol=0)


def test_further_costs_are_added_on_the_trajectory_itself_not_through_the_map(line):
    height = lambda y: y[..., 1].sum(-1)  # noqa: E731 - (..., T, D) -> (...)
    p = Penalties(length=1.0, map=lambda y: 3 * y, costs=[height])
    traj = line()
    torch.testing.assert_close(p(traj), 3.0 + height(traj))
    torch.testing.assert_close(p.of_trajectory(traj), height(traj))
    assert Penalties().of_trajectory(traj).item() == 0.0
    with pytest.raises(TypeError, match=r"costs\[0\] must be callable"):
        Penalties(costs=[1.0])
    with pytest.raises(TypeError, match="costs must be a sequence of callables"):
        Penalties(costs=height)
    with pytest.raises(ValueError, match=r"Penalties.costs\[0\] must map trajectories .* to "
                                         r"costs \(...\) = \(\), got \(11,\)"):
        Penalties(costs=[lambda y: y[..., 0]])(traj)


def test_rwpo_adds_further_costs_to_every_update_also_where_via_points_share_the_map():
    """A cost on the trajectory's DoF 1 above 0 keeps the optimised mean below it: with the
    via point's map shared by the penalties (one mapping per update) and without a map."""
    from torch_rwpo import RWPO, ProMP
    from torch_rwpo.objectives import ViaPoint

    promp = ProMP(2, 6, dtype=torch.float64)
    promp.fit_weights(torch.randn(8, 12, dtype=torch.float64,
                                  generator=torch.Generator().manual_seed(0)) * 0.3)
    above = lambda y: 1e3 * torch.relu(y[..., 1]).square().sum(-1)  # noqa: E731
    scale = lambda y: 1.0 * y  # noqa: E731 - the same map object for both
    for map_ in (None, scale):
        via = ViaPoint([1.0, 0.5], phase=0.5, map=map_)
        peaks = []
        for costs in ((), (above,)):
            penalties = Penalties(length=1e-3, map=map_, costs=costs)
            opt = RWPO(promp, [via], penalties=penalties, n_steps=30,
                       generator=torch.Generator().manual_seed(1))
            result = opt.run(40)
            peaks.append(float(result.promp.mean_trajectory(30)[:, 1].max()))
        assert peaks[0] > 0.3, peaks  # the via point pulls DoF 1 up to 0.5 without it
        assert peaks[1] < 0.5 * peaks[0], peaks
