"""Sphinx configuration for the ua-env documentation (MyST Markdown pages, furo theme).

Build from the repository root, warnings as errors:

    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # document the working tree, also without `pip install -e .`

import ua_env  # noqa: E402  (after the path tweak on purpose)

# -- Project -----------------------------------------------------------------------------
project = "ua-env"
author = "ua-env developers"
copyright = "ua-env developers"
release = ua_env.__version__
version = ".".join(release.split(".")[:2])

# -- General -----------------------------------------------------------------------------
extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
nitpicky = False

# MyST: $...$ and $$...$$ math, amsmath environments, ::: fences, definition lists.
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3  # so that pages can link to [a section](physics.md#vsdm)

# -- autodoc / napoleon ------------------------------------------------------------------
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"show-inheritance": False}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
# "Attributes:" sections as :ivar: fields: the dataclass fields are then not described a
# second time as attribute directives (which would be duplicate object descriptions).
napoleon_use_ivar = True

# -- HTML --------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"ua-env {release}"


# -- Docstrings: plain-text habits that reStructuredText misreads ------------------------
# The env's class docstring is its user manual in Gymnasium's style: "## Section" headings
# and a Markdown pipe table, which reStructuredText (what autodoc parses) would misread
# (a pipe starts a line block or a substitution). Convert just those two constructs.
_HEADING = re.compile(r"^(\s*)##\s+(.+?)\s*$")
_TABLE_RULE = re.compile(r"^\s*\|[\s:|-]+\|\s*$")


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _join(a: str, b: str) -> str:
    """Merge a cell with its continuation; single words (units) are listed with a comma."""
    if a and b and " " not in a and " " not in b:
        return f"{a}, {b}"
    return f"{a} {b}".strip()


def _markdown_to_rst(lines: list[str]) -> list[str]:
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        heading = _HEADING.match(line)
        if heading:
            out += [f"{heading.group(1)}.. rubric:: {heading.group(2)}", ""]
            i += 1
            continue
        if line.lstrip().startswith("|") and i + 1 < len(lines) and _TABLE_RULE.match(lines[i + 1]):
            indent = line[: len(line) - len(line.lstrip())]
            header = _cells(line)
            rows: list[list[str]] = []
            i += 2
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                cells = _cells(lines[i])
                if rows and cells and not cells[0]:  # continuation row: merge upwards
                    rows[-1] = [_join(a, b) for a, b in zip(rows[-1], cells, strict=False)]
                else:
                    rows.append(cells)
                i += 1
            out += [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
            for row in [header, *rows]:
                for j, cell in enumerate(row):
                    bullet = "* -" if j == 0 else "  -"
                    text = "\\-" if cell == "-" else cell  # a lone "-" would start a list
                    out.append(f"{indent}   {bullet} {text}")
            out.append("")
            continue
        out.append(line)
        i += 1
    return out


# Docstrings write absolute values and norms as |x| and ||x||, as plain text would;
# reStructuredText reads |x| as a substitution reference ("Undefined substitution
# referenced" errors). Escape every bar outside ``inline literals`` and doctest lines.
_LITERAL = re.compile(r"(``.+?``)")


def _escape_bars(line: str) -> str:
    if "|" not in line or line.lstrip().startswith((">>>", "... ")):
        return line
    parts = _LITERAL.split(line)
    return "".join(p if p.startswith("``") else p.replace("|", "\\|") for p in parts)


def _process_docstring(app, what, name, obj, options, lines):  # noqa: ARG001
    if any(_HEADING.match(line) for line in lines):
        lines[:] = _markdown_to_rst(lines)
    lines[:] = [_escape_bars(line) for line in lines]


def setup(app):
    app.connect("autodoc-process-docstring", _process_docstring)
