"""
Bar through a window
====================

The experiment of thesis chapter 5: a bar of 0.4 m x 3 cm is carried from a start before a
wall to an end behind it, through a 0.15 x 0.5 m window at a random position. Carried
level it does not fit; rolled about the wall normal it does. Four 6D via points (position
and the xyz part of the orientation quaternion) ask for it: the start, the bar turned just
before and just after the window, and the end. Twenty 6D demonstrations explore the space:
each crosses the wall plane at a random point, rolled by a random angle.

For 20 random windows, the thesis' two-stage scheme (5.2: RWPO on the position in 3D, then
a 6D ProMP whose orientation is optimised on the weight indices that stage one found
relevant for each via point) is compared with the one-stage 6D variant the thesis found to
fail (overlapping relevances). The mean trajectory of each result is checked for
collisions of the bar with the wall, in torch and in MuJoCo, and counts as a success when
its centre crosses the wall inside the window and the bar never touches the wall.

Run::

    python examples/bar_through_window.py [--quick] [--out out/bar_through_window]

Figures: ``scene.png`` (the bar along both mean trajectories, thesis Fig. 5.4-5.6),
``relevances_position.png`` and ``relevances_orientation.png`` (the two stages, thesis
Fig. 5.3 a/b), ``relevances_one_stage.png`` (Fig. 5.2), ``orientation.png`` (the bar's
rotation away from the turned orientation along the trajectories, Fig. 5.3 d) and
``clearance.png`` (the smallest clearance from the wall, per window and method).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import torch
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from torch_rwpo.plotting import plot_relevances
from torch_rwpo.rotations import geodesic_angle, quaternion_from_xyz
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.bar_window import (
    Bar,
    BarWindowTask,
    TwoStageSettings,
    Window,
    bar_demos,
    bar_segment,
    one_stage,
    random_windows,
    two_stage,
    wall_boxes,
)

METHODS = {"two-stage": two_stage, "one-stage 6D": one_stage}
QUICK = TwoStageSettings(iterations=(80, 30), samples=150, relevance_samples=3_000)
#: The 6 DoFs of a bar trajectory: its centre and the xyz part of its orientation.
POSE_DOFS = ("x", "y", "z", "qx", "qy", "qz")


def _mujoco_check():
    """The MuJoCo check, or None where MuJoCo is not installed."""
    try:
        from torch_rwpo.sim._mujoco import require_mujoco
        from torch_rwpo.tasks.bar_window.mujoco import mujoco_check_trajectories

        require_mujoco()
    except ImportError:
        return None
    return mujoco_check_trajectories


def main(*, quick: bool = False, out: str | Path = Path("out/bar_through_window"),
         seed: int = 0) -> dict:
    """Run both methods on 20 random windows (2, with fewer iterations, with ``quick``).

    Returns
    -------
    dict
        Per method (``"two-stage"``, ``"one-stage 6D"``): ``success_rate`` (the bar
        through the window without touching the wall), ``criterion_rate`` (that and the
        orientation at the wall within 5 degrees of the turned one), ``statuses``,
        ``window_error_deg`` (per window, degrees), ``clearance`` (m), ``seconds``; and
        ``mujoco_agrees`` (None without MuJoCo), ``infeasible`` (the status of a bar that
        cannot turn), ``n_windows``, ``seconds`` (all of it).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    threads = torch.get_num_threads()
    # the tensors are small (200 samples x 100 steps): one thread avoids the sync cost
    # that made two threads up to 20x slower on a shared 2-core machine
    torch.set_num_threads(1)
    try:
        return _run(quick=quick, out=out, seed=seed)
    finally:
        torch.set_num_threads(threads)


def _run(*, quick: bool, out: Path, seed: int) -> dict:
    start = time.perf_counter()
    settings = QUICK if quick else TwoStageSettings()
    demos = bar_demos(n=20, generator=torch.Generator().manual_seed(seed))
    windows = random_windows(2 if quick else 20,
                             generator=torch.Generator().manual_seed(seed + 1))
    mujoco_check = _mujoco_check()
    outcomes: dict[str, list] = {name: [] for name in METHODS}
    agree = []
    seconds = {}
    for name, method in METHODS.items():
        tic = time.perf_counter()
        for i, window in enumerate(windows):
            task = BarWindowTask(window)
            result = method(task, demos, settings=settings,
                            generator=torch.Generator().manual_seed(seed + 100 + i))
            outcomes[name].append(result)
            if mujoco_check is not None and result.trajectory is not None:
                agree.append(bool(mujoco_check(result.trajectory, task))
                             == bool(result.check.hit))
        seconds[name] = time.perf_counter() - tic

    # a bar that may not turn cannot pass: reported at once, nothing optimised
    stiff = BarWindowTask(Window(0.0, 1.0), bar=Bar(), can_turn=False)
    infeasible = two_stage(stiff, demos, settings=settings)

    summary: dict = {"n_windows": len(windows),
                     "mujoco_agrees": all(agree) if mujoco_check is not None else None,
                     "infeasible": infeasible.status}
    rows = []
    for name, results in outcomes.items():
        errors = [r.window_error_deg for r in results]
        good = [r.success and r.window_error_deg < 5.0 for r in results]
        summary[name] = {
            "success_rate": sum(r.success for r in results) / len(results),
            "criterion_rate": sum(good) / len(results),
            "statuses": [r.status for r in results],
            "window_error_deg": errors,
            "clearance": [float(r.check.clearance) for r in results],
            "seconds": seconds[name],
        }
        finite = [e for e in errors if math.isfinite(e)]
        rows.append([name, f"{sum(r.success for r in results)}/{len(results)}",
                     f"{sum(good)}/{len(results)}",
                     sum(finite) / max(len(finite), 1), max(finite, default=float("nan")),
                     max(float(r.position_errors[1:3].max()) for r in results) * 100,
                     seconds[name] / len(results)])
    print(f"Bar through a window: {len(windows)} random windows, 20 demonstrations")
    print(format_table(["method", "no contact", "and < 5 deg", "window err mean (deg)",
                        "window err max (deg)",
                        "worst window via point (cm)", "s/window"], rows))
    per_window = [[i + 1, f"({w.y:+.2f}, {w.z:.2f})",
                   *(f"{_verdict(r[i])}, {r[i].window_error_deg:.1f} deg, "
                     f"{1000 * float(r[i].check.clearance):+.0f} mm"
                     for r in outcomes.values())] for i, w in enumerate(windows)]
    print("per window: passed (no contact and within 5 deg of the turned bar at the wall) "
          "or why not, the angle to the turned bar at the wall, the smallest clearance")
    print(format_table(["window", "(y, z) m", *METHODS], per_window))
    if mujoco_check is not None:
        print(f"MuJoCo contact check agrees with the torch check on {sum(agree)}/"
              f"{len(agree)} mean trajectories")
    print(f"bar that cannot turn: {infeasible.status} ({infeasible.feasibility.reason})")

    # the figures show the first window where the methods' outcomes differ (else the first)
    differ = [i for i in range(len(windows))
              if len({r[i].status for r in outcomes.values()}) > 1]
    k = differ[0] if differ else 0
    _figures(out, demos, windows[k], {n: r[k] for n, r in outcomes.items()}, outcomes)
    summary["seconds"] = time.perf_counter() - start
    print(f"total {summary['seconds']:.0f} s (figures of window {k + 1})")
    return summary


def _verdict(result) -> str:
    """``passed`` (no contact, within 5 degrees at the wall), or why not."""
    if not result.success:
        return result.status
    return "passed" if result.window_error_deg < 5.0 else "no contact, orientation > 5 deg"


def _draw_wall(ax, task: BarWindowTask) -> None:
    lo, hi = wall_boxes(task.wall, task.window, dtype=torch.float64)
    x = task.wall.x
    faces = [[(x, a[1], a[2]), (x, b[1], a[2]), (x, b[1], b[2]), (x, a[1], b[2])]
             for a, b in zip(lo.tolist(), hi.tolist(), strict=True)]
    ax.add_collection3d(Poly3DCollection(faces, facecolor="0.75", edgecolor="0.5",
                                         alpha=0.35, label="wall"))


def _figures(out: Path, demos, window: Window, first: dict, outcomes: dict) -> None:
    task = BarWindowTask(window)
    fig = Figure(figsize=(12, 10), layout="constrained")
    for i, (name, result) in enumerate(first.items()):
        ax = fig.add_subplot(2, 2, i + 1, projection="3d")
        _draw_wall(ax, task)
        for j, demo in enumerate(demos):
            ax.plot(demo[:, 0], demo[:, 1], demo[:, 2], color="0.6", alpha=0.3, lw=0.8,
                    label=None if j else "demonstrations (centre)")
        traj = result.trajectory
        ax.plot(traj[:, 0], traj[:, 1], traj[:, 2], color="C0", lw=1.5,
                label="optimised mean (centre)")
        a, b = bar_segment(traj[:, :3], quaternion_from_xyz(traj[:, 3:]), task.bar)
        for t in range(0, traj.shape[0], 8):
            ax.plot([a[t, 0], b[t, 0]], [a[t, 1], b[t, 1]], [a[t, 2], b[t, 2]], color="C3",
                    lw=2, label=None if t else "the bar, every 8th step")
        pos, _ = task.via_points()
        ax.scatter(pos[:, 0], pos[:, 1], pos[:, 2], color="k", s=30, depthshade=False,
                   label="via points")
        ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)",
               title=f"{name}: {_verdict(result)}")
        ax.legend(fontsize="small", loc="upper left")
        ax.view_init(elev=20, azim=-60)
        # seen along the wall normal: the bar wherever it is within 5 cm of the wall
        ax = fig.add_subplot(2, 2, i + 3)
        w = task.window
        ax.add_patch(Rectangle((w.y - w.width / 2, w.z - w.height / 2), w.width, w.height,
                               fill=False, color="k", lw=1.5))
        near = ((traj[:, 0] - task.wall.x).abs() < task.wall.thickness / 2 + 0.05).nonzero()
        r = task.bar.radius
        for t in near.flatten().tolist():
            # the bar's outline projected on the wall plane (to scale)
            u = (b[t, 1:] - a[t, 1:]).double()
            n = torch.stack([-u[1], u[0]]) / u.norm().clamp_min(1e-9) * r
            corners = torch.stack([a[t, 1:] + n, b[t, 1:] + n, b[t, 1:] - n, a[t, 1:] - n])
            ax.add_patch(Polygon(corners.tolist(), closed=True, color="C3", alpha=0.25,
                                 lw=0))
        ax.set(xlabel="y (m)", ylabel="z (m)", aspect="equal",
               xlim=(w.y - 0.3, w.y + 0.3), ylim=(w.z - 0.35, w.z + 0.35),
               title=f"{name}: the bar near the wall, seen along x (window in black)")
    fig.savefig(out / "scene.png")

    two, one = first["two-stage"], first["one-stage 6D"]
    position = two.results["position"]
    plot_relevances(position.relevances, n_dofs=3, names=position.objective_names,
                    dof_names=["x", "y", "z"], title="Stage 1: relevances for the position (3D)"
                    ).savefig(out / "relevances_position.png")
    orientation = two.results["orientation"]
    plot_relevances(orientation.relevances, n_dofs=6, names=orientation.objective_names,
                    dof_names=POSE_DOFS, title="Stage 2: relevances for the orientation (6D)"
                    ).savefig(out / "relevances_orientation.png")
    plot_relevances(one.results["6d"].relevances, n_dofs=6, dof_names=POSE_DOFS,
                    names=one.results["6d"].objective_names,
                    title="One stage: relevances of the 6D via points"
                    ).savefig(out / "relevances_one_stage.png")

    fig = Figure(figsize=(7, 3.5), layout="constrained")
    ax = fig.add_subplot()
    turned = task.turned
    for name, result in first.items():
        traj = result.trajectory.double()
        z = torch.linspace(0, 1, traj.shape[0])
        ax.plot(z, torch.rad2deg(geodesic_angle(quaternion_from_xyz(traj[:, 3:]), turned)),
                label=name)
        s = traj[:, 0] - task.wall.x
        cross = ((s[:-1] < 0) != (s[1:] < 0)).nonzero()
        if len(cross):
            ax.axvline(float(z[int(cross[0])]), color=ax.lines[-1].get_color(), ls=":")
    ax.set(xlabel="phase", ylabel="angle to the turned bar (deg)",
           title="Orientation along the mean (dotted: crossing the wall)")
    ax.legend(fontsize="small")
    fig.savefig(out / "orientation.png")

    fig = Figure(figsize=(8, 3.5), layout="constrained")
    ax = fig.add_subplot()
    n = len(next(iter(outcomes.values())))
    for k, (name, results) in enumerate(outcomes.items()):
        ax.bar([i + 1 + 0.4 * (k - 0.5) for i in range(n)],
               [1000 * float(r.check.clearance) for r in results], width=0.4, label=name)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(range(1, n + 1))  # the windows of the per-window table, numbered from 1
    ax.set(xlabel="window (as numbered in the per-window table)",
           ylabel="smallest clearance (mm)",
           title="Bar vs wall along the mean trajectory (< 0: contact)")
    ax.legend(fontsize="small")
    fig.savefig(out / "clearance.png")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="2 windows, fewer iterations")
    parser.add_argument("--out", default="out/bar_through_window")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    main(quick=args.quick, out=Path(args.out), seed=args.seed)
