"""RWPO quality over seeded task families: which settings reach every via point.

For each family of :mod:`torch_rwpo.tasks.families` (216 tasks in 10 families, plus a
batched family of B = 32 tasks run at once) and each variant, the table prints the success
rate (every via point reached within 1% of the task's scale, and for the wall the mean
trajectory clear of it), the median and the worst via point distance (in % of the scale)
and the time per task. A via point's distance is the mean over 1,000 trajectories sampled
from the optimised distribution (what the command line's table prints).

Variants:

- ``defaults``: ``RWPO`` with its default settings, given the family's budget
  (iterations, samples, T) and penalties;
- ``restarting``: the same through :func:`torch_rwpo.restarts.run_restarting`, which runs a
  task whose via points stalled once more at ``phase_gap=0``;
- ``authors``: the update of the RWPO authors' code (MATLAB ``main.m`` of
  Relevance_Weighted_Policy_Optimization and ``rwpo.py`` of avoid_moving_walls),
  re-implemented plainly below with their published settings (the thesis' for its tasks,
  converted to millimetres for the task in mm, avoid_moving_walls' for the wall) and
  torch_rwpo's PCC relevances;
- one row per alternative: ``variance_update="weighted_mean"`` (torch_rwpo 0.1's
  update), plain RWR (``relevance="uniform"``), ``rescale`` max / none, relevances every
  10 iterations and every iteration, the thesis' absolute ``beta = 200``, and beta 2 and 6.

Run::

    python benchmarks/bench_quality.py [--seeds N] [--families NAME ...] [--variants NAME ...]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import torch

from torch_rwpo import RWPO, UnreachedWarning
from torch_rwpo.basis import weights_to_trajectory
from torch_rwpo.relevance import PCCRelevance, pcc_relevance, rescale_relevance
from torch_rwpo.restarts import run_restarting
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.families import FAMILIES, Task, thesis_3d

#: The authors' published settings: avoid_moving_walls' for its wall problem, the thesis'
#: (3.2) for everything else.
AUTHORS = {"wall gap": dict(beta=20.0, relevance_every=1, relevance_samples=100,
                            relevance_variance=1e-5, rescale="max")}
THESIS = dict(beta=200.0, relevance_every=None, relevance_samples=10_000,
              relevance_variance=1e-7, rescale="threshold")

VARIANTS = {
    "defaults": {},
    "restarting": {},  # run_restarting below
    "authors": None,  # authors_rwpo below
    "weighted-mean variance": {"variance_update": "weighted_mean"},
    "plain RWR": {"relevance": "uniform"},
    "rescale max": {"relevance": PCCRelevance(rescale="max")},
    "rescale none": {"relevance": PCCRelevance(rescale="none")},
    "relevances every 10": {"relevance_every": 10},
    "relevances every 1": {"relevance_every": 1},
    "absolute beta 200": {"temperature": "absolute", "beta": 200.0},
    "beta 2": {"beta": 2.0},
    "beta 6": {"beta": 6.0},
}


def authors_rwpo(task: Task, settings: dict, generator: torch.Generator):
    """The RWPO authors' optimisation loop: per objective, sample from
    ``N(mu, diag(var * f))``, reward ``exp(-beta c)``, new mean the reward-weighted mean,
    ``Sigma`` the reward-weighted second moment around the OLD mean, and
    ``var <- (1 - f) var + f diag(Sigma)``. Rewards are shifted by the best cost before the
    exponential (identical after the normalisation; the original underflows to 0/0 for
    large costs). No variance floor, as in the original."""
    promp = task.promp
    mu = promp.mean.double().clone()
    var = torch.diagonal(promp.cov, dim1=-2, dim2=-1).double().clone()
    basis = promp.basis(task.n_steps).double()
    objectives = task.objectives

    def evaluate(w):  # (R, N) -> (O, R)
        traj = weights_to_trajectory(w.to(promp.dtype), basis.to(promp.dtype))
        return torch.stack([o(traj) for o in objectives])

    def relevances():
        pcc = pcc_relevance(mu.to(promp.dtype), evaluate,
                            samples=settings["relevance_samples"],
                            variance=settings["relevance_variance"], generator=generator)
        return rescale_relevance(pcc, settings["rescale"]).double()

    f = relevances()
    for it in range(task.iterations):
        if settings["relevance_every"] and it and it % settings["relevance_every"] == 0:
            f = relevances()
        for o, objective in enumerate(objectives):
            eps = torch.randn(task.samples, mu.shape[-1], dtype=torch.float64,
                              generator=generator)
            w = mu + (var * f[o]).sqrt() * eps
            traj = weights_to_trajectory(w, basis)
            cost = objective(traj)
            if task.penalties is not None:
                cost = cost + task.penalties(traj)
            reward = torch.exp(-settings["beta"] * (cost - cost.min()))
            reward = reward / reward.sum()
            new_mu = reward @ w
            second = reward @ (w - mu).square()  # around the mean the samples came from
            var = (1 - f[o]) * var + f[o] * second
            mu = new_mu
    return promp.with_distribution(mu.to(promp.dtype), torch.diag_embed(var).to(promp.dtype))


def evaluate(task: Task, promp, seed: int) -> tuple[bool, list[float]]:
    """Success and the via points' distances in % of the task's scale (mean over 1,000
    samples of ``promp``)."""
    w = promp.sample_weights(1000, generator=torch.Generator().manual_seed(seed + 10_000))
    basis = promp.basis(task.n_steps)
    traj = weights_to_trajectory(w, basis)
    distances = [100 * float(vp(traj).mean()) / task.scale for vp in task.via_points]
    ok = all(d <= 1.0 for d in distances)
    if task.clearance is not None:
        mean_traj = weights_to_trajectory(promp.mean, basis)
        ok = ok and float(task.clearance.signed_distance(mean_traj).amin()) > 0
    return ok, distances


def run_variant(task: Task, variant: str) -> tuple[bool, list[float], float]:
    generator = torch.Generator().manual_seed(task.seed)
    start = time.perf_counter()
    if VARIANTS[variant] is None:
        settings = AUTHORS["wall gap"] if task.family.startswith("wall") else THESIS
        if task.family.endswith("in mm"):  # the thesis' settings are in metres: converted
            settings = {**settings, "beta": settings["beta"] / 1000,
                        "relevance_variance": settings["relevance_variance"] * 1e6}
        promp = authors_rwpo(task, settings, generator)
    else:
        opt = RWPO(task.promp, task.objectives, samples=task.samples, n_steps=task.n_steps,
                   penalties=task.penalties, generator=generator, **VARIANTS[variant])
        run = run_restarting if variant == "restarting" else RWPO.run
        promp = run(opt, task.iterations).promp
    seconds = time.perf_counter() - start
    ok, distances = evaluate(task, promp, task.seed)
    return ok, distances, seconds


def batched_rows(n_tasks: int) -> list[list[str]]:
    """B tasks of "3D near, 3 via" in one batched run vs the same tasks one by one."""
    tasks = [thesis_3d(s, n_via_points=3) for s in range(n_tasks)]
    first = tasks[0]
    promp = first.promp.with_distribution(torch.stack([t.promp.mean for t in tasks]),
                                          torch.stack([t.promp.cov for t in tasks]))
    from torch_rwpo.objectives import ViaPoint

    objectives = [ViaPoint(torch.stack([t.objectives[i].target for t in tasks]),
                           name=f"via point {i + 1}") for i in range(3)]
    start = time.perf_counter()
    opt = RWPO(promp, objectives, samples=first.samples, n_steps=first.n_steps,
               generator=torch.Generator().manual_seed(0))
    result = opt.run(first.iterations)
    seconds = (time.perf_counter() - start) / n_tasks
    d = opt.sample_distances(result.promp, 1000, generator=torch.Generator().manual_seed(1))
    d = 100 * d.mean(1) / first.scale  # (O, B)
    batched = _row(f"3D near, 3 via, B = {n_tasks} at once", "defaults",
                   [(bool((d[:, b] <= 1.0).all()), d[:, b].tolist(), seconds)
                    for b in range(n_tasks)])
    single = _row(f"3D near, 3 via, the same {n_tasks} one by one", "defaults",
                  [run_variant(t, "defaults") for t in tasks])
    return [batched, single]


def penalty_rows(n_tasks: int, scales=(1.0, 0.2, 0.05, 0.02, 0.005, 0.0)) -> list[list[str]]:
    """The iiwa family with its penalties multiplied by each of ``scales``: the worst via
    point distance and the optimised mean path's length and jerk relative to the
    (IK-conditioned) initial mean's."""
    from torch_rwpo.objectives import Penalties, trajectory_jerk, trajectory_length

    build, _ = FAMILIES["iiwa task space"]
    tasks = [build(s) for s in range(n_tasks)]
    rows = []
    for scale in scales:
        outcomes, lengths, jerks = [], [], []
        for t in tasks:
            p = t.penalties
            penalties = (None if scale == 0 else
                         Penalties(p.length * scale, p.jerk * scale, map=p.map))
            opt = RWPO(t.promp, t.objectives, samples=t.samples, n_steps=t.n_steps,
                       penalties=penalties, generator=torch.Generator().manual_seed(t.seed))
            promp = opt.run(t.iterations).promp
            outcomes.append((*evaluate(t, promp, t.seed), 0.0))
            before, after = (p.map(weights_to_trajectory(q.mean, opt.basis))
                             for q in (t.promp, promp))
            lengths.append(float(trajectory_length(after) / trajectory_length(before)))
            jerks.append(float(trajectory_jerk(after) / trajectory_jerk(before)))
        row = _row("iiwa task space", f"penalties x {scale:g}", outcomes)
        rows.append(row[:5] + [f"{statistics.median(lengths):.3f}",
                               f"{statistics.median(jerks):.2f}"])
    return rows


def _row(family: str, variant: str, outcomes) -> list[str]:
    successes = sum(ok for ok, _, _ in outcomes)
    distances = [d for _, ds, _ in outcomes for d in ds]
    worst = [max(ds) for _, ds, _ in outcomes]
    return [family, variant, f"{successes}/{len(outcomes)}",
            f"{statistics.median(distances):.3f}", f"{max(worst):.2f}",
            f"{statistics.median(s for _, _, s in outcomes):.2f}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=None,
                        help="seeds per family (default: each family's own count)")
    parser.add_argument("--families", nargs="*", default=list(FAMILIES))
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS))
    parser.add_argument("--batched", type=int, default=32, help="B of the batched family "
                        "(0: skip it)")
    parser.add_argument("--penalties", type=int, default=16, help="iiwa tasks of the "
                        "penalty table (0: skip it)")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    warnings.simplefilter("ignore", UnreachedWarning)  # the table reports the outcomes
    rows = []
    for family in args.families:
        build, seeds = FAMILIES[family]
        seeds = seeds if args.seeds is None else range(args.seeds)
        tasks = [build(s) for s in seeds]
        for variant in args.variants:
            rows.append(_row(family, variant, [run_variant(t, variant) for t in tasks]))
            print(format_table(["family", "variant", "success", "median %", "worst %",
                                "s/task"], rows[-1:]), flush=True)
    if args.batched:
        rows.extend(batched_rows(args.batched))
    print()
    print(format_table(["family", "variant", "success", "median %", "worst %", "s/task"],
                       rows))
    if args.penalties:
        print()
        print(format_table(["family", "penalties", "success", "median %", "worst %",
                            "length / initial", "jerk / initial"],
                           penalty_rows(args.penalties)))
        print("penalties x 1: the recipe's (IIWA_PENALTIES); lengths and jerks of the "
              "optimised mean end-effector path, medians")
    print("success: every via point's mean sample distance <= 1% of the task's scale (and "
          "the wall's mean trajectory clear of it); distances in % of the scale")


if __name__ == "__main__":
    main()
