"""Result records of many tasks: one shard file per batch, written atomically.

A shard (``shard-<digest of its ids>.pt``, :func:`~torch_rwpo.runs.files.save_checked`:
checksummed, written to a temporary file and renamed) holds one record per task of its
batch. A batch is either all there or not there: a worker killed while solving a batch
loses that batch and nothing else, and a rerun skips every task that has a record.

A record is a dict: ``id``, ``seed``, ``fingerprint`` (the SHA-256 of the task's
definition: its robot, demonstrations, via points, phases, settings and seed), ``report``
(``distance``, ``spread``, ``tolerance`` ``(O,)`` and ``reached`` ``(O,)`` bool),
``mean`` and ``var`` ``(N,)`` (the optimised weight distribution ``N(mean, diag(var))``),
``iterations``, ``converged``, and ``seconds`` (the batch's wall time divided by its
tasks; the only entry that differs between runs). A task with a scene adds ``clearance``:
of its optimised mean trajectory (``n_steps`` steps), ``links``, the ``path_clearance``
``(links,)`` (m, the bound between the steps included) and the ``colliding`` pairs
(:class:`~torch_rwpo.collision.objective.ClearanceReport`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from torch_rwpo.runs._digest import content_digest
from torch_rwpo.runs.files import load_checked, remove_stale_temporaries, save_checked

__all__ = ["SHARD_FORMAT", "shard_path", "write_shard", "read_results", "done_ids"]

SHARD_FORMAT = "torch_rwpo.many-shard"


def shard_path(out, ids: Sequence[str]) -> Path:
    """The shard of the batch of tasks ``ids`` in the folder ``out``."""
    return Path(out) / f"shard-{content_digest(sorted(ids))[:16]}.pt"


def write_shard(out, records: list[dict]) -> Path:
    """Write the records of one batch atomically into their shard in ``out``."""
    path = shard_path(out, [r["id"] for r in records])
    return save_checked({"format": SHARD_FORMAT, "version": 1, "records": records}, path)


def read_results(out) -> dict[str, dict]:
    """Every record in the shards of the folder ``out``, by task id, sorted by id; a
    damaged shard is a ValueError naming it (see :func:`~torch_rwpo.runs.files.load_checked`).
    """
    out = Path(out)
    records: dict[str, dict] = {}
    for path in sorted(out.glob("shard-*.pt")):
        for record in load_checked(path, SHARD_FORMAT, "result shard")["records"]:
            records[record["id"]] = record
    return dict(sorted(records.items()))


def done_ids(out) -> set[str]:
    """The ids of the tasks with a record in ``out`` (none when the folder does not exist);
    temporary files of killed writers are removed first."""
    out = Path(out)
    if not out.is_dir():
        return set()
    for tmp in out.glob(".shard-*.pt.*.tmp"):  # .<shard>.<pid>.<random>.tmp
        remove_stale_temporaries(out / (tmp.name[1:].split(".pt.")[0] + ".pt"))
    return set(read_results(out))
