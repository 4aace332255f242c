"""Sphinx configuration of the fnnsmc-cg documentation.

Build: ``pip install ".[docs]"`` then ``sphinx-build -W --keep-going -b html docs docs/_build/html``.
The CLI reference (``cli.rst``) and the API pages (``api/*.rst``) are written at build time by the
two small extensions in ``docs/_ext`` from ``fnnsmc_cg.cli.build_parser()`` and the modules
themselves; ``bench-latest.md`` from ``docs/_data/bench.json`` and ``gallery.md`` (with its figures
in ``docs/_gallery/``) by running the paper's simulations; nothing in them is typed by hand.
"""
from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))  # the project (its checkout, not an installed copy)
sys.path.insert(0, os.path.join(HERE, "_ext"))

import fnnsmc_cg  # noqa: E402

project = "fnnsmc-cg"
author = "The fnnsmc-cg developers"
copyright = "2026, The fnnsmc-cg developers"
release = fnnsmc_cg.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "myst_parser",
    "apigen",
    "cliref",
    "benchpage",
    "gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_data", "_gallery", "Thumbs.db", ".DS_Store"]
myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3

# API reference: every object documented once, on the page of the module that defines it.
autodoc_member_order = "bysource"
autodoc_typehints = "none"

autosummary_generate = False
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()

# Nitpicky for the project's own references: every :func:/:class:/:mod:/:data: into symbolic,
# codegen or fnnsmc_cg must resolve; references to other libraries (CasADi, NumPy, the standard
# library, python-control) are not checked (no network for intersphinx).
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(?!(symbolic|codegen|fnnsmc_cg)(\.|$)).*"),
]

html_theme = "alabaster"
html_title = f"fnnsmc-cg {release}"
html_static_path = []
