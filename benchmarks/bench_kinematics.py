"""Forward-kinematics throughput on the KUKA iiwa 14 and the test robots: pytorch-kinematics
vs torch_rwpo.

What it measures
----------------
Configurations per second of one call on a batch of random joint configurations within
the limits, at batch 1, 100, 25,600 and 256,000, in float32 and float64:

``pk forward_kinematics``
    pytorch-kinematics' ``SerialChain.forward_kinematics(q)`` (the end-link pose as a
    ``Transform3d``; it has no position-only mode). The baseline of the ratio.
``pose``
    :meth:`torch_rwpo.Kinematics.pose`, position and quaternion, ``(B, 7)`` input.
``position``
    :meth:`torch_rwpo.Kinematics.position`, ``(B, 7) -> (B, 3)`` (it transposes to the
    kernel's joint-major layout and back).
``position_joint_major``
    :meth:`torch_rwpo.Kinematics.position_joint_major`, ``(7, B) -> (3, B)``: the RWPO
    hot path, whose weights -> trajectory product produces that layout for free.

each run eagerly (``compile_mode="never"``) and compiled (``compile_mode="always"``; one
``torch.compile(dynamic=True)`` graph per kernel and dtype, plus one for batch 1). Each
time is the median of ``--repeats`` calls (default 7; pytorch-kinematics at batch
256,000 takes at most 3) after one untimed warm-up call, which includes the compile;
the calls of all rows at one batch size and dtype are interleaved, so that a slow spell
of the machine does not land on one row only. torch uses its default number of threads.
A cell reads ``configurations/s (ratio)``, the ratio being the row's rate over
pytorch-kinematics' rate at the same batch and dtype.

A second table gives the RWPO hot path, ``position_joint_major`` eager and compiled, for
every robot of ``tests/data/robots/`` beside the iiwa (a Panda-like and a Gen3-like 7-DoF
arm, the Gen3 from MJCF; a UR5e-like and an xArm-like 6-DoF arm), float32, at batch
25,600 and 256,000, against pytorch-kinematics' FK of the same chain.

``--hot-path`` prints only the rows of issues 18 and 31: the iiwa's ``position_joint_major``
in float32 at batch 25,600, eager and compiled, against pytorch-kinematics, with
``--repeats`` calls of each interleaved (run it with ``--threads 1`` on a shared machine;
``PYTHONPATH=<another checkout>`` measures that checkout with this script): on one fixed
input, on the same configurations row-major through ``position`` (``(25,600, 7)``, the
public API's usual layout), and on the trajectories of an RWPO update (256 samples x 100
steps) made by the weights -> trajectory product just before each call, as RWPO hands
them over; and, as the eager kernel's floor, one ``torch.sin`` and one ``torch.cos`` call
on the 6 joints the end position depends on (what every eager call computes first).

A third table times one full iiwa RWPO run (7 DoF, K = 21, T = 100, 3 task-space via
points of :func:`torch_rwpo.tasks.iiwa.iiwa_table_scenario`, 100 iterations x 256 samples
per objective, PCC relevances from 10,000 samples) with the fused kinematics (compiled
where it helps, ``compile_mode="auto"``; and compiled always, with
``RWPO(compile=True)``) against the same run through pytorch-kinematics' FK
(``backend="pk"``, one run: it takes about half a minute). Target: < 0.5 s.

How to run
----------
From the repository root::

    python benchmarks/bench_kinematics.py                # a few minutes on 2 cores
    python benchmarks/bench_kinematics.py --repeats 3    # quicker
    python benchmarks/bench_kinematics.py --robots       # the table per robot only
    python benchmarks/bench_kinematics.py --device cuda
    python benchmarks/bench_kinematics.py --hot-path --threads 1 --repeats 30
"""

from __future__ import annotations

import argparse
import platform
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import torch
from timing import time_round_robin  # benchmarks/timing.py

from torch_rwpo import RWPO, Kinematics
from torch_rwpo.basis import unchecked_weights_to_trajectory
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.iiwa import iiwa_promp, iiwa_table_scenario

BATCHES = (1, 100, 25_600, 256_000)
ROBOT_BATCHES = (25_600, 256_000)
ROBOTS_DIR = Path(__file__).resolve().parents[1] / "tests" / "data" / "robots"
#: The test robots: (label, file, end link); the iiwa is the built-in one.
ROBOTS = (("iiwa 14 (URDF)", None, "iiwa_link_ee"),
          ("Panda-like (URDF, mimic fingers)", "panda_like.urdf", "panda_hand_tcp"),
          ("UR5e-like (URDF)", "ur5e_like.urdf", "tool0"),
          ("xArm-like (URDF, transmissions)", "xarm_like/xarm_like.urdf", "link_eef"),
          ("Gen3-like (MJCF)", "gen3_like.xml", "pinch"))
DTYPES = (torch.float32, torch.float64)
BASELINE = "pk forward_kinematics"
PK_MAX_REPEATS_LARGE = 3  # pytorch-kinematics takes about a second per call at 256,000


@dataclass
class Row:
    """One line of the table: configurations/s per batch size (missing: not measured)."""

    label: str
    dtype: torch.dtype
    rates: dict[int, float] = field(default_factory=dict)


def fk_rows(device: torch.device, repeats: int) -> list[Row]:
    """pytorch-kinematics and torch_rwpo's kernels, every batch size, both dtypes."""
    rows = []
    gen = torch.Generator().manual_seed(0)
    for dtype in DTYPES:
        eager = Kinematics.iiwa14(dtype=dtype, device=device, compile_mode="never")
        compiled = Kinematics.iiwa14(dtype=dtype, device=device, compile_mode="always")
        lower, upper = eager.joint_limits
        cases: list[tuple[str, Callable[[torch.Tensor, torch.Tensor], object]]] = [
            (BASELINE, lambda q, qT, chain=eager.chain: chain.forward_kinematics(q)),
        ]
        for mode, kin in (("eager", eager), ("compiled", compiled)):
            cases += [
                (f"pose, {mode}", lambda q, qT, kin=kin: kin.pose(q)),
                (f"position, {mode}", lambda q, qT, kin=kin: kin.position(q)),
                (f"position_joint_major, {mode}",
                 lambda q, qT, kin=kin: kin.position_joint_major(qT)),
            ]
        dtype_rows = [Row(label, dtype) for label, _ in cases]
        for batch in BATCHES:
            u = torch.rand(batch, eager.n_joints, generator=gen, dtype=torch.float64)
            q = (lower + (upper - lower) * u.to(device=device, dtype=dtype)).contiguous()
            qT = q.T.contiguous()
            fns = [lambda fn=fn, q=q, qT=qT: fn(q, qT) for _, fn in cases]
            counts = [min(repeats, PK_MAX_REPEATS_LARGE)
                      if label == BASELINE and batch > 25_600 else repeats
                      for label, _ in cases]
            for row, seconds in zip(dtype_rows, time_round_robin(fns, counts, device),
                                    strict=True):
                row.rates[batch] = batch / seconds
        rows += dtype_rows
    return rows


def print_table(rows: list[Row]) -> None:
    """One table: a line per row, a column per batch size, ratios over the baseline."""
    baseline = {row.dtype: row.rates for row in rows if row.label == BASELINE}
    width = max(len(row.label) for row in rows) + 10
    header = f"{'method':<{width}}" + "".join(f"{f'batch {b:,}':>22}" for b in BATCHES)
    print(header)
    print("-" * len(header))
    for row in rows:
        name = f"{row.label} {str(row.dtype).removeprefix('torch.')}"
        cells = []
        for batch in BATCHES:
            rate = row.rates.get(batch)
            if rate is None:
                cells.append(f"{'-':>22}")
                continue
            ratio = rate / baseline[row.dtype][batch]
            cells.append(f"{f'{rate:.3g} ({ratio:.3g}x)':>22}")
        print(f"{name:<{width}}" + "".join(cells))


def load_robot(file: str | None, end: str, **kwargs) -> Kinematics:
    if file is None:
        return Kinematics.iiwa14(**kwargs)
    return Kinematics.from_file(ROBOTS_DIR / file, end, **kwargs)


def print_robot_table(device: torch.device, repeats: int) -> None:
    """position_joint_major, eager and compiled, per robot, against pk's FK (float32)."""
    gen = torch.Generator().manual_seed(0)
    rows = []
    for label, file, end in ROBOTS:
        eager = load_robot(file, end, device=device, compile_mode="never")
        compiled = load_robot(file, end, device=device, compile_mode="always")
        lower, upper = (torch.where(x.isfinite(), x, s * torch.pi)
                        for x, s in zip(eager.joint_limits, (-1, 1), strict=True))
        row = [label, eager.n_joints]
        for batch in ROBOT_BATCHES:
            u = torch.rand(batch, eager.n_joints, generator=gen).to(device)
            q = (lower + (upper - lower) * u).contiguous()
            qT = q.T.contiguous()
            fns = [lambda q=q, kin=eager: kin.chain.forward_kinematics(q),
                   lambda qT=qT, kin=eager: kin.position_joint_major(qT),
                   lambda qT=qT, kin=compiled: kin.position_joint_major(qT)]
            counts = [min(repeats, PK_MAX_REPEATS_LARGE) if batch > 25_600 else repeats,
                      repeats, repeats]
            pk_s, eager_s, compiled_s = time_round_robin(fns, counts, device)
            row += [f"{batch / pk_s:.3g}", f"{batch / eager_s:.3g} ({pk_s / eager_s:.3g}x)",
                    f"{batch / compiled_s:.3g} ({pk_s / compiled_s:.3g}x)"]
        rows.append(row)
    headers = ["robot", "joints"]
    for batch in ROBOT_BATCHES:
        headers += [f"pk @{batch:,}", f"eager @{batch:,}", f"compiled @{batch:,}"]
    print("\nposition_joint_major per robot, float32, configurations/s (ratio over "
          "pytorch-kinematics' FK of the same chain)")
    print(format_table(headers, rows))


def print_hot_path(device: torch.device, repeats: int) -> None:
    """The iiwa's position_joint_major, float32, batch 25,600: eager, compiled, pk; on one
    fixed input (and the same row-major through position), and on trajectories made just
    before each call, as in RWPO."""
    batch = 25_600
    eager = Kinematics.iiwa14(device=device, compile_mode="never")
    compiled = Kinematics.iiwa14(device=device, compile_mode="always")
    lower, upper = eager.joint_limits
    u = torch.rand(batch, eager.n_joints, generator=torch.Generator().manual_seed(0)).to(device)
    q = lower + (upper - lower) * u
    qT = q.T.contiguous()
    # pk on its own: its large temporaries, freed between the calls of a round robin,
    # would hand the kernels' small allocations fresh pages (page faults) every call
    (pk,) = time_round_robin([lambda: eager.chain.forward_kinematics(q)], [repeats], device)
    # the eager kernel's floor: one sine and one cosine call on the rows of the joints the
    # end position depends on (6 of the 7), what every eager FK of these batches computes
    used = qT[:6]
    fns = [lambda: eager.position_joint_major(qT), lambda: compiled.position_joint_major(qT),
           lambda: eager.position(q), lambda: compiled.position(q),
           lambda: (torch.sin(used), torch.cos(used))]
    t_eager, t_compiled, r_eager, r_compiled, t_trig = time_round_robin(fns, [repeats] * 5,
                                                                        device)
    # RWPO's hot path: the (7, 256 x 100) trajectories of one update, made by the weights
    # -> trajectory product just before the call (in cache, as RWPO hands them over); the
    # fixed input above comes out of the cache after the other kernel's call
    promp = iiwa_promp(iiwa_table_scenario(eager), device=device)
    psi, g = promp.basis(100), torch.Generator(device=device).manual_seed(0)

    def trajectories() -> tuple[torch.Tensor]:
        w = promp.sample_weights(batch // 100, generator=g)
        return (unchecked_weights_to_trajectory(w, psi).movedim(-1, 0).reshape(7, batch),)

    fresh = [eager.position_joint_major, compiled.position_joint_major]
    f_eager, f_compiled = time_round_robin(fresh, [repeats] * 2, device, trajectories)
    rows = [[BASELINE, batch / pk, 1.0, "-"],
            ["position_joint_major, eager", batch / t_eager, pk / t_eager, ">= 4e7"],
            ["position_joint_major, compiled", batch / t_compiled, pk / t_compiled, ">= 1e8"],
            ["position on (25,600, 7), eager", batch / r_eager, pk / r_eager, ">= 5e7"],
            ["position on (25,600, 7), compiled", batch / r_compiled, pk / r_compiled,
             ">= 1e8"],
            ["  the same on fresh trajectories, eager", batch / f_eager, pk / f_eager,
             ">= 4e7"],
            ["  the same on fresh trajectories, compiled", batch / f_compiled,
             pk / f_compiled, ">= 1e8"],
            ["sine and cosine alone (6 joints; the eager floor)", batch / t_trig,
             pk / t_trig, "-"]]
    print(f"iiwa 14 position FK, float32, batch {batch:,}, joint-major input")
    print(format_table(["kernel", "configurations/s", "over pk", "target"], rows))


def rwpo_run_seconds(device: torch.device, repeats: int, *, backend: str = "fused",
                     compile_mode: str = "auto", compile_rwpo: bool = False) -> float:
    """Median seconds of one full iiwa RWPO run (after a warm-up run, which compiles)."""
    kin = Kinematics.iiwa14(device=device, backend=backend, compile_mode=compile_mode)
    scenario = iiwa_table_scenario(Kinematics.iiwa14(compile_mode="never"))
    promp = iiwa_promp(scenario, device=device)
    objectives = [type(v)(v.target.to(device), phase=v.phase, map=kin.position, name=v.name)
                  for v in scenario.objectives()]
    opt = RWPO(promp, objectives, samples=256, n_steps=100,
               compile=compile_rwpo, generator=torch.Generator(device=device).manual_seed(0))
    return time_round_robin([lambda: opt.run(100)], [repeats], device)[0]


def print_rwpo_table(device: torch.device, repeats: int) -> None:
    pk = rwpo_run_seconds(device, 1, backend="pk")
    cases = [("fused FK (compile auto), eager RWPO", {}),
             ("fused FK (compile always), RWPO(compile=True)",
              {"compile_mode": "always", "compile_rwpo": True})]
    rows = []
    for label, kw in cases:
        seconds = rwpo_run_seconds(device, repeats, **kw)
        rows.append([label, seconds, "< 0.5", pk / seconds])
    rows.append(["pytorch-kinematics FK (backend='pk')", pk, "", 1.0])
    print("\nfull iiwa RWPO run: 7 DoF, K = 21, T = 100, 3 task-space via points, "
          "100 it x 256 samples, PCC from 10,000 samples")
    print(format_table(["FK and RWPO", "seconds", "target s", "speed-up over pk"], rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument("--repeats", type=int, default=7,
                        help="timed calls per cell, the median is reported (default: 7)")
    parser.add_argument("--robots", action="store_true",
                        help="only the table per robot")
    parser.add_argument("--hot-path", action="store_true",
                        help="only the iiwa's position_joint_major, float32, batch 25,600")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch threads (default: torch's)")
    args = parser.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    print(f"forward kinematics, configurations/s (ratio over pytorch-kinematics); "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads, device {device}, "
          f"{platform.processor() or platform.machine()}, median of {args.repeats}\n")
    if args.hot_path:
        print_hot_path(device, args.repeats)
        return
    if not args.robots:
        print("iiwa 14")
        print_table(fk_rows(device, args.repeats))
    print_robot_table(device, args.repeats)
    if not args.robots:
        print_rwpo_table(device, min(args.repeats, 3))


if __name__ == "__main__":
    main()
