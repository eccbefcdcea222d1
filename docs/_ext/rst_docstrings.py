"""A griffe extension for the API pages: render the project's RST-flavoured docstrings as Markdown.

The docstrings are Google style (``Args:``, ``Returns:``) with a few reStructuredText habits
that Markdown does not understand. This extension rewrites them before mkdocstrings parses
them, so the API pages read well and ``mkdocs build --strict`` stays quiet:

* Sphinx roles (``:class:`~a.b.C```, ``:func:`f```) become inline code (``C``, ``f``);
* RST simple tables (rows of ``====  ====`` borders) become Markdown pipe tables;
* a paragraph ending in ``::`` keeps one colon (the indented block after it already renders
  as a code block);
* a ``<<NAME>>`` placeholder that the module fills in at import time (the env's options
  table) is taken from the imported object's runtime ``__doc__``.

Nothing here changes the source: only the text the documentation shows.
"""

from __future__ import annotations

import importlib
import inspect
import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|obj|exc|const):`(~?)([^`]+)`")
_BORDER = re.compile(r"^\s*=+(?:\s+=+)+\s*$")
_PLACEHOLDER = re.compile(r"<<[A-Z_]+>>")


def _role(match: re.Match[str]) -> str:
    tilde, target = match.groups()
    target = target.strip()
    if target.startswith("<") or "<" in target:  # "text <target>" form: keep the text
        target = target.split("<")[0].strip()
    if tilde:
        target = target.rsplit(".", 1)[-1]
    return f"`{target}`"


def _spans(border: str) -> list[tuple[int, int]]:
    return [(m.start(), m.end()) for m in re.finditer(r"=+", border)]


def _cells(line: str, spans: list[tuple[int, int]]) -> list[str]:
    out = []
    for i, (start, _end) in enumerate(spans):
        stop = spans[i + 1][0] if i + 1 < len(spans) else len(line)
        out.append(line[start:stop].strip())
    return out


def _rows(lines: list[str], spans: list[tuple[int, int]]) -> list[list[str]]:
    rows: list[list[str]] = []
    for ln in lines:
        if not ln.strip():
            continue
        cells = _cells(ln, spans)
        if rows and cells[0] == "":  # a continuation line: extend the row above
            rows[-1] = [f"{a} {b}".strip() for a, b in zip(rows[-1], cells, strict=True)]
        else:
            rows.append(cells)
    return rows


def _table(lines: list[str], spans: list[tuple[int, int]], indent: str) -> list[str]:
    """An RST simple table (its lines, borders included) as a Markdown pipe table."""
    borders = [i for i, ln in enumerate(lines) if _BORDER.match(ln)]
    if len(borders) >= 3:  # border, header, border, rows, border
        header_rows = _rows(lines[borders[0] + 1 : borders[1]], spans)
        header = [" ".join(col).strip() for col in zip(*header_rows, strict=True)]
        rows = _rows(lines[borders[1] + 1 : borders[-1]], spans)
    else:  # border, rows, border: Markdown needs a header, leave it empty
        header = [" "] * len(spans)
        rows = _rows(lines[borders[0] + 1 : borders[-1]], spans)
    md = [header, ["---"] * len(spans), *rows]
    return ["", *(indent + "| " + " | ".join(c.replace("|", "\\|") for c in r) + " |"
                  for r in md), ""]


def rst_to_markdown(text: str) -> str:
    """The docstring ``text`` with the RST habits above rewritten as Markdown."""
    text = _ROLE.sub(_role, text)
    lines = text.split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if _BORDER.match(line):
            # the table ends at the next border followed by a blank line (or the end)
            end = next((j for j in range(i + 1, len(lines)) if _BORDER.match(lines[j])
                        and (j + 1 == len(lines) or not lines[j + 1].strip())), None)
            if end is not None:
                indent = line[: len(line) - len(line.lstrip())]
                out.extend(_table(lines[i : end + 1], _spans(line), indent))
                i = end + 1
                continue
        if line.rstrip().endswith("::") and not line.strip() == "::":
            line = line.rstrip()[:-1]
        elif line.strip() == "::":
            line = ""
        out.append(line)
        i += 1
    return "\n".join(out)


def _runtime_doc(obj: griffe.Object) -> str | None:
    """The imported object's ``__doc__`` (for docstrings completed at import time)."""
    try:
        module = importlib.import_module(obj.module.path)
        target: Any = module
        for part in obj.path[len(obj.module.path) + 1 :].split("."):
            if part:
                target = getattr(target, part)
        doc = getattr(target, "__doc__", None)
    except Exception:  # noqa: BLE001 - fall back to the static text
        return None
    return inspect.cleandoc(doc) if isinstance(doc, str) else None


class RstDocstrings(griffe.Extension):
    """Rewrite every docstring once the package is loaded (see the module docstring)."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:  # griffe >= 1.x
        self._walk(pkg, set())

    def _walk(self, obj: griffe.Object, seen: set[str]) -> None:
        if obj.path in seen:
            return
        seen.add(obj.path)
        if obj.docstring is not None:
            value = obj.docstring.value
            if _PLACEHOLDER.search(value):
                value = _runtime_doc(obj) or _PLACEHOLDER.sub("", value)
            obj.docstring.value = rst_to_markdown(value)
        for member in obj.members.values():
            if not member.is_alias:
                self._walk(member, seen)
