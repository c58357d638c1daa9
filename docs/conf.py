"""Sphinx configuration of the smcvs documentation.

Build: ``.venv/bin/python -m sphinx -b html docs docs/_build/html`` (CI adds ``-W --keep-going``:
warnings are errors). No network is needed to build or to view the site: the equations are
typeset by MathJax 3 from ``docs/_static/mathjax/tex-svg-full.js`` (the npm registry's
``mathjax`` package, vendored: one self-contained file), the theme is Sphinx's default
alabaster.
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent / "src"))  # the source tree even without an install

import smcvs  # noqa: E402

project = "smcvs"
author = "smcvs contributors"
copyright = "2024-2025, smcvs contributors"
release = getattr(smcvs, "__version__", "0.1.0")
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "smcvs_docs",
]

smartquotes = False  # code-like text ('pinv', --error) stays as typed
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_ext", "Thumbs.db", ".DS_Store"]
templates_path = []

# MyST: Markdown with $...$ / $$...$$ math and amsmath environments, typeset by the vendored
# MathJax (offline: a relative path into _static, never a CDN).
myst_enable_extensions = ["dollarmath", "amsmath"]
mathjax_path = "mathjax/tex-svg-full.js"
myst_heading_anchors = 3

# autodoc: members in source order, signatures without the type hints (numpydoc documents the
# types in the Parameters sections).
autodoc_member_order = "bysource"
autodoc_typehints = "none"
autodoc_default_options = {}
add_module_names = False

# numpydoc: no autosummary member tables (they would need stub pages), no toctree of members.
numpydoc_show_class_members = False
numpydoc_show_inherited_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_static_path = ["_static"]
html_css_files = ["smcvs.css"]
html_title = "smcvs"
html_theme_options = {
    "description": "Sliding-mode control for robust, smooth visual servoing",
    "fixed_sidebar": True,
    "page_width": "1140px",
}
html_show_sourcelink = False
