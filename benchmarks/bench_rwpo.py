"""RWPO timings on this machine: one table from one run.

Rows (median of ``--repeats`` runs after a warm-up, float32, CPU):

(a) 3D, 3 via points, 60 iterations x 120 samples (thesis: 2.02 s on a 2016 laptop):
    the policy optimisation with given relevances (eager and ``RWPO(compile=True)``, with
    torch's threads and with one), and the whole run with PCC relevances from 10,000
    samples; baseline: the same optimisation written the straightforward way, one sample at
    a time in NumPy.
(b) PCC relevances from 100,000 sampled 3D trajectories, 36 weights, 4 via points, T = 80
    (thesis: about 4 s), eager and with ``RWPO(compile=True)`` (its one-off compilation
    is reported apart); baseline: a naive torch version (all trajectories at once,
    ``vector_norm`` distances, ``corrcoef`` per weight).
(c) Sigmoid relevances, 20 iterations x 40 samples (thesis: 13 s including optimisation).
(d) B = 1 (the run of (a)) vs B = 64 batched tasks of (a): time per task, eager and
    with ``RWPO(compile=True)`` (compilation in the warm-up); and the floor every implementation
    shares, timed alone: drawing the run's standard normal noise (torch.randn), and that
    plus the 180 weights -> trajectory products.
(e) PCC relevances from the default 10,000 samples in chunks of
    :func:`~torch_rwpo.relevance.default_chunk` samples, against the 2,048 of earlier
    versions: the iiwa recipe (task space, T = 100), (a)'s 3D task, and 32 of them batched.
(f) The iiwa recipe (:func:`~torch_rwpo.tasks.iiwa.iiwa_ik_rwpo`: IK conditioning, 100
    iterations x 256 samples, the 1,000-sample evaluation) with ``compile=True`` against
    eager, the calls in turns; its first call (the compilation, with whatever inductor
    has cached on disk) is reported apart.

Run::

    python benchmarks/bench_rwpo.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from timing import median_seconds, seconds, time_round_robin  # benchmarks/timing.py

from torch_rwpo import RWPO, Kinematics, SigmoidRelevance
from torch_rwpo.basis import weights_to_trajectory
from torch_rwpo.objectives import Penalties
from torch_rwpo.relevance import PCCRelevance, default_chunk, pcc_relevance
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.iiwa import (
    IIWA_N_STEPS,
    IIWA_PENALTIES,
    iiwa_ik_rwpo,
    iiwa_promp,
    iiwa_table_scenario,
    ik_conditioned,
)
from torch_rwpo.tasks.scenarios import cartesian_scenario


def numpy_rwpo(promp, targets: np.ndarray, relevances: np.ndarray, *, iterations: int,
               samples: int, n_steps: int, beta: float, seed: int) -> np.ndarray:
    """The same algorithm, one sample at a time in NumPy (the baseline of row a)."""
    rng = np.random.default_rng(seed)
    psi = promp.basis(n_steps).double().numpy()  # (T, K)
    mean = promp.mean.double().numpy().copy()
    var = np.diag(promp.cov.double().numpy()).copy()
    var0 = var.mean()  # RWPO's variance floor is relative to it
    n_dofs, n_basis = promp.n_dofs, promp.n_basis
    for _ in range(iterations):
        for target, f in zip(targets, relevances, strict=True):
            w = mean + np.sqrt(var * f) * rng.standard_normal((samples, mean.size))
            cost = np.empty(samples)
            for s in range(samples):
                traj = psi @ w[s].reshape(n_dofs, n_basis).T  # (T, D)
                cost[s] = np.linalg.norm(traj - target, axis=1).min()
            r = np.exp(-beta * (cost - cost.min()) / cost.std(ddof=1))  # relative
            r /= r.sum()
            # the variance around the mean the samples were drawn from, then the new mean
            var = np.maximum((1 - f) * var + f * (r @ (w - mean) ** 2), 1e-10 * var0)
            mean = r @ w
    return mean


def naive_pcc(promp, targets: torch.Tensor, samples: int, n_steps: int) -> torch.Tensor:
    """PCC relevances the naive torch way (the baseline of row b)."""
    eps = torch.randn(samples, promp.n_weights)
    w = promp.mean + 1e-7**0.5 * eps
    traj = promp.trajectory(w, n_steps)
    dist = torch.stack([torch.linalg.vector_norm(traj - t, dim=-1).amin(-1) for t in targets])
    return torch.stack([torch.stack([torch.corrcoef(torch.stack([eps[:, n], d]))[0, 1]
                                     for n in range(promp.n_weights)]) for d in dist]).abs()


def chunk_rows(reps: int) -> list[list]:
    """(e): the default PCC relevances with the default chunk and with 2,048 samples."""
    kin = Kinematics.iiwa14(compile_mode="never")
    scenario = iiwa_table_scenario(kin)
    iiwa = ik_conditioned(iiwa_promp(scenario), kin, scenario.via_points, scenario.phases,
                          n_steps=IIWA_N_STEPS)
    s3 = cartesian_scenario(3)
    p3 = s3.promp()
    b = 32
    shift = torch.linspace(-0.05, 0.05, b)[:, None]
    cases = [("iiwa recipe, T = 100", iiwa, scenario.objectives(), IIWA_N_STEPS,
              Penalties(**IIWA_PENALTIES, map=kin.position)),
             ("3D of (a), T = 80", p3, s3.objectives(), 80, None),
             (f"3D of (a), B = {b} batched", p3.expand(b),
              [type(v)(v.target + shift) for v in s3.objectives()], 80, None)]
    rows = []
    for what, promp, objectives, n_steps, penalties in cases:
        var = promp.cov.diagonal(dim1=-2, dim2=-1)
        runs = [RWPO(promp, objectives, samples=120, n_steps=n_steps, penalties=penalties,
                     relevance=PCCRelevance(chunk=chunk),
                     generator=torch.Generator().manual_seed(0)) for chunk in (None, 2048)]
        ours, old = time_round_robin(
            [lambda opt=opt, mean=promp.mean, var=var: opt.compute_relevances(mean, var)
             for opt in runs], [reps] * 2)
        n = default_chunk(int(torch.Size(promp.batch_shape).numel()))
        rows.append([f"(e) PCC 10k, {what}, chunk {n}", ours, "", "chunk 2048", old,
                     old / ours])
    return rows


def recipe_rows(reps: int) -> list[list]:
    """(f): the iiwa recipe with compile=True against eager, in turns."""
    kin = Kinematics.iiwa14()
    scenario = iiwa_table_scenario(kin)
    first = seconds(lambda: iiwa_ik_rwpo(kin, scenario, compile=True))
    eager, compiled = time_round_robin(
        [lambda compile_=compile_: iiwa_ik_rwpo(kin, scenario, compile=compile_)
         for compile_ in (False, True)], [reps] * 2)
    return [[f"(f) iiwa recipe, compile=True (first call {first:.1f} s)", compiled, "",
             "eager", eager, eager / compiled]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    reps = args.repeats
    torch.manual_seed(0)
    rows = []

    # (a) 3D, 3 via points, 60 x 120
    s3 = cartesian_scenario(3)
    p3 = s3.promp()
    opt = RWPO(p3, s3.objectives(), samples=120, n_steps=80,
               generator=torch.Generator().manual_seed(0))
    rel = opt.compute_relevances(p3.mean, p3.cov.diagonal())
    given = RWPO(p3, s3.objectives(), samples=120, n_steps=80, relevance=rel,
                 generator=torch.Generator().manual_seed(0))
    t_given = median_seconds(lambda: given.run(60), reps)
    t_full = median_seconds(lambda: opt.run(60), reps)
    t_numpy = median_seconds(lambda: numpy_rwpo(p3, s3.via_points.double().numpy(),
                                                rel.double().numpy(), iterations=60,
                                                samples=120, n_steps=80, beta=4.0, seed=0),
                             max(1, reps // 2))
    compiled_given = RWPO(p3, s3.objectives(), samples=120, n_steps=80, relevance=rel,
                          compile=True, generator=torch.Generator().manual_seed(0))
    t_compiled = median_seconds(lambda: compiled_given.run(60), reps)  # compiles in warm-up
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small tensors: the thread pool's hand-offs cost more than it wins
    t_given_1 = median_seconds(lambda: given.run(60), reps)
    t_compiled_1 = median_seconds(lambda: compiled_given.run(60), reps)
    torch.set_num_threads(threads)
    for case, elapsed, target in (("(a) 60 it x 120, policy optimisation", t_given, "< 40"),
                                  ("(a) same, torch.set_num_threads(1)", t_given_1, "< 40"),
                                  ("(a) same, compile=True", t_compiled, "< 40"),
                                  ("(a) same, compile=True, 1 thread", t_compiled_1, "< 40"),
                                  ("(a) 60 it x 120, with PCC (10k samples)", t_full, "")):
        rows.append([case, elapsed, target, "numpy loop", t_numpy, t_numpy / elapsed])

    # (b) PCC from 100,000 trajectories, 36 weights, 4 via points, T = 80
    s4 = cartesian_scenario(4)
    p4 = s4.promp()
    opt4 = RWPO(p4, s4.objectives(), samples=120, n_steps=80)
    g = torch.Generator().manual_seed(0)
    t_pcc = median_seconds(lambda: pcc_relevance(p4.mean, opt4.distances, samples=100_000,
                                                 generator=g), reps)
    compiled = RWPO(p4, s4.objectives(), samples=120, n_steps=80,
                    relevance=PCCRelevance(samples=100_000),
                    compile=True, generator=g)
    tic = time.perf_counter()
    compiled.compute_relevances(p4.mean, p4.cov.diagonal())  # includes the compilation
    t_compile = time.perf_counter() - tic
    t_pcc_c = median_seconds(lambda: compiled.compute_relevances(p4.mean, p4.cov.diagonal()),
                             reps)
    t_naive = median_seconds(lambda: naive_pcc(p4, s4.via_points, 100_000, 80),
                             max(1, reps // 2))
    rows.append(["(b) PCC, 100k trajectories, N = 36, 4 via", t_pcc, "< 100",
                 "naive torch", t_naive, t_naive / t_pcc])
    rows.append([f"(b) same, compile=True (first call {t_compile:.1f} s)", t_pcc_c,
                 "< 100", "naive torch", t_naive, t_naive / t_pcc_c])

    # (c) sigmoid relevances, 20 x 40
    sig = SigmoidRelevance(iterations=20, samples=40)
    t_sig = median_seconds(lambda: sig(p4.mean, p4.cov.diagonal(), opt4.distances,
                                       n_objectives=4, n_basis=p4.n_basis, generator=g),
                           max(1, reps // 2))
    rows.append(["(c) sigmoid relevances, 20 it x 40", t_sig, "", "thesis (2018 laptop)",
                 13.0, 13.0 / t_sig])

    # (d) B = 1 vs B = 64 tasks of (a): per-task time, eager and compiled; B = 1 is (a)'s run
    b = 64
    shift = torch.linspace(-0.05, 0.05, b)[:, None]
    for compile_, t_1 in ((False, t_given), (True, t_compiled)):
        batched = RWPO(p3.expand(b), [type(v)(v.target + shift) for v in s3.objectives()],
                       samples=120, n_steps=80, relevance=rel[:, None].expand(3, b, -1),
                       compile=compile_, generator=torch.Generator().manual_seed(0))
        t_b = median_seconds(lambda batched=batched: batched.run(60), max(1, reps // 2)) / b
        label = "compile=True" if compile_ else "eager"
        rows.append([f"(d) per task at B = {b}, {label}", t_b, "<= 1/8 of B = 1",
                     f"B = 1, {label}", t_1, t_1 / t_b])
    # the floor of (d): what every implementation does at B = 64, timed alone: the normal
    # draws of 60 iterations, and those plus the 180 weights -> trajectory products
    noise_shape = (3, 120, b, p3.n_weights)
    psi = p3.basis(80)

    def noise_and_trajectories(products: bool) -> None:
        for _ in range(60):
            eps = torch.randn(noise_shape, generator=g)
            if products:
                for e in eps:
                    weights_to_trajectory(p3.mean + 0.01 * e, psi)

    for products, what in ((False, "the noise"), (True, "the noise, weights, trajectories")):
        t_floor = median_seconds(lambda products=products: noise_and_trajectories(products),
                                 max(1, reps // 2)) / b
        rows.append([f"(d) {what} alone, per task at B = {b}", t_floor, "", "", "", ""])

    rows.extend(chunk_rows(reps))
    rows.extend(recipe_rows(reps))

    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, float32, CPU")
    rows = [[case, ms * 1e3, target, baseline, base * 1e3 if base else "", ratio]
            for case, ms, target, baseline, base, ratio in rows]
    print(format_table(["case", "ms", "target ms", "baseline", "baseline ms", "speed-up"],
                       rows))


if __name__ == "__main__":
    main()
