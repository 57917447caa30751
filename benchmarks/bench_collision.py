"""Collision-cost throughput on the KUKA iiwa 14 against the table scene, beside FK alone.

What it measures
----------------
For 25,600 configurations (256 trajectories x 100 steps, an RWPO update: each a straight
joint-space path between two configurations drawn uniformly within the joint limits), on
the iiwa's 14 collision capsules and the 30 obstacles of ``robots/scenes/table.xml`` (a
plane, 5 boxes, 24 capsules) plus its 3 self pairs:

``FK position`` (the baseline)
    :meth:`Kinematics.position_joint_major`, the end effector only, as RWPO uses it.
``all-link frames``
    :class:`~torch_rwpo.kinematics.frames.LinkFrames`, every link's pose.
``one point per link``
    :meth:`LinkFrames.points` of one point per collision link (the centre of its capsules'
    end points' box in the link's frame): what a clearance with one bounding sphere per
    link (7 moving links of the iiwa) computes of FK at the least.
``capsule end points``
    :meth:`RobotCollision.segments`, the 28 end points of the 14 capsules in the world
    (26 of them moved by a joint): what a clearance of the capsules computes at the least
    before it tests anything.
``sphere test, root box``
    Given the end points: each capsule's bounding sphere (about its segment's midpoint)
    against the box around every solid obstacle and against the floor,
    one test each: the least a broad phase does per capsule and configuration.
``sphere test, every obstacle``
    Given the end points: each bounding sphere against every obstacle's box and the
    floor, dense (no gathers: compiles), the number of (capsule, obstacle, configuration)
    triples within the margin.
``sphere test, the cost's broad phase``
    Given the end points: the broad phases the eager cost runs, as
    :meth:`Clearance.forward` calls them (the motion bounds between steps, then
    :func:`~torch_rwpo.collision.sweep.swept_pairs` for the scene and
    :func:`~torch_rwpo.collision.sweep.needed` for the self pairs); the number of pairs
    they keep; eager only.
``end points + root box test``, ``end points + every obstacle test``
    The two in one call from the configurations: compiled, one fused kernel that never
    writes the end points to memory.
``distances``
    :meth:`Clearance.distances`, the signed distance of every pair (397) at every
    configuration.
``clearance cost``
    :class:`Clearance` on the ``(256, 100, 7)`` trajectories: distances and the bound
    between steps, the penalty (eager: with the broad phase, exact distances for the pairs
    near the margin only).
``cost from every pair``
    The same cost from :meth:`Clearance.path_clearance`: every pair's exact distance.

each eager and, with ``--compile``, under ``torch.compile`` (compiling takes minutes on 2
cores). A time is the median of ``--repeats`` interleaved calls after a warm-up call
(benchmarks/timing.py); the ratio is over FK position in the same mode. Because wall times
on a shared machine are noisy, the table also gives the calls' CPU time on 1 thread
(``--threads 1``: the calling thread's user and system time, which leaves out the time
other processes hold the core) and counts the aten operations of one eager call
(torch.profiler), which do not depend on the machine.

``--rwpo`` also times an RWPO run on the iiwa (joint space, 2 via points, a ball on the
straight path: :func:`torch_rwpo.tasks.ball.ball_on_the_path`, the task of the outcome tests
of tests/test_collision_objective.py; ``--iterations`` iterations of 40 samples x 16 steps)
with and without ``Penalties(costs=[clearance])``.

How to run
----------
From the repository root::

    python benchmarks/bench_collision.py                 # minutes: every-pair rows ~20 s a call
    python benchmarks/bench_collision.py --compile       # and compiled: several minutes
    python benchmarks/bench_collision.py --rwpo --threads 1
    python benchmarks/bench_collision.py --compile --no-every-pair   # the lower bounds only
    python benchmarks/bench_collision.py --device cuda
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings

import torch
from timing import time_round_robin  # benchmarks/timing.py

from torch_rwpo import RWPO, Kinematics
from torch_rwpo.collision import Clearance, RobotCollision, Scene
from torch_rwpo.objectives import Penalties
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.ball import ball_on_the_path

SAMPLES, STEPS = 256, 100


def _op_count(fn) -> int:
    with torch.profiler.profile() as prof:
        fn()
    return sum(e.count for e in prof.key_averages() if e.key.startswith("aten::"))


def _link_points(robot: RobotCollision):
    """``qT (n_joints, M) -> (3, links, M)``: one point per link with collision capsules,
    the centre of the box around its capsules' end points in the link's frame, traced once
    with ``torch.fx`` as :meth:`RobotCollision.segments` is."""
    local = []
    for k in sorted(set(robot.link_index.tolist())):
        ends = torch.cat([robot.a, robot.b])[torch.cat([robot.link_index] * 2) == k]
        local.append((k, tuple(((ends.amin(0) + ends.amax(0)) / 2).tolist())))
    frames = robot.frames
    return torch.fx.symbolic_trace(lambda qT: frames.points(qT, local))


def _sphere_tests(robot: RobotCollision, scene: Scene, margin: float):
    """The bounding-sphere tests of a broad phase on the capsules' end points ``a``, ``b``
    ``(3, P, M)``: ``dense=False`` each sphere against the box around all solid obstacles
    and the planes (one test each), ``dense=True`` against every solid's box and the
    planes; the number of (sphere, box or plane) pairs within ``margin``."""
    radius = (robot.radius + (robot.b - robot.a).norm(dim=-1) / 2)[:, None]  # (P, 1)
    lo = (scene.bound_center - scene.bound_half).amin(1)
    hi = (scene.bound_center + scene.bound_half).amax(1)
    root_center, root_half = (lo + hi) / 2, (hi - lo) / 2
    normal = scene.plane_rotation[:, :, 2]  # (planes, 3)
    offset = (normal * scene.plane_position).sum(-1)

    def box_gap(c, center, half):  # c (3, P, M), center and half (3,) -> (P, M)
        q = ((c[0] - center[0]).abs() - half[0]).clamp_min(0).square()
        q = q + ((c[1] - center[1]).abs() - half[1]).clamp_min(0).square()
        q = q + ((c[2] - center[2]).abs() - half[2]).clamp_min(0).square()
        return q.sqrt() - radius

    def tests(a, b, *, dense):
        c = (a + b) / 2
        near = sum(((normal[k, 0] * c[0] + normal[k, 1] * c[1] + normal[k, 2] * c[2]
                     - offset[k] - radius) < margin).sum() for k in range(len(normal)))
        boxes = ([(scene.bound_center[:, k], scene.bound_half[:, k])
                  for k in range(scene.bound_center.shape[1])] if dense
                 else [(root_center, root_half)])
        for center, half in boxes:
            near = near + (box_gap(c, center, half) < margin).sum()
        return near

    return tests


def _swept(clearance: Clearance, q: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> int:
    """The (obstacle or self pair, configuration) pairs whose exact distance can add to the
    cost, as :meth:`Clearance.forward` finds them for trajectories ``q`` ``(B, T, n)`` with
    capsules ``a``-``b`` ``(3, P, B * T)``: the motion between steps, the scene's swept
    bounds and the self pairs' bounding spheres."""
    motion = (torch.diff(q, dim=-2).abs() @ clearance.robot.reach).permute(2, 0, 1)
    kept = len(clearance._scene_pairs(a, b, motion)[0])
    i, j = clearance.robot.pair_index[clearance._self_columns].unbind(1)
    return kept + len(clearance._self_pairs(a, b, motion, i, j)[0])


def throughput_rows(device: torch.device, repeats: int, compile_: bool,
                    dtype: torch.dtype, every_pair_rows: bool = True) -> list[list]:
    kin = Kinematics.iiwa14(dtype=dtype, device=device, compile_mode="never")
    robot = RobotCollision.from_kinematics(kin, generator=torch.Generator().manual_seed(0))
    scene = Scene.from_mjcf("table", dtype=dtype, device=device)
    clearance = Clearance(robot, scene)
    gen = torch.Generator().manual_seed(0)
    lower, upper = kin.joint_limits
    ends = lower + (upper - lower) * torch.rand(2, SAMPLES, 1, 7, generator=gen,
                                                dtype=torch.float64).to(lower)
    s = torch.linspace(0, 1, STEPS, dtype=dtype, device=device)[:, None]
    traj = (ends[0] + s * (ends[1] - ends[0])).contiguous()

    def every_pair():
        d, bound = clearance.path_clearance(traj)
        short, between = (clearance.margin - d).clamp_min(0), (clearance.margin
                                                               - bound).clamp_min(0)
        return clearance.weight * ((short * short).sum((-2, -1))
                                   + (between * between).sum((-2, -1)))

    qT = traj.reshape(-1, 7).T.contiguous()
    frames = kin.link_frames()
    per_link = _link_points(robot)
    a, b = robot.segments(qT)
    spheres = _sphere_tests(robot, scene, clearance.margin)
    cases = {
        "FK position": lambda: kin.position_joint_major(qT),
        "all-link frames": lambda: frames(qT),
        "one point per link": lambda: per_link(qT),
        "capsule end points": lambda: robot.segments(qT),
        "sphere test, root box": lambda: spheres(a, b, dense=False),
        "sphere test, every obstacle": lambda: spheres(a, b, dense=True),
        "end points + root box test": lambda: spheres(*robot.segments(qT), dense=False),
        "end points + every obstacle test": lambda: spheres(*robot.segments(qT), dense=True),
        "sphere test, the cost's broad phase": lambda: _swept(clearance, traj, a, b),
        "distances": lambda: clearance.distances(traj),
        "clearance cost": lambda: clearance(traj),
        "cost from every pair": every_pair,
    }
    if not every_pair_rows:
        for label in ("distances", "cost from every pair"):
            del cases[label]
    modes = [("eager", cases)]
    if compile_:
        compiled = {}
        for label, fn in cases.items():
            if label == "clearance cost" and not every_pair_rows:
                continue  # compiled, it evaluates every pair
            if label == "sphere test, the cost's broad phase":
                continue  # eager only: its sizes depend on the data
            c = torch.compile(fn)
            start = time.perf_counter()
            with torch.no_grad():
                c()
            print(f"compiled {label} in {time.perf_counter() - start:.0f} s")
            compiled[label] = c
        modes.append(("compiled", compiled))
    rows = []
    for mode, fns in modes:
        with torch.no_grad():
            seconds = time_round_robin(list(fns.values()), [repeats] * len(fns), device)
            cpu = (time_round_robin(list(fns.values()), [repeats] * len(fns), device,
                                    clock=time.thread_time)
                   if device.type == "cpu" and torch.get_num_threads() == 1
                   else [float("nan")] * len(fns))
            ops = [_op_count(fn) for fn in fns.values()] if mode == "eager" else [""] * len(fns)
        for (label, _), s, c, n in zip(fns.items(), seconds, cpu, ops, strict=True):
            rows.append([f"{label}, {mode}", 1e3 * s, s / seconds[0], 1e3 * c, c / cpu[0], n])
    return rows


def rwpo_rows(iterations: int) -> list[list]:
    T = 16
    task = ball_on_the_path(Kinematics.iiwa14(dtype=torch.float64), n_steps=T)
    clearance, promp, vias = task.clearance, task.promp, task.via_points
    rows = []
    for label, costs in (("without clearance", ()), ("with clearance", (clearance,))):
        opt = RWPO(promp, vias, penalties=Penalties(costs=costs), n_steps=T, samples=40,
                   generator=torch.Generator().manual_seed(0))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            mean = opt.run(iterations).promp.mean_trajectory(T)
            seconds = time.perf_counter() - t0
        rows.append([label, seconds, 1e3 * min(clearance.report(mean).path_clearance)])
    rows[1].append(rows[1][1] / rows[0][1])
    rows[0].append(1.0)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--compile", action="store_true")
    parser.add_argument("--float64", action="store_true")
    parser.add_argument("--rwpo", action="store_true")
    parser.add_argument("--iterations", type=int, default=12)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--no-every-pair", action="store_true",
                        help="leave out the rows that evaluate every pair (distances, the "
                        "cost from every pair, the compiled cost): seconds a call each")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    dtype = torch.float64 if args.float64 else torch.float32
    print(f"torch {torch.__version__}, {platform.processor() or platform.machine()}, "
          f"{torch.get_num_threads()} threads, device {device}, {dtype}")
    rows = throughput_rows(device, args.repeats, args.compile, dtype,
                           every_pair_rows=not args.no_every_pair)
    print(f"\niiwa (14 capsules) vs the table scene (30 obstacles) + 3 self pairs, "
          f"{SAMPLES * STEPS:,} configurations")
    print(format_table(["what", "ms per call", "x FK position", "CPU ms per call",
                        "CPU x FK position", "aten ops"], rows))
    if args.rwpo:
        print(f"\nRWPO on the iiwa, joint space, a ball on the path, {args.iterations} "
              f"iterations x 40 samples x 16 steps (float64)")
        print(format_table(["run", "seconds", "path clearance (mm)", "x without"],
                           rwpo_rows(args.iterations)))


if __name__ == "__main__":
    main()
