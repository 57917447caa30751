"""A configuration's run with and without ``scene = "table"`` (torch_rwpo.app.scene).

What it measures
----------------
The demo's task (the iiwa 14, the ``iiwa_table`` demonstrations, its three end-effector
via points, IK conditioning + RWPO, the demo's penalties) at a reduced size
(``--iterations`` x ``--samples`` x ``--steps``), run by
:func:`~torch_rwpo.app.runner.run_config` as ``torch-rwpo run`` runs it: without a scene,
and with ``scene = "table"`` and the ``[clearance]`` defaults (and, with
``--self-collision``, the robot's self pairs too). Per case: RWPO's seconds (the
optimisation alone, ``RWPOResult.seconds``: the median of ``--repeats`` runs, the cases
interleaved), the whole ``run_config`` (the collision model, the scene, the fingerprint
and the final clearance report included), the ratio to the run without a scene, the
optimised distances to the via points (mm, 1,000 samples), and the mean trajectory's
colliding pairs. The issue's goal: a run with clearance within 3x the same run without.

How to run
----------
From the repository root::

    python benchmarks/bench_scene_run.py                       # a few minutes on 2 cores
    python benchmarks/bench_scene_run.py --self-collision --repeats 1
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from torch_rwpo.app.config import load_config
from torch_rwpo.app.runner import DEMO_CONFIG, run_config
from torch_rwpo.tables import format_table


def _config(folder: Path, scene: str | None, args):
    """The demo's configuration at the benchmark's size, with ``scene`` if given."""
    text = DEMO_CONFIG.read_text()
    if scene is not None:  # a top-level key: before the first table
        text = f"scene = {scene!r}\n" + text
        if args.self_collision:
            text += "\n[clearance]\nself_collision = true\n"
    path = folder / f"{scene or 'none'}.toml"
    path.write_text(text)
    config = load_config(path)
    rwpo = dict(config.rwpo, iterations=args.iterations, samples=args.samples,
                n_steps=args.steps, relevance_samples=args.relevance_samples)
    return dataclasses.replace(config, rwpo=rwpo, out=folder / (scene or "none"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--relevance-samples", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--self-collision", action="store_true",
                        help="[clearance] self_collision = true")
    args = parser.parse_args()
    cases = {"no scene": None, "scene = table": "table"}
    seconds = {name: [] for name in cases}
    totals = {name: [] for name in cases}
    outcomes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for name, scene in cases.items():
                config = _config(Path(tmp), scene, args)
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    outcome = run_config(config, overwrite=True)
                totals[name].append(time.perf_counter() - start)
                seconds[name].append(outcome.result.seconds)
                outcomes[name] = outcome
    base = statistics.median(seconds["no scene"])
    rows = []
    for name in cases:
        o = outcomes[name]
        rwpo = statistics.median(seconds[name])
        colliding = ("-" if o.clearance is None else
                     "; ".join(f"{a}-{b}" for a, b, _, _ in o.clearance.colliding) or "none")
        rows.append([name, rwpo, statistics.median(totals[name]), rwpo / base,
                     " / ".join(f"{1e3 * float(d):.1f}" for d in o.after),
                     "yes" if o.first is not None else "no", colliding])
    print(f"demo task, {args.iterations} iterations x {args.samples} samples x {args.steps} "
          f"steps, the runner's 1 thread, eager, medians of {args.repeats} "
          f"runs; self pairs {'on' if args.self_collision else 'off'}")
    print(format_table(["run", "RWPO (s)", "run_config (s)", "x no scene",
                        "start / grasp / place (mm)", "rerun", "mean collides"], rows))


if __name__ == "__main__":
    main()
