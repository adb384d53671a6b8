"""The C of the improved law: the paper's I-PD's constants (:mod:`epid.laws.paper.c_values`)
and the improved law's, its template values (``LAW_IMPROVED`` 1 in the paper's
``ctrl.h`` / ``ctrl.c``), README rows and what its C can hold.

The sources in the C and the README name the defaults ``epid.controller.IMPROVED_*``, the
module they had before issue 20 (the exported C stays bit-identical); they are
:mod:`epid.laws.improved.law`'s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from epid.codegen.literals import Const, _src
from epid.errors import UsageError
from epid.laws.improved import law as ctl
from epid.laws.paper import c_values as paper
from epid.params import Project

if TYPE_CHECKING:
    from epid.laws.improved.law import ImprovedParams

__all__ = ["N_MAX", "controller_constants", "readme_rows", "template_values", "validate"]

#: The improved law's integer parameters must fit the C state's uint16_t counters.
N_MAX = 10000


def controller_constants(project: Project, loaded: bool, p: ImprovedParams) -> list[Const]:
    """The paper's constants with the improved law's floats and counts (in the C's order).

    Parameters
    ----------
    project : Project
        The project the parameters came from (each constant's source).
    loaded : bool
        The load case.
    p : ImprovedParams
        The law's parameters (SI: V, m, s; counts in samples).

    Returns
    -------
    list[Const]
        The paper's constants with the improved law's floats and ``uint16_t`` counts
        (:func:`epid.laws.paper.c_values.controller_constants`).
    """
    fr = f"friction.{'loaded' if loaded else 'unloaded'}"
    src_km = _src(project, "plant", "K_m")
    floats = improved_rows(p, src_km, _src(project, fr, "u_co"), _src(project, "valve", "u_hi"))
    return paper.controller_constants(project, loaded, p, floats, improved_ints(p))


def template_values(project: Project, loaded: bool, params: ImprovedParams) -> dict[str, str]:
    """The values ``ctrl.h`` / ``ctrl.c`` take besides the common ones (LAW_IMPROVED 1).

    Parameters
    ----------
    project : Project
        The project the parameters came from (the constants' sources).
    loaded : bool
        The load case.
    params : ImprovedParams
        The law's parameters.

    Returns
    -------
    dict[str, str]
        The paper's template values with ``law_improved`` 1 and the improved constants.
    """
    constants = controller_constants(project, loaded, params)
    return paper.template_values(project, loaded, params, constants)


def readme_rows(project: Project, loaded: bool, p: ImprovedParams) -> list[tuple[str, str, str]]:
    """The generated README's table: the paper's rows, then the improved law's.

    Parameters
    ----------
    project : Project
        The project the parameters came from (each row's source).
    loaded : bool
        The load case.
    p : ImprovedParams
        The law's parameters (SI).

    Returns
    -------
    list[tuple[str, str, str]]
        ``(quantity, value with its engineering unit, source)`` per row.
    """
    return paper.readme_rows(project, loaded, p) + [
        ("e_in / e_out (in-position window)",
         f"{p.e_in * 1e3:g} / {p.e_out * 1e3:g} mm", _law_src(p, "e_in")),
        ("e_near / e_far (creep zone, its outer edge)",
         f"{p.e_near * 1e3:g} / {p.e_far * 1e3:g} mm", _law_src(p, "e_near")),
        ("e_coast (I6: brake a relaunched piston)", f"{p.e_coast * 1e3:g} mm",
         _law_src(p, "e_coast")),
        ("n_still", f"{p.n_still} samples", _law_src(p, "n_still")),
        ("creep cycle: vent / preload / pulse / brake",
         f"{p.n_vent} / {p.n_pre} / {p.n_pulse} / {p.n_brake} samples",
         "epid.controller defaults or overrides"),
        ("first preload u_co - pre_drop", f"{p.u_co - p.pre_drop:g} V",
         _law_src(p, "pre_drop")),
        ("preload gain / zero at / max", f"{p.pre_gain:g} V/m / "
         f"{p.e_pre * 1e3:g} mm / {p.pre_max:g} V", _law_src(p, "pre_gain")),
        ("preload learning: slope / one-count step / no-move raise",
         f"{p.pre_slope:g} V/count / {p.pre_step:g} V / {p.pre_up0:g}, "
         f"{p.pre_up:g} .. {p.pre_up_max:g} V", _law_src(p, "pre_slope")),
        ("preload limit (I7): abort / drop / raise",
         f"{p.n_abort} counts after {p.n_abort_from} samples / "
         f"{p.cap_drop:g} V / {p.cap_up:g} V", _law_src(p, "cap_drop")),
    ]  # fmt: skip


def validate(params: ImprovedParams) -> None:
    """UsageError unless the C template can express ``params`` exactly: the improved law's
    counts must fit its uint16_t counters.

    Parameters
    ----------
    params : ImprovedParams
        The law's parameters.

    Raises
    ------
    UsageError
        A count (``n_still``, ``n_vent``, ``n_pre``, ``n_pulse``, ``n_brake``, ``n_abort``,
        ``n_abort_from``) is not a whole number within 1 .. :data:`N_MAX`.
    """
    for key in ("n_still", "n_vent", "n_pre", "n_pulse", "n_brake", "n_abort", "n_abort_from"):
        v = getattr(params, key)
        if int(v) != v or not 1 <= int(v) <= N_MAX:
            raise UsageError(
                f"improved law: {key} = {v!r} must be a whole number 1 .. {N_MAX} for the C "
                "export (uint16_t counters)"
            )


def improved_ints(p: ImprovedParams) -> list[Const]:
    """The improved law's integer constants (uint16_t counts and samples)."""
    out = []
    for name, key, doc in (
        ("N_STILL", "n_still", "samples within one count: the piston is at rest"),
        ("N_VENT", "n_vent", "creep cycle: samples with both valves vented"),
        ("N_PRE", "n_pre", "creep cycle: samples of preload on the driving valve"),
        ("N_PULSE", "n_pulse", "creep cycle: samples of the driving valve at u_hi"),
        ("N_BRAKE", "n_brake", "creep cycle: samples of the other valve at u_hi"),
        ("N_ABORT", "n_abort", "ADC counts of move during the preload that abort it (I7)"),
        ("N_ABORT_FROM", "n_abort_from", "preload samples before I7 watches the move"),
    ):
        value = int(getattr(p, key))
        out.append(Const("uint16_t", name, f"{value}u", f"{doc} = {value}", _law_src(p, key)))
    return out


def _law_src(p: ImprovedParams, key: str) -> str:
    """Where an improved-law parameter came from: the epid default or the export's override."""
    default = getattr(ctl, "IMPROVED_" + key.upper())
    value = getattr(p, key)
    how = (
        f"the default epid.controller.IMPROVED_{key.upper()}" if value == default else "an override"
    )
    return f"ImprovedParams.{key} = {value!r} ({how})"


def improved_rows(p: ImprovedParams, src_km: str, src_uco: str, src_uhi: str) -> list[tuple]:
    """The improved law's float constants: (C name, float32_constants key, doc, source)."""
    return [
        ("E_IN", "e_in", f"K_m e_in [V] in-position window, enter = {p.e_in * p.K_m!r}",
         _law_src(p, "e_in") + "; " + src_km),
        ("E_OUT", "e_out", f"K_m e_out [V] in-position window, leave = {p.e_out * p.K_m!r}",
         _law_src(p, "e_out") + "; " + src_km),
        ("E_NEAR", "e_near", f"K_m e_near [V] near zone: creep pulses = {p.e_near * p.K_m!r}",
         _law_src(p, "e_near") + "; " + src_km),
        ("E_FAR", "e_far",
         f"K_m e_far [V] creep zone's outer edge (I5, I6) = {p.e_far * p.K_m!r}",
         _law_src(p, "e_far") + "; " + src_km),
        ("E_COAST", "e_coast",
         f"K_m e_coast [V] I6: brake a relaunched piston here = {p.e_coast * p.K_m!r}",
         _law_src(p, "e_coast") + "; " + src_km),
        ("U_PRE0", "u_pre0", f"u_co - pre_drop [V] first creep preload = {p.u_co - p.pre_drop!r}",
         _law_src(p, "pre_drop") + "; " + src_uco),
        ("PRE_STEP", "pre_step",
         f"pre_step [V] preload raise after a one-count move = {p.pre_step!r}",
         _law_src(p, "pre_step")),
        ("PRE_GAIN", "pre_gain",
         f"pre_gain / K_m [V/V] extra preload per volt of error = {p.pre_gain / p.K_m!r}",
         _law_src(p, "pre_gain") + "; " + src_km),
        ("E_PRE", "e_pre", f"K_m e_pre [V] error of zero extra preload = {p.e_pre * p.K_m!r}",
         _law_src(p, "e_pre") + "; " + src_km),
        ("PRE_MAX", "pre_max", f"pre_max [V] largest extra preload = {p.pre_max!r}",
         _law_src(p, "pre_max")),
        ("PRE_SLOPE", "pre_slope",
         f"pre_slope [V/count] preload per count a pulse moves = {p.pre_slope!r}",
         _law_src(p, "pre_slope")),
        ("PRE_UP0", "pre_up0", f"pre_up0 [V] first raise after no move = {p.pre_up0!r}",
         _law_src(p, "pre_up0")),
        ("PRE_UP", "pre_up", f"pre_up [V] raise after no move following a move = {p.pre_up!r}",
         _law_src(p, "pre_up")),
        ("PRE_UP_MAX", "pre_up_max",
         f"pre_up_max [V] the doubling raise's limit = {p.pre_up_max!r}",
         _law_src(p, "pre_up_max")),
        ("CAP_DROP", "cap_drop",
         f"cap_drop [V] preload limit below a preload that broke away = {p.cap_drop!r}",
         _law_src(p, "cap_drop")),
        ("CAP_UP", "cap_up", f"cap_up [V] limit raise after a capped no-move = {p.cap_up!r}",
         _law_src(p, "cap_up")),
    ]  # fmt: skip
