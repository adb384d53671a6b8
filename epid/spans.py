"""The converters' spans a project must fit (issue 23): the position sensor over the
stroke within the laws' 12-bit ADC, and the laws' 12-bit DAC up to the valve's full drive.

Pure checks on a project's ``[plant]`` and ``[valve]`` values (anything with their
attributes: :class:`epid.params.Plant`, :class:`epid.params.Valve`), raising one
:class:`~epid.errors.DataError` line that names the keys, their product and what to do.
The fixes it suggests come from the caller (``fixes(way, limits, fallback)``:
:func:`epid.params` words each key's limit that lies in its own range), so this module
does not import the project model. :mod:`epid.params` runs them on every load and update.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from epid.errors import DataError
from epid.laws.common import ADC_MAX, COUNT_LENGTH_MAX, DAC_MAX, STROKE_COUNT_MAX, U_MAX

__all__ = ["SPAN_MIN", "ceil4", "check_dac_span", "check_sensor_span", "dac_needed", "floor4"]

#: ``fixes(way, limits, fallback)``: ``"raise K_m to at least 1.042 V/m or ..."``, each
#: key's limit in ``limits`` ("raise"/"lower") that lies in its own range, else ``way`` +
#: ``fallback``.
Fixes = Callable[..., str]


#: The fewest ADC counts the stroke may span. The adaptive and combined laws' windows are
#: counts (HOLD is left 2.5 counts from the target, its window grows to 4): on a 10 mm
#: stroke at 12 counts their faults check finds no frozen-ADC fault (a reference 20 % of
#: the stroke away is inside the window), at 4 no jump phase at all; from 16 every law's
#: back-to-back sequences and fault cases are built, and every check but accuracy passes
#: (issue 23, measured on 4 .. 128 counts). The paper's rig has 2048; 16 counts are 4
#: bits, below any converter of a rig.
SPAN_MIN = 16


def floor4(x: float) -> float:
    """``x`` > 0 rounded down to 4 significant digits (a limit a user can type).

    Parameters
    ----------
    x : float
        A positive value.

    Returns
    -------
    float
        ``x`` rounded down to 4 significant digits.
    """
    unit = 10.0 ** (math.floor(math.log10(x)) - 3)
    return math.floor(x / unit) * unit


def ceil4(x: float) -> float:
    """``x`` > 0 rounded up to 4 significant digits.

    Parameters
    ----------
    x : float
        A positive value.

    Returns
    -------
    float
        ``x`` rounded up to 4 significant digits.
    """
    unit = 10.0 ** (math.floor(math.log10(x)) - 3)
    return math.ceil(x / unit) * unit


def check_sensor_span(obj: Any, section: str, where: str, fixes: Fixes) -> None:
    """The position sensor over the stroke fits the laws' 12-bit ADC: the stroke spans
    :data:`SPAN_MIN` .. ``STROKE_COUNT_MAX`` (4093) counts, stroke K_m K_AD. A wider sensor
    reads only a part of the stroke, and its end at or beyond the rail (4095: the rail
    fault; 4094 reads beyond the stroke, the range fault): the law cannot hold a position
    there, and the checks' scenarios read beyond the ADC (issue 23: a 10 m stroke at 20 V/m
    and 204.8 count/V spans 40960 counts; the faults check, back-to-back and cppcheck
    failed). The paper's rig: 2048 counts. One count, 1 / (K_m K_AD), is at most
    :data:`~epid.laws.common.COUNT_LENGTH_MAX` (15 mm): what fails on a coarse sensor is
    the count's length against the laws' zones in metres, not the counts over the stroke
    (10 m at 0.5 V/m and 40 count/V is 200 counts of 50 mm).

    Parameters
    ----------
    obj : Plant
        The ``[plant]`` values (stroke [m], K_m [V/m], K_AD [count/V]).
    section : str
        The section's name in the message (``"plant"``).
    where : str
        The file (or source) the message names.
    fixes : Fixes
        Words the limits of the keys that fit (``epid.params``).

    Raises
    ------
    DataError
        The span outside :data:`SPAN_MIN` .. STROKE_COUNT_MAX counts, or a count longer than
        COUNT_LENGTH_MAX.
    """
    stroke, K_m, K_AD = obj.stroke, obj.K_m, obj.K_AD
    n = stroke * K_m * K_AD
    product = (f"{where}: [{section}] stroke x K_m x K_AD = {stroke:g} m x {K_m:g} V/m x "
               f"{K_AD:g} count/V = {n:.6g} counts")  # fmt: skip
    if n < SPAN_MIN:
        fixes = fixes("raise", {"K_m": SPAN_MIN / (stroke * K_AD),
                       "K_AD": SPAN_MIN / (stroke * K_m),
                       "stroke": SPAN_MIN / (K_m * K_AD)})  # fmt: skip
        raise DataError(
            f"{product}, fewer than the {SPAN_MIN} the laws need over the stroke (one "
            f"count is {1e3 / (K_m * K_AD):.4g} mm); {fixes}"
        )
    count = 1.0 / (K_m * K_AD)
    if count > COUNT_LENGTH_MAX:
        per_m = 1.0 / COUNT_LENGTH_MAX  # counts a metre
        fixes = fixes("raise", {"K_m": per_m / K_AD, "K_AD": per_m / K_m})
        raise DataError(
            f"{where}: [{section}] K_m x K_AD = {K_m:g} V/m x {K_AD:g} count/V = "
            f"{K_m * K_AD:.6g} counts a metre: one count is {1e3 * count:.5g} mm, longer "
            f"than the {1e3 * COUNT_LENGTH_MAX:g} mm the laws resolve (the improved law's "
            f"creep zone holds no count); {fixes}"
        )
    top = STROKE_COUNT_MAX
    if n > top:
        fixes = fixes("lower", {"K_m": top / (stroke * K_AD),
                       "K_AD": top / (stroke * K_m), "stroke": top / (K_m * K_AD)})  # fmt: skip
        raise DataError(
            f"{product}, more than the 12-bit position ADC reads: the stroke must read at "
            f"most {top} counts (a reading above is a fault: beyond the stroke, or the rail "
            f"at {ADC_MAX}); {fixes}"
        )


def dac_needed(valve: Any) -> float:
    """The command [V] the laws' 12-bit DAC must reach: the valve's full drive ``u_hi``,
    at most the valves' 5 V input (:data:`~epid.laws.common.U_MAX`: no law writes more,
    :func:`~epid.laws.common.dac_limit`).

    Parameters
    ----------
    valve : Valve
        The ``[valve]`` values (u_hi [V]).

    Returns
    -------
    float, V
        min(u_hi, U_MAX).
    """
    return min(valve.u_hi, U_MAX)


def check_dac_span(plant: Any, valve: Any, where: str, fixes: Fixes) -> None:
    """The laws' 12-bit DAC reaches the valve's full drive: DAC_MAX K_DA >= ``u_hi`` (at
    most 5 V, :func:`dac_needed`). Every law commands within u_lo .. u_hi: the paper's I-PD
    clamps its command there, the improved law's creep pulse and brake are u_hi, and the
    adaptive laws' full drive F_max is the pressure at u_hi; a DAC whose 4095 counts are
    less writes every stronger command as its top count (issue 23: a 16-bit DAC's 1.526e-4
    V/count gives 0.62 V, below u_lo = 1.1 V, so every command is the same count and the
    piston never moves). Measured on the paper's drive, every law (README): the top at
    0.62, 1.19 and 2.05 V fails accuracy by 12 to 258 mm while the other checks pass (the
    C and the reference clamp alike). The other end, a coarse DAC, is not refused: K_DA =
    1 V/count (5 counts up to 5 V, 0.22 MPa a count) breaks no check but accuracy.

    Parameters
    ----------
    plant : Plant
        The ``[plant]`` values (K_DA [V/count]).
    valve : Valve
        The ``[valve]`` values (u_lo, u_hi [V]).
    where : str
        The file (or source) the message names.
    fixes : Fixes
        Words the limits of K_DA that fit (``epid.params``).

    Raises
    ------
    DataError
        DAC_MAX K_DA below :func:`dac_needed`.
    """
    top = DAC_MAX * plant.K_DA
    need = dac_needed(valve)
    if top >= need:
        return
    if valve.u_hi <= U_MAX:
        what = f"the valve's u_hi = {valve.u_hi:g} V"
    else:
        what = f"the valves' {U_MAX:g} V input (u_hi = {valve.u_hi:g} V is above it)"
    fixes = fixes("raise", {"K_DA": need / DAC_MAX}, "K_DA")
    u_fix = floor4(top)
    if valve.u_lo < u_fix and valve.u_hi <= U_MAX:
        fixes += f", or lower [valve] u_hi to at most {u_fix:g} V"
    raise DataError(
        f"{where}: [plant] K_DA x {DAC_MAX} = {plant.K_DA:g} V/count x {DAC_MAX} counts = "
        f"{top:.4g} V, below {what}: the laws' 12-bit DAC cannot write their full drive "
        f"(every command above {top:.4g} V comes out as its top count); {fixes}"
    )
