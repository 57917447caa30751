"""Import and ``--help`` times, each in a fresh interpreter: one table.

Rows: the interpreter alone, ``import torch`` (the baseline), ``import torch_rwpo`` (the
package root imports its public names on first use), the algorithm (``from torch_rwpo
import RWPO, ProMP, ViaPoint``), the robot (``torch_rwpo.Kinematics``: pytorch-kinematics),
the figures (``torch_rwpo.plotting``: matplotlib), the MuJoCo check (``torch_rwpo.sim``
and MuJoCo), and ``torch-rwpo --help`` (the console script). Median of ``--repeats``
processes each, run in turns so that a change of the machine's load hits every row alike;
the ratio is to ``import torch`` measured in the same run.

Run::

    python benchmarks/bench_import.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time

from torch_rwpo.tables import format_table

PYTHON = [sys.executable, "-c"]
ROWS = {
    "python -c pass": PYTHON + ["pass"],
    "import torch": PYTHON + ["import torch"],
    "import torch_rwpo": PYTHON + ["import torch_rwpo"],
    "from torch_rwpo import RWPO, ProMP, ViaPoint": PYTHON + [
        "from torch_rwpo import RWPO, ProMP, ViaPoint"],
    "torch_rwpo.Kinematics (pytorch-kinematics)": PYTHON + [
        "import torch_rwpo; torch_rwpo.Kinematics"],
    "import torch_rwpo.plotting (matplotlib)": PYTHON + ["import torch_rwpo.plotting"],
    "torch_rwpo.sim + require_mujoco()": PYTHON + [
        "from torch_rwpo.sim._mujoco import require_mujoco; require_mujoco()"],
    "torch-rwpo --help": [shutil.which("torch-rwpo") or "torch-rwpo", "--help"],
}


def seconds(command: list[str]) -> float:
    """Wall time of one process running ``command``."""
    tic = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=dict(os.environ))
    return time.perf_counter() - tic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    load = os.getloadavg()[0]
    for command in ROWS.values():  # warm the file system cache
        seconds(command)
    times: dict[str, list[float]] = {name: [] for name in ROWS}
    for _ in range(args.repeats):
        for name, command in ROWS.items():
            times[name].append(seconds(command))
    medians = {name: statistics.median(t) for name, t in times.items()}
    base = medians["import torch"]
    print(f"fresh processes, median of {args.repeats} (in turns) on {os.cpu_count()} cores; "
          f"load average {load:.1f} before, {os.getloadavg()[0]:.1f} after")
    print(format_table(["what", "s", "/ import torch"],
                       [[name, m, m / base] for name, m in medians.items()]))


if __name__ == "__main__":
    main()
