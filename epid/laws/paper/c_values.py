"""The C of the I-PD laws (the paper's and the improved one): constants, template values,
README rows and what the C can hold.

Both laws fill one template pair, ``ctrl.h`` / ``ctrl.c``; the law reaches the C as one
preprocessor constant, ``NAME_LAW_IMPROVED`` 0 or 1 in ``NAME_ctrl.h``. The improved law's
rules and state are inside ``#if NAME_LAW_IMPROVED`` blocks and its constants are written
only for it, so the paper law's code path compiles to the same object as before the
improved law. Their registry entries (:mod:`epid.laws.registry`) name the functions here.
"""

from __future__ import annotations

from typing import Any

from epid.codegen.export import Const, _src, c_float
from epid.errors import UsageError
from epid.params import Project

__all__ = ["N_MAX", "controller_constants", "readme_rows", "template_values", "validate"]


def controller_constants(project: Project, loaded: bool, params: Any) -> list[Const]:
    """The controller's float32 constants (exactly :meth:`IPDParams.float32_constants`)
    with the project keys they come from."""
    p = params
    k = p.float32_constants()
    case = "loaded" if loaded else "unloaded"
    ctl, fr = f"controller.{case}", f"friction.{case}"

    def s(*keys: tuple[str, str]) -> str:
        return "; ".join(_src(project, sec, key) for sec, key in keys)

    STROKE = ("plant", "stroke")
    T, KR, T1, TD = ("plant", "T"), (ctl, "K_R"), (ctl, "T_1"), (ctl, "T_D")
    filt = f"N = {p.N!r} (epid.tuning.DERIVATIVE_FILTER_N)"
    ctrl_defaults = "epid.controller defaults (IPDParams)"
    rows = [
        ("K_R", "K_R", f"K_R [V/V] proportional gain on the measurement = {p.K_R!r}", s(KR)),
        ("C_I", "c_i", f"c_i = K_R T / T_1 [V/V] integral increment = {p.c_i!r}", s(KR, T1, T)),
        (
            "A_D",
            "a_d",
            f"a_d = T_f / (T_f + T), T_f = T_D / N [1] derivative filter pole = {p.a_d!r}",
            s(TD, T) + "; " + filt,
        ),
        (
            "C_D",
            "c_d",
            f"c_d = K_R T_D / (T_f + T) [V/V] derivative gain = {p.c_d!r}",
            s(KR, TD, T) + "; " + filt,
        ),
        ("K_M", "K_m", f"K_m [V/m] position measuring gain = {p.K_m!r}", s(("plant", "K_m"))),
        (
            "INV_K_AD",
            "inv_K_AD",
            f"1 / K_AD [V/count] ADC count to volts = {1.0 / p.K_AD!r}",
            s(("plant", "K_AD")),
        ),
        (
            "INV_K_DA",
            "inv_K_DA",
            f"1 / K_DA [count/V] volts to DAC count = {1.0 / p.K_DA!r}",
            s(("plant", "K_DA")),
        ),
        ("U_CO", "u_co", f"u_co [V] friction offset = {p.u_co!r}", s((fr, "u_co"))),
        ("U_LO", "u_lo", f"u_lo [V] usable range, lower end = {p.u_lo!r}", s(("valve", "u_lo"))),
        ("U_HI", "u_hi", f"u_hi [V] usable range, upper end = {p.u_hi!r}", s(("valve", "u_hi"))),
        (
            "U_SPAN",
            "u_span",
            f"u_hi - u_co [V] largest |u_c| the valve range expresses = {p.u_hi - p.u_co!r}",
            s(("valve", "u_hi"), (fr, "u_co")),
        ),
        (
            "S_ON",
            "e_on" if p.by_error else "u_on",
            (
                f"K_m (e_band + e_hysteresis) [V] |e| that switches a valve on = "
                f"{(p.e_band + p.e_hysteresis) * p.K_m!r}"
                if p.by_error
                else f"deadband + hysteresis [V] |u_c| that switches a valve on = "
                f"{p.deadband + p.hysteresis!r}"
            ),
            ctrl_defaults,
        ),
        (
            "S_OFF",
            "e_band" if p.by_error else "u_off",
            (
                f"K_m e_band [V] |e| below which both valves vent = {p.e_band * p.K_m!r}"
                if p.by_error
                else f"deadband [V] |u_c| below which both valves vent = {p.deadband!r}"
            ),
            ctrl_defaults,
        ),
        (
            "E_BAND",
            "e_band",
            f"e_band K_m [V] integration band = {p.e_band * p.K_m!r}",
            ctrl_defaults + "; " + s(("plant", "K_m")),
        ),
        ("REF_MIN", "ref_min", "smallest reference [m] = 0.0", "the stroke's start"),
        ("REF_MAX", "ref_max", f"largest reference = stroke [m] = {p.stroke!r}", s(STROKE)),
    ]  # fmt: skip
    if p.law == "improved":
        rows += improved_rows(p, s(("plant", "K_m")), s((fr, "u_co")), s(("valve", "u_hi")))
    out = [Const("float", name, c_float(k[key]), doc, src) for name, key, doc, src in rows]
    if p.law == "improved":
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
    out += [
        Const("uint16_t", "ADC_MAX", f"{int(p.adc_max)}u", "full-scale ADC count (12 bit)", "ADC"),
        Const(
            "uint16_t",
            "ADC_STROKE",
            f"{int(k['adc_stroke'])}u",
            f"largest plausible ADC count: floor((stroke + {p.x_margin!r} m) K_m K_AD)",
            s(("plant", "stroke"), ("plant", "K_m"), ("plant", "K_AD")),
        ),
        Const(
            "uint16_t",
            "DAC_MAX",
            f"{int(p.dac_max)}u",
            "largest DAC count: floor(5 V / K_DA), the valves' input range",
            s(("plant", "K_DA")),
        ),
        Const(
            "uint16_t",
            "DAC_STUCK",
            f"{int(k['dac_stuck'])}u",
            f"stuck-sensor fault: a valve at this count or more drives, (u_co + u_hi) / 2 = "
            f"{p.u_stuck:.6g} V",
            s((fr, "u_co"), ("valve", "u_hi"), ("plant", "K_DA")),
        ),
        Const(
            "uint16_t",
            "N_STUCK",
            f"{int(k['n_stuck'])}u",
            f"stuck-sensor fault: samples of drive without a count = {stuck_why(p)}",
            s(("pressure", "T_p"), (fr, "F_s"))
            + "; theta, m, F_c, A, slope too (epid.controller.stuck_samples)",
        ),
    ]
    return out


def stuck_why(p: Any) -> str:
    """How n_stuck came about: ``29 (2 x 0.141 s to move a count, T = 10 ms)``."""
    from epid.laws.paper.law import STUCK_SAFETY

    if not p.t_stuck > 0:
        return f"{int(p.n_stuck)} (given)"
    return (
        f"{int(p.n_stuck)} ({STUCK_SAFETY:g} x {p.t_stuck:.3g} s to move a count, "
        f"T = {p.T * 1e3:g} ms)"
    )


#: The improved law's integer parameters must fit the C state's uint16_t counters.
N_MAX = 10000


def _switch_src(p: Any) -> str:
    """The direction switch's deadband / hysteresis: epid.controller's defaults or an
    override (not a project key)."""
    import epid.laws.paper.law as ctl

    default = (p.deadband, p.hysteresis) == (ctl.DEFAULT_DEADBAND, ctl.DEFAULT_HYSTERESIS)
    how = "the defaults" if default else "an override of the defaults"
    return f"{how} epid.controller.DEFAULT_DEADBAND / DEFAULT_HYSTERESIS"


def _law_src(p: Any, key: str) -> str:
    """Where an improved-law parameter came from: the epid default or the export's override."""
    import epid.laws.paper.law as ctl

    default = getattr(ctl, "IMPROVED_" + key.upper())
    value = getattr(p, key)
    how = (
        f"the default epid.controller.IMPROVED_{key.upper()}" if value == default else "an override"
    )
    return f"ImprovedParams.{key} = {value!r} ({how})"


def improved_rows(p: Any, src_km: str, src_uco: str, src_uhi: str) -> list[tuple]:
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


def validate(params: Any) -> None:
    """UsageError unless the C template can express ``params`` exactly: the improved law's
    counts must fit its uint16_t counters."""
    if params.law != "improved":
        return
    for key in ("n_still", "n_vent", "n_pre", "n_pulse", "n_brake", "n_abort", "n_abort_from"):
        v = getattr(params, key)
        if int(v) != v or not 1 <= int(v) <= N_MAX:
            raise UsageError(
                f"improved law: {key} = {v!r} must be a whole number 1 .. {N_MAX} for the C "
                "export (uint16_t counters)"
            )


def template_values(project: Project, loaded: bool, params: Any) -> dict[str, str]:
    """The values ``ctrl.h`` / ``ctrl.c`` take besides the common ones."""
    return {
        "switch_var": "e" if params.by_error else "u",
        "law": params.law,
        "law_improved": "1" if params.law == "improved" else "0",
        "n_stuck": str(int(params.n_stuck)),
        "constants": "\n".join(c.render() for c in controller_constants(project, loaded, params)),
    }


def readme_rows(project: Project, loaded: bool, params: Any) -> list[tuple[str, str, str]]:
    """The generated README's table: (quantity, value, source)."""
    from epid.provenance import sources_of
    from epid.units import show, show_many

    case = "loaded" if loaded else "unloaded"
    ctl, fr = f"controller.{case}", f"friction.{case}"
    rows = [
        ("K_R", show(params.K_R, "V/V"), project.source(ctl, "K_R")),
        ("T_1", show(params.T_1, "s"), project.source(ctl, "T_1")),
        ("T_D", show(params.T_D, "s"), project.source(ctl, "T_D")),
        ("N (derivative filter)", f"{params.N:g}", "epid.tuning.DERIVATIVE_FILTER_N"),
        ("T (sample time)", show(params.T, "s", "T"), project.source("plant", "T")),
        ("u_co (friction offset)", show(params.u_co, "V"), project.source(fr, "u_co")),
        ("u_lo .. u_hi", show_many((params.u_lo, params.u_hi), "V", " .. "),
         sources_of(project, ("u_lo", "valve", "u_lo"), ("u_hi", "valve", "u_hi"))),
        ("K_m", show(params.K_m, "V/m"), project.source("plant", "K_m")),
        ("K_AD", show(params.K_AD, "count/V"), project.source("plant", "K_AD")),
        ("K_DA", show(params.K_DA, "V/count"), project.source("plant", "K_DA")),
        ("stroke", show(params.stroke, "m"), project.source("plant", "stroke")),
        ("deadband / hysteresis", f"{params.deadband:g} / {params.hysteresis:g} V",
         _switch_src(params)),
        ("controller law", params.law, "epid export-c --law (epid.laws.registry)"),
    ]  # fmt: skip
    if params.law == "improved":
        rows += [
            ("e_in / e_out (in-position window)",
             f"{params.e_in * 1e3:g} / {params.e_out * 1e3:g} mm", _law_src(params, "e_in")),
            ("e_near / e_far (creep zone, its outer edge)",
             f"{params.e_near * 1e3:g} / {params.e_far * 1e3:g} mm", _law_src(params, "e_near")),
            ("e_coast (I6: brake a relaunched piston)", f"{params.e_coast * 1e3:g} mm",
             _law_src(params, "e_coast")),
            ("n_still", f"{params.n_still} samples", _law_src(params, "n_still")),
            ("creep cycle: vent / preload / pulse / brake",
             f"{params.n_vent} / {params.n_pre} / {params.n_pulse} / {params.n_brake} samples",
             "epid.controller defaults or overrides"),
            ("first preload u_co - pre_drop", f"{params.u_co - params.pre_drop:g} V",
             _law_src(params, "pre_drop")),
            ("preload gain / zero at / max", f"{params.pre_gain:g} V/m / "
             f"{params.e_pre * 1e3:g} mm / {params.pre_max:g} V", _law_src(params, "pre_gain")),
            ("preload learning: slope / one-count step / no-move raise",
             f"{params.pre_slope:g} V/count / {params.pre_step:g} V / {params.pre_up0:g}, "
             f"{params.pre_up:g} .. {params.pre_up_max:g} V", _law_src(params, "pre_slope")),
            ("preload limit (I7): abort / drop / raise",
             f"{params.n_abort} counts after {params.n_abort_from} samples / "
             f"{params.cap_drop:g} V / {params.cap_up:g} V", _law_src(params, "cap_drop")),
        ]  # fmt: skip
    return rows
