"""The documentation builds without a warning (``sphinx-build -W``), gallery included."""

import os
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_docs_build_without_warnings(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", MUJOCO_GL="egl")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                           "html", str(DOCS), str(tmp_path / "html")], capture_output=True,
                          text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    html = tmp_path / "html"
    for page in ("index.html", "getting_started.html", "cli.html", "api.html",
                 "auto_tutorials/plot_2_rwpo.html", "auto_examples/via_points_3d.html"):
        assert (html / page).stat().st_size > 5_000, page
    # the tutorials' figures were scraped into the pages
    assert "sphx_glr_plot_2_rwpo_001.png" in (html / "auto_tutorials/plot_2_rwpo.html"
                                              ).read_text()
    api = (html / "api.html").read_text()
    for name in ("torch_rwpo.rwpo.RWPO", "torch_rwpo.promp.ProMP.condition",
                 "torch_rwpo.kinematics.robot.Kinematics.inverse", "torch_rwpo.sim.execute"):
        assert f'id="{name}"' in api, name
    # no page carries the build machine's paths: not the checkout's (warnings the
    # examples print, module constants that are paths), the environment's or the
    # gallery's scratch folder
    root = str(DOCS.parent)
    leaks = {}
    for page in html.rglob("*"):
        if page.suffix not in (".html", ".txt", ".js") or ".doctrees" in page.parts:
            continue
        text = page.read_text(errors="replace")
        found = [s for s in (root, sys.prefix, "site-packages", "torch_rwpo_gallery_")
                 if s in text]
        if found:
            leaks[str(page.relative_to(html))] = found
    assert not leaks, leaks


def test_warnings_in_the_gallery_name_files_relative_to_the_repository(monkeypatch):
    """The build's warning format (docs/conf.py): a file of the checkout relative to it,
    an installed package's from its package folder."""
    monkeypatch.syspath_prepend(str(DOCS))
    from gallery_support import format_warning, relative_path

    root = DOCS.parent
    text = format_warning(UserWarning("m"), UserWarning, str(root / "examples" / "x.py"), 3)
    assert text.startswith("examples/x.py:3: UserWarning: m")
    assert relative_path("/opt/env/lib/python3.12/site-packages/torch/nn/f.py") == \
        "torch/nn/f.py"
    assert str(root) not in format_warning(UserWarning("m"), UserWarning,
                                           str(root / "torch_rwpo" / "rwpo.py"), 1)


def test_tests_named_in_the_docs_exist():
    """Every ``tests/test_x.py::test_name`` a docs page cites is a test of that file."""
    import re

    root = DOCS.parent
    cited = set()
    for page in DOCS.glob("*.md"):
        cited |= set(re.findall(r"(tests/test_\w+\.py)::(test_\w+)", page.read_text()))
    assert len(cited) > 20
    for path, name in sorted(cited):
        source = (root / path).read_text()
        assert re.search(rf"^def {name}\(", source, re.M), f"{path}::{name} does not exist"
