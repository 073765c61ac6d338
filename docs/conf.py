"""Sphinx configuration of the optivelo documentation.

Build with ``bash scripts/docs.sh`` (or ``sphinx-build -W --keep-going -b html docs docs/_build/html``).
The build works offline: intersphinx links to NumPy, SciPy and pandas are made only where
their inventories are at hand (``docs/_intersphinx/NAME.inv``) or when
``OPTIVELO_DOCS_ONLINE=1`` allows fetching them.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent / "src"))

import optivelo  # noqa: E402

project = "optivelo"
author = "the optivelo authors"
copyright = "the optivelo authors, MIT licence"
release = optivelo.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax shipped with the pages: they render without a network
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "optivelo_docs",
]

exclude_patterns = ["_build", "reference/_generated", "examples/GALLERY_HEADER.rst"]
default_role = "literal"
nitpicky = False

# The API reference: the public names of optivelo.__all__ (see api.rst).
autosummary_generate = True
autodoc_typehints = "none"
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "inherited-members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# intersphinx only where its inventories are available: offline builds stay free of warnings.
_INVENTORIES = {
    "python": "https://docs.python.org/3/",
    "numpy": "https://numpy.org/doc/stable/",
    "scipy": "https://docs.scipy.org/doc/scipy/",
    "pandas": "https://pandas.pydata.org/docs/",
}
_ONLINE = os.environ.get("OPTIVELO_DOCS_ONLINE") == "1"
intersphinx_mapping = {
    name: (url, str(local) if (local := HERE / "_intersphinx" / f"{name}.inv").is_file() else None)
    for name, url in _INVENTORIES.items()
    if _ONLINE or (HERE / "_intersphinx" / f"{name}.inv").is_file()
}
if intersphinx_mapping:
    extensions.append("sphinx.ext.intersphinx")

# Examples run when the docs build (sphinx-gallery): docs/examples/plot_*.py.
sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "image_scrapers": ("optivelo_docs.figure_scraper",),
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "plot_gallery": "True",
}

html_theme = "furo"
html_title = f"optivelo {release}"
html_static_path: list[str] = []
