"""The README's usage example runs, and its test command is what CI runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_usage_example_runs(capsys):
    readme = (ROOT / "README.md").read_text()
    code = re.search(r"## Usage\s+```python\n(.*?)```", readme, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})
    assert "tensor" in capsys.readouterr().out


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, re.S)
    ci_command = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci_command in blocks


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
    assert (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1] == test
