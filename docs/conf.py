"""Sphinx configuration: myst-parser pages, numpydoc API reference, sphinx-gallery for the
examples (run with ``--quick``) and the tutorials. ``sphinx-build -W docs docs/_build``."""

import os
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).parent))

import warnings  # noqa: E402

from gallery_support import format_warning  # noqa: E402

import torch_rwpo  # noqa: E402

# warnings that examples print name their file relative to the repository: the pages carry
# no path of the build machine (tests/test_docs.py checks the built HTML)
warnings.formatwarning = format_warning

project = "torch_rwpo"
author = "the torch_rwpo developers"
copyright = "2026, the torch_rwpo developers"
release = torch_rwpo.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "tutorials", "auto_examples/*.ipynb", "auto_tutorials/*.ipynb",
                    "**/*.codeobj.json", "**/sg_execution_times.rst"]
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3

autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_static_path = []

sphinx_gallery_conf = {
    "examples_dirs": ["../examples", "tutorials"],
    "gallery_dirs": ["auto_examples", "auto_tutorials"],
    "filename_pattern": r".*\.py",
    "reset_argv": "gallery_support.reset_argv",
    "image_scrapers": ("gallery_support.scrape_images",),
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "within_subsection_order": "FileNameSortKey",
    "write_computation_times": False,
    "plot_gallery": "True",
}
