"""callgrind's profile of the host build, by function of the exported C: the C file's
functions (:func:`function_spans`) and a profile's self cost by function
(:func:`parse_callgrind`). :mod:`epid.codegen.cycles` counts a step's instructions with
them."""

from __future__ import annotations

import re
from collections import Counter
from typing import Any

__all__ = ["function_spans", "parse_callgrind"]

_SIGNATURE = re.compile(r"^[A-Za-z_][\w \t\*]*?\b([A-Za-z_]\w*)\s*\(")


def function_spans(source: str) -> list[tuple[int, int, str]]:
    """(first line, last line, name) of every function defined in a C file of the export's
    layout (signature from column 0, ``{`` and ``}`` alone at column 0).

    Parameters
    ----------
    source : str
        The C file's text.

    Returns
    -------
    list of (int, int, str)
        The signature's line and the closing ``}``'s (from 1, inclusive) and the
        function's name, in file order.
    """
    spans = []
    name, start, open_at = None, 0, None
    for i, line in enumerate(source.splitlines(), 1):
        if open_at is None:
            m = _SIGNATURE.match(line)
            if m and not line.startswith(("static const", "typedef", "#")):
                name, start = m.group(1), i
            elif line.rstrip() == "{" and name is not None:
                open_at = start
        elif line.rstrip() == "}":
            spans.append((open_at, i, name))
            name, open_at = None, None
    return spans


def _function_at(spans: list[tuple[int, int, str]], line: int) -> str | None:
    for a, b, name in spans:
        if a <= line <= b:
            return name
    return None


def parse_callgrind(text: str, source_name: str = "", spans: Any = ()) -> tuple[int, Counter]:
    """The total of one callgrind profile (``--compress-strings=no --compress-pos=no``) and
    its self cost by function; lines of the file ending in ``source_name`` go to the
    function of ``spans`` that holds them (:func:`function_spans`), the rest to callgrind's
    function name. The costs add up to the total (a ToolError says otherwise).

    Parameters
    ----------
    text : str
        The profile's text.
    source_name : str
        The C file whose lines are attributed by ``spans``; empty: none.
    spans : iterable of (int, int, str)
        :func:`function_spans` of that file.

    Returns
    -------
    (int, Counter)
        The total instructions and the self instructions by function name.

    Raises
    ------
    ToolError
        When the profile has no ``summary:`` line or its costs do not add up to it.
    """
    from epid.codegen.toolchain import ToolError

    total = None
    by: Counter = Counter()
    fn, fl, cur, skip = "?", "", "", False
    for line in text.splitlines():
        if line.startswith("summary:"):
            total = int(line.split()[1])
        elif line.startswith("fl="):
            fl = cur = line[3:].strip()
        elif line.startswith(("fi=", "fe=")):
            cur = line[3:].strip()
        elif line.startswith("fn="):
            fn, cur = line[3:].strip(), fl
        elif line.startswith("calls="):
            skip = True  # the next cost line is the call's inclusive cost
        elif line[:1].isdigit():
            if skip:
                skip = False
                continue
            pos, cost = line.split()[:2]
            name = None
            if source_name and cur.endswith(source_name):
                name = _function_at(list(spans), int(pos))
            by[name or fn] += int(cost)
    if total is None:
        raise ToolError("callgrind profile without a summary line")
    if sum(by.values()) != total:
        raise ToolError(f"callgrind profile: self costs add to {sum(by.values())}, not {total}")
    return total, by


# ------------------------------------------------------------------------- host count
