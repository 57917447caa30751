"""
Haptic guidance from an optimised ProMP
=======================================

The teleoperation use of RWPO (thesis 2.2.3 and 5.2, after Ewerton et al. 2018): a haptic
device pulls the user's hand towards the mean trajectory of the optimised ProMP with a
spring whose stiffness falls as the standard deviation of the distribution grows, stiff
where the distribution is narrow and compliant where it is wide.

RWPO optimises a ProMP, fitted to ten 3D demonstrations, through three via points (start,
middle, end; 60 iterations x 120 samples). The relevances are the plain PCCs (rescale
``"none"``): the weights that no via point needs then keep the demonstrations' variance,
so the distribution is narrow at the via points and wide between them, the profile the
guidance turns into stiffness. Twenty simulated users (point masses of 1 kg holding to
their target with an arm stiffness of 200 N/m), each following a fresh demonstration-like
path that misses the via points plus smooth noise of 2 cm, then execute it without
guidance, with a constant stiffness of 2000 N/m and with the variable stiffness
(20-2000 N/m). The table gives the mean distance of their paths to each via point, the
mean guidance force and the mean deviation from where the users aimed, averaged over 5
seeds.

The guide pulls towards the closest point of the mean path, normal to it: it brings the
users onto the path, not along it, so at the start and the end, where a user starts
further along or stops short, the error shrinks less than at the middle via point.

Run::

    python examples/haptic_guidance.py [--quick] [--out out/haptic_guidance]

Figure: ``haptic_guidance.png`` (paths without and with guidance; stiffness and standard
deviation along the phase).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from matplotlib.figure import Figure

from torch_rwpo import RWPO
from torch_rwpo.guidance import HapticGuidance
from torch_rwpo.plotting import plot_trajectories_3d
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.scenarios import cartesian_scenario
from torch_rwpo.user_simulation import simulate_user

MASS = 1.0  # kg, the hand and the handle
DT = 0.01  # s
USER_STIFFNESS = 200.0  # N/m, how firmly users hold to their own target
K_MAX, K_MIN = 2000.0, 20.0  # N/m
DAMPING = 40.0  # N s/m, on the velocity off the path (about half of critical for K_MAX)
WINDOW = 0.1  # phase window of the closest-point search around the previous phase


def resample(path: torch.Tensor, n_steps: int) -> torch.Tensor:
    """A ``(T_i, D)`` path linearly resampled to ``(n_steps, D)``."""
    return torch.nn.functional.interpolate(path.T[None], size=n_steps, mode="linear",
                                           align_corners=True)[0].T


def via_point_errors(paths: torch.Tensor, via_points: torch.Tensor) -> torch.Tensor:
    """``(M,)`` mean over the paths ``(U, T, D)`` of the distance to each via point
    ``(M, D)``, the minimum over each path (as the via point objectives measure it)."""
    d = torch.linalg.vector_norm(paths[:, None] - via_points[None, :, None], dim=-1)
    return d.amin(-1).mean(0)


def main(*, quick: bool = False, out: str | Path = Path("out/haptic_guidance"),
         seed: int = 0) -> dict:
    """Run the comparison.

    Returns
    -------
    dict
        ``{label: {"via_error": (M,) tensor, "force": float, "deviation": float}}`` for
        ``"no guidance"``, ``"constant stiffness"`` and ``"variable stiffness"``, and
        ``"promp"``: the ``(M,)`` via point errors of the optimised mean trajectory.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    iterations, samples = (30, 120) if quick else (60, 120)
    n_users, n_steps = (10, 200) if quick else (20, 400)
    seeds = [seed] if quick else [seed + i for i in range(5)]
    scenario = cartesian_scenario(3)
    via = scenario.via_points
    labels = ["no guidance", "constant stiffness", "variable stiffness"]
    acc = {label: {"via_error": [], "force": [], "deviation": []} for label in labels}
    promp_errors = []
    for s in seeds:
        opt = RWPO(scenario.promp(), scenario.objectives(), samples=samples, n_steps=80,
                   relevance=PCCRelevance(rescale="none"),
                   generator=torch.Generator().manual_seed(s + 1))
        promp = opt.run(iterations).promp
        promp_errors.append(via_point_errors(promp.mean_trajectory(n_steps)[None], via))
        guides = {
            "no guidance": None,
            "constant stiffness": HapticGuidance(promp, stiffness_max=K_MAX,
                                                 stiffness_min=K_MAX, damping=DAMPING,
                                                 window=WINDOW),
            "variable stiffness": HapticGuidance(promp, stiffness_max=K_MAX,
                                                 stiffness_min=K_MIN, damping=DAMPING,
                                                 window=WINDOW),
        }
        # new users every seed: fresh demonstration-like paths along the same route
        users = cartesian_scenario(3, n_demos=n_users, seed=100 + s).demos
        intention = torch.stack([resample(u, n_steps) for u in users])  # (U, T, 3)
        runs = {}
        for label, guide in guides.items():
            run = simulate_user(intention, guidance=guide, mass=MASS, dt=DT,
                                stiffness=USER_STIFFNESS, noise=0.02, noise_time=0.25,
                                generator=torch.Generator().manual_seed(s))
            runs[label] = run
            acc[label]["via_error"].append(via_point_errors(run.paths, via))
            acc[label]["force"].append(float(run.forces.norm(dim=-1).mean()))
            acc[label]["deviation"].append(
                float((run.paths - run.targets).norm(dim=-1).mean()))
    result = {label: {"via_error": torch.stack(v["via_error"]).mean(0),
                      "force": sum(v["force"]) / len(seeds),
                      "deviation": sum(v["deviation"]) / len(seeds)}
              for label, v in acc.items()}
    result["promp"] = torch.stack(promp_errors).mean(0)

    base = result["no guidance"]["via_error"]
    rows = [[label, *(1e3 * r["via_error"]).tolist(), 1e3 * float(r["via_error"].mean()),
             float(base.mean() / r["via_error"].mean()), r["force"], 1e3 * r["deviation"]]
            for label, r in result.items() if label != "promp"]
    # the mean trajectory itself: no user, so no reduction, force or deviation
    rows.append(["(optimised mean)", *(1e3 * result["promp"]).tolist(),
                 1e3 * float(result["promp"].mean()), "-", "-", "-"])
    print(f"{scenario.name} - {n_users} users x {n_steps} steps of {DT} s, "
          f"RWPO {iterations} it x {samples} samples, mean over {len(seeds)} seeds")
    print(format_table(["users", "via 1 mm", "via 2 mm", "via 3 mm", "mean mm", "reduction",
                        "|F| N", "off target mm"], rows))

    _figure(guides["variable stiffness"], runs, via).savefig(
        out / "haptic_guidance.png")
    return result


def _figure(guide: HapticGuidance, runs: dict, via: torch.Tensor) -> Figure:
    fig = Figure(figsize=(16.5, 4.8), layout="constrained")
    fig.get_layout_engine().set(wspace=0.06)  # room for the 3D panels' z labels
    mean = guide.mean
    for i, label in enumerate(["no guidance", "variable stiffness"]):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        plot_trajectories_3d(runs[label].paths, via_points=via, title=f"users, {label}",
                             label="users' paths", unit="m", ax=ax)
        ax.plot(mean[:, 0], mean[:, 1], mean[:, 2], color="k", lw=2.5, label="ProMP mean")
        ax.legend(fontsize="small")
    ax = fig.add_subplot(1, 3, 3)
    z = guide.phases
    stiffness = guide.stiffness_profile()
    twin = ax.twinx()
    for d, name in enumerate("xyz"):
        ax.plot(z, stiffness[:, d], color=f"C{d}", label=f"stiffness {name} (solid)")
        twin.semilogy(z, guide.std[:, d], color=f"C{d}", ls=":", label=f"std {name} (dotted)")
    for i, zv in enumerate(guide.closest_phase(via)[0]):
        ax.axvline(float(zv), color="crimson", lw=0.8, ls="--",
                   label=None if i else "via points")
    ax.set(xlabel="phase z", ylabel="stiffness (N/m)",
           title="stiffness and ProMP std along the phase")
    twin.set_ylabel("ProMP std (m)")
    handles = [h for a in (ax, twin) for h in a.get_legend_handles_labels()[0]]
    labels = [lab for a in (ax, twin) for lab in a.get_legend_handles_labels()[1]]
    ax.legend(handles, labels, fontsize="x-small", loc="center left", ncols=2)
    return fig


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Haptic guidance from an optimised ProMP")
    parser.add_argument("--quick", action="store_true", help="a reduced run for smoke tests")
    parser.add_argument("--out", default="out/haptic_guidance")
    args = parser.parse_args()
    main(quick=args.quick, out=Path(args.out))
