"""What the iiwa recipe computes, counted: aten calls, sines, cosines and normal numbers.

Counts do not depend on the machine's load, unlike times (the test machine is shared with
other jobs). ``torch.profiler`` records every aten call of each part of one
``iiwa_ik_rwpo``-like run (the IK-conditioned ProMP, 256 samples x 100 steps, 3 via points,
length and jerk penalties through ``Kinematics.position``, eager, one thread):

- ``relevances``: the PCC relevances (10,000 samples, in chunks);
- ``one iteration``: the difference of a 30- and a 10-iteration run over 20 (uniform
  relevances, so that only the iterations differ);
- ``final report``: what ``run`` adds after its iterations (the report's 1,000 sampled
  trajectories), the difference of a 1-iteration run and one iteration;
- ``recipe's evaluation``: ``sample_distances`` of 1,000 trajectories of the result.

For each: the aten calls, the calls and elements of ``aten::sin`` and ``aten::cos`` and
the standard normal numbers drawn (``aten::normal_`` elements), and the configurations
the part has to map (samples x steps per update, plus the points between the steps that
the distance of a via point without a phase is refined on), so that ``sin / config``
is the sines per configuration: the joints the end position depends on (6 of the iiwa's
7) when each configuration's trigonometry is computed once, more where it is repeated.

Run::

    python benchmarks/bench_counts.py
"""

from __future__ import annotations

import collections
import math
import warnings

import torch
from torch.profiler import ProfilerActivity, profile

from torch_rwpo import RWPO, Kinematics
from torch_rwpo.objectives import Penalties
from torch_rwpo.rwpo import REFINE_SUBSTEPS
from torch_rwpo.tables import format_table
from torch_rwpo.tasks.iiwa import (
    IIWA_N_STEPS,
    IIWA_PENALTIES,
    IIWA_SAMPLES,
    iiwa_promp,
    iiwa_table_scenario,
    ik_conditioned,
)

COUNTED = ("aten::sin", "aten::cos", "aten::normal_")


def counts(fn) -> dict:
    """aten calls, and calls and input elements of the :data:`COUNTED` operators, of
    ``fn()``."""
    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        fn()
    out = collections.Counter()
    for event in prof.events():
        if not event.name.startswith("aten::"):
            continue
        out["aten"] += 1
        if event.name in COUNTED:
            out[event.name + " calls"] += 1
            shapes = event.input_shapes
            out[event.name] += math.prod(shapes[0]) if shapes and shapes[0] else 0
    return out


def difference(a: dict, b: dict, n: int = 1) -> dict:
    return {k: (a.get(k, 0) - b.get(k, 0)) / n for k in set(a) | set(b)}


def main() -> None:
    torch.set_num_threads(1)
    warnings.simplefilter("ignore")  # the short runs' unreached via points
    kin = Kinematics.iiwa14()
    sc = iiwa_table_scenario(kin)
    promp = ik_conditioned(iiwa_promp(sc), kin, sc.via_points, sc.phases,
                           n_steps=IIWA_N_STEPS)
    objectives = sc.objectives()
    uniform = torch.ones(len(objectives), promp.n_weights)

    def make(relevance="pcc") -> RWPO:
        return RWPO(promp, objectives, samples=IIWA_SAMPLES, n_steps=IIWA_N_STEPS,
                    relevance=relevance, generator=torch.Generator().manual_seed(0),
                    penalties=Penalties(**IIWA_PENALTIES, map=kin.position))

    make(uniform).run(2)  # warm-up: first-call work is not counted
    var = torch.diagonal(promp.cov, dim1=-2, dim2=-1)
    opt = make()
    rows = {}
    rows["relevances"] = (counts(lambda: opt.compute_relevances(promp.mean, var)),
                          opt.relevance.samples * IIWA_N_STEPS)
    runs = {n: counts(lambda n=n: make(uniform).run(n)) for n in (1, 10, 30)}
    iteration = difference(runs[30], runs[10], 20)
    rows["one iteration"] = (iteration, len(objectives) * IIWA_SAMPLES * IIWA_N_STEPS)
    # 1,000 trajectories, and the grasp (no phase) refined between its steps
    evaluation = 1000 * (IIWA_N_STEPS + 2 * (REFINE_SUBSTEPS - 1))
    built = counts(lambda: make(uniform))
    rows["final report"] = (difference(difference(runs[1], built), iteration), evaluation)
    result = make(uniform).run(1)
    rows["recipe's evaluation"] = (
        counts(lambda: opt.sample_distances(result.promp, 1000,
                                            generator=torch.Generator().manual_seed(0))),
        evaluation)
    table = []
    for name, (c, configs) in rows.items():
        table.append([name, f"{c.get('aten', 0):,.0f}",
                      f"{c.get('aten::sin calls', 0):.0f} / {c.get('aten::cos calls', 0):.0f}",
                      f"{c.get('aten::sin', 0):,.0f} / {c.get('aten::cos', 0):,.0f}",
                      f"{c.get('aten::normal_', 0):,.0f}", f"{configs:,.0f}",
                      f"{c.get('aten::sin', 0) / configs:.3f}"])
    print("iiwa recipe, eager, one thread, counted by torch.profiler (counts do not depend "
          "on the machine's load); configurations: what the part has to map (samples x "
          "steps; for 1,000 trajectories also the 6 points between the steps around the "
          "grasp's closest step)")
    print(format_table(["part", "aten calls", "sin / cos calls", "sin / cos elements",
                        "normal numbers", "configurations", "sin / config"], table))


if __name__ == "__main__":
    main()
