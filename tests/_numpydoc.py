"""A small numpydoc section parser for the docstring meta-tests.

``numpydoc.docscrape`` is used when it is installed; otherwise this parser
reads the same layout: a section title followed by a line of dashes, and in
``Parameters``-like sections one entry per unindented line,
``name : type`` or ``name1, name2 : type`` (``*args`` / ``**kwargs`` included),
its description indented below.
"""

from __future__ import annotations

import inspect
import re

PARAMETER_SECTIONS = ("Parameters", "Other Parameters")


def sections(doc: str) -> dict[str, list[str]]:
    """Section title -> its lines (the summary and extended summary are not sections)."""
    lines = inspect.cleandoc(doc or "").splitlines()
    out: dict[str, list[str]] = {}
    cur = None
    i = 0
    while i < len(lines):
        line = lines[i]
        if (i + 1 < len(lines) and line.strip() and not line.startswith(" ")
                and re.fullmatch(r"-{3,}", lines[i + 1].strip()) and len(lines[i + 1].strip()) >= len(line.strip()) - 2):
            cur = line.strip()
            out[cur] = []
            i += 2
            continue
        if cur is not None:
            out[cur].append(line)
        i += 1
    return out


def documented_names(doc: str, kinds: tuple[str, ...] = PARAMETER_SECTIONS) -> list[str]:
    """Names documented in the given sections, in order (``*`` prefixes kept)."""
    try:
        from numpydoc.docscrape import NumpyDocString
    except ImportError:
        NumpyDocString = None
    names: list[str] = []
    if NumpyDocString is not None:
        try:
            parsed = NumpyDocString(inspect.cleandoc(doc or ""))
            for kind in kinds:
                for entry in parsed[kind] if kind in parsed else []:
                    names += [n.strip() for n in entry.name.split(",")]
            return names
        except Exception:        # numpydoc is strict about unknown sections: fall back to the parser
            names = []
    for title, body in sections(doc).items():
        if title not in kinds:
            continue
        for line in body:
            if not line.strip() or line.startswith((" ", "\t")):
                continue
            head = line.split(" : ")[0].strip()
            names += [n.strip() for n in head.split(",") if n.strip()]
    return names
