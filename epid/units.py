"""Units: SI base units for storage and ``--json``, the paper's engineering units for people.

Every physical number inside epid is in SI (s, m, kg, N, Pa, V). Human output converts
with :func:`to_display`, which knows the paper's engineering units (MPa, mm, ...). The units
a log may be written in are :mod:`epid.logs`' concern.
Unit strings are plain ASCII (``"Pa/V"``, ``"N*s/m"``) so they survive any terminal.
"""

from __future__ import annotations

# SI unit -> (display unit, factor such that display = factor * SI)
DISPLAY: dict[str, tuple[str, float]] = {
    "Pa": ("MPa", 1e-6),
    "Pa/V": ("MPa/V", 1e-6),
    "m": ("mm", 1e3),
    "m/s": ("mm/s", 1e3),
    "m/V": ("mm/V", 1e3),
    "m/(V*s)": ("mm/(V*s)", 1e3),
    "m^2": ("mm^2", 1e6),
    "m^3": ("cm^3", 1e6),
    "N": ("N", 1.0),
    "V": ("V", 1.0),
    "s": ("s", 1.0),
    "s^2": ("s^2", 1.0),
    "kg": ("kg", 1.0),
    "N*s/m": ("N*s/m", 1.0),
    "kg/(s*Pa*V)": ("kg/(s*Pa*V)", 1.0),
    "V/count": ("mV/count", 1e3),
    "count/V": ("count/V", 1.0),
    "V/m": ("V/m", 1.0),
    "V/Pa": ("V/MPa", 1e6),
    "1": ("", 1.0),
    "%": ("%", 1.0),
    "1/s": ("1/s", 1.0),
    "V/V": ("V/V", 1.0),
    "rad": ("deg", 57.29577951308232),
    "rad/s": ("rad/s", 1.0),
    "dB": ("dB", 1.0),
}


def to_display(value: float, si_unit: str) -> tuple[float, str]:
    """Convert ``value`` in ``si_unit`` to the paper's engineering unit.

    Unknown units pass through unchanged, so a ``raw`` fit keeps its own units.
    """
    unit, factor = DISPLAY.get(si_unit, (si_unit, 1.0))
    return value * factor, unit


def display_unit(si_unit: str) -> str:
    """The engineering unit that :func:`to_display` would use for ``si_unit``."""
    return DISPLAY.get(si_unit, (si_unit, 1.0))[0]
