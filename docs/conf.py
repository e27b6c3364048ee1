"""Sphinx configuration of nhmf's documentation (Markdown pages through MyST).

Build it from the repository root (``.ci/run`` does, with warnings as errors)::

    pip install -e '.[docs]'
    sphinx-build -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))  # the package of this checkout, installed or not

import nhmf  # noqa: E402

project = "nhmf"
author = "the nhmf authors"
copyright = "2026, the nhmf authors"
release = version = nhmf.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3  # README-style [links](#section) within a page

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_class_signature = "separated"
# heavy or optional imports are mocked so that the reference builds without them
autodoc_mock_imports = ["mujoco", "meshcat", "dask", "distributed"]
napoleon_numpy_docstring = True
napoleon_google_docstring = False

html_theme = "alabaster"
html_title = f"nhmf {release}"
html_static_path: list[str] = []


# -- docstrings as the package writes them -------------------------------------------
# The docstrings are read as plain text too (``help()``), so they write |x| for an
# absolute value and "Name [unit]: text" in attribute docstrings.  Two small adaptations
# keep them as they are:
import re  # noqa: E402

from sphinx.ext.napoleon.docstring import GoogleDocstring  # noqa: E402


def _prose_attribute(self: GoogleDocstring) -> tuple[str, list[str]]:
    """An attribute's docstring is prose ("Wheel radius [m] (default: ...)"), never an
    inline "type: description" (napoleon would cross-reference every word of it)."""
    lines = [self._lines.next(), *self._dedent(self._consume_to_end())]
    return "", self.__class__(lines, self._config).lines()


GoogleDocstring._consume_inline_attribute = _prose_attribute  # type: ignore[method-assign]

_LITERAL = re.compile(r"(``.*?``|:math:`[^`]*`|`[^`]*`)")


def _escape_bars(app, what, name, obj, options, lines):
    """``|x|`` is an absolute value, not a reStructuredText substitution: escape the bars
    outside literals, roles and ``.. math::`` blocks (where ``\\|`` would be a norm)."""
    in_math, math_indent = False, 0
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if in_math:
            if stripped and indent <= math_indent:
                in_math = False
            else:
                continue
        if stripped.startswith(".. math::"):
            in_math, math_indent = True, indent
            continue
        parts = _LITERAL.split(line)
        lines[i] = "".join(p if j % 2 else p.replace("|", r"\|") for j, p in enumerate(parts))


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars, priority=400)  # before napoleon
