"""
torch_rwpo in learning code
===========================

Everything between a ProMP's parameters and a task-space cost is differentiable: the
reparameterised samples (:mod:`torch_rwpo.reparam`), the basis, the robot's forward
kinematics and the via point distances and penalties. This tutorial uses that three ways:
a ProMP as a layer of a network, gradient refinement of a mean after RWPO or IK
conditioning (:func:`~torch_rwpo.refine.refine_mean`), and a network that adapts the
iiwa's ProMP to new via points in one forward pass
(:mod:`torch_rwpo.tasks.amortised`; the full-size run is
``examples/amortised_adaptation.py``).
"""

# %%
# A ProMP as a layer
# ------------------
# :meth:`ProMP.from_distribution <torch_rwpo.promp.ProMP.from_distribution>` builds a
# ProMP from tensors that a network computed, without cutting the graph; its dtype and
# device are the inputs'. Its samples are reparameterised, so a loss of the sampled
# end-effector paths reaches the network's parameters.
import torch
from matplotlib.figure import Figure
from torch import nn

from torch_rwpo import Kinematics, Penalties, ProMP, ViaPoint
from torch_rwpo.refine import refine_mean
from torch_rwpo.tasks.amortised import (
    ViaPointNetwork,
    sample_iiwa_targets,
    train_network,
    via_point_distances,
)
from torch_rwpo.tasks.iiwa import (
    IIWA_N_STEPS,
    IIWA_PENALTIES,
    IIWA_TASK,
    iiwa_promp,
    iiwa_table_scenario,
)

torch.set_num_threads(1)  # small tensors: one thread is faster (see Performance)
torch.manual_seed(0)
kin = Kinematics.iiwa14()
scenario = iiwa_table_scenario(kin)
base = iiwa_promp(scenario)  # 7 DoFs x 21 basis functions, fitted to 10 demonstrations
n = base.n_weights

head = nn.Linear(3, n)  # place target (3,) -> residual weights (N,)
places = IIWA_TASK[2] + 0.05 * torch.randn(8, 3)  # 8 tasks
promp = ProMP.from_distribution(base.mean + 0.01 * head(places), base.cov.expand(8, n, n),
                               n_dofs=7, width=base.width)
paths = promp.sample(16, 50, generator=torch.Generator().manual_seed(1))  # (S, B, T, 7)
place = ViaPoint(places, phase=1.0, map=kin.position)  # one target per task: (B, 3)
loss = place(paths).mean()
loss.backward()
print(f"loss {float(loss.detach()):.3f} m; gradient norm of the head's weight "
      f"{float(head.weight.grad.norm()):.3g}")

# %%
# ``torch.func`` works on the pieces as well: per-task gradients with ``vmap(grad(...))``
# over the mean weights of 8 tasks, through the kinematics.
basis = base.basis(50)


def place_distance(mean, target):  # one task: (N,), (3,) -> ()
    path = (mean.view(7, -1) @ basis.T).T  # (T, 7)
    return (kin.position(path[-1]) - target).norm()


grads = torch.func.vmap(torch.func.grad(place_distance))(base.mean.expand(8, n), places)
print("per-task gradients:", tuple(grads.shape))

# %%
# Gradient refinement
# -------------------
# The mean of the demonstrations misses the task's via points by centimetres. A few
# L-BFGS steps on the mean weights through the forward kinematics, with RWPO's length
# and jerk penalties and the joint limits, bring it onto them; the covariance is kept.
# After RWPO (or IK conditioning,
# :func:`~torch_rwpo.tasks.iiwa.ik_conditioned`), pass its result the same way: the
# last fraction of a millimetre is what sampling reaches slowest.
objectives = scenario.objectives()
penalties = Penalties(**IIWA_PENALTIES, map=kin.position)
refined = refine_mean(base, objectives, n_steps=IIWA_N_STEPS, limits=kin,
                      penalties=penalties)
for name, before, after in zip(refined.names, refined.before, refined.after, strict=True):
    print(f"{name}: {1e3 * float(before):.1f} mm -> {1e3 * float(after):.5f} mm")
print(f"{refined.steps} L-BFGS steps, {refined.evaluations} evaluations; within the joint "
      f"limits: {bool(refined.within_limits)}")

# %%
# Amortised adaptation
# --------------------
# :class:`~torch_rwpo.tasks.amortised.ViaPointNetwork` maps the three via points of a task
# to the ProMP's mean weights (residuals on the fitted ProMP), and
# :func:`~torch_rwpo.tasks.amortised.train_network` trains it through the kinematics on
# random targets in 10 cm cubes around the demo task. A short training here; the example
# trains longer and compares with RWPO.
network = ViaPointNetwork(base, centre=IIWA_TASK)
log = train_network(network, kin, steps=150, batch_size=128, penalties=penalties,
                    generator=torch.Generator().manual_seed(0))
unseen = sample_iiwa_targets(kin, 200, generator=torch.Generator().manual_seed(1))
with torch.no_grad():
    d = via_point_distances(network(unseen), unseen, kin, base.basis(IIWA_N_STEPS))
print(f"trained in {log.seconds:.1f} s; 200 unseen tasks: median {1e3 * float(d.median()):.2f}"
      f" mm, worst {1e3 * float(d.max()):.2f} mm")

fig_loss = Figure(figsize=(5, 3), layout="constrained")
ax = fig_loss.subplots()
ax.semilogy(log.loss.numpy())
ax.set_xlabel("training step")
ax.set_ylabel("summed distances (m)")
