"""How many graphs the compiled FK kernel compiles across grad modes and input kinds.

``Kinematics.iiwa14(compile_mode="always").position`` on float32 configurations, in one
process with one thread, in order: under ``torch.enable_grad()``, ``torch.no_grad()`` and
``torch.inference_mode()``, each on (``--batch``, 7) rows, (7, ``--batch``) joint-major
configurations and a (7, ``--batch``) slice of a wider batch made in the block (in
inference mode an inference tensor). Each row prints the call's wall time (the first call
and each new graph compile, from inductor's cache where it holds them) and dynamo's
``unique_graphs`` and ``calls_captured`` counts so far (``torch._dynamo.utils.counters``).
The counts are what to compare; the seconds swing with the machine's load.

Run::

    python benchmarks/bench_fk_graphs.py [--batch 5000]
"""

from __future__ import annotations

import argparse
import time

import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=5000, help="configurations per call")
    args = parser.parse_args()
    torch.set_num_threads(1)
    from torch._dynamo.utils import counters

    from torch_rwpo.kinematics import Kinematics

    kin = Kinematics.iiwa14(dtype=torch.float32, compile_mode="always")
    generator = torch.Generator().manual_seed(0)
    m = args.batch
    rows = torch.rand(m, 7, generator=generator)
    joint_major = torch.rand(7, m, generator=generator)
    calls = [("rows", lambda: kin.position(rows)),
             ("joint-major", lambda: kin.position_joint_major(joint_major)),
             ("joint-major slice", lambda: kin.position_joint_major(
                 torch.rand(7, m + 1000, generator=generator)[:, :m]))]
    print(f"{'context':<16} {'input':<18} {'seconds':>8} {'unique_graphs':>14} "
          f"{'calls_captured':>15}")
    for context in (torch.enable_grad, torch.no_grad, torch.inference_mode):
        for what, call in calls:
            tic = time.perf_counter()
            with context():
                call()
            seconds = time.perf_counter() - tic
            print(f"{context.__name__:<16} {what:<18} {seconds:>8.2f} "
                  f"{counters['stats']['unique_graphs']:>14} "
                  f"{counters['stats']['calls_captured']:>15}")


if __name__ == "__main__":
    main()
