"""The project file's text, written with tomlkit: the edit of a save (only what changed,
everything else of the user's file kept) and a new file (what is not a default, or every
key for ``epid params --init``)."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from epid.params import SECTIONS, Project, follows_default, parameter_range

__all__ = ["apply_changes", "dumps_project", "key_comment", "new_project_text", "project_changes"]


def key_comment(section: str, key: str) -> str:
    """The comment written beside a key: unit, meaning and plausible range.

    Parameters
    ----------
    section : str
        The section (``"plant"``, ``"friction.loaded"`` ...).
    key : str
        A key of that section.

    Returns
    -------
    str
        ``"<SI unit>: <meaning>; range <lo .. hi>"``.
    """
    meta = {f.name: f.metadata for f in fields(SECTIONS[section][1])}[key]
    return f"{meta['unit']}: {meta['doc']}; range {parameter_range(section, key)[2]}"


def project_changes(project: Project) -> dict[str, Any]:
    """What ``project`` changed relative to what was read: values, sources and columns.

    Parameters
    ----------
    project : Project
        The project; its ``base`` is what was read (None: the defaults).

    Returns
    -------
    dict[str, Any]
        ``{"values": {"section.key": SI value}, "sources": {...}, "columns": {...},
        "units": {...}}``: the changed or newly sourced values, the changed sources and
        column map entries (what :func:`apply_changes` writes).
    """
    base = project.base if project.base is not None else Project()
    values: dict[str, float] = {}
    for name, (attr, cls, _) in SECTIONS.items():
        new, old = getattr(project, attr), getattr(base, attr)
        for f in fields(cls):
            key = f"{name}.{f.name}"
            moved = getattr(new, f.name) != getattr(old, f.name)
            resourced = project.sources.get(key) != base.sources.get(key)
            if moved and key not in project.sources and follows_default(new, f.name):
                continue  # F_c following F_s: the file's F_s gives it back
            if moved or (resourced and key in project.sources):
                values[key] = float(getattr(new, f.name))
    sources = {k: v for k, v in project.sources.items() if base.sources.get(k) != v}
    columns = {k: v for k, v in project.columns.items() if base.columns.get(k) != v}
    units = {k: v for k, v in project.column_units.items() if base.column_units.get(k) != v}
    return {"values": values, "sources": sources, "columns": columns, "units": units}


def _table(doc: Any, dotted: str, *, comment: str | None = None) -> Any:
    """The table ``dotted`` ("plant", "friction.loaded") of a tomlkit document, created when
    missing: at the end, before ``[sources]`` (a new sub-table after its siblings)."""
    import tomlkit

    node = doc
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        if part not in node:
            last = i == len(parts) - 1
            t = tomlkit.table(is_super_table=not last)
            if last and comment:
                t.comment(comment)
            if i == 0 and part != "sources" and "sources" in doc:
                sources = doc["sources"]  # a new section goes before [sources], kept last
                doc.remove("sources")
                doc.add(part, t)
                doc.add("sources", sources)
            else:
                node.add(part, t)
        node = node[part]
    return node


def _set(table: Any, key: str, value: Any, comment: str | None) -> None:
    """Set ``key``, keeping an existing key's comment and place; a new key gets ``comment``."""
    import tomlkit
    import tomlkit.items

    if key in table:
        old = table[key]
        item = tomlkit.item(value)
        trivia = getattr(old, "trivia", None)
        if trivia is not None and hasattr(item, "trivia"):
            item.trivia.comment = trivia.comment
            item.trivia.comment_ws = trivia.comment_ws
            item.trivia.indent = trivia.indent
        table[key] = item
        return
    item = tomlkit.item(value)
    if comment and not isinstance(table, tomlkit.items.InlineTable):
        item.comment(comment)
    table[key] = item


def apply_changes(doc: Any, changes: dict[str, Any]) -> None:
    """Write ``changes`` into the tomlkit document, leaving everything else as it is.

    Parameters
    ----------
    doc : tomlkit.TOMLDocument
        The parsed project file, edited in place.
    changes : dict[str, Any]
        What :func:`project_changes` gives.
    """
    for full, value in changes["values"].items():
        section, _, key = full.rpartition(".")
        _set(_table(doc, section), key, value, key_comment(section, key))
    if changes["columns"] or changes["units"]:
        cols = _table(doc, "columns")
        for role, col in changes["columns"].items():
            _set(cols, role, col, None)
        if changes["units"]:
            units = _table(doc, "columns.units")
            for role, unit in changes["units"].items():
                _set(units, role, unit, None)
    if changes["sources"]:
        src = _table(doc, "sources", comment="where each value came from (written by epid)")
        for k in sorted(changes["sources"]):
            _set(src, k, changes["sources"][k], None)


def new_project_text(project: Project) -> str:
    """A new project file holding only what is not a default: the values the project read
    from a file, those a command identified, and those that differ from the default.

    Parameters
    ----------
    project : Project
        The values (SI), sources and column map to write.

    Returns
    -------
    str
        The file's text (TOML), two header comments first, each new key with its
        :func:`key_comment`.
    """
    import tomlkit

    doc = tomlkit.document()
    doc.add(tomlkit.comment("epid project file: values in SI units, keys are the paper's symbols."))
    doc.add(tomlkit.comment("Keys not written here take the paper's defaults ('epid params')."))
    default = Project()
    changes: dict[str, Any] = {"values": {}, "sources": dict(project.sources),
                               "columns": dict(project.columns),
                               "units": dict(project.column_units)}  # fmt: skip
    for name, (attr, cls, _) in SECTIONS.items():
        obj, ref = getattr(project, attr), getattr(default, attr)
        for f in fields(cls):
            key = f"{name}.{f.name}"
            v = getattr(obj, f.name)
            kept = key in project.in_file or key in project.sources
            if kept or (v != getattr(ref, f.name) and not follows_default(obj, f.name)):
                changes["values"][key] = float(v)
    apply_changes(doc, changes)
    return tomlkit.dumps(doc)


#: The first lines of a file of every key (``epid params --init``).
_HEADER = (
    "epid project file: values in SI units, keys are the paper's symbols.",
    "'epid params' shows each value in engineering units with its source.",
)
#: The column of a key's comment in such a file: after ``key = value`` padded to 24.
_VALUE_WIDTH = 24


def dumps_project(project: Project) -> str:
    """The complete project file as TOML text, one commented key per line (every key).

    Parameters
    ----------
    project : Project
        The values (SI) and sources to write.

    Returns
    -------
    str
        The file: the header comments, one ``[section]`` a block with every key and its
        comment (unit, meaning, range) beside it, then ``[columns]`` and ``[sources]``
        when the project has them.
    """
    import tomlkit

    doc = tomlkit.document()
    for line in _HEADER:
        doc.add(tomlkit.comment(line))
    for name, (attr, cls, _) in SECTIONS.items():
        obj, table = getattr(project, attr), _table(doc, name)
        for f in fields(cls):
            item = tomlkit.item(float(getattr(obj, f.name)))
            item.comment(key_comment(name, f.name))
            item.trivia.comment_ws = " " * max(1, _VALUE_WIDTH + 1 - len(item.as_string()))
            table.add(f.name, item)
    if project.columns or project.column_units:
        columns = _table(doc, "columns")
        for role, col in project.columns.items():
            columns.add(role, col)
        if project.column_units:
            units = _table(doc, "columns.units")
            for role, unit in project.column_units.items():
                units.add(role, unit)
    if project.sources:
        sources = _table(doc, "sources")
        for k in sorted(project.sources):
            sources.add(k, project.sources[k])
    return tomlkit.dumps(doc)
