"""What each saved result was computed from, and which saved values are stale.

A command that reads another command's result (fit-step reads the valve's width, breakaway
the valve curve and T_p, tune the plant and the pressure lag) records what it read when it
saves. The record is a ``[sources]`` entry named ``"section@command"``::

    "controller.unloaded@tune" = "K_R = 3.21, T_1 = 0.31, T_D = 0.05 <- plant.A = 0.000491, ..."

left of ``<-`` the values the command wrote into the section, right of it the project
values it read. A record is *stale* when a value it read has changed since; the values it
wrote are then identified from stale inputs (``epid params --check`` lists them). A value
that no longer equals what the record says it wrote was changed afterwards (by hand or by
another command): the record no longer speaks for it. "Changed" means by more than
:data:`STALE_REL` (1 %) of the value read: a value identified again within its own
uncertainty invalidates nothing.

What a workflow function read is found by :func:`reading`, a view of the project that notes
every ``section.key`` looked up; :func:`records_reads` puts it into ``run.read``.

The controller's gains (:mod:`epid.tuning.gains`): ``tune --save`` records
the plant and identified values it tuned from. ``export-c``, ``simulate square``, ``run``
and ``demo`` compare that record with the current values. The default ``[controller.*]``
sections are the paper's gains, tuned from the paper's values (Table 1, T_p = 0.15 s,
K_p = 0.22 MPa/V): they are stale as soon as one of those differs. Stale gains, and the
default ones (the paper's design, unstable with the paper's own dead time), are retuned
by ``epid tune``'s default design, the robust one (:func:`epid.tuning.default_design`),
with a line that says why; with ``--keep-gains`` they are used as saved (stale: with a
warning). Gains typed into the file by hand (no
record, or values other than the record's) are used as given, with a note.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from epid.params import SECTIONS, Project

__all__ = [
    "Change",
    "changes_since",
    "Stale",
    "format_record",
    "parse_record",
    "reading",
    "same_value",
    "records_reads",
    "sources_of",
    "stale_values",
    "took_lines",
    "with_records",
]

_REL = 1e-9  # values equal to this relative tolerance are the same (repr round trip is exact)

#: An input a record read has *moved* (and what was computed from it is stale) only when it
#: differs from the value read by more than this fraction of it. Why 1 %: a value identified
#: again from a log of the same rig comes back within its own 95 % interval, which on the
#: shipped logs is 0.02 % (K_p) to 1.7 % (delta) wide each way (T_p 0.7 %, k_f 0.4 %, v_s
#: 0.4 %); the README's sequence moves k_f by 0.02 %, T_p by 0.09 %, K_p by 0.02 %, which
#: changes nothing computed from them beyond their own uncertainty. The project does not
#: keep the intervals, so this one tolerance stands for them; a value moved from exactly 0
#: has always moved.
STALE_REL = 0.01


# ------------------------------------------------------------------------- what was read


class _SectionView:
    """A section whose attribute reads are noted in ``log`` as ``section.key``."""

    def __init__(self, obj: Any, name: str, log: dict[str, float]) -> None:
        object.__setattr__(self, "_obj", obj)
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_log", log)

    def __getattr__(self, key: str) -> Any:
        value = getattr(self._obj, key)
        if isinstance(value, int | float) and not key.startswith("_"):
            self._log[f"{self._name}.{key}"] = float(value)
        return value


_ATTR_TO_SECTION = {attr: name for name, (attr, _, _) in SECTIONS.items()}


class RecordingProject:
    """A read-only view of a :class:`Project` that notes every ``section.key`` read.

    ``read`` maps ``"section.key"`` to the value read. Anything else (``sources``,
    ``source()``, ``moving_mass()``) passes through.
    """

    def __init__(self, project: Project) -> None:
        object.__setattr__(self, "_project", project)
        object.__setattr__(self, "read", {})

    def __getattr__(self, name: str) -> Any:
        value = getattr(self._project, name)
        if name in _ATTR_TO_SECTION:
            return _SectionView(value, _ATTR_TO_SECTION[name], self.read)
        return value

    def friction(self, loaded: bool) -> Any:
        return getattr(self, "friction_loaded" if loaded else "friction_unloaded")

    def controller(self, loaded: bool) -> Any:
        return getattr(self, "controller_loaded" if loaded else "controller_unloaded")

    def section(self, name: str) -> Any:
        return getattr(self, SECTIONS[name][0])

    def moving_mass(self, loaded: bool) -> float:
        return self.plant.m_p + (self.plant.m_L if loaded else 0.0)


def reading(project: Project) -> RecordingProject:
    """A view of ``project`` that notes what is read (``.read``).

    Parameters
    ----------
    project : Project
        The project to view (not changed).

    Returns
    -------
    RecordingProject
        A read-only view; its ``read`` maps each ``"section.key"`` looked up to its value
        (SI).
    """
    return RecordingProject(project)


def records_reads(func: Callable) -> Callable:
    """Decorate a workflow ``*_file(log, project, ...)``: the :class:`~epid.workflow.Run`
    it returns then has ``read``, the ``{"section.key": value}`` it read from the project.

    Parameters
    ----------
    func : Callable
        A ``*_file(log, project, ...)`` function that returns a :class:`~epid.workflow.Run`.

    Returns
    -------
    Callable
        ``func`` called with a :func:`reading` view of the project, its Run's ``read`` set
        to what it read.
    """

    @functools.wraps(func)
    def wrapper(log: Any, project: Project, *args: Any, **kwargs: Any) -> Any:
        view = reading(project)
        run = func(log, view, *args, **kwargs)
        return dataclasses.replace(run, read=dict(view.read))

    return wrapper


def sources_of(project: Project, *keys: tuple[str, str, str]) -> str:
    """The source of one table row that shows several values, each ``(label, section,
    key)``: the one source when they share it, else ``"label: source; ..."`` (the export
    README's "F_s / F_c" row: F_s from breakaway, F_c from friction).

    Parameters
    ----------
    project : Project
        The project whose ``[sources]`` are looked up.
    *keys : tuple[str, str, str]
        ``(label, section, key)`` of each value the row shows.

    Returns
    -------
    str
        The shared source, or ``"label: source; ..."``.
    """
    found = [(label, project.source(section, key)) for label, section, key in keys]
    if len({src for _, src in found}) == 1:
        return found[0][1]
    return "; ".join(f"{label}: {src}" for label, src in found)


def _unit(name: str) -> str:
    section, _, key = name.rpartition(".")
    return {f.name: f.metadata["unit"] for f in fields(SECTIONS[section][1])}[key]


def _shown(name: str, value: float) -> str:
    from epid.units import to_display

    v, unit = to_display(value, _unit(name))
    return f"{v:.6g} {unit}".rstrip()


def took_lines(
    project: Project, read: Mapping[str, float], written: Iterable[str] = ()
) -> list[str]:
    """Lines saying what a command took from the project and from where, one per origin.

    ``written`` (``"section.key"`` or a whole ``"section"``) are left out: what a command
    writes is its result, even when it read the old value as a starting point.

    Parameters
    ----------
    project : Project
        The project read; gives each value's source.
    read : Mapping[str, float]
        ``{"section.key": value}`` (SI) the command read (a Run's ``read``).
    written : Iterable[str]
        ``"section.key"`` or ``"section"`` names to leave out.

    Returns
    -------
    list[str]
        ``"took a = v unit, ... from the project (origin)"``, one per origin, the values in
        engineering units.
    """
    skip = set(written)
    groups: dict[str, list[str]] = {}
    for name, value in read.items():
        section, _, key = name.rpartition(".")
        if name in skip or section in skip:
            continue
        origin = project.source(section, key)
        groups.setdefault(origin, []).append(f"{name} = {_shown(name, value)}")
    return [f"took {', '.join(v)} from the project ({origin})" for origin, v in groups.items()]


# ------------------------------------------------------------------------------ records


def format_record(outputs: Mapping[str, float], inputs: Mapping[str, float]) -> str:
    """``"K = v, ... <- section.key = v, ..."`` (repr floats: exact round trip).

    Parameters
    ----------
    outputs : Mapping[str, float]
        The values the command wrote, by key (SI).
    inputs : Mapping[str, float]
        The values it read, by ``"section.key"`` (SI); written sorted.

    Returns
    -------
    str
        The record's text, as :func:`parse_record` reads it.
    """
    left = ", ".join(f"{k} = {float(v)!r}" for k, v in outputs.items())
    right = ", ".join(f"{k} = {float(v)!r}" for k, v in sorted(inputs.items()))
    return f"{left} <- {right}"


def parse_record(text: str) -> tuple[dict[str, float], dict[str, float]] | None:
    """The (outputs, inputs) of a record, or None if the text is not one.

    Parameters
    ----------
    text : str
        A ``[sources]`` value.

    Returns
    -------
    tuple[dict[str, float], dict[str, float]] | None
        ``(outputs, inputs)``, or None when ``text`` has no `` <- `` or a pair is malformed.
    """
    left, arrow, right = text.partition(" <- ")
    if not arrow:
        return None

    def pairs(part: str) -> dict[str, float]:
        out = {}
        for item in part.split(", "):
            if not item.strip():
                continue
            k, eq, v = item.partition(" = ")
            if not eq:
                raise ValueError(item)
            out[k.strip()] = float(v)
        return out

    try:
        return pairs(left), pairs(right)
    except ValueError:
        return None


def same_value(a: float, b: float) -> bool:
    """Whether ``a`` and ``b`` are the same value: equal, or within 1e-9 of each other (a
    repr round trip is exact; a record holds the values as repr writes them).

    Parameters
    ----------
    a, b : float
        Two values in one unit.

    Returns
    -------
    bool
        The same to 1e-9, relative.
    """

    return a == b or math.isclose(a, b, rel_tol=_REL, abs_tol=0.0)


def _moved(was: float, now: float) -> bool:
    """An input changed by more than :data:`STALE_REL` of its value."""
    return not (was == now or math.isclose(was, now, rel_tol=STALE_REL, abs_tol=0.0))


def with_records(
    project: Project,
    updates: Mapping[str, Mapping[str, float]],
    command: str,
    read: Mapping[str, float] | None,
) -> Project:
    """``project`` with a ``"section@command"`` record per updated section: the values
    written and what was read (less what was written). No record when nothing was read.

    Parameters
    ----------
    project : Project
        The project, its sections already updated.
    updates : Mapping[str, Mapping[str, float]]
        Section -> key -> value (SI) the command wrote.
    command : str
        The command's name in the record's key (``"fit-step"``).
    read : Mapping[str, float] | None
        ``{"section.key": value}`` the command read; None or empty: no record.

    Returns
    -------
    Project
        ``project`` with the records in its ``[sources]`` (as given when nothing but the
        written values was read).
    """
    if not read:
        return project
    written = {f"{s}.{k}" for s, vals in updates.items() for k in vals}
    inputs = {k: v for k, v in read.items() if k not in written}
    if not inputs:
        return project
    entries = {f"{s}@{command}": format_record(vals, inputs) for s, vals in updates.items()}
    return project.with_sources(entries)


@dataclass(frozen=True)
class Change:
    """A value a record read, then (``was``) and now (``now``)."""

    name: str
    was: float
    now: float

    def text(self) -> str:
        return f"{self.name} {_shown(self.name, self.was)} -> {_shown(self.name, self.now)}"


@dataclass(frozen=True)
class Stale:
    """Values of ``section`` written by ``command`` from inputs that have changed since."""

    section: str
    command: str
    keys: tuple[str, ...]
    changes: tuple[Change, ...]

    def text(self) -> str:
        keys = ", ".join(f"{self.section}.{k}" for k in self.keys)
        what = "; ".join(c.text() for c in self.changes)
        return (
            f"{keys}: identified by epid {self.command} from values that changed since "
            f"({what}); run epid {self.refresh} again"
        )

    @property
    def refresh(self) -> str:
        """The command line that identifies the values again (``--loaded`` for a loaded
        section: ``breakaway --loaded --save``)."""
        loaded = " --loaded" if self.section.endswith(".loaded") else ""
        return f"{self.command}{loaded} --save"


def changes_since(project: Project, inputs: Mapping[str, float]) -> tuple[Change, ...]:
    """The inputs of a record that moved since it was written: each beyond
    :data:`STALE_REL` of its value (:func:`_moved`); keys the project no longer has are left
    out.

    Parameters
    ----------
    project : Project
        The project now.
    inputs : Mapping[str, float]
        ``{"section.key": value}`` as the record read them (SI).

    Returns
    -------
    tuple[Change, ...]
        One per moved input: its name, the value read and the value now.
    """

    out = []
    for name, was in inputs.items():
        try:
            now = project.value(name)
        except (KeyError, AttributeError):
            continue
        if _moved(was, now):
            out.append(Change(name, was, now))
    return tuple(out)


def stale_values(project: Project) -> list[Stale]:
    """Every saved value identified from inputs that have changed since it was saved.

    Parameters
    ----------
    project : Project
        The project whose ``"section@command"`` records are checked.

    Returns
    -------
    list[Stale]
        One per record that still speaks for at least one value and has an input moved by
        more than :data:`STALE_REL`, in the order of the record keys.
    """
    out = []
    for key, text in sorted(project.sources.items()):
        section, at, command = key.partition("@")
        parsed = parse_record(text) if at else None
        if parsed is None or section not in SECTIONS:
            continue
        outputs, inputs = parsed
        sec = project.section(section)
        keys = tuple(
            k
            for k, v in outputs.items()
            if hasattr(sec, k) and same_value(float(getattr(sec, k)), v)
        )
        changes = changes_since(project, inputs)
        if keys and changes:
            out.append(Stale(section, command, keys, changes))
    return out
