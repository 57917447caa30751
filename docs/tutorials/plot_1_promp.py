"""
ProMPs: learn a trajectory distribution from demonstrations
===========================================================

A Probabilistic Movement Primitive (ProMP; thesis 2.1, Algorithm 1) represents each
demonstration by the weights ``w`` of a normalised Gaussian basis on the phase
``z in [0, 1]``, and the demonstrations by a Gaussian ``N(mu_w, Sigma_w)`` over the
weights. Demonstrations may have different lengths: each one gets its own phase grid.
"""

# %%
# Demonstrations
# --------------
# :func:`~torch_rwpo.synthetic_demos` draws human-like demonstrations: smooth
# minimum-jerk paths through noisy copies of a few waypoints, of different lengths.
import torch

from torch_rwpo import ProMP, synthetic_demos
from torch_rwpo.plotting import plot_mean_std, plot_trajectories_3d

waypoints = torch.tensor([[0.0, 0.0, 1.0], [0.5, 0.3, 1.4], [1.0, -0.2, 1.1]])
demos = synthetic_demos(waypoints, n=10, generator=torch.Generator().manual_seed(0))
print([tuple(d.shape) for d in demos])

# %%
# Fitting
# -------
# ``K`` basis functions per DoF give ``N = D K`` weights, flattened DoF-major. The fit is
# a ridge regression per demonstration (in float64) and the unbiased mean/covariance of
# the weights, plus a small diagonal floor (``cov_floor``).
promp = ProMP(n_dofs=3, n_basis=9).fit(demos)
print(promp)
print("weights:", promp.n_weights, "mean", tuple(promp.mean.shape), "cov",
      tuple(promp.cov.shape))

# %%
# Mean and standard deviation over the phase, with the demonstrations:
fig_mean_std = plot_mean_std(promp, 100, demos=demos, dof_names=["x", "y", "z"], unit="m")

# %%
# Sampling
# --------
# Shapes follow ``torch.distributions``: the sample dimension comes first.
gen = torch.Generator().manual_seed(1)
samples = promp.sample(20, 100, generator=gen)  # (S, T, D)
print(tuple(samples.shape))
fig_samples = plot_trajectories_3d(samples, demos=demos, via_points=waypoints,
                                   title="20 samples of the fitted ProMP", unit="m",
                                   via_names=["start", "top", "end"])

# %%
# Conditioning on a via point
# ---------------------------
# Gaussian conditioning makes every trajectory pass (up to the observation noise) through
# a point at a given phase; the spread collapses there and grows away from it.
target = torch.tensor([0.5, 0.45, 1.3])
conditioned = promp.condition(0.5, target, 1e-6 * torch.eye(3))
mid = conditioned.sample(1000, 101, generator=gen)[:, 50]
print("distance of the conditioned samples to the target at z = 0.5:",
      f"{torch.linalg.vector_norm(mid - target, dim=-1).mean():.2e}")
fig_conditioned = plot_mean_std(conditioned, 100, demos=demos, dof_names=["x", "y", "z"], unit="m",
                                title="conditioned on (0.5, 0.45, 1.3) at z = 0.5")

# %%
# Log-likelihood and batches
# --------------------------
# :meth:`~torch_rwpo.ProMP.log_prob` scores trajectories (computed in float64). A ProMP
# can be batched: ``expand(B)`` repeats it over B independent tasks, and every method
# broadcasts over the batch.
print("log p(demo 0 resampled to 100 steps):",
      float(promp.log_prob(promp.mean_trajectory(100))))
batched = promp.expand(4)
print("batched samples:", tuple(batched.sample(5, 100, generator=gen).shape))
