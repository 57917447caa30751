"""
Amortised adaptation: a network from via points to iiwa ProMP weights, trained through FK
=========================================================================================

RWPO adapts the iiwa's joint-space ProMP to one set of via points at a time. Here a small
MLP learns the adaptation once: it maps the three 3D via points of a task (start at phase
0, grasp anywhere, place at phase 1), drawn in 10 cm cubes around the demo task inside the
robot's reachable workspace, to the mean weights of the ProMP, as residuals on the ProMP
fitted to the demonstrations (:class:`~torch_rwpo.tasks.amortised.ViaPointNetwork`). It is
trained by back-propagating the end-effector distances of its mean trajectories through the
forward kinematics, on batches of random targets, with RWPO's length and jerk penalties on
the end-effector path and a joint-limit penalty
(:func:`~torch_rwpo.tasks.amortised.train_network`).

On 1,000 unseen targets the table gives the distance of each predicted mean trajectory to
its via points, whether it stays in the joint limits, its end-effector path length, and the
time per task (one forward pass for the whole batch); then the same predictions polished by
:func:`~torch_rwpo.refine.refine_mean` (300 Adam steps through the kinematics, all tasks at once);
and, on the first few of the same targets, the library's RWPO recipe (IK conditioning, then
RWPO with length and jerk penalties, :mod:`torch_rwpo.tasks.iiwa`) beside the network.

Run::

    python examples/amortised_adaptation.py [--quick] [--threads 1] [--out out/amortised]

Figures: ``training_loss.png`` and ``distances.png`` (the distances of the unseen tasks).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from matplotlib.figure import Figure

from torch_rwpo.basis import weights_to_trajectory
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.objectives import JointLimits, Penalties, ViaPoint, trajectory_length
from torch_rwpo.refine import refine_mean
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.amortised import (
    ViaPointNetwork,
    sample_iiwa_targets,
    train_network,
    via_point_distances,
)
from torch_rwpo.tasks.iiwa import (
    IIWA_ITERATIONS,
    IIWA_N_STEPS,
    IIWA_PENALTIES,
    IIWA_SAMPLES,
    IIWA_TASK,
    IIWA_TASK_PHASES,
    iiwa_promp,
    iiwa_table_scenario,
    ik_conditioned,
    optimise_task,
)


def _row(label: str, distances: torch.Tensor, traj: torch.Tensor, kin: Kinematics,
         limits: JointLimits, seconds_per_task: float) -> list:
    """A table row: distances ``(3, n)`` (m), mean trajectories ``(n, T, 7)``."""
    d = 1e3 * distances.flatten()
    path = trajectory_length(kin.position(traj))
    return [label, distances.shape[1], float(d.median()), float(d.quantile(0.9)),
            float(d.max()), f"{float(limits.within(traj).float().mean()):.1%}",
            float(path.median()), 1e3 * seconds_per_task]


def main(*, steps: int = 2000, batch_size: int = 256, n_test: int = 1000, n_rwpo: int = 5,
         rwpo_iterations: int = IIWA_ITERATIONS, rwpo_samples: int = IIWA_SAMPLES,
         refine_steps: int = 300, seed: int = 0, threads: int | None = 1,
         out: str | Path = "out/amortised_adaptation") -> dict:
    """Train, evaluate on ``n_test`` unseen targets, compare with RWPO on ``n_rwpo`` of them.

    ``threads``: ``torch.set_num_threads`` during the run (restored after it); on a small
    CPU one thread is much faster for these small tensors (docs/performance.md).

    Returns ``{label: {"distances": (3, n) m, "within_limits": (n,) bool, "seconds_per_task":
    float}}`` for "network", "network + refinement", "network (RWPO's tasks)" and "RWPO"
    ("network + refinement" and "RWPO" with ``"mean"``, their mean joint trajectories
    ``(n, T, 7)``, and ``"targets"`` ``(n, 3, 3)``), and ``"training": TrainingLog``.
    """
    previous = torch.get_num_threads()
    if threads:
        torch.set_num_threads(threads)
    try:
        return _run(steps, batch_size, n_test, n_rwpo, rwpo_iterations, rwpo_samples,
                    refine_steps, seed, Path(out))
    finally:
        torch.set_num_threads(previous)


def _run(steps, batch_size, n_test, n_rwpo, rwpo_iterations, rwpo_samples, refine_steps,
         seed, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    kin = Kinematics.iiwa14()
    scenario = iiwa_table_scenario(kin, seed=seed)
    base = iiwa_promp(scenario)
    limits = JointLimits.of(kin)
    basis = base.basis(IIWA_N_STEPS)

    torch.manual_seed(seed)
    network = ViaPointNetwork(base, centre=IIWA_TASK)
    penalties = Penalties(**IIWA_PENALTIES, map=kin.position)  # RWPO's, for paths alike
    log = train_network(network, kin, steps=steps, batch_size=batch_size, penalties=penalties,
                        generator=torch.Generator().manual_seed(seed))

    # unseen targets: another generator than the training's
    targets = sample_iiwa_targets(kin, n_test, generator=torch.Generator().manual_seed(
        seed + 10_000))
    with torch.no_grad():
        times = []
        for _ in range(5):  # the median of 5 predictions of the whole batch
            tic = time.perf_counter()
            traj = weights_to_trajectory(network(targets), basis)
            times.append(time.perf_counter() - tic)
        weights = network(targets)
        predicted = via_point_distances(weights, targets, kin, basis)
    report = {"training": log}
    rows = []
    per_task = sorted(times)[2] / n_test
    report["network"] = {"distances": predicted, "within_limits": limits.within(traj),
                         "seconds_per_task": per_task}
    rows.append(_row("network", predicted, traj, kin, limits, per_task))

    # the predictions polished by batched gradient steps through the kinematics
    objectives = [ViaPoint(targets[:, m], phase=z, map=kin.position, name=name)
                  for m, (z, name) in enumerate(zip(IIWA_TASK_PHASES,
                                                    ("start", "grasp", "place"), strict=True))]
    with torch.no_grad():
        predicted_promp = network.promp(targets)
    refined = refine_mean(predicted_promp, objectives, n_steps=IIWA_N_STEPS, limits=kin,
                          penalties=penalties, steps=refine_steps)
    refined_traj = refined.promp.mean_trajectory(IIWA_N_STEPS)
    report["network + refinement"] = {
        "distances": refined.after, "within_limits": refined.within_limits,
        "seconds_per_task": per_task + refined.seconds / n_test, "mean": refined_traj,
        "targets": targets}
    rows.append(_row("network + refinement", refined.after, refined_traj, kin, limits,
                     per_task + refined.seconds / n_test))

    # the library's RWPO recipe on the first n_rwpo of the same targets, one task at a time
    rwpo_d, rwpo_traj, rwpo_seconds = [], [], 0.0
    for i in range(n_rwpo):
        tic = time.perf_counter()
        task = [ViaPoint(targets[i, m], phase=z, map=kin.position)
                for m, z in enumerate(IIWA_TASK_PHASES)]
        conditioned = ik_conditioned(base, kin, targets[i], IIWA_TASK_PHASES,
                                     n_steps=IIWA_N_STEPS)
        result, _ = optimise_task(kin, conditioned, task, iterations=rwpo_iterations,
                                  samples=rwpo_samples, seed=seed)
        rwpo_seconds += time.perf_counter() - tic
        mean = result.promp.mean_trajectory(IIWA_N_STEPS)
        rwpo_traj.append(mean)
        rwpo_d.append(torch.stack([obj(mean) for obj in task]))
    if n_rwpo:
        rwpo_d, rwpo_traj = torch.stack(rwpo_d, 1), torch.stack(rwpo_traj)
        rows.append(_row("network (RWPO's tasks)", predicted[:, :n_rwpo], traj[:n_rwpo], kin,
                         limits, per_task))
        rows.append(_row("RWPO recipe", rwpo_d, rwpo_traj, kin, limits, rwpo_seconds / n_rwpo))
        report["network (RWPO's tasks)"] = {
            "distances": predicted[:, :n_rwpo], "within_limits": limits.within(traj[:n_rwpo]),
            "seconds_per_task": per_task}
        report["RWPO"] = {"distances": rwpo_d, "within_limits": limits.within(rwpo_traj),
                          "seconds_per_task": rwpo_seconds / n_rwpo, "mean": rwpo_traj,
                          "targets": targets[:n_rwpo]}

    print(f"iiwa 14, 3 via points in {network.radius * 100:g} cm cubes around the demo "
          f"task; network trained {steps} steps x {batch_size} targets in "
          f"{log.seconds:.1f} s ({log.cpu_seconds:.1f} s CPU, {torch.get_num_threads()} "
          f"threads); RWPO {rwpo_iterations} it x {rwpo_samples} samples")
    print("distance (mm) of each mean trajectory to its 3 via points, T = "
          f"{IIWA_N_STEPS}")
    print(format_table(["method", "tasks", "median mm", "p90 mm", "worst mm", "in limits",
                        "path m", "ms per task"], rows))

    fig = Figure(figsize=(5, 3.2), layout="constrained")
    ax = fig.subplots()
    ax.semilogy(log.loss.numpy())
    ax.set_xlabel("training step")
    ax.set_ylabel("loss (m)")
    ax.set_title("summed via point distances of a batch")
    fig.savefig(out / "training_loss.png", dpi=90)
    fig = Figure(figsize=(5, 3.2), layout="constrained")
    ax = fig.subplots()
    for label, d in (("network", predicted), ("network + refinement", refined.after)):
        ax.hist((1e3 * d.flatten()).clamp_min(1e-4).log10().numpy(), bins=40, alpha=0.6,
                label=label)
    ax.set_xlabel("log10 distance (mm)")
    ax.set_ylabel("via points")
    ax.legend()
    ax.set_title(f"{n_test} unseen tasks")
    fig.savefig(out / "distances.png", dpi=90)
    return report


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a reduced run for smoke tests")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch.set_num_threads for the run (0: torch's default)")
    parser.add_argument("--out", default="out/amortised_adaptation")
    args = parser.parse_args()
    kw = ({"steps": 150, "batch_size": 128, "n_test": 200, "n_rwpo": 1, "rwpo_iterations": 20,
           "rwpo_samples": 64, "refine_steps": 100} if args.quick else {})
    main(out=args.out, threads=args.threads, **kw)
