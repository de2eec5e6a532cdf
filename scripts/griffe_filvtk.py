"""A griffe extension for the API reference (``make docs``, mkdocs.yml): filvtk's docstrings
read as the site shows them.

- Sphinx roles (``:class:`~filvtk.look.Look```, ``:func:`run```) become code spans
  (``Look``, ``run``): mkdocstrings does not know the roles.
- In Parameters and Attributes sections, filvtk writes ``name : what it is`` (the
  description on the name's line, seldom a type); numpy's convention reads the text after the
  colon as a type, so such a line becomes ``name`` with the text as its description.  A lone
  type (``frame_time : float``) stays a type.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:class|func|meth|mod|attr|data|exc|obj|ref):`(~?)([^`]+)`")
ITEM = re.compile(r"([A-Za-z_*][\w*]*(?:, [A-Za-z_*][\w*]*)*) : (.+)")
TYPE = re.compile(r"[\w.\[\], ]+?(?: \| [\w.\[\], ]+?)*")
SECTIONS = {"Parameters", "Attributes", "Other Parameters"}


def _code(match: re.Match) -> str:
    target = match[2].lstrip(".")
    return f"`{target.rsplit('.', 1)[-1] if match[1] else target}`"


def _is_type(text: str) -> bool:
    return bool(TYPE.fullmatch(text)) and " " not in text.replace(" | ", "").replace(", ", "")


def rewrite(text: str) -> str:
    """The docstring ``text`` with roles as code and ``name : description`` items split."""
    lines = ROLE.sub(_code, text).split("\n")
    out: list[str] = []
    section = ""
    for i, line in enumerate(lines):
        following = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and re.fullmatch(r"-{3,}", following.strip()):
            section = line.strip()
        item = ITEM.fullmatch(line) if section in SECTIONS else None
        if item and not _is_type(item[2]):
            out += [item[1], "    " + item[2]]
        else:
            out.append(line)
    return "\n".join(out)


class FilvtkDocstrings(griffe.Extension):
    """Rewrite every docstring as it is loaded (:func:`rewrite`)."""

    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = rewrite(obj.docstring.value)
