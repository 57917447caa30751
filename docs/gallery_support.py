"""sphinx-gallery hooks: run the examples with ``--quick``, embed what they produce.

The examples write their figures to ``--out`` and the library's plotting functions return
``matplotlib.figure.Figure`` objects without pyplot, so the default matplotlib scraper sees
nothing: :func:`scrape_images` embeds the new image files of the example's output folder
and the figures bound to new global variables after each code block.
"""

from __future__ import annotations

import shutil
import tempfile
import warnings
from pathlib import Path

from matplotlib.figure import Figure
from sphinx_gallery.scrapers import figure_rst

OUT = Path(tempfile.mkdtemp(prefix="torch_rwpo_gallery_"))
ROOT = Path(__file__).resolve().parents[1]
_format_warning = warnings.formatwarning


def relative_path(filename: str) -> str:
    """``filename`` as the pages show it: relative to the repository, or from the package
    folder for an installed package (``torch/...``), never the build machine's path."""
    path = Path(filename)
    try:
        return str(path.resolve().relative_to(ROOT))
    except (ValueError, OSError):
        pass
    parts = path.parts
    if "site-packages" in parts:
        return str(Path(*parts[parts.index("site-packages") + 1:]))
    return path.name


def format_warning(message, category, filename, lineno, line=None) -> str:
    """:func:`warnings.formatwarning` with the file named by :func:`relative_path`: the
    examples' and tutorials' printed warnings carry no absolute path into the pages."""
    return _format_warning(message, category, relative_path(filename), lineno, line)
_seen: dict[str, set] = {}


def reset_argv(gallery_conf, script_vars) -> list[str]:
    """Examples run reduced, writing into a scratch folder per script."""
    src = Path(script_vars["src_file"])
    if src.parent.name != "examples":
        return []
    return ["--quick", "--out", str(OUT / src.stem)]


def scrape_images(block, block_vars, gallery_conf) -> str:
    """rST for the images an example block wrote and the figures it left in variables."""
    src = Path(block_vars["src_file"])
    seen = _seen.setdefault(str(src), set())
    paths = []
    iterator = block_vars["image_path_iterator"]
    for value in list(block_vars["example_globals"].values()):
        if isinstance(value, Figure) and id(value) not in seen:
            seen.add(id(value))
            path = next(iterator)
            value.savefig(path, dpi=90)
            paths.append(path)
    folder = OUT / src.stem
    files = sorted(folder.glob("*.png")) + sorted(folder.glob("*.gif")) if folder.is_dir() \
        else []
    for image in files:
        if str(image) in seen:
            continue
        seen.add(str(image))
        path = Path(next(iterator)).with_suffix(image.suffix)
        shutil.copyfile(image, path)
        paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])
