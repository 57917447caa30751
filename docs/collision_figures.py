"""The figures of the collision tutorial (docs/collision.md): the iiwa's collision capsules,
the table scene, a run with and without clearance and its closest approach per link.

Run::

    python docs/collision_figures.py [--quick] [--out docs/_static/collision]

It writes ``capsules.png``, ``table_scene.png``, ``with_without.png`` and
``closest_approach.png`` into ``--out`` and prints each run's clearance report. The task:
a joint-space ProMP from 8 demonstrations between two configurations of the iiwa whose
straight path sweeps the wrist through a ball hanging over the table (the table scene of
``torch_rwpo/robots/scenes/table.xml`` plus the ball, from Python), optimised by RWPO
through its start and goal, without and with ``Penalties(costs=[Clearance(...)])``.
``--quick`` runs fewer iterations and samples (the tests run it).
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from torch_rwpo import RWPO, ProMP, ViaPoint  # noqa: E402
from torch_rwpo.collision import Clearance, Obstacle, RobotCollision, Scene  # noqa: E402
from torch_rwpo.kinematics import Kinematics  # noqa: E402
from torch_rwpo.objectives import Penalties  # noqa: E402
from torch_rwpo.tasks.ball import ball_on_the_path  # noqa: E402
from torch_rwpo.threads import num_threads  # noqa: E402

F64 = torch.float64
#: The ball's radius (m), and the run's steps.
BALL_RADIUS, N_STEPS = 0.05, 12


def _capsule_surface(a, b, r, n: int = 16):
    """``(x, y, z)`` grids of a capsule's surface: the segment ``a``-``b`` swept by a
    sphere of radius ``r`` (a cylinder and two half spheres)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    axis = b - a
    length = np.linalg.norm(axis)
    w = axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    u = np.cross(w, [1.0, 0, 0] if abs(w[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    phi = np.linspace(0, 2 * np.pi, n)
    theta = np.linspace(-np.pi / 2, np.pi / 2, n)
    # a sphere split at its equator, the halves moved to the ends
    ct, st = np.cos(theta)[:, None], np.sin(theta)[:, None]
    ring = np.cos(phi)[None, :, None] * u + np.sin(phi)[None, :, None] * v
    pts = r * (ct[..., None] * ring + st[..., None] * w)
    pts = pts + np.where(st[..., None] < 0, a, b)
    return pts[..., 0], pts[..., 1], pts[..., 2]


def _draw_capsules(ax, a, b, radius, colors, alpha: float = 0.6) -> None:
    for k in range(len(radius)):
        ax.plot_surface(*_capsule_surface(a[k], b[k], float(radius[k])), color=colors[k],
                        alpha=alpha, linewidth=0, shade=True)


def _box_faces(o: Obstacle):
    rot, c, h = np.array(o.rotation), np.array(o.position), np.array(o.size)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    p = c + (corners * h) @ rot.T
    quads = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4],
             [1, 3, 7, 5]]
    return [p[q] for q in quads]


def _draw_scene(ax, scene: Scene, *, skip=("floor",)) -> None:
    """Boxes as translucent faces, capsules and spheres as surfaces; the floor plane is
    left out (it lies 0.74 m below the table)."""
    for o in scene.obstacles:
        if o.name in skip:
            continue
        if o.kind == "box":
            ax.add_collection3d(Poly3DCollection(_box_faces(o), facecolor="0.7",
                                                 edgecolor="0.45", alpha=0.25, lw=0.3))
        elif o.kind in ("capsule", "sphere"):
            c = np.array(o.position)
            half = np.array(o.rotation)[:, 2] * (o.size[1] if o.kind == "capsule" else 0.0)
            color = "C3" if o.name == "ball" else "0.35"
            ax.plot_surface(*_capsule_surface(c - half, c + half, o.size[0], n=10),
                            color=color, alpha=0.8, linewidth=0)


def _axes(ax, title: str, lim=((-0.3, 1.0), (-0.65, 0.65), (-0.1, 1.2))) -> None:
    ax.set(xlim=lim[0], ylim=lim[1], zlim=lim[2], xlabel="x (m)", ylabel="y (m)",
           zlabel="z (m)", title=title)
    ax.set_box_aspect([hi - lo for lo, hi in lim])


def _link_colors(robot: RobotCollision) -> list:
    links = list(dict.fromkeys(robot.links))
    return [f"C{links.index(link) % 10}" for link in robot.links]


def capsules_figure(kin: Kinematics, robot: RobotCollision, configurations) -> Figure:
    """The robot's collision capsules (one colour per link) at ``configurations``
    ``(C, 7)``, each in its own axes, with the chain of link frames."""
    fig = Figure(figsize=(5 * len(configurations), 5), layout="constrained")
    colors = _link_colors(robot)
    frames = kin.link_frames()
    with torch.no_grad():
        a, b = robot.capsules(configurations.T)  # (C, P, 3)
        origins = frames(configurations.T)[1]  # (F, 3, C)
    for c, name in enumerate(["home", "goal"][:len(configurations)]):
        ax = fig.add_subplot(1, len(configurations), c + 1, projection="3d")
        _draw_capsules(ax, a[c].numpy(), b[c].numpy(), robot.radius.numpy(), colors)
        o = origins[:, :, c].numpy()
        ax.plot(o[:, 0], o[:, 1], o[:, 2], color="k", marker="o", ms=3, lw=1.5,
                label="link frames (the kinematic chain)")
        for link in dict.fromkeys(robot.links):
            ax.plot([], [], color=colors[robot.links.index(link)], lw=6, label=link)
        _axes(ax, f"iiwa 14 at {name}: {len(robot.radius)} capsules from its URDF",
              lim=((-0.5, 0.7), (-0.6, 0.6), (0.0, 1.3)))
        ax.legend(fontsize="x-small", loc="upper left")
        ax.view_init(elev=15, azim=-60)
    return fig


def scene_figure(kin: Kinematics, robot: RobotCollision, scene: Scene, n_file: int) -> Figure:
    """The table scene (table top and legs as boxes, the U- and S-shapes as capsules) with
    the robot's capsules at home: in 3D and from above; ``n_file`` obstacles of ``scene``
    come from the file."""
    fig = Figure(figsize=(12, 5.5), layout="constrained")
    with torch.no_grad():
        a, b = robot.capsules(kin.home[:, None].to(F64))
    colors = _link_colors(robot)
    for i, (elev, azim, title) in enumerate([(20, -50, "the table scene and the iiwa"),
                                             (89, -90, "from above")]):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        _draw_scene(ax, scene)
        _draw_capsules(ax, a[0].numpy(), b[0].numpy(), robot.radius.numpy(), colors, 0.4)
        _axes(ax, title, lim=((-0.3, 1.2), (-0.8, 0.8), (-0.8, 1.3)))
        ax.view_init(elev=elev, azim=azim)
        if i:
            ax.set_zticks([])
            ax.set_zlabel("")
        ax.plot([], [], color="0.35", lw=4, label=f"{n_file} obstacles from table.xml "
                "(capsules: U- and S-shapes)")
        ax.plot([], [], color="C3", lw=4, label="the ball added from Python (tutorial)")
        ax.legend(fontsize="x-small", loc="upper left")
    return fig


def with_without_figure(kin, robot, scene, runs: dict) -> Figure:
    """Per run, the robot's capsules at the step of the wrist's closest approach to the
    ball and the path of the wrist (link 7's origin) over the whole trajectory."""
    fig = Figure(figsize=(12, 5.5), layout="constrained")
    frames = kin.link_frames()
    colors = _link_colors(robot)
    wrist = frames.names.index("iiwa_link_7")
    for i, (name, run) in enumerate(runs.items()):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        _draw_scene(ax, scene)
        mean, report = run["mean"], run["report"]
        k = report.links.index("iiwa_link_7")
        step = report.step[k]
        with torch.no_grad():
            a, b = robot.capsules(mean[step][:, None])
            path = frames(mean.T)[1][wrist].numpy()  # (3, T)
        _draw_capsules(ax, a[0].numpy(), b[0].numpy(), robot.radius.numpy(), colors, 0.5)
        ax.plot(*path, color="k", lw=2, marker=".", label="wrist (link 7 origin) path")
        state = ("hits: " + ", ".join(sorted({f"{x.removeprefix('iiwa_')}-{y}" for x, y, _, _
                                               in report.colliding}))
                 if report.colliding else "no collision")
        _axes(ax, f"{name}: {state}\nthe robot at step {step}; link 7's least clearance "
              f"to the ball {1e3 * float(run['wrist'].min()):+.0f} mm",
              lim=((0.0, 1.0), (-0.35, 0.75), (0.0, 1.1)))
        ax.view_init(elev=20, azim=-35)
        ax.legend(fontsize="x-small", loc="upper left")
    return fig


def closest_approach_figure(runs: dict, margin: float) -> Figure:
    """Left: per link, its smallest clearance at the steps (bars) and the bound between
    them (markers) for each run; right: the wrist's clearance over the steps."""
    fig = Figure(figsize=(12, 4.5), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    first = next(iter(runs.values()))["report"]
    links = [n for n, c in zip(first.links, first.clearance, strict=True) if np.isfinite(c)]
    x = np.arange(len(links))
    for i, (name, run) in enumerate(runs.items()):
        r = run["report"]
        c = [1e3 * r.clearance[r.links.index(n)] for n in links]
        p = [1e3 * r.path_clearance[r.links.index(n)] for n in links]
        ax.bar(x + (i - 0.5) * 0.38, c, width=0.38, color=f"C{i}", label=f"{name}: at the steps")
        ax.plot(x + (i - 0.5) * 0.38, p, "v", color=f"C{i}", mec="k",
                label=f"{name}: lower bound between steps")
        ax2.plot(1e3 * run["wrist"], color=f"C{i}", marker="o", label=name)
    for a_ in (ax, ax2):
        a_.axhline(0, color="k", lw=0.8)
        a_.axhline(1e3 * margin, color="0.5", ls="--", lw=0.8, label=f"margin {1e3 * margin:g} mm")
    low, high = ax.get_ylim()
    ax.set_ylim(low, low + 1.5 * (high - low))  # room for the legend above the bars
    ax.set_xticks(x, [n.replace("iiwa_", "") for n in links])
    ax.set(ylabel="closest approach (mm)", title="closest approach per link (to the scene)")
    ax.legend(fontsize="x-small", loc="upper right")
    ax2.set(xlabel="step", ylabel="clearance of link 7 to the ball (mm)",
            title="the wrist along the path")
    ax2.legend(fontsize="x-small")
    return fig


def main(quick: bool = False, out: Path | str = "docs/_static/collision") -> dict:
    """Make the figures; returns per run (``"without clearance"``, ``"with clearance"``)
    its mean trajectory, its ClearanceReport, link 7's clearance to the ball per step and
    its via point distances."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with num_threads(1):  # the fastest for these small tensors (docs/devices.md)
        kin = Kinematics.iiwa14(dtype=F64)
        robot = RobotCollision.from_kinematics(kin,
                                               generator=torch.Generator().manual_seed(0))
        table = Scene.from_mjcf("table", dtype=F64)
        # the wrist's straight path from start to goal passes through the ball's centre at
        # its middle (torch_rwpo.tasks.ball), hung over the table
        ball_task = ball_on_the_path(kin, robot, n_steps=N_STEPS, radius=BALL_RADIUS)
        start, goal, promp = ball_task.start, ball_task.goal, ball_task.promp
        scene = Scene([*table.obstacles, *ball_task.scene.obstacles], dtype=F64)
        # the capsules of links 5 and 7 (a self pair) come within 12 mm of each other in
        # the demonstrations, closer than the margin but not touching: the scene's pairs
        margin = 0.03
        clearance = Clearance(robot, scene, margin=margin, weight=1e3, self_collision=False)
        vias = [ViaPoint(start, phase=0.0, name="start"),
                ViaPoint(goal, phase=1.0, name="goal")]
        runs = {name: _run(promp, vias, clearance, penalties, quick=quick) for name, penalties
                in (("without clearance", None),
                    ("with clearance", Penalties(costs=[clearance])))}
        figures = {"capsules.png": capsules_figure(kin, robot, torch.stack([start, goal])),
                   "table_scene.png": scene_figure(kin, robot, scene, len(table)),
                   "with_without.png": with_without_figure(kin, robot, scene, runs),
                   "closest_approach.png": closest_approach_figure(runs, margin)}
    for name, run in runs.items():
        print(f"{name}: via point distances (rad) "
              + ", ".join(f"{v.name} {d:.3f}" for v, d in zip(vias, run["via"], strict=True)))
        print(run["report"].format())
    for file, fig in figures.items():
        fig.savefig(out / file, dpi=60 if quick else 90)
    print(f"written to {out}/: {', '.join(figures)}")
    return runs


def _run(promp: ProMP, vias, clearance: Clearance, penalties, *, quick: bool) -> dict:
    """RWPO through ``vias`` with ``penalties``, and the mean trajectory's clearance."""
    iterations, samples = (6, 20) if quick else (10, 30)
    opt = RWPO(promp, vias, penalties=penalties, n_steps=N_STEPS, samples=samples,
               generator=torch.Generator().manual_seed(0))
    with warnings.catch_warnings():  # the joint-space via points end a few 1e-2 rad short
        warnings.simplefilter("ignore", UserWarning)
        mean = opt.run(iterations).promp.mean_trajectory(N_STEPS)
    ball = [k for k, pair in enumerate(clearance.pairs) if pair == ("iiwa_link_7", "ball")]
    with torch.no_grad():
        wrist = clearance.distances(mean)[:, ball].amin(-1).numpy()
    return {"mean": mean, "report": clearance.report(mean), "wrist": wrist,
            "via": [float(v(mean)) for v in vias]}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer iterations and samples")
    parser.add_argument("--out", type=Path, default=Path("docs/_static/collision"))
    args = parser.parse_args()
    main(quick=args.quick, out=args.out)
