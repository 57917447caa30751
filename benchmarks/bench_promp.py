"""Timing of torch_rwpo's ProMP beside movement_primitives and mp_pytorch.

What it measures
----------------
One workload, the one from the performance issue: 20 demonstrations of 100 steps and
7 DoF, K = 20 basis functions per DoF (N = 140 weights), and four operations:

``fit``
    per-demo ridge regression + mean and covariance of the weights.
``sample``
    10,000 trajectories of T = 100 steps drawn from the fitted distribution.
``std``
    the standard deviation of each DoF along the trajectory (T = 100).
``condition``
    Gaussian conditioning on one exact via point (phase 0.5).

for torch_rwpo in float32 (the baseline of the ratio column) and float64, for
movement_primitives (numpy, float64) and for mp_pytorch (torch, float32 and float64),
all configured with the same basis (movement_primitives' width, ``overlap = 0.7``).
movement_primitives fits with ``imitate``, an EM algorithm (a different estimator); its
per-demo ``weights()`` followed by ``np.mean``/``np.cov`` is what torch_rwpo computes, so
both are timed and labelled. mp_pytorch has per-demo regression
(``learn_mp_params_from_trajs``), to which we add ``torch.mean``/``torch.cov``; its
``sample_trajectories`` always also computes velocities, and it is given the covariance
square root from torch_rwpo's ``cov_sqrt`` (timed with it), because ``torch.linalg.cholesky``
fails on the float32 covariance of 20 demos (rank 19 + a 1e-8 floor that float32 cannot
resolve); it has no conditioning (n/a).

The last rows show why :mod:`torch_rwpo.basis` flushes tiny basis values to zero: they
sample 10,000 float32 trajectories with torch_rwpo's basis and with the raw softmax
basis (whose far tails include float32 denormals, ``exp(-87)`` to ``exp(-103)`` relative
to the row's peak), for the issue's K = 20, T = 100 and for a narrower basis, K = 50,
T = 500. Whether denormals cost anything depends on the CPU (many Intel cores take a
microcode assist on denormal operands or results unless FTZ/DAZ is set; the AMD EPYC
(Zen) of our 2-core test VM handles them at full speed, even in a GEMM of all-denormal
operands), so these rows report what the machine running them does.

Each time is the median of ``--repeats`` runs (default 5) after one untimed warm-up
pass, the runs of all rows interleaved; the min column shows the spread. torch uses its
default number of threads unless ``--threads`` says otherwise. The ratio column is the
row's median over torch_rwpo float32's median for the same operation (for the denormal
rows: over the flushed basis at the same K and T), so 10x means 10 times slower than
torch_rwpo float32. The last line says whether torch_rwpo float32 fits and samples at
least 5x faster than the fastest peer row (the target of the performance issue).

Run it on an otherwise idle machine. When another process competes for the cores, a
multi-threaded torch kernel waits at each OpenMP barrier for its preempted thread (its
times then come out as multiples of the 4 ms scheduler tick, 10-50x the quiet value).
Interleaving keeps short spells out of most medians, a large gap between the median and
min columns flags the rows they hit, and ``--threads 1`` avoids the barriers.

How to run
----------
From the repository root, with the dev extras installed::

    python benchmarks/bench_promp.py              # median of 5, about 45 s on 2 cores
    python benchmarks/bench_promp.py --repeats 1  # a quick look, about 15-20 s
    python benchmarks/bench_promp.py --threads 1  # single-threaded torch
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch

from torch_rwpo import ProMP
from torch_rwpo.basis import default_width, phase, weights_to_trajectory
from torch_rwpo.promp import cov_sqrt

N_DEMOS, N_STEPS, N_DOFS, N_BASIS = 20, 100, 7, 20
N_SAMPLES = 10_000
VIA_PHASE = 0.5
RIDGE, FLOOR = 1e-11, 1e-8  # torch_rwpo's defaults, passed to the peers too
BASELINE = "torch_rwpo float32"
SETTLE_S = 0.3  # pause where the timed library changes (see time_round_robin)


def smooth_demos(n: int, n_steps: int, n_dofs: int, seed: int = 0) -> np.ndarray:
    """``(n, T, D)`` random smooth demos: a trend plus three sines, varied per demo."""
    rng = np.random.default_rng(seed)
    z = np.linspace(0.0, 1.0, n_steps)[None, :, None]  # (1, T, 1)
    coef = rng.normal(size=(1, 1, n_dofs, 5)) + 0.3 * rng.normal(size=(n, 1, n_dofs, 5))
    shift = rng.uniform(0, 2 * np.pi, size=(n, 1, n_dofs, 3))
    y = coef[..., 0] + coef[..., 1] * z
    for j, freq in enumerate((1.0, 2.0, 3.5)):
        y = y + coef[..., 2 + j] * np.sin(np.pi * freq * z + shift[..., j])
    return y


def time_round_robin(cases: list[tuple[str, Callable[[], object]]],
                     repeats: int) -> list[list[float]]:
    """Wall times in ms of every ``(library, fn)``, ``repeats`` each, after a warm-up pass.

    The repeats are interleaved (one run of every function per pass), so a slow spell of
    the machine (another process busy on the cores) lands in one or two of a row's
    samples rather than in all of them, and the median stays clean. Where the library
    changes between two timed calls we pause first: numpy's OpenBLAS workers spin for
    ~0.1 s after each call, and on 2 cores they slowed the next torch call by 1.7x.
    """
    for _, fn in cases:
        fn()
    times: list[list[float]] = [[] for _ in cases]
    previous = None
    for _ in range(repeats):
        for (library, fn), out in zip(cases, times, strict=True):
            if library != previous:
                time.sleep(SETTLE_S)
            previous = library
            start = time.perf_counter()
            fn()
            out.append(1e3 * (time.perf_counter() - start))
    return times


def mp_grid(n_steps: int) -> np.ndarray:
    """A fresh time grid: movement_primitives normalises its ``T`` argument in place."""
    return np.linspace(0.0, 1.0, n_steps)


# ---------------------------------------------------------------------- implementations


def torch_rwpo_ops(demos: np.ndarray, dtype: torch.dtype) -> dict[str, Callable[[], object]]:
    y = torch.as_tensor(demos, dtype=dtype)
    promp = ProMP(N_DOFS, N_BASIS, dtype=dtype).fit(y)
    via = y[0, N_STEPS // 2]
    gen = torch.Generator().manual_seed(0)
    return {
        "fit": lambda: ProMP(N_DOFS, N_BASIS, dtype=dtype).fit(y),
        "sample": lambda: promp.sample(N_SAMPLES, N_STEPS, generator=gen),
        "std": lambda: promp.std_trajectory(N_STEPS),
        "condition": lambda: promp.condition(VIA_PHASE, via),
    }


def movement_primitives_ops(demos: np.ndarray) -> dict[str, Callable[[], object]]:
    from movement_primitives.promp import ProMP as MPProMP

    def fit_weights() -> MPProMP:
        mp = MPProMP(N_DOFS, N_BASIS)
        w = np.stack([mp.weights(mp_grid(N_STEPS), y, lmbda=RIDGE) for y in demos])
        cov = np.cov(w, rowvar=False) + FLOOR * np.eye(mp.n_weights)
        return mp.from_weight_distribution(w.mean(0), cov)

    def fit_em() -> MPProMP:
        mp = MPProMP(N_DOFS, N_BASIS)
        mp.imitate(np.tile(mp_grid(N_STEPS), (len(demos), 1)), demos)
        return mp

    mp = fit_weights()
    rng = np.random.RandomState(0)
    via = demos[0, N_STEPS // 2]
    return {
        "fit (imitate: EM)": fit_em,
        "fit (weights() per demo + np.cov)": fit_weights,
        "sample": lambda: mp.sample_trajectories(mp_grid(N_STEPS), N_SAMPLES, rng),
        "std": lambda: np.sqrt(mp.var_trajectory(mp_grid(N_STEPS))),
        "condition": lambda: mp.condition_position(via, None, t=VIA_PHASE, t_max=1.0),
    }


def mp_pytorch_ops(demos: np.ndarray, dtype: torch.dtype) -> dict[str, Callable[[], object]]:
    from mp_pytorch.mp import MPFactory

    # mp_pytorch's basis: exp(-(z - c)^2 * bandwidth / 2), bandwidth = factor / spacing^2
    factor = (1.0 / (N_BASIS - 1)) ** 2 / default_width(N_BASIS)
    mp = MPFactory.init_mp(mp_type="promp", num_dof=N_DOFS, tau=1.0, dtype=dtype,
                           mp_args={"num_basis": N_BASIS, "basis_bandwidth_factor": factor,
                                    "num_basis_outside": 0})
    y = torch.as_tensor(demos, dtype=dtype)
    times = torch.linspace(0.0, 1.0, N_STEPS, dtype=dtype)
    eye = torch.eye(N_DOFS * N_BASIS, dtype=dtype)

    def fit() -> tuple[torch.Tensor, torch.Tensor]:
        w = mp.learn_mp_params_from_trajs(times.expand(len(y), -1), y, reg=RIDGE)["params"]
        return w.mean(0), torch.cov(w.T) + FLOOR * eye

    mean, cov = fit()

    def sample() -> torch.Tensor:
        # torch_rwpo's sample includes its cov_sqrt, so this does too; plain Cholesky fails
        # on the float32 covariance (the 1e-8 floor is below float32's resolution there)
        chol = cov_sqrt(cov)
        pos, _vel = mp.sample_trajectories(times=times, params=mean, params_L=chol,
                                           num_smp=N_SAMPLES)
        return pos

    chol = cov_sqrt(cov)

    def std() -> torch.Tensor:
        mp.update_inputs(times=times, params=mean, params_L=chol)  # clears mp's caches
        return mp.get_traj_pos_std()

    return {"fit (learn_mp_params_from_trajs + torch.cov)": fit, "sample": sample,
            "std": std}


def denormal_cases() -> list[tuple[str, str, Callable[[], object]]]:
    """Sampling in float32 with torch_rwpo's flushed basis vs the raw softmax basis."""
    cases = []
    tiny = torch.finfo(torch.float32).tiny
    for n_basis, n_steps in ((N_BASIS, N_STEPS), (50, 500)):
        demos = torch.as_tensor(smooth_demos(N_DEMOS, n_steps, N_DOFS, seed=1),
                                dtype=torch.float32)
        promp = ProMP(N_DOFS, n_basis, dtype=torch.float32).fit(demos)
        z = phase(n_steps, dtype=torch.float32)
        centres = torch.linspace(0.0, 1.0, n_basis, dtype=torch.float32)
        logits = -((z[:, None] - centres) ** 2) / (2.0 * default_width(n_basis))  # (T, K)
        raw = torch.softmax(logits, dim=-1)  # (T, K), not flushed
        frac = float(((raw > 0) & (raw < tiny)).double().mean())
        op = f"sample f32, K={n_basis} T={n_steps}"
        flushed, unflushed = _sample_flushed_and_raw(promp, raw, n_steps)
        cases.append((op, "torch_rwpo basis (flushed)", flushed))
        cases.append((op, f"raw softmax basis ({100 * frac:.1f}% denormal)", unflushed))
    return cases


def _sample_flushed_and_raw(promp: ProMP, raw: torch.Tensor, n_steps: int):
    """``promp.sample`` (flushed basis) and the same sampling with the ``(T, K)`` basis ``raw``."""
    gen = torch.Generator().manual_seed(0)

    def flushed() -> torch.Tensor:
        return promp.sample(N_SAMPLES, n_steps, generator=gen)

    def unflushed() -> torch.Tensor:
        return weights_to_trajectory(promp.sample_weights(N_SAMPLES, generator=gen), raw)

    return flushed, unflushed


# ---------------------------------------------------------------------- checks and table


def check_agreement(demos: np.ndarray) -> None:
    """The timed implementations compute the same fit (so the table compares like with like)."""
    ours = ProMP(N_DOFS, N_BASIS, dtype=torch.float64).fit(torch.as_tensor(demos))
    mp = movement_primitives_ops(demos)["fit (weights() per demo + np.cov)"]()
    mean, cov = mp_pytorch_ops(demos, torch.float64)[
        "fit (learn_mp_params_from_trajs + torch.cov)"]()
    for name, m, c in (("movement_primitives", mp.weight_mean, mp.weight_cov),
                       ("mp_pytorch", mean.numpy(), cov.numpy())):
        err = max(np.abs(ours.mean.numpy() - m).max(), np.abs(ours.cov.numpy() - c).max())
        if not err < 1e-9:
            raise RuntimeError(f"{name}'s fit differs from torch_rwpo's by {err:.3g}")


def fmt_ms(ms: float) -> str:
    return f"{ms:.3g}" if ms < 100 else f"{ms:.0f}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5,
                        help="timed runs per row; the table shows their median (default 5)")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch.set_num_threads(THREADS) first (default: torch's default)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if args.threads is not None:
        if args.threads < 1:
            parser.error("--threads must be >= 1")
        torch.set_num_threads(args.threads)

    demos = smooth_demos(N_DEMOS, N_STEPS, N_DOFS)
    check_agreement(demos)
    impls = {
        BASELINE: torch_rwpo_ops(demos, torch.float32),
        "torch_rwpo float64": torch_rwpo_ops(demos, torch.float64),
        "movement_primitives (numpy f64)": movement_primitives_ops(demos),
        "mp_pytorch float32": mp_pytorch_ops(demos, torch.float32),
        "mp_pytorch float64": mp_pytorch_ops(demos, torch.float64),
    }
    # (operation, implementation, fn or None for n/a, label of the ratio's baseline row)
    cases: list[tuple[str, str, Callable[[], object] | None, str]] = []
    for op in ("fit", "sample", "std", "condition"):
        for impl, fns in impls.items():
            variants = [k for k in fns if k == op or k.startswith(op + " (")]
            cases += [(op, impl + key[len(op):], fns[key], BASELINE) for key in variants]
            if not variants:
                cases.append((op, impl, None, BASELINE))
    cases += [(op, impl, fn, "torch_rwpo basis (flushed)")
              for op, impl, fn in denormal_cases()]

    timed = [case for case in cases if case[2] is not None]
    samples = time_round_robin(
        [("numpy" if impl.startswith("movement_primitives") else "torch", fn)
         for _, impl, fn, _ in timed], args.repeats)
    ms = {(op, impl): statistics.median(t) for (op, impl, _, _), t in zip(timed, samples,
                                                                           strict=True)}
    best = {(op, impl): min(t) for (op, impl, _, _), t in zip(timed, samples, strict=True)}

    sizes = (f"{N_DEMOS} demos x {N_STEPS} steps x {N_DOFS} DoF, K={N_BASIS}; "
             f"sample/std T={N_STEPS}, {N_SAMPLES:,} samples; via point at phase {VIA_PHASE}")
    print(f"ProMP benchmark: {sizes}")
    print(f"median of {args.repeats} (interleaved) after 1 warm-up | torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, numpy {np.__version__} | "
          f"{platform.machine()} {_cpu_name()}")
    widths = (24, 61, 9, 9, 8)
    header = ("operation", "implementation", "median ms", "min ms", "ratio")
    line = "-" * (sum(widths) + 3 * (len(widths) - 1))

    def row(cells) -> str:
        return " | ".join(c.ljust(w) if i < 2 else c.rjust(w)
                          for i, (c, w) in enumerate(zip(cells, widths, strict=True)))

    print(line)
    print(row(header))
    fastest_peer: dict[str, float] = {}  # per operation, for the targets
    previous = None
    for op, impl, fn, base_impl in cases:
        if op != previous:
            print(line)
        previous = op
        if fn is None:
            print(row((op, impl, "n/a", "n/a", "n/a")))
            continue
        ratio = ms[op, impl] / ms[op, base_impl]
        if not impl.startswith("torch_rwpo") and base_impl == BASELINE:
            fastest_peer[op] = min(fastest_peer.get(op, math.inf), ratio)
        print(row((op, impl, fmt_ms(ms[op, impl]), fmt_ms(best[op, impl]), f"{ratio:.1f}x")))
    print(line)
    print("ratio: median / median of torch_rwpo float32 for the same operation (denormal "
          "rows: / the flushed basis at the same K, T).")
    verdict = ", ".join(
        f"{op} {fastest_peer[op]:.1f}x ({'met' if fastest_peer[op] >= 5 else 'NOT met'})"
        for op in ("fit", "sample"))
    print(f"target, torch_rwpo float32 >= 5x faster than the fastest peer: {verdict}")


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for row in f:
                if row.startswith("model name"):
                    return row.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


if __name__ == "__main__":
    main()
