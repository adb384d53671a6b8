"""Numeric options with a declared range, checked when the option is parsed.

A command declares a numeric option's range with the option itself::

    duration: Annotated[float, bounded("--duration", 0.1, 3600, "s", help="...")] = 16.0

The value is refused (exit 2, one line naming the option and its range) when it is not a
finite number inside ``lo .. hi`` (inclusive), before the command body runs. Every such
option is an instance of :class:`Bounds` on its typer parameter, so
:func:`declared_ranges` lists them all for a fuzzer or a test, walking the app.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import typer

from epid.errors import UsageError
from epid.sim.registry import check_range, describe_range

__all__ = ["Bounds", "Choices", "bounded", "choice", "declared_ranges"]


# NamedTuple, not a dataclass: it is built when the CLI is imported, and a frozen dataclass
# costs 1-2 ms each there (``epid --help``), a NamedTuple a tenth of that.
@dataclass(frozen=True)
class Bounds:
    """A closed range ``lo .. hi`` in ``unit`` (None: no bound on that side); finite only.

    A frozen dataclass, not a NamedTuple: typing.NamedTuple drops a ``__name__`` of the
    class body, which click before 8.2 reads off a parser (typer before 0.20)."""

    lo: float | None
    hi: float | None
    unit: str = ""
    integer: bool = False

    def __call__(self, text: Any) -> float | int:
        """Parse one option value (typer's ``parser``): the number, or BadParameter.

        A whole-number option is read as an int (exact, whatever its size: a seed).
        """
        if self.integer:
            try:
                n = int(str(text).strip())
            except ValueError:
                n = _whole(text)
            if (self.lo is not None and n < self.lo) or (self.hi is not None and n > self.hi):
                raise typer.BadParameter(f"{text}: {self.describe()}")
            return n
        try:
            float(text)
        except (TypeError, ValueError):
            raise typer.BadParameter(f"{text!r} is not a number") from None
        try:
            return check_range("value", text, self.lo, self.hi, self.unit)
        except UsageError:
            raise typer.BadParameter(f"{text}: {self.describe()}") from None

    def describe(self) -> str:
        return describe_range(self.lo, self.hi, self.unit)

    @property
    def __name__(self) -> str:  # click < 8.2 (typer < 0.20) names a parser by it
        return "integer" if self.integer else "float"


def _whole(text: Any) -> int:
    """``1e6`` as 1000000; anything not a whole number is a BadParameter."""
    try:
        x = float(text)
    except (TypeError, ValueError):
        x = float("nan")
    if not (math.isfinite(x) and x.is_integer()):
        raise typer.BadParameter(f"{text!r} is not a whole number")
    return int(x)


def bounded(
    name: str,
    lo: float | None,
    hi: float | None,
    unit: str = "",
    *,
    help: str,
    integer: bool = False,
    metavar: str | None = None,
    **option: Any,
) -> Any:
    """A ``typer.Option`` for ``name`` whose value must lie in ``lo .. hi`` (``unit``).

    The range is appended to the help text, so ``--help`` shows it.
    """
    b = Bounds(lo, hi, unit, integer)
    span = describe_range(lo, hi, unit).removeprefix("must be ").removeprefix("within ")
    return typer.Option(
        name,
        parser=b,
        metavar=metavar or ("INTEGER" if integer else "FLOAT"),
        help=f"{help} (range {span})",
        **option,
    )


@dataclass(frozen=True)
class Choices:
    """A text option that takes one of ``choices`` (typer's ``parser``)."""

    choices: tuple[str, ...]

    @property
    def __name__(self) -> str:  # see Bounds.__name__
        return "choice"

    def __call__(self, text: Any) -> str:
        if text not in self.choices:
            raise typer.BadParameter(f"{text!r}: choose {' or '.join(self.choices)}")
        return str(text)


def choice(name: str, choices: tuple[str, ...], *, help: str, **option: Any) -> Any:
    """A ``typer.Option`` for ``name`` that takes one of ``choices``, checked when parsed."""
    return typer.Option(
        name, parser=Choices(tuple(choices)), metavar="|".join(choices), help=help, **option
    )


def declared_ranges(app: typer.Typer) -> Iterator[tuple[str, str, Bounds]]:
    """Every bounded option of ``app``: ``(command path, option, Bounds)``."""
    root = typer.main.get_command(app)

    def walk(cmd: Any, path: str) -> Iterator[tuple[str, str, Bounds]]:
        for p in getattr(cmd, "params", ()):
            func = _parser(p)
            if isinstance(func, Bounds):
                yield path, p.opts[0], func
        for name, sub in getattr(cmd, "commands", {}).items():
            yield from walk(sub, f"{path} {name}".strip())

    yield from walk(root, "")


def _parser(param: Any) -> Any:
    """The ``parser=`` of a typer parameter: typer 0.2x keeps it on the parameter's type
    descriptor; older typer (on click) on a function-type wrapper."""
    info = getattr(getattr(param, "type_descriptor", None), "parameter_info", None)
    if info is not None:
        return getattr(info, "parser", None)
    return getattr(getattr(param, "type", None), "func", None)
