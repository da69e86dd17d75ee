"""Sphinx configuration of the cicrl-bench documentation.

Build (warnings are errors): ``sphinx-build -W --keep-going -b html docs docs/_build/html``.
Pages are Markdown (myst-parser); the API reference is generated from the docstrings (autodoc).
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path[:0] = [str(DOCS.parent), str(DOCS)]  # document this checkout's package, installed or not

import generated  # noqa: E402

import cicrl_bench  # noqa: E402

generated.write_all(DOCS / "_generated")

project = "cicrl-bench"
author = "The cicrl-bench authors"
copyright = "the cicrl-bench authors, MIT licence"
version = release = cicrl_bench.__version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.mathjax"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store"]

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_mock_imports = ["torch", "stable_baselines3", "sb3_contrib", "matplotlib"]
autodoc_inherit_docstrings = False  # gymnasium's generic step/reset texts say nothing about these envs

html_theme = "furo"
html_title = f"cicrl-bench {release}"


def gymnasium_style_to_rest(lines: list[str]) -> list[str]:
    """Env docstrings follow gymnasium's Markdown convention (``## Section`` headings, fenced
    ``python`` blocks); turn those two constructs into reST (a rubric, a code block), in place of
    the lines, so autodoc can parse the rest of the docstring as usual."""
    out: list[str] = []
    in_code = False
    for line in lines:
        stripped = line.strip()
        if in_code:
            if stripped == "```":
                in_code = False
                out.append("")
            else:
                out.append("   " + line if stripped else "")
        elif stripped.startswith("```"):
            in_code = True
            out += ["", f".. code-block:: {stripped[3:] or 'text'}", ""]
        elif line.startswith("## "):
            out += ["", f".. rubric:: {line[3:].strip()}", ""]
        else:
            out.append(line)
    return out


def convert_docstring(app, what, name, obj, options, lines):
    if any(line.startswith("## ") for line in lines):
        lines[:] = gymnasium_style_to_rest(lines)


def setup(app):
    app.connect("autodoc-process-docstring", convert_docstring)
