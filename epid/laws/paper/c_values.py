"""The C of the paper's I-PD: constants, template values and README rows; the improved law
(:mod:`epid.laws.improved.c_values`) extends them.

Both laws fill one template pair, ``ctrl.h`` / ``ctrl.c``; the law reaches the C as one
preprocessor constant, ``NAME_LAW_IMPROVED`` 0 or 1 in ``NAME_ctrl.h``. The improved law's
rules and state are inside ``#if NAME_LAW_IMPROVED`` blocks and its constants are written
only for it, so the paper law's code path compiles to the same object as before the
improved law. The paper's registry entry (:mod:`epid.laws.registry`) names the functions
here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from epid.codegen.literals import Const, _src, c_float
from epid.params import Project

if TYPE_CHECKING:
    from epid.laws.paper.law import IPDParams

__all__ = ["controller_constants", "readme_rows", "stuck_why", "template_values"]


def controller_constants(
    project: Project,
    loaded: bool,
    params: IPDParams,
    floats: Sequence[tuple[str, str, str, str]] = (),
    ints: Sequence[Const] = (),
) -> list[Const]:
    """The controller's float32 constants (exactly :meth:`IPDParams.float32_constants`)
    with the project keys they come from; a law that extends the I-PD adds its ``floats``
    (C name, float32_constants key, doc, source) and its ``ints`` (the improved law's:
    :mod:`epid.laws.improved.c_values`).

    Parameters
    ----------
    project : Project
        The project the parameters came from; gives each constant's source.
    loaded : bool
        The load case (the ``controller.*`` and ``friction.*`` sections named as sources).
    params : IPDParams
        The law's parameters (SI: V, m, s); their :meth:`float32_constants` are written.
    floats : Sequence[tuple[str, str, str, str]]
        An extending law's float constants: (C name, float32_constants key, doc, source).
    ints : Sequence[Const]
        An extending law's integer constants, written after the floats.

    Returns
    -------
    list[Const]
        The float32 constants, then ``ints``, then the converters' and stuck-sensor
        fault's ``uint16_t`` constants, each with its doc (unit in brackets) and source.
    """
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
    rows += floats
    out = [Const("float", name, c_float(k[key]), doc, src) for name, key, doc, src in rows]
    return out + list(ints) + _io_constants(p, k, s, fr)


def _io_constants(p: IPDParams, k: dict[str, Any], s: Any, fr: str) -> list[Const]:
    """The converters' and the stuck-sensor fault's constants (both I-PD laws)."""
    return [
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


def stuck_why(p: IPDParams) -> str:
    """How n_stuck came about: ``29 (2 x 0.141 s to move a count, T = 10 ms)``.

    Parameters
    ----------
    p : IPDParams
        The law's parameters: ``n_stuck``, ``t_stuck`` (s; 0 when n_stuck was given) and T
        (s).

    Returns
    -------
    str
        ``n_stuck`` and how it came about, T shown in ms.
    """
    from epid.laws.common import STUCK_SAFETY

    if not p.t_stuck > 0:
        return f"{int(p.n_stuck)} (given)"
    return (
        f"{int(p.n_stuck)} ({STUCK_SAFETY:g} x {p.t_stuck:.3g} s to move a count, "
        f"T = {p.T * 1e3:g} ms)"
    )


def _switch_src(p: IPDParams) -> str:
    """The direction switch's deadband / hysteresis: epid.laws.paper.law's defaults or an
    override (not a project key)."""
    import epid.laws.paper.law as ctl

    default = (p.deadband, p.hysteresis) == (ctl.DEFAULT_DEADBAND, ctl.DEFAULT_HYSTERESIS)
    how = "the defaults" if default else "an override of the defaults"
    return f"{how} epid.controller.DEFAULT_DEADBAND / DEFAULT_HYSTERESIS"


def template_values(
    project: Project, loaded: bool, params: IPDParams, constants: Sequence[Const] | None = None
) -> dict[str, str]:
    """The values ``ctrl.h`` / ``ctrl.c`` take besides the common ones; ``constants``
    those of a law that extends the I-PD (default the paper's, ``LAW_IMPROVED`` 0).

    Parameters
    ----------
    project : Project
        The project the parameters came from (the constants' sources).
    loaded : bool
        The load case.
    params : IPDParams
        The law's parameters.
    constants : Sequence[Const] | None
        An extending law's constants (sets ``law_improved`` 1); None: the paper's
        (:func:`controller_constants`).

    Returns
    -------
    dict[str, str]
        ``switch_var``, ``law``, ``law_improved``, ``n_stuck`` and ``constants`` (the C
        lines), as ``string.Template`` fills them.
    """
    improved = constants is not None
    if constants is None:
        constants = controller_constants(project, loaded, params)
    return {
        "switch_var": "e" if params.by_error else "u",
        "law": params.law,
        "law_improved": "1" if improved else "0",
        "n_stuck": str(int(params.n_stuck)),
        "constants": "\n".join(c.render() for c in constants),
    }


def readme_rows(project: Project, loaded: bool, params: IPDParams) -> list[tuple[str, str, str]]:
    """The generated README's table: (quantity, value, source).

    Parameters
    ----------
    project : Project
        The project the parameters came from (each row's source).
    loaded : bool
        The load case (which ``controller.*`` and ``friction.*`` sections are named).
    params : IPDParams
        The law's parameters (SI).

    Returns
    -------
    list[tuple[str, str, str]]
        ``(quantity, value with its engineering unit, source)`` per row.
    """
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
    return rows
