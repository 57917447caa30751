"""What a checkpoint costs as a run gets longer: one table from one run.

The task of issue 16: 2 objectives x 120 samples, 3D via points, float32, CPU. Rows
(medians of ``--repeats`` runs after a warm-up):

(a) One checkpoint after L = 100, 1,000 and 10,000 iterations, with ``checkpoint_every =
    20``: this version appends the history rows completed since the previous checkpoint
    to ``checkpoint.history`` and rewrites the fixed-size state (``CheckpointWriter.save``).
    Baseline, measured in the same run: the format before it (``torch_rwpo.checkpoint/1``),
    which re-wrote every sample's distance and cost of the whole run, written the same way
    (``atomic_save``, with ``fsync``). Sizes: the state file and the history file, against
    the single file of the old format.
(b) ``RWPO.run`` resumed at iteration L for 1,000 more iterations with
    ``checkpoint_every=20``: milliseconds per iteration, against the same 1,000
    iterations checkpointed only at the end (the baseline, measured in the same run,
    alternating with it), and the overhead.

Run::

    python benchmarks/bench_checkpoint.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import statistics
import tempfile
from pathlib import Path

import torch
from timing import median_seconds, seconds  # benchmarks/timing.py

from torch_rwpo import RWPO
from torch_rwpo.relevance import PCCRelevance
from torch_rwpo.runs.checkpoint import Checkpoint, CheckpointWriter
from torch_rwpo.runs.files import atomic_save
from torch_rwpo.runs.history import BLOCK, FIELDS, HistoryLog, HistoryRecorder
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.scenarios import cartesian_scenario

LENGTHS = (100, 1_000, 10_000)
SAMPLES, EVERY, MORE = 120, 20, 1_000


def optimiser() -> RWPO:
    scenario = cartesian_scenario(2)
    return RWPO(scenario.promp(), scenario.objectives(), samples=SAMPLES, n_steps=50,
                relevance=PCCRelevance(samples=1000), generator=torch.Generator().manual_seed(0))


def synthetic_state(opt: RWPO, iterations: int) -> tuple[Checkpoint, dict]:
    """A run's state after ``iterations`` iterations (random numbers of the right shapes),
    as this version's Checkpoint and as the old format's dict."""
    g = torch.Generator().manual_seed(1)
    n_obj, n = len(opt.objectives), opt.promp.n_weights
    pending = iterations % BLOCK
    rows = torch.rand(iterations - pending, len(FIELDS), n_obj, dtype=torch.float64, generator=g)
    raw = [torch.rand(n_obj, SAMPLES, generator=g) for _ in range(2 * pending)]
    recorder = HistoryRecorder(n_obj, (), rows=rows,
                               pending=(torch.stack(raw[:pending]) if pending else
                                        torch.zeros(0, n_obj, 0),
                                        torch.stack(raw[pending:]) if pending else
                                        torch.zeros(0, n_obj, 0)))
    state = dict(iteration=iterations, mean=torch.rand(n, generator=g),
                 var=torch.rand(n, generator=g), relevances=torch.rand(n_obj, n, generator=g),
                 rng_state=torch.Generator().get_state(), converged=False, seconds=1.0,
                 relevance_seconds=0.1)
    checkpoint = Checkpoint(history=recorder, fingerprint=opt._fingerprint(), **state)
    old = {"format": "torch_rwpo.checkpoint/1", **state,
           "distances": torch.rand(iterations * n_obj, SAMPLES, generator=g),
           "costs": torch.rand(iterations * n_obj, SAMPLES, generator=g),
           "fingerprint": {"objectives": list(opt.names), "samples": SAMPLES}}
    return checkpoint, old


def one_checkpoint(opt: RWPO, folder: Path, iterations: int, repeats: int) -> list:
    checkpoint, old = synthetic_state(opt, iterations)
    path, old_path = folder / f"ck{iterations}.pt", folder / f"old{iterations}.pt"
    CheckpointWriter(path).save(checkpoint)  # the history of the run so far, once
    recorder = checkpoint.history
    written = max(recorder.rows - BLOCK * (EVERY // BLOCK + 1), 0)  # the last save's rows
    row_shape = (len(FIELDS), recorder.n_objectives)

    def save_new():
        log = HistoryLog(HistoryLog.for_checkpoint(path), row_shape, rows=written,
                         digest=hashlib.sha256())
        CheckpointWriter(path, log).save(checkpoint)

    t_new = median_seconds(save_new, repeats)
    t_old = median_seconds(lambda: atomic_save(old, old_path), repeats)
    state_kb = path.stat().st_size / 1e3
    log_kb = HistoryLog.for_checkpoint(path).stat().st_size / 1e3
    old_mb = old_path.stat().st_size / 1e6
    return [f"(a) one checkpoint at L = {iterations:,}", t_new * 1e3, state_kb, log_kb,
            t_old * 1e3, old_mb, t_old / t_new]


def resumed_runs(folder: Path, iterations: int, repeats: int) -> list:
    opt = optimiser()
    source = folder / f"run{iterations}.pt"
    opt.run(iterations, checkpoint=source)  # a real run to L, its checkpoint at the end
    copy = folder / "copy.pt"

    def resumed(every: int) -> float:
        for suffix in ("", ".history"):
            shutil.copy(f"{source}{suffix}", f"{copy}{suffix}")
        return seconds(lambda: optimiser().run(iterations + MORE, checkpoint=copy,
                                               checkpoint_every=every, resume=True)) / MORE

    resumed(EVERY)  # warm-up
    # the two alternate, so that both see the same load of the machine
    pairs = [(resumed(EVERY), resumed(10**9)) for _ in range(repeats)]
    t_with = statistics.median(p[0] for p in pairs)
    t_without = statistics.median(p[1] for p in pairs)
    return [f"(b) run(checkpoint_every={EVERY}) from L = {iterations:,}", t_with * 1e3,
            t_without * 1e3, (t_with - t_without) * 1e3, t_with / t_without]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    torch.manual_seed(0)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        opt = optimiser()
        rows = [one_checkpoint(opt, folder, n, args.repeats) for n in LENGTHS]
        print(format_table(["case", "this version (ms)", "state (kB)", "history (kB)",
                            "format /1 (ms)", "format /1 (MB)", "/1 / this"], rows))
        print()
        rows = [resumed_runs(folder, n, args.repeats) for n in LENGTHS]
        print(format_table(["case", "ms / iteration", "no checkpoints (ms / it)",
                            "overhead (ms / it)", "ratio"], rows))


if __name__ == "__main__":
    main()
