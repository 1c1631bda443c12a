"""Sphinx configuration of the skfem-meshfree documentation.

Build: ``pip install ".[docs]"`` then ``python -m sphinx -W -b html docs docs/_build/html``.
Pages are Markdown (myst-parser); the API reference is autodoc + numpydoc.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import skfem_meshfree  # noqa: E402

project = "skfem-meshfree"
author = "skfem-meshfree authors"
copyright = "skfem-meshfree authors"
version = release = skfem_meshfree.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "numpydoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
# stability.md and speed_vs_error.md are generated tables that pages pull in with
# {include}, not pages of their own.
exclude_patterns = ["_build", "stability.md", "speed_vs_error.md", "dynamics_speed_vs_error.md"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False

html_theme = "alabaster"
html_title = f"skfem-meshfree {release}"

# numpydoc formats the docstrings of classes and functions only; in a module's
# docstring a numpydoc section ("Examples" over a dashed line) would be a reST
# section, and two modules on one page would give two targets of one name.
# Render those headers as rubrics, as numpydoc does for the other docstrings.
_MODULE_SECTIONS = {"Examples", "Notes", "References", "See Also"}


def _module_section_rubrics(app, what, name, obj, options, lines):
    if what != "module":
        return
    for i in range(len(lines) - 1):
        head, rule = lines[i].strip(), lines[i + 1].strip()
        if head in _MODULE_SECTIONS and len(rule) >= len(head) and set(rule) == {"-"}:
            lines[i], lines[i + 1] = f".. rubric:: {head}", ""


def setup(app):
    app.connect("autodoc-process-docstring", _module_section_rubrics)
