"""``epid-run.toml``: which log in a folder is which experiment (the input of ``epid run``).

Example::

    # epid-run.toml
    [calibration]
    file = "calibration.csv"          # reference pressure p_ref and transducer voltage u_p

    [step]
    file = "step.csv"
    columns = { u = "u_A", p = "up_A" }   # optional: role = column name or 0-based index
    units = { p = "V" }                   # optional: role = unit

    [sweep]
    file = "sweep.csv"
    valve = "A"                       # which valve was swept (default A)

    [ramp]
    file = "ramp.csv"                 # unloaded breakaway ramps

    [ramp_loaded]
    file = "ramp_loaded.csv"          # the same with the load on the slider

    [friction]
    file = "friction.csv"             # constant-velocity moves with a load cell
    loaded = false

Every section is optional: a missing experiment is skipped with a note and the chain uses
the project's values (the paper's defaults) for what it would have identified.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from epid.errors import DataError

MANIFEST = "epid-run.toml"
EXPERIMENTS = ("calibration", "step", "sweep", "ramp", "ramp_loaded", "friction")
_KEYS = {"file", "columns", "units", "valve", "loaded"}


@dataclass(frozen=True)
class Entry:
    """One experiment's log and how to read it."""

    experiment: str
    file: Path
    columns: dict[str, str | int] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    valve: str = "A"
    loaded: bool = False


@dataclass(frozen=True)
class Manifest:
    folder: Path
    entries: dict[str, Entry]

    def get(self, experiment: str) -> Entry | None:
        return self.entries.get(experiment)


def default_manifest_text() -> str:
    """The manifest of the shipped logs (the demo writes it beside them)."""
    return (
        "# epid-run.toml: which log is which experiment (see 'epid run --help')\n"
        '[calibration]\nfile = "calibration.csv"\n\n'
        '[step]\nfile = "step.csv"\ncolumns = { u = "u_A", p = "up_A" }\n\n'
        '[sweep]\nfile = "sweep.csv"\nvalve = "A"\n\n'
        '[ramp]\nfile = "ramp.csv"\n\n'
        '[ramp_loaded]\nfile = "ramp_loaded.csv"\n\n'
        '[friction]\nfile = "friction.csv"\nloaded = false\n'
    )


def load_manifest(folder: Path) -> Manifest:
    """Read ``folder/epid-run.toml``, checking every key; files must exist."""
    folder = Path(folder)
    path = folder / MANIFEST
    if not folder.is_dir():
        raise DataError(f"{folder}: not a folder of logs")
    if not path.exists():
        raise DataError(
            f"{path}: no manifest; write one naming each log (see 'epid run --help' for an example)"
        )
    if not path.is_file():
        raise DataError(f"{path} is not a file; the manifest must be a TOML file of that name")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    entries: dict[str, Entry] = {}
    for name, body in data.items():
        if name not in EXPERIMENTS:
            raise DataError(f"{path}: unknown experiment [{name}]; known: {', '.join(EXPERIMENTS)}")
        if not isinstance(body, dict) or "file" not in body:
            raise DataError(f'{path}: [{name}] needs file = "LOG.csv"')
        extra = set(body) - _KEYS
        if extra:
            raise DataError(
                f"{path}: [{name}] has unknown key(s) {', '.join(sorted(extra))}; "
                f"known: {', '.join(sorted(_KEYS))}"
            )
        if not isinstance(body["file"], str):
            raise DataError(f'{path}: [{name}] file must be a text, file = "LOG.csv"')
        f = folder / body["file"]
        if not f.exists():
            raise DataError(f"{path}: [{name}] file {f} does not exist")
        if not f.is_file():
            raise DataError(f"{path}: [{name}] file {f} is not a file")
        cols = body.get("columns", {})
        units = body.get("units", {})
        if not isinstance(cols, dict) or not isinstance(units, dict):
            raise DataError(f"{path}: [{name}] columns and units must be tables (role = value)")
        for role, value in cols.items():
            if isinstance(value, bool) or not isinstance(value, str | int):
                raise DataError(
                    f"{path}: [{name}] columns.{role} = {value!r}: give a column name "
                    f'("u_A") or a 0-based index (3)'
                )
        for role, value in units.items():
            if not isinstance(value, str):
                raise DataError(
                    f'{path}: [{name}] units.{role} = {value!r}: give a unit as text ("V", "bar")'
                )
        valve = str(body.get("valve", "A")).upper()
        if valve not in ("A", "B"):
            raise DataError(f'{path}: [{name}] valve must be "A" or "B"')
        loaded = body.get("loaded", name == "ramp_loaded")
        if not isinstance(loaded, bool):
            raise DataError(f"{path}: [{name}] loaded must be true or false")
        entries[name] = Entry(
            name, f, dict(cols), {k: str(v) for k, v in units.items()}, valve, loaded
        )
    return Manifest(folder, entries)
