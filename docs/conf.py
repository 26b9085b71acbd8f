"""Sphinx configuration of the twistwalk documentation (built offline: no intersphinx)."""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

project = "twistwalk"
author = "the twistwalk developers"
copyright = "2026, the twistwalk developers"  # noqa: A001 (Sphinx's name)

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
]
templates_path = ["_templates"]
exclude_patterns = ["_build", "jupyter_execute", "Thumbs.db", ".DS_Store",
                    "**.ipynb_checkpoints"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options: dict[str, bool] = {}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
nb_execution_mode = "off"  # the test suite executes the notebooks; the site renders them
suppress_warnings = ["myst.header"]

html_theme = "pydata_sphinx_theme"
html_title = "twistwalk"
html_theme_options = {"navigation_depth": 3, "show_toc_level": 2, "header_links_before_dropdown": 4}


def _copy_notebooks() -> None:
    """Copy ``notebooks/*.ipynb`` into ``docs/notebooks/`` (generated, not committed)."""
    dest = HERE / "notebooks"
    dest.mkdir(exist_ok=True)
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        shutil.copyfile(nb, dest / nb.name)


_copy_notebooks()

# --------------------------------------------------------------------------- docstrings
# The docstrings are written to be read in a terminal too: |e1| is an absolute value and
# b_ a subscript, not reStructuredText substitutions and references. They are escaped
# here, outside literals, roles and tables.
_PROTECTED = re.compile(r"(``.*?``|:\w+:`[^`]*`|`[^`]*`_{0,2})")
_TRAILING_UNDERSCORE = re.compile(r"(?<=\w)_(?=[\s,.;:)\]+\-]|$)")


def _escape_line(line: str) -> str:
    stripped = line.strip()
    if stripped.startswith(("| ", "+-", "+=")) or (stripped[:1] == "|" and stripped[-1:] == "|"):
        return line  # a table row or a line block
    parts = _PROTECTED.split(line)
    for i in range(0, len(parts), 2):
        parts[i] = _TRAILING_UNDERSCORE.sub(r"\\_", parts[i].replace("|", r"\|"))
    return "".join(parts)


def _escape_docstring(app, what, name, obj, options, lines) -> None:  # noqa: ARG001
    lines[:] = [_escape_line(line) for line in lines]


def setup(app) -> None:
    """Escape the docstrings' absolute values and subscripts before numpydoc reads them."""
    app.connect("autodoc-process-docstring", _escape_docstring, priority=100)
