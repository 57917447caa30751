"""The suite's own rule (tests/optional_deps.py, hooked in by tests/conftest.py): a missing
optional dependency is a skip that names its extra outside CI, and a failure in CI
(``CI=true``), at module level too."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import optional_deps
import pytest
from optional_deps import require

TESTS = Path(__file__).resolve().parent
MISSING = "torch_rwpo_no_such_module"


def test_outside_ci_the_skip_names_the_extra(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match=rf"{MISSING}.*pip install -e '\.\[sim\]'"):
        require(MISSING, "sim")
    assert require("math", "sim").pi > 3


def test_in_ci_a_skipped_module_or_test_fails_the_run(tmp_path):
    # a module skipped during collection has no test report: the hook on test reports alone
    # let such a module pass CI as "1 skipped" (issue 32)
    shutil.copy(TESTS / "optional_deps.py", tmp_path / "optional_deps.py")
    # the suite's conftest holds these very hooks
    conftest = sys.modules["conftest"]
    assert conftest.pytest_make_collect_report is optional_deps.pytest_make_collect_report
    assert conftest.pytest_runtest_makereport is optional_deps.pytest_runtest_makereport
    (tmp_path / "conftest.py").write_text(
        "from optional_deps import pytest_make_collect_report, pytest_runtest_makereport\n")
    (tmp_path / "test_module_level.py").write_text(
        f"from optional_deps import require\nrequire({MISSING!r}, 'sim')\n\n\n"
        "def test_never_collected():\n    pass\n")
    (tmp_path / "test_in_a_test.py").write_text(
        f"from optional_deps import require\n\n\ndef test_needs_it():\n"
        f"    require({MISSING!r}, 'dev')\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_ADDOPTS"}
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "--continue-on-collection-errors", str(tmp_path)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, env={**env, "CI": "true"})
    out = proc.stdout
    assert proc.returncode == 1, out + proc.stderr
    assert "1 failed" in out and "1 error" in out and "skipped" not in out.splitlines()[-1], out
    assert "ERROR test_module_level.py" in out and "FAILED test_in_a_test.py::test_needs_it" in out
    assert "skipped in CI" in out and ".[sim]" in out and ".[dev]" in out
