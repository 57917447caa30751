"""Objectives: via point distances, penalties, the user objective protocol."""

import pytest
import torch

from torch_rwpo.basis import gaussian_basis, phase, weights_to_trajectory
from torch_rwpo.objectives import (
    Penalties,
    ViaPoint,
    at_phase,
    trajectory_jerk,
    trajectory_length,
)


def line(n_steps=11, dtype=torch.float64):
    """x from 0 to 1 along a straight line, y = z = 0: ``(T, 3)``."""
    x = torch.linspace(0, 1, n_steps, dtype=dtype)
    return torch.stack([x, torch.zeros_like(x), torch.zeros_like(x)], -1)


def test_min_distance_over_trajectory_closed_form():
    vp = ViaPoint(torch.tensor([0.55, 0.3, 0.4], dtype=torch.float64))
    # closest step of the line: x = 0.5 or 0.6, at distance sqrt(0.05^2 + 0.3^2 + 0.4^2)
    expected = (0.05**2 + 0.3**2 + 0.4**2) ** 0.5
    torch.testing.assert_close(vp(line()), torch.tensor(expected, dtype=torch.float64))


def test_distance_at_phase_interpolates():
    vp = ViaPoint(torch.tensor([0.0, 0.0, 0.0], dtype=torch.float64), phase=0.33)
    torch.testing.assert_close(vp(line()), torch.tensor(0.33, dtype=torch.float64))
    torch.testing.assert_close(at_phase(line(), 1.0), line()[-1])
    torch.testing.assert_close(at_phase(line(), 0.0), line()[0])


def test_batched_targets_and_sample_dims():
    traj = line().expand(5, 2, 11, 3)  # (S, B, T, D)
    targets = torch.tensor([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]], dtype=torch.float64)  # (B, P)
    d = ViaPoint(targets)(traj)
    assert d.shape == (5, 2)
    torch.testing.assert_close(d[0], torch.tensor([0.0, 1.0], dtype=torch.float64))


def test_map_turns_trajectory_into_target_space():
    vp = ViaPoint(torch.tensor([2.0], dtype=torch.float64), map=lambda y: y[..., :1] * 2)
    torch.testing.assert_close(vp(line()), torch.tensor(0.0, dtype=torch.float64))
    mapped_calls = []

    def fk(y):
        mapped_calls.append(y.shape)
        return y[..., :1]

    ViaPoint(torch.tensor([0.5]), phase=0.5, map=fk)(line(dtype=torch.float32).expand(4, 11, 3))
    assert mapped_calls == [(4, 3)], "with a phase only the interpolated point is mapped"


def test_target_must_match_map_output():
    vp = ViaPoint(torch.tensor([1.0, 2.0]))
    with pytest.raises(ValueError, match="target has P = 2 coordinates but the trajectory map "
                                         "gives 3"):
        vp(line(dtype=torch.float32))


def test_via_point_bad_input():
    with pytest.raises(ValueError, match=r"phase must lie in \[0, 1\]"):
        ViaPoint(torch.zeros(3), phase=1.2)
    with pytest.raises(ValueError, match="target must be finite"):
        ViaPoint(torch.tensor([0.0, float("nan")]))
    with pytest.raises(ValueError, match=r"target must be a floating tensor of shape"):
        ViaPoint(torch.tensor(1.0))


def test_length_and_jerk_closed_form():
    torch.testing.assert_close(trajectory_length(line()), torch.tensor(1.0, dtype=torch.float64))
    # a straight line at constant speed has no jerk; y = t^3 has a constant third
    # difference of 6 dt^3 = 6 for unit steps: 7 of them, squared
    assert float(trajectory_jerk(line())) < 1e-12
    t = torch.arange(10, dtype=torch.float64)
    cubic = torch.stack([t**3, torch.zeros_like(t)], -1)
    torch.testing.assert_close(trajectory_jerk(cubic), torch.tensor(36.0 * 7, dtype=torch.float64))
    assert trajectory_jerk(line(3)).shape == ()


def test_penalties_weights_and_map():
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


def test_gradient_flows_through_via_point():
    traj = line().clone().requires_grad_()
    ViaPoint(torch.tensor([0.5, 1.0, 0.0], dtype=torch.float64), phase=0.5)(traj).backward()
    assert torch.isfinite(traj.grad).all() and traj.grad.abs().sum() > 0


def test_gradcheck_of_the_minimum_distance_on_joint_major_trajectories():
    # weights_to_trajectory returns (..., T, D) views of (..., D, T) memory, which the
    # minimum distance works on directly: its gradient must survive that path
    psi = gaussian_basis(phase(12, dtype=torch.float64), 4)
    w = torch.randn(5, 2, 12, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    vp = ViaPoint(torch.tensor([0.2, -0.1, 0.3], dtype=torch.float64))
    assert weights_to_trajectory(w, psi).transpose(-1, -2).is_contiguous()
    assert torch.autograd.gradcheck(lambda w: vp(weights_to_trajectory(w, psi)),
                                    (w.requires_grad_(),))


def test_trajectory_length_equals_vector_norm_and_has_finite_gradients():
    y = torch.randn(4, 10, 3, dtype=torch.float64, requires_grad=True)
    reference = torch.linalg.vector_norm(torch.diff(y, dim=-2), dim=-1).sum(-1)
    torch.testing.assert_close(trajectory_length(y), reference)
    assert torch.autograd.gradcheck(trajectory_length, (y,))
    still = torch.zeros(6, 3, dtype=torch.float64, requires_grad=True)  # zero-length steps
    trajectory_length(still).backward()
    assert torch.equal(still.grad, torch.zeros_like(still))
