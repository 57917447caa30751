"""The documentation builds without a warning (``sphinx-build -W``), gallery included; the
scripts that make its figures run."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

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


@pytest.mark.outcome
def test_the_collision_tutorials_figures(tmp_path):
    """docs/collision_figures.py at its quick size: the four figures of docs/collision.md,
    and the runs they show (the rate over seeds of the same task is
    test_collision_objective.py's): without clearance the wrist's links pass through the
    ball, with it the whole path clears it (its bound between the steps too)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("collision_figures",
                                                  DOCS / "collision_figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    runs = module.main(quick=True, out=tmp_path)
    for name in ("capsules.png", "table_scene.png", "with_without.png",
                 "closest_approach.png"):
        assert (tmp_path / name).stat().st_size > 20_000, name
    without, with_ = runs["without clearance"]["report"], runs["with clearance"]["report"]
    assert {("iiwa_link_6", "ball"), ("iiwa_link_7", "ball")} <= {
        (a, b) for a, b, _, _ in without.colliding}
    assert with_.collision_free and min(with_.path_clearance) > 0.01, with_.format()
    assert float(runs["with clearance"]["wrist"].min()) > 0.05
    assert max(runs["with clearance"]["via"]) < 0.06  # rad, joint space
