"""What ``epid export-c --check`` says: one :class:`Check` per check, their :class:`Tally`
and the :class:`Verdict` of one export (the types every output of the checks shows).

A check that could not run (its tool missing, ``--no-pil``) is ``passed`` None: it is not a
failure unless ``require_all`` (``--require-all``) asks for every check.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["TOOL_PACKAGES", "Check", "Tally", "Verdict", "install_hint", "tally"]

#: The Debian packages that bring each tool a check runs (for the "install: ..." hint).
TOOL_PACKAGES = {
    "make": ("make",),
    "cc": ("gcc",),
    "gcc": ("gcc",),
    "clang": ("clang",),
    "arm-none-eabi-gcc": ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi"),
    "qemu-system-arm": ("qemu-system-arm",),
    "cppcheck": ("cppcheck",),
    "valgrind": ("valgrind",),
}


@dataclass(frozen=True)
class Check:
    """One line of the verdict: ``passed`` None means not run (``missing`` names the tools)."""

    name: str
    passed: bool | None
    figure: str
    #: a JSON payload (``--json``, checks.json): the check's figures by name, numbers,
    #: words and lists of them, SI with ``units``
    values: dict[str, Any] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    missing: tuple[str, ...] = ()

    @property
    def status(self) -> str:
        return "not run" if self.passed is None else ("pass" if self.passed else "FAIL")


@dataclass(frozen=True)
class Tally:
    """How many checks passed, which failed and which did not run (and what they lack).

    ``failed`` and ``not_run`` name the checks; ``missing`` the tools whose absence kept
    checks from running; ``reasons`` the other causes (``PIL: --no-pil``).
    """

    passed: int
    failed: tuple[str, ...] = ()
    not_run: tuple[str, ...] = ()
    missing: tuple[str, ...] = ()
    reasons: tuple[str, ...] = ()

    @property
    def total(self) -> int:
        return self.passed + len(self.failed) + len(self.not_run)

    def ok(self, require_all: bool = False) -> bool:
        """No check failed (and, with ``require_all``, none was left unrun)."""
        return not self.failed and not (require_all and self.not_run)

    def line(self, require_all: bool = False) -> str:
        """``1 failed (footprint), 7 passed, 2 not run (install: apt-get install ...)``."""
        parts = []
        if self.failed:
            parts.append(f"{len(self.failed)} failed ({', '.join(self.failed)})")
        parts.append(f"{self.passed} passed")
        if self.not_run:
            why = list(self.reasons)
            if self.missing:
                why.insert(0, "install: " + install_hint(self.missing))
            parts.append(f"{len(self.not_run)} not run" + (f" ({'; '.join(why)})" if why else ""))
        text = ", ".join(parts)
        if require_all and self.not_run:
            text += "; --require-all: a check not run fails"
        return text

    def to_dict(self) -> dict[str, Any]:
        return {
            "passed": self.passed,
            "failed": list(self.failed),
            "not_run": list(self.not_run),
            "missing_tools": list(self.missing),
            "install": install_hint(self.missing) if self.missing else None,
        }


def tally(checks: Iterable[Check], prefix: str = "") -> Tally:
    """The :class:`Tally` of ``checks`` (names prefixed with ``prefix``).

    Parameters
    ----------
    checks : iterable of Check
        The checks of one export or of several.
    prefix : str
        Put before each check's name in ``failed``, ``not_run`` and ``reasons`` (e.g. the
        export's case, to tell several apart).

    Returns
    -------
    Tally
        The count passed, the names failed and not run, the tools missing (in order, once
        each) and the other reasons a check did not run.
    """
    checks = list(checks)
    failed = tuple(prefix + c.name for c in checks if c.passed is False)
    not_run = [c for c in checks if c.passed is None]
    reasons = tuple(
        f"{prefix}{c.name}: {c.figure.removeprefix('not run: ')}" for c in not_run if not c.missing
    )
    return Tally(
        passed=sum(c.passed is True for c in checks),
        failed=failed,
        not_run=tuple(prefix + c.name for c in not_run),
        missing=tuple(dict.fromkeys(t for c in not_run for t in c.missing)),
        reasons=tuple(dict.fromkeys(reasons)),
    )


@dataclass(frozen=True)
class Verdict:
    """All checks of one export. ``passed``: no check failed (not-run ones excepted);
    :meth:`ok` with ``require_all`` also fails on a check not run."""

    case: str
    checks: list[Check]

    @property
    def passed(self) -> bool:
        return all(c.passed is not False for c in self.checks)

    def ok(self, require_all: bool = False) -> bool:
        return self.tally().ok(require_all)

    def tally(self) -> Tally:
        return tally(self.checks)

    def summary(self, require_all: bool = False) -> str:
        """The verdict line: ``N passed, M not run (install: ...)``, failures first."""
        return self.tally().line(require_all)

    def to_dict(self, require_all: bool = False) -> dict[str, Any]:
        return {
            "case": self.case,
            "passed": self.passed,
            "ok": self.ok(require_all),
            "require_all": require_all,
            "summary": self.summary(require_all),
            "tally": self.tally().to_dict(),
            "checks": {
                c.name: {"status": c.status, "figure": c.figure, **c.values} for c in self.checks
            },
        }

    def units(self) -> dict[str, str]:
        out = {"tally.passed": "1"}
        out.update({f"checks.{c.name}.{k}": u for c in self.checks for k, u in c.units.items()})
        return out

    @property
    def missing(self) -> tuple[str, ...]:
        """The tools whose absence kept a check from running, in check order."""
        return tuple(dict.fromkeys(t for c in self.checks for t in c.missing))


def install_hint(tools: Sequence[str]) -> str:
    """The Debian packages that bring ``tools``: ``apt-get install gcc-arm-none-eabi ...``.

    Parameters
    ----------
    tools : sequence of str
        Executables' names; one not in :data:`TOOL_PACKAGES` is taken as its own package.

    Returns
    -------
    str
        ``apt-get install`` and the packages, each once, in order.
    """
    pkgs = dict.fromkeys(p for t in tools for p in TOOL_PACKAGES.get(t, (t,)))
    return "apt-get install " + " ".join(pkgs)
