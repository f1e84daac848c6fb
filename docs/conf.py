"""Sphinx configuration of the flexmanip documentation.

Build (from the repository root)::

    python -m pip install -e ".[docs]" && sphinx-build -W -b html docs docs/_build/html

The gallery executes the notebooks of ``notebooks/`` (copied into
``docs/gallery/`` at build time; the copies are not committed) and shows one
of each notebook's figures as its thumbnail.  Set
``FLEXMANIP_DOCS_EXECUTE=off`` to build without executing them (the gallery
then shows the stored notebooks, without figures), or ``force`` to re-run
them even when the execution cache is valid.  The Benchmarks page renders the
benchmark scripts' CSV output, ``docs/benchmarks/*.csv`` (``docs/_ext``).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))          # import the checkout, also without an editable install
sys.path.insert(0, str(HERE / "_ext"))  # this site's own extensions
# ... and so do the kernels that execute the gallery's notebooks
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p])

import flexmanip  # noqa: E402

# -- project -----------------------------------------------------------------
project = "flexmanip"
author = "the flexmanip developers"
copyright = "2026, the flexmanip developers"
release = flexmanip.__version__
version = ".".join(release.split(".")[:2])

# -- extensions --------------------------------------------------------------
extensions = [
    "myst_nb",                 # Markdown (MyST) pages and executed notebooks
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "benchmark_tables",        # docs/_ext: the benchmark CSVs as tables
    "gallery_thumbnails",      # docs/_ext: a figure of each executed notebook on the gallery page
    "viewcode_anchors",        # docs/_ext: the source view's [docs] links land on their object
]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "_ext", "benchmarks", "jupyter_execute", "**.ipynb_checkpoints", "Thumbs.db", ".DS_Store"]
root_doc = "index"

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist", "substitution"]
myst_substitutions = {"release": release}
myst_heading_anchors = 3

# -- API reference -----------------------------------------------------------
autosummary_generate = False         # the API pages list every name themselves (tests/test_docs.py checks)
autodoc_member_order = "bysource"
numpydoc_show_class_members = False  # members are documented by autodoc's :members: where wanted
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
add_module_names = False

# -- notebooks (the gallery) -------------------------------------------------
nb_execution_mode = os.environ.get("FLEXMANIP_DOCS_EXECUTE", "cache")
if nb_execution_mode not in ("off", "force", "auto", "cache"):
    raise ValueError(f"FLEXMANIP_DOCS_EXECUTE must be off, force, auto or cache, got {nb_execution_mode!r}")
nb_execution_timeout = 900           # per cell [s]
nb_execution_raise_on_error = True   # a failing notebook fails the build
nb_execution_show_tb = True
nb_execution_in_temp = True          # files the notebooks write stay out of docs/
nb_merge_streams = True
nb_execution_cache_path = str(HERE / "_build" / ".jupyter_cache")

# the kernels must draw with the inline backend, whose figures become the notebooks' outputs; a
# headless shell's MPLBACKEND=Agg would leave the gallery without figures
os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"


def _copy_notebooks() -> None:
    """Copy ``notebooks/*.ipynb`` into ``docs/gallery/`` (when changed) so Sphinx can read them."""
    dest = HERE / "gallery"
    sources = {nb.name for nb in (ROOT / "notebooks").glob("*.ipynb")}
    for stale in dest.glob("*.ipynb"):          # a notebook removed or renamed in notebooks/
        if stale.name not in sources:
            stale.unlink()
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        target = dest / nb.name
        if not target.exists() or target.read_bytes() != nb.read_bytes():
            shutil.copyfile(nb, target)


_copy_notebooks()

# which figure of a notebook is its gallery thumbnail (0-based among its images; default 0)
gallery_thumbnails = {
    "01_paper_reproduction": 0,
    "02_payload_and_joint_flexibility": 0,
    "03_vibration_suppression": 0,
    "04_closed_loop": 0,
}

# -- HTML --------------------------------------------------------------------
html_theme = "furo"
html_title = f"flexmanip {release}"
html_static_path: list[str] = []
