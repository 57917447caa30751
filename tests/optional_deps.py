"""Optional dependencies in the tests: ``require`` skips naming the extra to install, and in
CI (``CI=true``), where every extra is installed, a skip is a failure. tests/conftest.py
imports the hooks; this module imports nothing of the project, so that
tests/test_ci_skips.py can run it in a small pytest run of its own."""

import importlib
import os

import pytest


def require(module, extra):
    """Import ``module``, an optional dependency of the extra ``extra``, for a test, or skip
    saying which extra to install; at module level it skips the module. In CI
    (``CI=true``) the hooks below turn the skip into a failure."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        pytest.skip(f"{module} is not installed ({err}): it comes with the optional extra "
                    f"'{extra}', pip install -e '.[{extra}]'", allow_module_level=True)


def _in_ci():
    return os.environ.get("CI") == "true"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """In CI (``CI=true``) every optional dependency the project declares is installed, so
    a skipped test is a failure: a missing dependency never hides behind a skip."""
    outcome = yield
    report = outcome.get_result()
    if _in_ci() and report.skipped and not hasattr(report, "wasxfail"):
        report.outcome = "failed"
        report.longrepr = f"skipped in CI: {report.longrepr}"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    """The same for a skip during collection (a module-level ``require`` or
    ``pytest.importorskip``), which skips a whole module before any test report exists:
    in CI it is a collection error, and the run fails."""
    outcome = yield
    report = outcome.get_result()
    if _in_ci() and report.skipped:
        report.outcome = "failed"
        report.longrepr = f"skipped in CI: {report.longrepr}"
