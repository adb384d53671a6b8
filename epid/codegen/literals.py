"""How epid writes C: literals that round-trip, identifiers, comments and constants.

Every number that reaches C is formatted here so that it round-trips exactly: ``%.9g``
with an ``f`` suffix for float32 (9 significant digits identify every single), ``%.17g``
for double. Every name is checked here (the prefix must be a C identifier). The export
(:mod:`epid.codegen.export`) and the laws' C values (``epid/laws/<law>/c_values.py``) use
it; it imports neither.
"""

from __future__ import annotations

import math
import re
import string
from dataclasses import dataclass

import numpy as np

from epid.errors import UsageError
from epid.params import Project

__all__ = ["C_KEYWORDS", "CTemplate", "Const", "c_double", "c_float", "comment", "validate_prefix"]

# fmt: off
C_KEYWORDS = frozenset("""
auto break case char const continue default do double else enum extern float for goto if
inline int long register restrict return short signed sizeof static struct switch typedef
union unsigned void volatile while _Bool _Complex _Imaginary main
""".split())
# fmt: on

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class CTemplate(string.Template):
    """``string.Template`` that only knows ``${name}``: a bare ``$`` (``$(CC)``, ``$@`` in
    the Makefile) is left alone, so each template stays a real file of its kind."""

    pattern = r"""
    \$(?:
      (?P<escaped>(?!))              |
      (?P<named>(?!))                |
      \{(?P<braced>[a-z][a-z0-9_]*)\} |
      (?P<invalid>(?!))
    )
    """


# --------------------------------------------------------------------------- numbers


def _c_real(text: str) -> str:
    if not re.search(r"[.eEn]", text):  # "20" -> "20.0": a real literal, not an int
        text += ".0"
    return text


def c_float(x: float) -> str:
    """A float32 C literal that round-trips: ``%.9g`` of the float32 rounding, ``f``.

    Parameters
    ----------
    x : float
        The value, in whatever unit the constant carries; rounded to float32 first.

    Returns
    -------
    str
        E.g. ``"20.0f"``, ``"0.00999999978f"``: a real literal (never an integer one) with
        the ``f`` suffix.

    Raises
    ------
    ValueError
        When ``x`` (or its float32 rounding) is not finite.
    """
    v = np.float32(x)
    if not np.isfinite(v):
        raise ValueError(f"{x!r} has no finite C float literal")
    return _c_real(f"{float(v):.9g}") + "f"


def c_double(x: float) -> str:
    """A double C literal that round-trips: ``%.17g``.

    Parameters
    ----------
    x : float
        The value, in whatever unit the constant carries.

    Returns
    -------
    str
        E.g. ``"0.01"``, ``"20.0"``: a real literal, no suffix.

    Raises
    ------
    ValueError
        When ``x`` is not finite.
    """
    if not math.isfinite(x):
        raise ValueError(f"{x!r} has no finite C double literal")
    return _c_real(f"{float(x):.17g}")


def comment(text: str) -> str:
    """Text made safe inside a C comment (ASCII, no comment terminator).

    Parameters
    ----------
    text : str
        Any text.

    Returns
    -------
    str
        ``text`` with non-ASCII characters as ``?`` and ``*/`` and ``/*`` broken by a space.
    """
    text = text.encode("ascii", "replace").decode("ascii")
    return text.replace("*/", "* /").replace("/*", "/ *")


def validate_prefix(prefix: str) -> str:
    """The prefix as given, if it is a usable C identifier; UsageError otherwise.

    Parameters
    ----------
    prefix : str
        The ``--prefix`` of the exported names.

    Returns
    -------
    str
        ``prefix``, unchanged.

    Raises
    ------
    UsageError
        When it is not a C identifier, is a C keyword, is reserved (leading ``__`` or ``_``
        and a capital) or is longer than 24 characters.
    """
    if not _IDENT.match(prefix or ""):
        raise UsageError(
            f"--prefix '{prefix}' is not a C identifier: use letters, digits and '_', "
            "not starting with a digit (e.g. --prefix epid)"
        )
    if prefix in C_KEYWORDS:
        raise UsageError(f"--prefix '{prefix}' is a C keyword; choose another name")
    if prefix.startswith("__") or re.match(r"_[A-Z]", prefix):
        raise UsageError(f"--prefix '{prefix}' is reserved in C (leading __ or _X); drop it")
    if len(prefix) > 24:
        raise UsageError(f"--prefix '{prefix}' is longer than 24 characters")
    return prefix


# ------------------------------------------------------------------------ constants


@dataclass(frozen=True)
class Const:
    """One ``static const`` of a generated file."""

    ctype: str
    name: str
    literal: str
    doc: str  # meaning, unit and value
    source: str  # where it came from

    def render(self) -> str:
        src = "\n *        ".join(comment(x) for x in self.source.split("; "))
        return (
            f"/* {comment(self.doc)}\n *   from {src} */\n"
            f"static const {self.ctype} {self.name} = {self.literal};"
        )


def _src(project: Project, section: str, key: str) -> str:
    value = getattr(project.section(section), key)
    return f"[{section}] {key} = {value!r} ({project.source(section, key)})"
