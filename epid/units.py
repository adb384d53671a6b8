"""Units: SI base units for storage and ``--json``, the paper's engineering units for people.

Every physical number inside epid is in SI (s, m, kg, N, Pa, V). Human output converts
with :func:`to_display`, which knows the paper's engineering units (MPa, mm, ...). The units
a log may be written in are :mod:`epid.logs`' concern.
Unit strings are plain ASCII (``"Pa/V"``, ``"N*s/m"``) so they survive any terminal.

One display unit and one precision per quantity, wherever it is shown (tables, figures, the
report, the C README; issue 22, part 5):

- a quantity whose unit is not the one of its SI unit's row here has its own
  (:data:`QUANTITY_DISPLAY`: the dead time theta in ms, everywhere);
- a value has 4 significant digits (:func:`fmt`), a standard error 2 (:func:`fmt_error`);
- an interval is printed at the precision that shows its width (:func:`fmt_interval`:
  ``K_p 0.22000 [0.21992, 0.22008]``, not ``0.22 [0.2199, 0.2201]``);
- a quantised value to its step (:func:`fmt_step`: a position read in ADC counts of
  0.244 mm has 2 decimals in mm, not 4).

tests/test_output_units.py walks the outputs of the shipped chain and fails on a quantity
shown in two units.
"""

from __future__ import annotations

import math

__all__ = [
    "DISPLAY",
    "QUANTITY_DISPLAY",
    "display_unit",
    "fmt",
    "fmt_error",
    "fmt_interval",
    "fmt_step",
    "quantity_of",
    "show",
    "show_many",
    "to_display",
]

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


#: quantity -> (SI unit, display unit, factor): the quantities whose display unit is not
#: their SI unit's row of :data:`DISPLAY` (theta, about 10 ms, would be 0.009831 s)
QUANTITY_DISPLAY: dict[str, tuple[str, str, float]] = {
    "theta": ("s", "ms", 1e3),
    # a loop's delay margin (tune's table, the linear loop check, the Bode figure's DM)
    "delay": ("s", "ms", 1e3),
}


def quantity_of(label: str) -> str:
    """The quantity a table's label names: its first word, without a dotted section
    (``pressure.theta`` and ``theta (valve dead time)`` are ``theta``)."""
    word = label.split(maxsplit=1)[0] if label.strip() else ""
    return word.rsplit(".", 1)[-1].rstrip(",;:")


def to_display(value: float, si_unit: str, quantity: str | None = None) -> tuple[float, str]:
    """Convert ``value`` in ``si_unit`` to the paper's engineering unit (that of
    ``quantity`` in :data:`QUANTITY_DISPLAY` if it has its own).

    Unknown units pass through unchanged, so a ``raw`` fit keeps its own units.
    """
    own = QUANTITY_DISPLAY.get(quantity or "")
    if own is not None and own[0] == si_unit:
        return value * own[2], own[1]
    unit, factor = DISPLAY.get(si_unit, (si_unit, 1.0))
    return value * factor, unit


def display_unit(si_unit: str, quantity: str | None = None) -> str:
    """The engineering unit that :func:`to_display` would use for ``si_unit``."""
    return to_display(1.0, si_unit, quantity)[1]


def fmt(value: float, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits, without trailing zeros; fixed point
    from 1e-3 to 1e6 (``35.23``, ``0.009831``, ``598.1``, ``65536``), else ``3.845e-05``."""
    if not math.isfinite(value):
        return str(value)
    a = abs(value)
    if a == 0:
        return "0"
    if a < 1e-3 or a >= 1e6:
        return f"{value:.{digits}g}"
    if a >= 10**digits:
        return f"{value:.0f}"
    return f"{value:.{digits}g}"


def fmt_error(value: float) -> str:
    """A standard error: 2 significant digits (``0.00055``, ``0.21``)."""
    return fmt(value, 2)


def _decimals(x: float, digits: int) -> int:
    """Decimals that show ``x`` with ``digits`` significant digits (none below 0)."""
    return max(0, digits - 1 - math.floor(math.log10(abs(x))))


def fmt_interval(value: float, lo: float, hi: float, digits: int = 3) -> tuple[str, str, str]:
    """``value``, ``lo``, ``hi`` at one precision that shows the interval's width with 2
    significant digits, and the value with ``digits`` if that needs at most one decimal
    more: ``(0.22000, 0.21992, 0.22008)``, ``(24.5, 16.4, 28.6)``, ``(9.83, 9.05, 10.61)``.
    """
    width = hi - lo
    if not all(math.isfinite(x) for x in (value, lo, hi)) or width <= 0:
        return fmt(value), fmt(lo), fmt(hi)
    dec = _decimals(width, 2)
    if value != 0:
        dec = max(dec, min(_decimals(value, digits), dec + 1))
    dec = min(dec, 12)
    return tuple(f"{x:.{dec}f}" for x in (value, lo, hi))  # type: ignore[return-value]


def fmt_step(value: float, step: float) -> str:
    """A value quantised to ``step`` (both in one unit), at the decimals that show the step
    with 2 significant digits: one ADC count of 0.244 mm gives ``7.42`` (not ``7.4219``)."""
    if not (math.isfinite(value) and math.isfinite(step)) or step <= 0:
        return fmt(value)
    return f"{value:.{_decimals(step, 2)}f}"


def show(value: float, si_unit: str, quantity: str | None = None, digits: int = 4) -> str:
    """``value`` (SI) as a person reads it: ``9.831 ms``, ``35.23 N``, ``0.22 MPa/V``."""
    shown, unit = to_display(value, si_unit, quantity)
    text = fmt(shown, digits)
    return f"{text} {unit}" if unit else text


def show_many(
    values: list[float] | tuple[float, ...],
    si_unit: str,
    sep: str = " / ",
    quantity: str | None = None,
) -> str:
    """Values of one unit side by side: ``35.23 / 24.5 N``, ``1.096 .. 3.179 V``."""
    shown = [to_display(v, si_unit, quantity) for v in values]
    unit = shown[0][1] if shown else display_unit(si_unit, quantity)
    text = sep.join(fmt(v) for v, _ in shown)
    return f"{text} {unit}" if unit else text
