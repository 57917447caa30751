"""
KUKA iiwa 14: disentangling an S-shape from its U-shape without touching anything (issue 27)
============================================================================================

The thesis' object-disentangling task (thesis 1, 4.2): the iiwa at the table, two U-shapes
with an S-shape hanging on each; start, grasp the right S-shape from above, place it to the
left. A seeded variant moves both U-shapes by up to 3 cm
(:func:`~torch_rwpo.tasks.disentangling.disentangling_variant`). The demonstrations reach
the S-shape from below and sweep the wrist through the U-shape's bar; RWPO with the three
task-space via points and the whole arm's clearance in ``Penalties(costs=[...])``, then
``refine_mean``, plans a path clear of the scene
(:func:`~torch_rwpo.tasks.disentangling.solve_disentangling`). The mean is executed in
MuJoCo on the variant's scene file.

Run::

    python examples/disentangling.py [--quick] [--seed 0] [--out out/disentangling]

Prints the closest approach of each link before (the demonstrations' mean) and after, the
via point distances, the share of sampled trajectories clear of the scene, and the MuJoCo
report. Pictures: ``closest_approach.png`` (each wrist link's clearance along the path, and
the flange's path in front of the U-shapes, before and after) and ``closest_approach_mujoco.png``
(MuJoCo at the planned mean's closest approach).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering: before MuJoCo is imported

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from torch_rwpo.collision import Clearance, RobotCollision  # noqa: E402
from torch_rwpo.kinematics import Kinematics  # noqa: E402
from torch_rwpo.sim import format_reports, save_png  # noqa: E402
from torch_rwpo.tasks.disentangling import (  # noqa: E402
    DISENTANGLING_NAMES,
    LAYOUT,
    MOVED_BODIES,
    DisentanglingSettings,
    check_in_mujoco,
    disentangling_variant,
    solve_disentangling,
)

#: The reduced run of ``--quick`` (the tests run it too).
QUICK = {"settings": DisentanglingSettings(n_steps=25, samples=40, iterations=20,
                                          refine_steps=3), "n_samples": 200}
#: The links drawn in the figure (those that come near the U- and S-shapes).
WRIST = ("iiwa_link_5", "iiwa_link_6", "iiwa_link_7")


def _link_clearance(clearance: Clearance, traj: torch.Tensor) -> dict[str, np.ndarray]:
    """Per link of :data:`WRIST`, its smallest distance ``(T,)`` to any obstacle per step."""
    d = clearance.distances(traj)  # (T, K)
    return {link: d[:, [k for k, (a, b) in enumerate(clearance.pairs) if link in (a, b)]]
            .amin(1).numpy() for link in WRIST}


def plot_closest_approach(kin, clearance: Clearance, solution, path: Path) -> Path:
    """Clearance per wrist link along the path (left) and the flange's path seen from the
    robot (the y-z plane, right) in front of the U-shapes and S-shapes, for the
    demonstrations' mean and the plan."""
    variant = solution.variant
    fig = Figure(figsize=(12, 5))
    ax, front = fig.subplots(1, 2, width_ratios=(1.25, 1))
    colours = dict(zip(WRIST, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    for traj, style, label in ((solution.demo_mean, "--", "demonstrations' mean"),
                               (solution.mean, "-", "planned mean")):
        phase = np.linspace(0, 1, traj.shape[0])
        for link, c in _link_clearance(clearance, traj).items():
            ax.plot(phase, 1e3 * c, style, color=colours[link],
                    label=f"{link.removeprefix('iiwa_')}, {label}")
        ee = kin.position(traj).numpy()
        front.plot(ee[:, 1], ee[:, 2], style, color="k", label=f"flange, {label}")
    margin = 1e3 * clearance.margin
    ax.axhline(margin, color="grey", lw=0.8, ls=":")
    ax.axhline(0, color="red", lw=0.8)
    ax.text(1.0, margin, "margin ", ha="right", va="bottom", color="grey", fontsize=8)
    ax.text(1.0, 0, "contact ", ha="right", va="top", color="red", fontsize=8)
    ax.set_ylim(-80, 250)
    ax.set_xlabel("phase")
    ax.set_ylabel("smallest distance to the scene (mm)")
    ax.set_title("closest approach of the wrist links")
    ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.13))
    for o in variant.obstacles():
        if o.name.startswith(("u_", "s_")):
            axis = np.array(o.rotation)[:, 2] * o.size[1]
            a, b = np.array(o.position) - axis, np.array(o.position) + axis
            s_shape = o.name.startswith("s_")
            front.plot([a[1], b[1]], [a[2], b[2]], color="goldenrod" if s_shape else
                       "tab:blue", lw=2 if s_shape else 4, solid_capstyle="round")
    for target, name in zip(solution.scenario.via_points.numpy(), DISENTANGLING_NAMES,
                            strict=True):
        front.plot(target[1], target[2], "x", color="tab:red", ms=8, mew=2)
        front.annotate(name, (target[1], target[2]), textcoords="offset points",
                       xytext=(5, 5), fontsize=9, color="tab:red")
    front.set_aspect("equal")
    front.set_xlim(-0.6, 0.6)
    front.set_ylim(-0.02, 0.6)
    front.set_xlabel("y (m)")
    front.set_ylabel("z (m), the table top at 0")
    front.set_title("seen from the robot: U-shapes (blue), S-shapes (gold)")
    front.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def main(*, seed: int = 0, settings: DisentanglingSettings | None = None,
         n_samples: int = 1000, out: str | Path = "out/disentangling") -> dict:
    """Plan variant ``seed``, check it; returns the solution, the reports and the share of
    ``n_samples`` sampled trajectories clear of the planning scene."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kin = Kinematics.iiwa14()
    robot = RobotCollision.from_kinematics(kin, generator=torch.Generator().manual_seed(0))
    variant = disentangling_variant(seed)
    solution = solve_disentangling(kin, variant, settings=settings, robot=robot, seed=seed)
    clearance = Clearance(robot, variant.scene(), margin=solution.clearance.costs[0].margin,
                          ignore=solution.clearance.excluded)
    before, after = clearance.report(solution.demo_mean), clearance.report(solution.mean)
    moved = "; ".join(f"{name} {1e3 * (x - bx):+.0f}, {1e3 * (y - by):+.0f} mm" for name, (x, y, _),
                      (bx, by, _) in zip(MOVED_BODIES, variant.offsets, LAYOUT, strict=True))
    print(f"variant {seed}: the U-shapes moved (x, y) from the task's layout: {moved}")
    print("self pairs left out (closer than the margin in the demonstrations): "
          + (", ".join("-".join(p) for p in solution.clearance.excluded) or "none"))
    print(f"\nthe demonstrations' mean (collision-free: {before.collision_free}):")
    print(before.format())
    print(f"\nplanned in {solution.seconds:.1f} s, collision-free: {after.collision_free}:")
    print(after.format())
    print("via point distances of the planned mean (mm): " + ", ".join(
        f"{n} {1e3 * d:.2f}" for n, d in zip(DISENTANGLING_NAMES,
                                            solution.via_distances.tolist(), strict=True)))
    samples = solution.sample(n_samples, generator=torch.Generator().manual_seed(seed))
    free = float((solution.clearance.min_distance(samples) > 0).double().mean())
    print(f"{100 * free:.1f}% of {n_samples} sampled trajectories collision-free at the steps")
    execution = check_in_mujoco(solution, out)
    print(f"\nMuJoCo, the planned mean over {execution.duration:g} s on the variant's scene:")
    print(format_reports([execution], ["planned mean"]))
    plot_closest_approach(kin, clearance, solution, out / "closest_approach.png")
    closest = int(np.argmin(after.clearance))
    t = after.step[closest] / (solution.mean.shape[0] - 1) * execution.duration
    save_png(execution, out / "closest_approach_mujoco.png", time=t, width=640, height=480)
    return {"solution": solution, "before": before, "after": after, "free": free,
            "execution": execution}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a reduced run for smoke tests")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/disentangling")
    args = parser.parse_args()
    main(seed=args.seed, out=args.out, **(QUICK if args.quick else {}))
