"""Gradients through the whole path: ProMP parameters -> reparameterised samples ->
trajectories -> forward kinematics -> via point distances and penalties -> a loss.

gradcheck in float64 of the composition (the pieces are checked in their own modules'
tests), torch.func (grad, vmap, per-task gradients, jacrev), a torch.compile-d loss
against eager gradients, and a network trained through it (the ProMP as a layer)."""

import math

import pytest
import torch
from compile_checks import compiled
from torch import nn

from torch_rwpo import Penalties, ProMP, ViaPoint
from torch_rwpo.basis import gaussian_basis, phase, weights_to_trajectory
from torch_rwpo.objectives import JointLimits
from torch_rwpo.reparam import rsample_weights, weights_from_noise

F64 = torch.float64
TARGETS = torch.tensor([[0.45, -0.35, 0.45], [0.65, 0.0, 0.15], [0.45, 0.35, 0.45]],
                       dtype=F64)


def task(kin, targets=TARGETS):
    """The iiwa demo's objectives (start at phase 0, grasp anywhere, place at phase 1) and
    its penalties, for targets ``(3, 3)`` or batched ``(3, B, 3)``."""
    objectives = [ViaPoint(t, phase=z, map=kin.position, name=n) for t, z, n in
                  zip(targets, (0.0, None, 1.0), ("start", "grasp", "place"), strict=True)]
    return objectives, Penalties(length=0.03, jerk=20.0, map=kin.position)


def loss_of_weights(kin, w, psi, targets=TARGETS):
    """Mean over samples of the summed distances and penalties: ``(S, *batch, N) ->
    (*batch)``."""
    objectives, penalties = task(kin, targets)
    traj = weights_to_trajectory(w, psi)
    cost = sum(obj(traj) for obj in objectives) + penalties(traj)
    return cost.mean(0)


def parameters(n_basis=2, batch=(2,), seed=0):
    """Mean ``(*batch, N)`` near a bent iiwa posture and a lower-triangular scale."""
    g = torch.Generator().manual_seed(seed)
    n = 7 * n_basis
    posture = torch.tensor([0.0, 0.5, 0.0, -1.2, 0.0, 0.6, 0.0], dtype=F64)
    mean = posture.repeat_interleave(n_basis) + 0.2 * torch.randn(*batch, n, generator=g,
                                                                   dtype=F64)
    scale = 0.05 * torch.tril(torch.randn(*batch, n, n, generator=g, dtype=F64))
    eps = torch.randn(3, *batch, n, generator=g, dtype=F64)
    return mean, scale, eps


def basis(n_steps=8, n_basis=2):
    return gaussian_basis(phase(n_steps, dtype=F64), n_basis)


# ------------------------------------------------------------------------ gradcheck
def test_gradcheck_of_the_composition(iiwa_kin64):
    mean, scale, eps = parameters()
    psi = basis()

    def loss(mean, scale):  # (B, N), (B, N, N) -> (B,)
        return loss_of_weights(iiwa_kin64, weights_from_noise(mean, eps, scale=scale), psi)

    assert torch.autograd.gradcheck(loss, (mean.requires_grad_(), scale.requires_grad_()),
                                    fast_mode=True)
    # every entry of the mean, exactly (the scale's N^2 entries only in fast mode above)
    assert torch.autograd.gradcheck(lambda m: loss(m, scale), (mean,))


def test_gradcheck_through_the_promp_and_its_pose(iiwa_kin64):
    # mean and covariance factor -> a ProMP built from them -> its reparameterised
    # samples -> the end effector's pose -> a position and orientation loss
    mean, scale, _ = parameters(batch=())
    target_q = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=F64)

    def loss(mean, scale):
        cov = scale @ scale.mT + 1e-4 * torch.eye(14, dtype=F64)
        promp = ProMP.from_distribution(mean, cov, n_dofs=7)
        traj = promp.sample(3, 6, generator=torch.Generator().manual_seed(1))  # (S, T, 7)
        position, quaternion = iiwa_kin64.pose(traj)
        return (position - TARGETS[1]).square().sum() + (quaternion @ target_q).square().sum()

    assert torch.autograd.gradcheck(loss, (mean.requires_grad_(), scale.requires_grad_()),
                                    fast_mode=True)


def test_backward_twice_and_without_inplace_errors(iiwa_kin64):
    # every op on the path keeps what its backward needs: two backward passes over one
    # graph give the same gradient (an in-place op on a saved tensor would raise)
    mean, scale, eps = parameters()
    mean.requires_grad_()
    loss = loss_of_weights(iiwa_kin64, weights_from_noise(mean, eps, scale=scale),
                           basis()).sum()
    first, = torch.autograd.grad(loss, mean, retain_graph=True)
    second, = torch.autograd.grad(loss, mean)
    assert torch.equal(first, second) and first.abs().sum() > 0


# ------------------------------------------------------------------------ torch.func
def test_func_grad_equals_autograd(iiwa_kin64):
    mean, scale, eps = parameters()
    psi = basis()

    def total(mean):
        return loss_of_weights(iiwa_kin64, weights_from_noise(mean, eps, scale=scale),
                               psi).sum()

    leaf = mean.clone().requires_grad_()
    total(leaf).backward()
    torch.testing.assert_close(torch.func.grad(total)(mean), leaf.grad)


def test_vmap_over_tasks_and_per_task_gradients_equal_the_batched_call(iiwa_kin64):
    mean, scale, eps = parameters(batch=(4,))
    psi = basis()

    def one(mean, scale, eps):  # one task: (N,), (N, N), (S, N) -> ()
        return loss_of_weights(iiwa_kin64, weights_from_noise(mean, eps, scale=scale), psi)

    mapped = torch.func.vmap(one, in_dims=(0, 0, 1))(mean, scale, eps)
    torch.testing.assert_close(mapped, loss_of_weights(
        iiwa_kin64, weights_from_noise(mean, eps, scale=scale), psi))
    per_task = torch.func.vmap(torch.func.grad(one), in_dims=(0, 0, 1))(mean, scale, eps)
    for b in range(4):
        leaf = mean[b].clone().requires_grad_()
        one(leaf, scale[b], eps[:, b]).backward()
        torch.testing.assert_close(per_task[b], leaf.grad)


def test_jacrev_of_the_kinematics_is_its_jacobian(iiwa_kin64, generator):
    q = 0.5 * torch.randn(5, 7, dtype=F64, generator=generator)
    jac = torch.func.vmap(torch.func.jacrev(iiwa_kin64.position))(q)
    torch.testing.assert_close(jac, iiwa_kin64.jacobian(q))


# ------------------------------------------------------------------------ torch.compile
def test_compiled_kinematics_have_the_eager_gradient(iiwa_kin64, generator):
    # Kinematics compiles only calls without gradients; a torch.compile-d caller traces
    # the fused kernel, and AOTAutograd derives its backward: the eager gradient
    q = 0.5 * torch.randn(6, 7, dtype=F64, generator=generator)
    v = torch.randn(6, 3, dtype=F64, generator=generator)
    eager = q.clone().requires_grad_()
    (iiwa_kin64.position(eager) * v).sum().backward()
    traced = q.clone().requires_grad_()
    position = torch.compile(iiwa_kin64.position, dynamic=False)
    with compiled():
        (position(traced) * v).sum().backward()
    torch.testing.assert_close(traced.grad, eager.grad, rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------------ a layer
class Head(nn.Module):
    """Via point targets ``(B, 3, 3)`` -> residual weights on a base mean ``(B, N)``."""

    def __init__(self, base_mean: torch.Tensor, hidden: int = 32):
        super().__init__()
        self.register_buffer("base", base_mean)
        self.net = nn.Sequential(nn.Linear(9, hidden), nn.Tanh(),
                                 nn.Linear(hidden, base_mean.shape[-1]))

    def forward(self, targets):
        return self.base + 0.1 * self.net(targets.flatten(-2))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_a_network_receives_finite_nonzero_gradients_through_a_batched_task_space_loss(
        iiwa_kin, iiwa_kin64, iiwa_scenario, dtype):
    kin = iiwa_kin if dtype == torch.float32 else iiwa_kin64
    torch.manual_seed(0)
    base = ProMP(7, 5, cov_floor=1e-3, dtype=dtype).fit(iiwa_scenario.demos)
    head = Head(base.mean).to(dtype)
    g = torch.Generator().manual_seed(2)
    targets = (TARGETS.to(dtype) + 0.05 * torch.randn(8, 3, 3, generator=g, dtype=dtype))
    n = base.n_weights
    promp = ProMP.from_distribution(head(targets), base.cov.expand(8, n, n), n_dofs=7)
    assert promp.batch_shape == (8,) and promp.dtype == dtype
    traj = promp.sample(4, 40, generator=g)  # (S, B, T, 7), reparameterised
    objectives, penalties = task(kin, targets.transpose(0, 1))  # targets (3, B, 3)
    limits = JointLimits.of(kin, margin=0.05, weight=10.0)
    loss = (sum(o(traj) for o in objectives) + penalties(traj) + limits(traj)).mean()
    loss.backward()
    for name, p in head.named_parameters():
        assert torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, name


def test_gradcheck_of_a_network_through_the_promp_layer(iiwa_kin64):
    torch.manual_seed(0)
    lin = nn.Linear(3, 14, dtype=F64)
    posture = torch.tensor([0.0, 0.5, 0.0, -1.2, 0.0, 0.6, 0.0], dtype=F64)
    base = posture.repeat_interleave(2)
    x = torch.tensor([[0.1, -0.2, 0.3], [0.0, 0.4, -0.1]], dtype=F64)  # (B, 3) inputs
    cov = (1e-3 * torch.eye(14, dtype=F64)).expand(2, 14, 14)
    objectives, penalties = task(iiwa_kin64)

    def loss(weight, bias):
        mean = base + torch.nn.functional.linear(x, weight, bias)  # (B, N)
        promp = ProMP.from_distribution(mean, cov, n_dofs=7)
        traj = promp.sample(2, 8, generator=torch.Generator().manual_seed(3))
        return sum(o(traj) for o in objectives) + penalties(traj)  # (S, B)

    assert torch.autograd.gradcheck(loss, (lin.weight.detach().clone().requires_grad_(),
                                           lin.bias.detach().clone().requires_grad_()))


def test_rsample_of_a_network_scale_is_differentiable(iiwa_kin64):
    # a network may output a diagonal std instead of a covariance: rsample_weights takes it
    mean, _, _ = parameters(batch=(3,))
    log_std = torch.full_like(mean, math.log(0.05)).requires_grad_()

    def loss(log_std):  # the same noise at every call: a function of the std alone
        w = rsample_weights(mean, 6, std=log_std.exp(),
                            generator=torch.Generator().manual_seed(4))
        return loss_of_weights(iiwa_kin64, w, basis())

    loss(log_std).sum().backward()
    assert log_std.grad.abs().sum() > 0
    # and the gradient is the right one: float64 finite differences
    assert torch.autograd.gradcheck(loss, (log_std,), fast_mode=True)
