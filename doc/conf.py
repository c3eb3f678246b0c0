"""Sphinx configuration of the smrac_ros manual.

Laid out as rosdoc2 expects of an ament_python package (``doc/conf.py``, Markdown pages through
MyST), so that ``rosdoc2 build --package-path .`` builds it too. Here: ``scripts/docs`` (or the test
suite, with warnings as errors).
"""

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))          # the package, importable without installing it
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

project = "smrac_ros"
author = "smrac_ros team"
copyright = "2026, smrac_ros team"
release = "0.1.0"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "smrac_docs",                  # _ext/smrac_docs.py: the scenario-key table from SCHEMA
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "results/*.md"]   # results/*.md are included by the pages, not pages themselves
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]   # $$ ... $$ blocks as MathJax
myst_heading_anchors = 3

# The API reference: numpydoc parses the docstrings; a docstring that does not parse is a warning,
# and the build runs with warnings as errors.
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_mock_imports = []
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = set()

smartquotes = False              # p', q' are derivatives, not quotes
html_theme = "sphinx_rtd_theme"
html_title = "smrac_ros manual"
# Wide tables wrap their cells and the page may be wider than the theme's column: the comparison
# tables are read whole, not through a scroll bar.
html_static_path = ["_static"]
html_css_files = ["tables.css"]
