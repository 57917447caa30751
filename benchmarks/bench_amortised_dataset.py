"""The amortised network trained from RWPO solutions vs through the kinematics (issue 30).

A many-task run (:func:`~torch_rwpo.app.many.solve.solve_many`) solves ``--train`` variants
of the iiwa table task, their via points drawn uniformly in the 10 cm cubes that
:func:`~torch_rwpo.tasks.amortised.train_network` draws from; its shards are read back as a
dataset (:func:`~torch_rwpo.app.many.solutions.read_solutions`). The same network
(:class:`~torch_rwpo.tasks.amortised.ViaPointNetwork`, the same initialisation) is then
trained

- through the forward kinematics (``train_network``, RWPO's length and jerk penalties),
- from the solutions (:func:`~torch_rwpo.tasks.amortised_solutions.train_on_solutions`),
  plain and precision-weighted, and from those that reached every via point alone (their
  report's ``reached``),
- from the solutions, then through the kinematics (half the steps each),

for ``--steps`` steps of ``--batch`` each, and evaluated on the SAME ``--unseen`` unseen
tasks (reachable targets, :func:`~torch_rwpo.tasks.amortised.sample_iiwa_targets`): the
end-effector distances of the predicted mean trajectories (T = the tasks' ``n_steps``) to
the via points, and how many tasks have all three within 10 and 25 mm. Beside them: the
untrained network (the ProMP fitted to the demonstrations), and RWPO itself on the unseen
tasks (the teacher: the same many-task run on them). One run; the training times are wall
times on a shared machine (noisy).

Run::

    python benchmarks/bench_amortised_dataset.py [--train 512] [--unseen 128] [--steps 1000]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch

from torch_rwpo.app.many import Task, solve_many
from torch_rwpo.app.many.solutions import read_solutions
from torch_rwpo.app.many.taskset import SETTINGS, iiwa_task_set
from torch_rwpo.kinematics import Kinematics
from torch_rwpo.objectives import Penalties
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.amortised import (
    IIWA_TARGET_RADIUS,
    ViaPointNetwork,
    sample_iiwa_targets,
    train_network,
    via_point_distances,
)
from torch_rwpo.tasks.amortised_solutions import train_on_solutions
from torch_rwpo.tasks.iiwa import (
    IIWA_PENALTIES,
    IIWA_TASK,
    IIWA_TASK_PHASES,
    iiwa_promp,
    iiwa_table_scenario,
)


def row(label: str, distances: torch.Tensor, seconds: float | None) -> list:
    """distances ``(M, n)`` (m) -> the table's row (mm)."""
    mm = distances * 1e3
    worst = mm.amax(0)  # the farthest via point of each task
    return [label, float(mm.median()), float(worst.median()), float(worst.quantile(0.9)),
            float(worst.max()), f"{int((worst <= 10).sum())}/{worst.numel()}",
            f"{int((worst <= 25).sum())}/{worst.numel()}",
            "-" if seconds is None else f"{seconds:.1f}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=int, default=512, help="tasks of the dataset")
    parser.add_argument("--unseen", type=int, default=128, help="unseen tasks")
    parser.add_argument("--steps", type=int, default=1000, help="training steps")
    parser.add_argument("--batch", type=int, default=64, help="tasks per training step")
    parser.add_argument("--iterations", type=int, default=SETTINGS["iterations"],
                        help="RWPO iterations per task")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    settings = {"iterations": args.iterations}
    kinematics = Kinematics.iiwa14()
    base = iiwa_promp(iiwa_table_scenario(kinematics, seed=0))  # the task set's ProMP
    train = iiwa_task_set(args.train, seed=10_000 + args.seed, spread=IIWA_TARGET_RADIUS,
                          settings=settings)
    unseen_targets = sample_iiwa_targets(kinematics, args.unseen,
                                         generator=torch.Generator().manual_seed(args.seed))
    unseen = [Task(id=f"unseen-{i:04d}", seed=i, via_points=p.tolist(),
                   phases=IIWA_TASK_PHASES, settings=settings)
              for i, p in enumerate(unseen_targets)]
    basis = base.basis(train[0].settings["n_steps"])
    with tempfile.TemporaryDirectory() as out:
        tic = time.perf_counter()
        solve_many(train + unseen, out, batch_size=64)
        solve_seconds = time.perf_counter() - tic
        solutions = read_solutions(train, out)
        try:
            reached = read_solutions(train, out, reached_only=True)
        except ValueError:  # none reached every via point: no such row
            reached = None
        teacher = read_solutions(unseen, out)
    penalties = Penalties(**IIWA_PENALTIES, map=kinematics.position)

    def fk(net, steps):
        return train_network(net, kinematics, steps=steps, batch_size=args.batch,
                             penalties=penalties, n_steps=basis.shape[0],
                             generator=torch.Generator().manual_seed(args.seed + 1))

    def data(net, steps, precision=False, dataset=solutions):
        return train_on_solutions(net, dataset, steps=steps, batch_size=args.batch,
                                  precision=precision,
                                  generator=torch.Generator().manual_seed(args.seed + 2))

    half = max(1, args.steps // 2)
    only = {} if reached is None else {
        f"from the {len(reached)} solutions that reached every via point":
            lambda net: data(net, args.steps, dataset=reached).seconds}
    methods = {
        "untrained (the demonstrations' ProMP)": lambda net: 0.0,
        "through FK (train_network)": lambda net: fk(net, args.steps).seconds,
        "from the solutions (train_on_solutions)": lambda net: data(net, args.steps).seconds,
        "from the solutions, precision-weighted":
            lambda net: data(net, args.steps, precision=True).seconds,
        **only,
        "from the solutions, then through FK":
            lambda net: data(net, half).seconds + fk(net, half).seconds,
    }
    rows = [row(f"RWPO on the unseen tasks ({args.iterations} iterations)",
                via_point_distances(teacher.mean, teacher.targets, kinematics, basis), None),
            row(f"RWPO's solutions of the {len(solutions)} dataset tasks",
                via_point_distances(solutions.mean, solutions.targets, kinematics, basis),
                None)]
    for label, train_it in methods.items():
        torch.manual_seed(args.seed)  # the same initial network for every method
        net = ViaPointNetwork(base, centre=IIWA_TASK)
        seconds = train_it(net)
        with torch.no_grad():
            d = via_point_distances(net(unseen_targets), unseen_targets, kinematics, basis)
        rows.append(row(label, d, seconds))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; {len(train)} dataset "
          f"tasks and {len(unseen)} unseen ones solved by solve_many in {solve_seconds:.0f} s "
          f"({settings | {k: v for k, v in SETTINGS.items() if k not in settings}}); "
          f"{args.steps} training steps of {args.batch} tasks; T = {basis.shape[0]}")
    print(f"distances (mm) on the {len(unseen)} unseen tasks (the second row: on the "
          f"dataset's own tasks)")
    print(format_table(["method", "median, all via points", "median of the farthest",
                        "p90 farthest", "worst", "all <= 10 mm", "all <= 25 mm",
                        "training s"], rows))


if __name__ == "__main__":
    main()
