"""Many tasks in one call: task sets, batched solving on any executor, durable results.

- :mod:`~torch_rwpo.app.many.taskset`: :class:`Task` and task-set files (JSON Lines or
  Parquet), grouped into batches of compatible shapes;
- :mod:`~torch_rwpo.app.many.shards`: one result record per task, in one shard file per
  batch, written atomically;
- :mod:`~torch_rwpo.app.many.solve`: :func:`solve_many`, B-batched RWPO per batch on a
  ``concurrent.futures.Executor`` (in-process, a process pool, Ray, Dask);
- :mod:`~torch_rwpo.app.many.ray_executor`, :mod:`~torch_rwpo.app.many.dask_executor`: Ray
  and Dask behind the ``Executor`` interface;
- :mod:`~torch_rwpo.app.many.solutions`: the shards as a dataset of RWPO solutions (for
  :func:`~torch_rwpo.tasks.amortised_solutions.train_on_solutions`).
"""

from torch_rwpo.app.many.shards import read_results
from torch_rwpo.app.many.solve import ManyOutcome, solve_batch, solve_many
from torch_rwpo.app.many.taskset import Task, batches, read_tasks, write_tasks

__all__ = ["Task", "read_tasks", "write_tasks", "batches", "solve_many", "solve_batch",
           "ManyOutcome", "read_results"]
