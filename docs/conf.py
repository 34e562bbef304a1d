"""Sphinx configuration of the servopneu documentation.

Build (warnings are errors)::

    python -m pip install -e '.[docs]'
    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import servopneu

project = "servopneu"
author = "the servopneu authors"
copyright = "the servopneu authors"
release = servopneu.__version__
version = release

extensions = [
    "myst_parser",        # Markdown pages (MyST)
    "sphinx.ext.autodoc",
    "numpydoc",           # numpydoc docstrings
    "sphinx.ext.mathjax",
    "sphinxarg.ext",      # the command reference, generated from the argparse parser
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# _generated/ holds the tables that scripts/docs_tables.py writes: included by accuracy.md and speed.md
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store"]

myst_enable_extensions = ["dollarmath", "colon_fence", "deflist", "fieldlist"]
myst_heading_anchors = 3

# the package's names load on first use; autodoc imports the modules it documents
autodoc_member_order = "bysource"
autodoc_typehints = "none"           # the numpydoc sections carry the types
autodoc_default_options = {"show-inheritance": False}
numpydoc_show_class_members = False  # members are documented by autodoc, not as autosummary tables
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "pydata_sphinx_theme"
html_title = f"servopneu {release}"
html_static_path = ["_static"]
html_css_files = ["servopneu.css"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    # the format references' tables need the width the page-contents sidebar would take
    # (no two wildcard patterns may match one page; the last match wins)
    "secondary_sidebar_items": {
        "reference/*": [],
        **{page: ["page-toc"] for page in ("index", "accuracy", "speed", "changelog", "reference/index", "reference/cli",
                                           "tutorials/*", "howto/*", "explanation/*", "reference/api/*")},
    },
}
html_show_sourcelink = False
