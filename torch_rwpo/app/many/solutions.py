"""A many-task run's results as a dataset of RWPO solutions, for learning code.

:func:`read_solutions` joins a task set with the records of its shards
(:mod:`~torch_rwpo.app.many.shards`) into
:class:`~torch_rwpo.tasks.amortised_solutions.Solutions`: the via point targets of each
solved task beside the weight distribution RWPO found, ready for
:func:`~torch_rwpo.tasks.amortised_solutions.train_on_solutions`.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from torch_rwpo.app.many.shards import read_results
from torch_rwpo.app.many.solve import fingerprint
from torch_rwpo.app.many.taskset import Task
from torch_rwpo.tasks.amortised_solutions import Solutions

__all__ = ["read_solutions"]


def read_solutions(tasks: Sequence[Task], out, *, reached_only: bool = False) -> Solutions:
    """The solutions of ``tasks`` in the result folder ``out``, in the tasks' order.

    Parameters
    ----------
    tasks : sequence of Task
        The task set (their via points are the targets); tasks without a record are left
        out.
    out : str or Path
        The folder of the shards (``solve_many``'s ``out``).
    reached_only : bool
        Keep only the solutions that reached every via point (their report's ``reached``).

    Returns
    -------
    Solutions
        ``targets (n, M, P)`` in the records' dtype, ``mean`` and ``var`` ``(n, N)``.

    Raises
    ------
    ValueError
        If a record was solved for another definition of its task (its fingerprint
        differs), or no task is left.
    """
    records = read_results(out)
    kept = []
    for task in tasks:
        record = records.get(task.id)
        if record is None:
            continue
        if record["fingerprint"] != fingerprint(task):
            raise ValueError(f"the record of task {task.id!r} in {out} was solved for another "
                             f"definition of the task (its fingerprint differs)")
        if reached_only and not bool(record["report"]["reached"].all()):
            continue
        kept.append((task, record))
    if not kept:
        raise ValueError(f"no solutions of these tasks in {out}"
                         f"{' that reached every via point' if reached_only else ''}")
    mean = torch.stack([r["mean"] for _, r in kept])
    return Solutions(targets=torch.tensor([t.via_points for t, _ in kept], dtype=mean.dtype),
                     mean=mean, var=torch.stack([r["var"] for _, r in kept]),
                     ids=tuple(t.id for t, _ in kept))
