"""Sphinx configuration of the quadgym docs site (``make docs``; strict: every warning is an error)."""

from __future__ import annotations

import quadgym

project = "quadgym"
author = "The quadgym developers"
copyright = "2026, the quadgym developers"
release = quadgym.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
# Markdown headings get GitHub-style anchors, so that `page.md#section` links resolve (and a wrong one warns).
myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath"]

html_theme = "furo"
html_title = f"quadgym {release}"
html_static_path: list[str] = []
# rustdoc of the four crates is copied next to the site by `make docs` (docs/_build/html/rust/).
html_extra_path: list[str] = []

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True}
# The optional backends import their libraries lazily; their modules import without them.
napoleon_google_docstring = True
napoleon_numpy_docstring = False
nitpicky = False
# gymnasium's own docstrings (reset, step, ...) are its reference, not ours, and are not valid reStructuredText.
autodoc_inherit_docstrings = False


def _plain_text_docstrings(app, what, name, obj, options, lines):  # type: ignore[no-untyped-def]
    """The env classes' docstrings are ``help()`` text generated from the Rust declarations (the options table
    among them): shown as they are, in a literal block. Elsewhere ``|x|`` is an absolute value, not a
    reStructuredText substitution."""
    if what == "class" and name == "quadgym.envs.QuadgymEnv":
        lines[:] = ["::", ""] + ["    " + line for line in lines]
        return
    lines[:] = [line.replace("|", "\\|") for line in lines]


def setup(app):  # type: ignore[no-untyped-def]
    app.connect("autodoc-process-docstring", _plain_text_docstrings)
