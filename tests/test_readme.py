"""The README's usage example runs, and its test command is what CI runs."""

import re
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.outcome
def test_usage_example_runs_and_does_what_its_comments_say(capsys):
    readme = (ROOT / "README.md").read_text()
    code = re.search(r"## Usage\s+```python\n(.*?)```", readme, re.S).group(1)
    names = {}
    exec(compile(code, "README.md", "exec"), names)
    printed = capsys.readouterr().out
    assert printed.startswith("tensor([") and printed.count(",") == 2  # one per via point
    opt, result, promp = names["opt"], names["result"], names["promp"]
    # the optimised ProMP passes the via points: measured 0.055 / 0.16 / 0.033 mm on both
    # SIMD paths, from 67 / 171 / 75 mm before
    g = torch.Generator().manual_seed(9)
    after = opt.sample_distances(result.promp, 1000, generator=g).mean(1)
    before = opt.sample_distances(promp, 1000, generator=g).mean(1)
    assert (after < 5e-4).all() and (after < 0.01 * before).all(), (before, after)
    assert names["samples"].shape == (10, 80, 3)
    # conditioned on the via point at phase 0.5 (observed with a std of 1 mm): its mean
    # moves there from 16 cm away, to within that std (measured 0.11 mm)
    target = torch.tensor([0.5, 0.4, 1.3])
    prior, posterior = (p.mean_trajectory(101)[50] for p in (promp, names["cond"]))  # z = 0.5
    assert float((prior - target).norm()) > 0.05
    assert float((posterior - target).norm()) < 1e-3


def ci_commands():
    """The commands of .ci/run: its lines but comments, shell options and settings."""
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    return [line for line in lines
            if line.strip() and not line.startswith(("#", "set ", "cd ", "export "))]


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, re.S)
    assert ci_commands()[0] in blocks


def test_ci_runs_the_outcome_tests_again_on_the_portable_simd_path():
    # issue 24: an optimisation outcome asserted on one SIMD path failed on another
    first, second = ci_commands()
    assert second.startswith("ATEN_CPU_CAPABILITY=default ")
    assert second.endswith(" python -m pytest -q -m outcome")
    # kernels that inductor cached for the first run's SIMD path fail to build on the
    # default path (its cache keys do not hold ATEN_CPU_CAPABILITY): a cache of its own
    assert 'TORCHINDUCTOR_CACHE_DIR="$(mktemp -d)"' in second
    # both runs in CI mode (a skip fails) and with their slowest tests listed (issue 32)
    run = (ROOT / ".ci" / "run").read_text()
    assert 'export CI=true PYTEST_ADDOPTS="--durations=20"' in run.splitlines()
    readme = (ROOT / "README.md").read_text()
    assert "`ATEN_CPU_CAPABILITY=default`" in readme and "`outcome`" in readme


def test_the_two_commands_each_start_a_fresh_environment_of_their_own():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Set-up on a fresh machine")[1].split("\n## ")[0]
    demo, test = re.findall(r"```bash\n(.*?)\n```", section, re.S)
    venvs = [re.match(r"python3 -m venv --clear (\S+) && \. \1/bin/activate && ", c)
             for c in (demo, test)]
    assert all(venvs), (demo, test)
    assert venvs[0].group(1) != venvs[1].group(1)
    assert demo.endswith("torch-rwpo demo") and test.endswith("python -m pytest -q")
    ignored = (ROOT / ".gitignore").read_text().splitlines()
    assert {f"{v.group(1)}/" for v in venvs} <= set(ignored)
    # and CI runs the test command in the same fresh environment
    assert ci_commands()[0] == test
