"""``torch-rwpo fit CONFIG``: how well ProMPs of several sizes fit a configuration's
demonstrations, judged on the demonstration each fit did not see.

For every K of ``ks``, with the phases ``t / (T - 1)`` (``[promp] phases = "index"``) and
with phases aligned by dynamic time warping (``"aligned"``, :mod:`torch_rwpo.fitting`),
leave-one-out gives the held-out log-likelihood and reconstruction error of each
demonstration; the table prints them, the best setting is
named (the K and phases to put in the configuration), and ``fit.png`` shows the
demonstrations with the best setting's mean and spread beside the held-out error per K.
"""

from __future__ import annotations

from pathlib import Path

import torch
from matplotlib.figure import Figure

from torch_rwpo.app.config import RunConfig
from torch_rwpo.app.runner import demo_phases, demonstrations, prepare_output
from torch_rwpo.basis import gaussian_basis
from torch_rwpo.fitting import choose_n_basis
from torch_rwpo.promp import ProMP
from torch_rwpo.runs.files import atomic_write
from torch_rwpo.tables import format_table

__all__ = ["DEFAULT_KS", "fit"]

#: The K that ``torch-rwpo fit`` tries by default.
DEFAULT_KS = (4, 6, 8, 10, 15, 20, 30)

#: The phases compared, by their [promp] phases name.
PHASES = ("index", "aligned")


def fit(config: RunConfig, ks=DEFAULT_KS) -> int:
    """Print the leave-one-out table of ``config``'s demonstrations, write ``fit.png`` to
    its output folder; returns the exit code (0)."""
    demos = [d.double() for d in demonstrations(config)]
    if len(demos) < 3:
        raise ValueError(f"{config.source}: judging a fit needs at least 3 demonstrations "
                         f"(it holds out one and fits the others), got {len(demos)}")
    shortest = min(d.shape[0] for d in demos)
    ks = [k for k in ks if 2 <= k <= shortest]
    out = prepare_output(config.out)
    rows, selections, phases = [], {}, {}
    for kind in PHASES:
        phases[kind] = demo_phases(kind, demos)
        selections[kind] = choose_n_basis(demos, ks, phases=phases[kind],
                                          cov_floor=config.cov_floor)
        for k, _, ll, worst, median, max_error, _ in selections[kind].rows():
            rows.append([kind, k, ll, worst, median, max_error])
    best_kind = max(selections, key=lambda kind: float(
        selections[kind].scores[(selections[kind].n_basis, selections[kind].ridge)]
        .log_likelihood.mean()))
    best = selections[best_kind]
    for row in rows:
        row.append("best" if (row[0], row[1]) == (best_kind, best.n_basis) else "")
    print(f"{config.name}: {len(demos)} demonstrations of {demos[0].shape[1]} DoFs, "
          f"{shortest}-{max(d.shape[0] for d in demos)} steps; each held out in turn, the "
          f"others fitted")
    print(format_table(["phases", "K", "held-out log-lik", "worst", "error median",
                        "error worst", ""], rows))
    print("log-likelihood: per value of the held-out demonstration (higher is better); "
          "error: RMS distance of the others' mean from it, in the demonstrations' units")
    print(f"best: K = {best.n_basis} with phases {best_kind!r}: set [promp] n_basis = "
          f"{best.n_basis} and phases = {best_kind!r}")
    path = atomic_write(out / "fit.png", lambda f: _figure(
        demos, phases[best_kind], best.n_basis, selections, config).savefig(f, format="png"))
    print(f"{Path(path).name} written to {out}/ (the demonstrations with the best fit's mean "
          f"+- 2 std; the held-out error per K)")
    return 0


def _figure(demos, phases, k: int, selections: dict, config: RunConfig) -> Figure:
    d = demos[0].shape[1]
    promp = ProMP(d, k, dtype=torch.float64, cov_floor=config.cov_floor).fit(demos,
                                                                            phases=phases)
    z = torch.linspace(0, 1, 200, dtype=torch.float64)
    psi = gaussian_basis(z, k)
    cols = min(d, 4) + 1
    fig = Figure(figsize=(3.2 * cols, 3.2), layout="constrained")
    axes = fig.subplots(1, cols, squeeze=False)[0]
    cov = promp.cov.double()
    for j, ax in enumerate(axes[:-1]):
        block = slice(j * k, (j + 1) * k)
        mean = psi @ promp.mean.double()[block]
        std = torch.einsum("tk,kl,tl->t", psi, cov[block, block], psi).clamp_min(0).sqrt()
        for i, y in enumerate(demos):
            zi = torch.linspace(0, 1, y.shape[0]) if phases is None else phases[i]
            ax.plot(zi, y[:, j], color="0.65", lw=0.8, label=None if i else "demonstrations")
        ax.plot(z, mean, color="C0", label=f"mean, K = {k}")
        ax.fill_between(z, mean - 2 * std, mean + 2 * std, color="C0", alpha=0.2,
                        label="+- 2 std")
        ax.set(xlabel="phase", ylabel=f"DoF {j}", title=f"DoF {j}")
        if j == 0:
            ax.legend(fontsize="small")
    ax = axes[-1]
    for kind, selection in selections.items():
        ks = [key[0] for key in selection.scores]
        ax.plot(ks, [float(s.error.median()) for s in selection.scores.values()], "o-",
                label=f"phases {kind}")
    ax.set(xlabel="basis functions per DoF (K)", ylabel="held-out RMS error (median)",
           title="held-out error per K")
    ax.legend(fontsize="small")
    if d > 4:
        fig.suptitle(f"the first 4 of {d} DoFs")
    return fig
