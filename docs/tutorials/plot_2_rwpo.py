"""
RWPO: relevances and policy optimisation through via points
===========================================================

Relevance Weighted Policy Optimization (Ewerton et al. 2018; thesis 2.2 and 3) optimises
a ProMP so that its trajectories pass through via points. Each via point is one
objective; reward-weighted regression (RWR) updates the weight distribution once per
objective and iteration, but only along the weights that are *relevant* to it, so the
updates for one via point do not undo the others.
"""

# %%
# A task
# ------
# Ten demonstrations on a ~1 m scale and three via points on their path
# (:func:`~torch_rwpo.tasks.scenarios.cartesian_scenario`, the thesis' 3D task).
import torch

from torch_rwpo import RWPO
from torch_rwpo.plotting import plot_learning_curves, plot_relevances, plot_trajectories_3d
from torch_rwpo.relevance import PCCRelevance, pcc_relevance, rescale_relevance
from torch_rwpo.tasks.scenarios import cartesian_scenario

scenario = cartesian_scenario(3, seed=0)
promp = scenario.promp()  # K = D * M = 9 basis functions per DoF
objectives = scenario.objectives()
print(promp.n_weights, "weights;", [o.name for o in objectives])

# %%
# Relevances from Pearson correlations
# ------------------------------------
# Sample weights around the mean with a tiny isotropic variance (the thesis' 1e-7 m^2
# here, with the functional :func:`~torch_rwpo.relevance.pcc_relevance`; RWPO's
# :class:`~torch_rwpo.relevance.PCCRelevance` takes it relative to the weights' variance,
# so that it works in any units), evaluate every
# objective on the sampled trajectories, and take ``f_o(n) = |corr(w_n, d_o)|``. A via
# point at the start correlates with the first basis functions of each DoF, one at the
# end with the last: the relevance plot has one bump per DoF and via point.
opt = RWPO(promp, objectives, samples=120, n_steps=80,
           generator=torch.Generator().manual_seed(0))
pcc = pcc_relevance(promp.mean, opt.distances, samples=10_000, variance=1e-7,
                    generator=torch.Generator().manual_seed(0))
fig_pcc = plot_relevances(pcc, n_dofs=3, names=[o.name for o in objectives],
                          title="|PCC| relevances")

# %%
# Rescaling
# ---------
# Plain correlations rarely reach 1, so RWPO would only move the relevant weights part of
# the way. The thesis' ``threshold`` rescaling (the default) multiplies them by
# ``s = 2 n_viapoints`` and clips at 1; ``max`` divides by the largest.
fig_threshold = plot_relevances(rescale_relevance(pcc, "threshold"), n_dofs=3,
                                names=[o.name for o in objectives],
                                title="threshold-rescaled relevances (the default)")

# %%
# Optimisation
# ------------
# Per iteration and objective: sample from ``N(mu, diag(sigma^2 f_o))``, cost = distance,
# normalised rewards, the RWR mean update, and ``sigma^2 <- (1 - f_o) sigma^2 + f_o v`` so
# irrelevant weights keep their variance. Two details decide whether RWPO arrives:
#
# - ``v`` is the reward-weighted second moment of the samples around the mean they were
#   *drawn from*, as both of the RWPO authors' implementations compute it (the MATLAB
#   ``main.m`` and avoid_moving_walls' ``rwpo.py``). While the mean travels towards a via
#   point, ``v`` includes the squared step, so the distribution keeps exploring until it
#   has arrived. Centring ``v`` on the *new* mean (``variance_update="weighted_mean"``)
#   shrinks it by that step and freezes the optimiser short of far via points.
# - The rewards are ``softmax(-beta c / std(c))``: the temperature is relative to the
#   spread of the costs of each update (``temperature="relative"``, beta = 4). The
#   selection pressure stays the same as the distances shrink from decimetres to
#   micrometres, and does not depend on the task's units. The thesis' ``exp(-200 c)`` is
#   ``temperature="absolute", beta=200``: its selection fades once the samples' distances
#   differ by less than 1/200 m, and it means something else in millimetres.
#
# ``benchmarks/bench_quality.py`` measured both choices on 216 seeded tasks
# (:doc:`/experiments`). Plain RWR is ``relevance="uniform"``.
result = opt.run(60)
plain = RWPO(promp, objectives, samples=120, n_steps=80, relevance="uniform",
             generator=torch.Generator().manual_seed(0)).run(60)
check = torch.Generator().manual_seed(2)
for label, res in (("RWPO", result), ("plain RWR", plain)):
    d, kept = res.report.distance, res.promp.std_trajectory(80).mean()
    print(f"{label:10s} mean distance per via point (mm):",
          [f"{1e3 * x:.3f}" for x in d.tolist()], f"std kept: {1e3 * float(kept):.3f} mm")

# %%
# Both arrive here. The difference is the distribution they leave: plain RWR shrinks every
# weight's variance until all samples are one trajectory; RWPO shrinks the relevant ones
# and keeps the demonstrations' variability elsewhere. On harder tasks (5 via points far
# from the demonstrations, the iiwa) plain RWR also stops short (:doc:`/experiments`).
#
# Did it arrive?
# --------------
# ``result.report`` samples 1,000 trajectories from the optimised ProMP and says, per via
# point, how far they end on average, whether that is within the tolerance (1% of the
# task's scale: the extent of the initial mean path and the target), and whether a via
# point that was not reached has *collapsed* (its samples no longer explore, so more
# iterations will not help). A run that leaves a via point short also emits one
# :class:`~torch_rwpo.diagnostics.UnreachedWarning` naming it, with what to change.
print(result)  # per via point: distance and tolerance (mm: the scenario is in metres)

# %%
# The history holds distance and cost statistics per iteration and objective, over the
# samples of each update, which vary only the weights relevant to their objective; the
# diamonds are the report's distances of trajectories sampled from the optimised
# distribution, which vary every weight (so they can lie above the curves' ends), the
# dotted grey line the via points' tolerance:
fig_curves = plot_learning_curves(result, unit="mm", scale=1e3)
fig_samples = plot_trajectories_3d(result.promp.sample(20, 80, generator=check),
                                   demos=scenario.demos, via_points=scenario.via_points,
                                   title="samples after RWPO", unit="m")

# %%
# Penalties, sigmoid relevances, batches
# --------------------------------------
# ``penalties=Penalties(length=..., jerk=...)`` adds length and jerk terms to every cost;
# they trade via point distance for shorter, smoother paths, and at the relative
# temperature the thesis' weights (0.1, 1000) leave far via points centimetres short (the
# report says so): the examples use a fifth to a twentieth of them.
# ``relevance="sigmoid"`` learns explicit sigmoid relevance functions by
# RWR instead of correlations (see the gallery's sigmoid example); a ProMP with a batch
# shape ``(B,)`` and via points with targets ``(B, 3)`` optimise B tasks in the same
# tensor operations. Any callable ``(..., T, D) -> (...)`` is an objective, e.g. an
# obstacle clearance:
obstacle = torch.tensor([0.5, 0.1, 1.3])


def clearance(traj):
    """Cost that grows when a trajectory comes within 0.1 m of the obstacle."""
    d = torch.linalg.vector_norm(traj - obstacle, dim=-1).amin(-1)
    return torch.relu(0.1 - d)


clearance.name = "obstacle"
print(RWPO(promp, [*objectives, clearance], samples=60, n_steps=80,
           relevance=PCCRelevance(samples=2000),
           generator=torch.Generator().manual_seed(0)).run(5).objective_names)
