"""Via points: distances at a phase and over the trajectory, maps, batching, gradients."""

import pytest
import torch

from torch_rwpo.basis import gaussian_basis, phase, weights_to_trajectory
from torch_rwpo.objectives import (
    ViaPoint,
    at_phase,
)


def test_min_distance_over_trajectory_closed_form(line):
    vp = ViaPoint(torch.tensor([0.55, 0.3, 0.4], dtype=torch.float64))
    # closest step of the line: x = 0.5 or 0.6, at distance sqrt(0.05^2 + 0.3^2 + 0.4^2)
    expected = (0.05**2 + 0.3**2 + 0.4**2) ** 0.5
    torch.testing.assert_close(vp(line()), torch.tensor(expected, dtype=torch.float64))


def test_distance_at_phase_interpolates(line):
    vp = ViaPoint(torch.tensor([0.0, 0.0, 0.0], dtype=torch.float64), phase=0.33)
    torch.testing.assert_close(vp(line()), torch.tensor(0.33, dtype=torch.float64))
    torch.testing.assert_close(at_phase(line(), 1.0), line()[-1])
    torch.testing.assert_close(at_phase(line(), 0.0), line()[0])


def test_batched_targets_and_sample_dims(line):
    traj = line().expand(5, 2, 11, 3)  # (S, B, T, D)
    targets = torch.tensor([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]], dtype=torch.float64)  # (B, P)
    d = ViaPoint(targets)(traj)
    assert d.shape == (5, 2)
    torch.testing.assert_close(d[0], torch.tensor([0.0, 1.0], dtype=torch.float64))


def test_map_turns_trajectory_into_target_space(line):
    vp = ViaPoint(torch.tensor([2.0], dtype=torch.float64), map=lambda y: y[..., :1] * 2)
    torch.testing.assert_close(vp(line()), torch.tensor(0.0, dtype=torch.float64))
    mapped_calls = []

    def fk(y):
        mapped_calls.append(y.shape)
        return y[..., :1]

    ViaPoint(torch.tensor([0.5]), phase=0.5, map=fk)(line(dtype=torch.float32).expand(4, 11, 3))
    assert mapped_calls == [(4, 3)], "with a phase only the interpolated point is mapped"


def test_target_must_match_map_output(line):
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


def test_gradient_flows_through_via_point(line):
    traj = line().clone().requires_grad_()
    ViaPoint(torch.tensor([0.5, 1.0, 0.0], dtype=torch.float64), phase=0.5)(traj).backward()
    # the distance |traj[5] - target| (phase 0.5 is step 5 of 11): its gradient is the unit
    # vector from the target to the point there, (0, -1, 0), and 0 at every other step
    expected = torch.zeros(11, 3, dtype=torch.float64)
    expected[5, 1] = -1.0
    torch.testing.assert_close(traj.grad, expected, rtol=0, atol=1e-15)


def test_gradcheck_of_the_minimum_distance_on_joint_major_trajectories():
    # weights_to_trajectory returns (..., T, D) views of joint-major (D, ..., T) memory,
    # which the minimum distance works on directly: its gradient must survive that path
    psi = gaussian_basis(phase(12, dtype=torch.float64), 4)
    w = torch.randn(5, 2, 12, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    vp = ViaPoint(torch.tensor([0.2, -0.1, 0.3], dtype=torch.float64))
    assert weights_to_trajectory(w, psi).movedim(-1, 0).is_contiguous()
    assert torch.autograd.gradcheck(lambda w: vp(weights_to_trajectory(w, psi)),
                                    (w.requires_grad_(),))




@pytest.mark.parametrize("phase_", [0.5, None])
def test_an_exact_hit_has_a_zero_gradient_not_nan(line, phase_):
    # the distance |x - target| has the subgradient 0 at its minimum; a plain sqrt of the
    # squared distance would give 0 * inf = NaN there and poison a gradient step
    traj = line().clone().requires_grad_()  # passes through (0.5, 0, 0) at phase 0.5
    vp = ViaPoint(torch.tensor([0.5, 0.0, 0.0], dtype=torch.float64), phase=phase_)
    d = vp(traj)
    d.backward()
    assert float(d.detach()) == 0.0
    assert torch.equal(traj.grad, torch.zeros_like(traj))


def test_gradcheck_at_a_phase_and_of_the_target(line):
    traj = (line() + 0.1).requires_grad_()
    target = torch.tensor([0.3, -0.2, 0.4], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda y, t: ViaPoint(t, phase=0.37)(y), (traj, target))
    assert torch.autograd.gradcheck(lambda y, t: ViaPoint(t)(y), (traj, target))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_minimum_distance_is_the_same_in_either_layout_and_for_batched_tasks(dtype):
    # (S, B, T, D) trajectories of B tasks, each with its own via point (B, D)
    g = torch.Generator().manual_seed(1)
    psi = gaussian_basis(phase(20, dtype=dtype), 5)
    w = torch.randn(6, 4, 3 * 5, dtype=dtype, generator=g)
    traj = weights_to_trajectory(w, psi)  # joint-major memory
    targets = torch.randn(4, 3, dtype=dtype, generator=g)
    vp = ViaPoint(targets)
    got = vp(traj)
    assert got.shape == (6, 4)
    tol = 1e-6 if dtype == torch.float32 else 1e-12
    torch.testing.assert_close(got, vp(traj.contiguous()), rtol=tol, atol=tol)
    reference = (traj - targets[:, None, :]).norm(dim=-1).amin(-1)
    torch.testing.assert_close(got, reference, rtol=tol, atol=tol)
    for b in range(4):  # batch == loop over the tasks
        torch.testing.assert_close(got[:, b], ViaPoint(targets[b])(traj[:, b]))
    # a target of more batch dims than the trajectories broadcasts as in (..., T, P)
    torch.testing.assert_close(ViaPoint(targets[:, None, :])(traj[0]),
                               ViaPoint(targets[:, None, :])(traj[0].contiguous()),
                               rtol=tol, atol=tol)


def test_step_is_the_step_a_phase_falls_on():
    target = torch.zeros(3)
    assert ViaPoint(target).step(50) is None
    assert ViaPoint(target, phase=0.0).step(50) == 0
    assert ViaPoint(target, phase=1.0).step(50) == 49
    assert ViaPoint(target, phase=0.5).step(51) == 25
    assert ViaPoint(target, phase=0.5).step(50) is None  # between steps 24 and 25
    assert ViaPoint(target, phase=0.37).step(50) is None


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_a_phase_on_a_step_read_off_the_mapped_trajectory_equals_the_interpolation(
        iiwa_kin64, dtype):
    from torch_rwpo import Kinematics

    kin = iiwa_kin64 if dtype == torch.float64 else Kinematics.iiwa14(compile_mode="never")
    n_steps = 21
    g = torch.Generator().manual_seed(3)
    psi = gaussian_basis(phase(n_steps, dtype=dtype), 5)
    traj = weights_to_trajectory(0.5 * torch.randn(8, 3, 7 * 5, dtype=dtype, generator=g), psi)
    targets = torch.randn(3, 3, dtype=dtype, generator=g)  # B = 3 tasks
    mapped = kin.position(traj)  # (8, 3, T, 3), every configuration
    tol = 1e-6 if dtype == torch.float32 else 1e-12
    for z in (0.0, 0.25, 0.5, 1.0):
        vp = ViaPoint(targets, phase=z, map=kin.position)
        step = vp.step(n_steps)
        assert step == round(z * (n_steps - 1))  # a phase on a step: that step
        torch.testing.assert_close(vp.distance(mapped[..., step, :]), vp(traj),
                                   rtol=tol, atol=tol)
