"""Write the C folder of ``epid export-c``: Python decides, the templates only receive text.

The controller law (``law="paper"`` or ``"improved"``) reaches the C as one preprocessor
constant, ``NAME_LAW_IMPROVED`` 0 or 1 in ``NAME_ctrl.h``; the improved law's rules and
state are inside ``#if NAME_LAW_IMPROVED`` blocks and its constants are written only for it,
so the paper law's code path compiles to the same object as before the improved law.

Every number that reaches C is formatted here so that it round-trips exactly:
``%.9g`` with an ``f`` suffix for float32 (9 significant digits identify every single),
``%.17g`` for double. Every name is checked here (the prefix must be a C identifier).

Files written (``NAME`` = the prefix)::

    NAME_ctrl.h, NAME_ctrl.c     the controller for the target (float32, C99)
    NAME_plant.h, NAME_plant.c   the simulator's drive model (double), host only
    sil_main.c                   closed loop of the two on the host, CSV on stdout
    b2b_main.c, b2b_input.txt    back-to-back harness and its recorded sensor sequence
    startup_mps2.s, mps2_an386.ld  start-up and memory map of qemu's mps2-an386 (PIL)
    Makefile, README.md
"""

from __future__ import annotations

import datetime as _dt
import math
import re
import string
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from epid import __version__
from epid.errors import DataError, UsageError
from epid.params import Project

# fmt: off
C_KEYWORDS = frozenset("""
auto break case char const continue default do double else enum extern float for goto if
inline int long register restrict return short signed sizeof static struct switch typedef
union unsigned void volatile while _Bool _Complex _Imaginary main
""".split())
# fmt: on

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class CTemplate(string.Template):
    """``string.Template`` that only knows ``${name}``: a bare ``$`` (``$(CC)``, ``$@`` in
    the Makefile) is left alone, so each template stays a real file of its kind."""

    pattern = r"""
    \$(?:
      (?P<escaped>(?!))              |
      (?P<named>(?!))                |
      \{(?P<braced>[a-z][a-z0-9_]*)\} |
      (?P<invalid>(?!))
    )
    """


# --------------------------------------------------------------------------- numbers


def _c_real(text: str) -> str:
    if not re.search(r"[.eEn]", text):  # "20" -> "20.0": a real literal, not an int
        text += ".0"
    return text


def c_float(x: float) -> str:
    """A float32 C literal that round-trips: ``%.9g`` of the float32 rounding, ``f``."""
    v = np.float32(x)
    if not np.isfinite(v):
        raise ValueError(f"{x!r} has no finite C float literal")
    return _c_real(f"{float(v):.9g}") + "f"


def c_double(x: float) -> str:
    """A double C literal that round-trips: ``%.17g``."""
    if not math.isfinite(x):
        raise ValueError(f"{x!r} has no finite C double literal")
    return _c_real(f"{float(x):.17g}")


def comment(text: str) -> str:
    """Text made safe inside a C comment (ASCII, no comment terminator)."""
    text = text.encode("ascii", "replace").decode("ascii")
    return text.replace("*/", "* /").replace("/*", "/ *")


def validate_prefix(prefix: str) -> str:
    """The prefix as given, if it is a usable C identifier; UsageError otherwise."""
    if not _IDENT.match(prefix or ""):
        raise UsageError(
            f"--prefix '{prefix}' is not a C identifier: use letters, digits and '_', "
            "not starting with a digit (e.g. --prefix epid)"
        )
    if prefix in C_KEYWORDS:
        raise UsageError(f"--prefix '{prefix}' is a C keyword; choose another name")
    if prefix.startswith("__") or re.match(r"_[A-Z]", prefix):
        raise UsageError(f"--prefix '{prefix}' is reserved in C (leading __ or _X); drop it")
    if len(prefix) > 24:
        raise UsageError(f"--prefix '{prefix}' is longer than 24 characters")
    return prefix


# ------------------------------------------------------------------------ constants


@dataclass(frozen=True)
class Const:
    """One ``static const`` of a generated file."""

    ctype: str
    name: str
    literal: str
    doc: str  # meaning, unit and value
    source: str  # where it came from

    def render(self) -> str:
        src = "\n *        ".join(comment(x) for x in self.source.split("; "))
        return (
            f"/* {comment(self.doc)}\n *   from {src} */\n"
            f"static const {self.ctype} {self.name} = {self.literal};"
        )


def _src(project: Project, section: str, key: str) -> str:
    value = getattr(project.section(section), key)
    return f"[{section}] {key} = {value!r} ({project.source(section, key)})"


def controller_constants(project: Project, loaded: bool, params: Any) -> list[Const]:
    """The controller's float32 constants (exactly :meth:`ControllerParams.float32_constants`)
    with the project keys they come from."""
    from epid.controller import ControllerParams

    p: ControllerParams = params
    k = p.float32_constants()
    case = "loaded" if loaded else "unloaded"
    ctl, fr = f"controller.{case}", f"friction.{case}"

    def s(*keys: tuple[str, str]) -> str:
        return "; ".join(_src(project, sec, key) for sec, key in keys)

    STROKE = ("plant", "stroke")
    T, KR, T1, TD = ("plant", "T"), (ctl, "K_R"), (ctl, "T_1"), (ctl, "T_D")
    filt = f"N = {p.N!r} (epid.tuning.DERIVATIVE_FILTER_N)"
    ctrl_defaults = "epid.controller defaults (ControllerParams)"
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
    ]
    return out


#: The improved law's integer parameters must fit the C state's uint16_t counters.
N_MAX = 10000
#: sizeof(NAME_ctrl_state) on the Cortex-M4F per law (the footprint check measures it).
STATE_BYTES = {"paper": 20, "improved": 48}


def _law_src(p: Any, key: str) -> str:
    """Where an improved-law parameter came from: the epid default or the export's override."""
    import epid.controller as ctl

    default = getattr(ctl, "IMPROVED_" + key.upper())
    value = getattr(p, key)
    how = (
        f"the default epid.controller.IMPROVED_{key.upper()}" if value == default else "an override"
    )
    return f"ControllerParams.{key} = {value!r} ({how})"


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


def check_law(params: Any) -> None:
    """UsageError unless the C templates can express ``params``' law exactly."""
    law = getattr(params, "law", "paper")
    if law not in ("paper", "improved"):
        raise UsageError(
            f"controller law '{law}' has no C template (the export knows paper and improved)"
        )
    if law == "improved":
        for key in ("n_still", "n_vent", "n_pre", "n_pulse", "n_brake", "n_abort", "n_abort_from"):
            v = getattr(params, key)
            if int(v) != v or not 1 <= int(v) <= N_MAX:
                raise UsageError(
                    f"improved law: {key} = {v!r} must be a whole number 1 .. {N_MAX} for the C "
                    "export (uint16_t counters)"
                )


def plant_constants(project: Project, loaded: bool, config: Any) -> list[Const]:
    """The C plant's constants: the numbers :class:`epid.sim.plant.Drive` computes, as
    doubles (derived ones computed here exactly as ``Drive`` does)."""
    from epid.sim.plant import ADC_MAX, DAC_MAX, U_MAX, Drive

    d = Drive(project, loaded, config)
    case = "loaded" if loaded else "unloaded"
    curve = d.curve
    h, m = d.h, d.m
    T = d.T
    fs = 1.0 / T
    f0 = min(config.chatter_hz, 0.3 * fs)
    sim = "epid.sim.plant.SimConfig"

    def pv(key: str) -> str:
        return _src(project, "valve", key)

    def fr(key: str) -> str:
        return _src(project, f"friction.{case}", key)

    rows: list[tuple[str, float, str, str]] = [
        ("A", d.A, "piston area [m^2]", _src(project, "plant", "A")),
        ("L", d.L, "stroke [m]", _src(project, "plant", "stroke")),
        ("P0", d.p0, "ambient pressure [Pa]", _src(project, "plant", "p_0")),
        ("PS", d.ps, "supply pressure [Pa]", _src(project, "plant", "p_s")),
        ("P_LO", -0.95 * d.p0, "lowest relative chamber pressure -0.95 p_0 [Pa]", "Drive"),
        ("F_S_P", d.F_s_p, "breakaway force towards +x [N]", f"+: {fr('F_s')}, {fr('F_s_asym')}"),
        ("F_S_N", d.F_s_n, "breakaway force towards -x [N]", f"-: {fr('F_s')}, {fr('F_s_asym')}"),
        ("F_C_P", d.F_c_p, "Coulomb force towards +x [N]", f"+: {fr('F_c')}, {fr('F_c_asym')}"),
        ("F_C_N", d.F_c_n, "Coulomb force towards -x [N]", f"-: {fr('F_c')}, {fr('F_c_asym')}"),
        ("DF_P", d.dF_p, "F_s - F_c towards +x [N]", "derived"),
        ("DF_N", d.dF_n, "F_s - F_c towards -x [N]", "derived"),
        ("V_S", d.v_s, "Stribeck speed [m/s]", fr("v_s")),
        ("DELTA", d.delta, "Stribeck exponent [1]", fr("delta")),
        ("H", h, "integration step h [s]", f"{sim}.dt"),
        ("H_M", h / m, f"h / m [s/kg], m = {m!r} kg", "m_p (+ m_L when loaded)"),
        ("DAMP", 1.0 / (1.0 + h * d.k_f / m), "1 / (1 + h k_f / m)", _src(project, "plant", "k_f")),
        ("F_EXT", d.F_ext, "external force [N]", "none"),
        ("V_DEAD", config.V_dead, "dead volume of each chamber [m^3]", f"{sim}.V_dead"),
        ("ALPHA", d.alpha, "exp(-h / T_p) [1]", _src(project, "pressure", "T_p")),
        ("HW", 0.5 * curve.width, "half loop width [V]", _src(project, "valve", "width")),
        ("U_DZ", curve.u_dz, "dead-zone end [V]", _src(project, "valve", "u_dz")),
        ("KNEE_LO", curve.knee_lo, "lower corner half-width [V]", pv("knee_lo")),
        ("KNEE_HI", curve.knee_hi, "upper corner half-width [V]", pv("knee_hi")),
        ("SLOPE", curve.slope, "valve slope [Pa/V]", _src(project, "valve", "slope")),
        ("P_SAT", curve.p_sat, "saturation pressure [Pa]", _src(project, "valve", "p_sat")),
        ("U_KNEE", curve.u_knee, "u_dz + p_sat / slope [V]", "derived"),
        ("K_DA", d.K_DA, "DAC gain [V/count]", _src(project, "plant", "K_DA")),
        ("U_MAX", U_MAX, "valve input range [V]", "epid.sim.plant.U_MAX"),
        ("K_AD", d.K_AD, "ADC gain [count/V]", _src(project, "plant", "K_AD")),
        ("K_M", d.K_m, "position measuring gain [V/m]", _src(project, "plant", "K_m")),
        ("POT_NOISE", config.pot_noise, "potentiometer noise [V rms]", f"{sim}.pot_noise"),
        ("UP_NOISE", config.up_noise, "transducer noise [V rms]", f"{sim}.up_noise"),
        ("TR_GAIN", d.gain, "transducer gain [Pa/V]", _src(project, "transducer", "gain")),
        ("TR_OFFSET", d.offset, "transducer offset [Pa]", _src(project, "transducer", "offset")),
        ("TWO_PI", 2.0 * math.pi, "2 pi (Box-Muller)", "math.pi"),
        ("T_SAMPLE", T, "sample period T [s]", _src(project, "plant", "T")),
    ]  # fmt: skip
    names = ("BQ_B0", "BQ_B1", "BQ_B2", "BQ_A1", "BQ_A2")
    for name, c in zip(names, d._bq, strict=True):
        rows.append((name, c, f"chatter band-pass at {f0!r} Hz, Q {config.chatter_q!r}", sim))
    rows.append(("BQ_SCALE", d._bq_scale, "chatter rms / band-pass rms gain [Pa]", sim))
    out = [Const("double", n, c_double(v), f"{doc} = {v!r}", src) for n, v, doc, src in rows]
    out += [
        Const("int", "N_SUB", str(d.n_sub), "integration steps per sample T/h", "Drive"),
        Const("int", "DAC_MAX", str(DAC_MAX), "DAC full scale [count]", "12 bit"),
        Const("int", "ADC_MAX", str(ADC_MAX), "ADC full scale [count]", "12 bit"),
    ]
    return out


# -------------------------------------------------------------------------- rendering


@dataclass(frozen=True)
class SilSpec:
    """The closed-loop experiment that ``sil_main.c`` runs (piecewise-constant reference)."""

    n_samples: int
    x0: float
    noise: bool
    seed: int
    ref_start: tuple[int, ...]  # sample index where each reference level starts
    ref_m: tuple[float, ...]  # the levels [m] (float32 on the C side)


@dataclass(frozen=True)
class Export:
    """Everything that goes into the folder: file name -> text, and the figures behind it."""

    prefix: str
    loaded: bool
    files: dict[str, str]
    info: dict[str, Any] = field(default_factory=dict)


def template(name: str) -> CTemplate:
    text = resources.files("epid.codegen").joinpath("templates", name).read_text("utf-8")
    return CTemplate(text)


def fill(name: str, values: dict[str, Any]) -> str:
    """Fill template ``name``; a missing value is a bug (KeyError), not an empty string."""
    return template(name).substitute(values)


def b2b_text(ops: list[tuple]) -> str:
    """The back-to-back input: ``("I", adc)`` and ``("S", adc, ref_float32)`` lines."""
    lines = []
    for op in ops:
        if op[0] == "I":
            lines.append(f"I {int(op[1])}")
        else:
            bits = int(np.float32(op[2]).view(np.uint32))
            lines.append(f"S {int(op[1])} {bits:08x}")
    return "\n".join(lines) + "\n"


def render(
    project: Project,
    loaded: bool,
    prefix: str,
    *,
    params: Any,
    config: Any,
    sil: SilSpec,
    b2b_ops: list[tuple],
    command: str = "epid export-c",
    project_name: str = "the paper's values",
    date: str | None = None,
    readme: str = "",
    plant: Project | None = None,
) -> Export:
    """Fill every template; returns the file texts (nothing is written).

    ``plant``: the drive the C plant models (default ``project``, the controller's).
    """
    prefix = validate_prefix(prefix)
    case = "loaded" if loaded else "unloaded"
    common = {
        "prefix": prefix,
        "guard": prefix.upper(),
        "version": __version__,
        "command": comment(command),
        "date": date or _dt.date.today().isoformat(),
        "project": comment(project_name),
        "case": case,
    }
    k = params.float32_constants()
    ctrl = dict(
        common,
        T=c_float(params.T),
        T_ms=f"{params.T * 1e3:g}",
        stroke_mm=f"{params.stroke * 1e3:g}",
        adc_max=str(int(params.adc_max)),
        adc_stroke=str(int(k["adc_stroke"])),
        dac_max=str(int(params.dac_max)),
        switch_var="e" if params.by_error else "u",
        law=params.law,
        law_improved="1" if params.law == "improved" else "0",
        constants="\n".join(c.render() for c in controller_constants(project, loaded, params)),
    )
    from epid.sim.plant import Drive

    drive_project = project if plant is None else plant
    drive = Drive(drive_project, loaded, config)
    plant_values = dict(
        common,
        n_buf=str(drive.n_delay + 1),
        constants="\n".join(c.render() for c in plant_constants(drive_project, loaded, config)),
    )
    silv = dict(
        common,
        n_samples=str(int(sil.n_samples)),
        x0=c_double(sil.x0),
        noise="1" if sil.noise else "0",
        seed=str(int(sil.seed)),
        n_ref=str(len(sil.ref_m)),
        ref_start=", ".join(str(int(i)) for i in sil.ref_start),
        ref_m=", ".join(c_float(r) for r in sil.ref_m),
    )
    files = {
        f"{prefix}_ctrl.h": fill("ctrl.h", ctrl),
        f"{prefix}_ctrl.c": fill("ctrl.c", ctrl),
        f"{prefix}_plant.h": fill("plant.h", plant_values),
        f"{prefix}_plant.c": fill("plant.c", plant_values),
        "sil_main.c": fill("sil_main.c", silv),
        "b2b_main.c": fill("b2b_main.c", common),
        "b2b_input.txt": b2b_text(b2b_ops),
        "startup_mps2.s": fill("startup_mps2.s", common),
        "mps2_an386.ld": fill("mps2_an386.ld", common),
        "Makefile": fill("Makefile", common),
    }
    if readme:
        files["README.md"] = readme
    return Export(prefix, loaded, files, {"constants": {n: float(v) for n, v in k.items()}})


def write(export: Export, out: Path, force: bool = False) -> list[Path]:
    """Write the files into ``out`` (created); refuses a non-empty folder without force."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out} exists and is not a folder")
    if out.exists() and any(out.iterdir()) and not force:
        raise UsageError(f"{out} exists and is not empty; pass --force to overwrite its files")
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in export.files.items():
        p = out / name
        p.write_text(text, encoding="utf-8")
        paths.append(p)
    return paths


# --------------------------------------------------------------------- the experiment


@dataclass(frozen=True)
class Experiment:
    """The closed-loop square wave both the SIL and the back-to-back use (the ``square``
    experiment of :mod:`epid.sim.closedloop`: 150 <-> 350 mm, period 8 s, 16 s)."""

    amplitude: float = 0.1
    period: float = 8.0
    duration: float = 16.0
    seed: int = 0
    noise: bool = True

    def reference(self, project: Project) -> np.ndarray:
        """x_ref per sample, as ``epid.sim.closedloop.square`` builds it."""
        from epid.sim.closedloop import square_reference

        pl = project.plant
        center = 0.5 * pl.stroke
        n = int(round(self.duration / pl.T))
        t = np.arange(n) * pl.T
        ref = square_reference(t - pl.T, center, self.amplitude, self.period)
        ref[0] = center - self.amplitude
        return ref

    def config(self) -> Any:
        from epid.sim.plant import SimConfig

        return SimConfig(seed=self.seed, noise=self.noise)


def sil_spec(exp: Experiment, ref: np.ndarray) -> SilSpec:
    """The piecewise-constant reference of ``ref`` as (start sample, level) pairs."""
    starts = [0] + [int(i) for i in np.nonzero(np.diff(ref) != 0)[0] + 1]
    return SilSpec(
        n_samples=len(ref),
        x0=float(ref[0]),
        noise=exp.noise,
        seed=exp.seed,
        ref_start=tuple(starts),
        ref_m=tuple(float(ref[i]) for i in starts),
    )


def sensor_ops(project: Project, trajectory: Any) -> list[tuple]:
    """The back-to-back sequence of a closed-loop run: init with the first ADC count, then
    one step per sample with the measured count and the reference."""
    pl = project.plant
    adc = np.rint(np.asarray(trajectory.x) * (pl.K_m * pl.K_AD)).astype(int)
    ref = np.asarray(trajectory.x_ref, dtype=float)
    ops: list[tuple] = [("I", int(adc[0]))]
    ops += [("S", int(a), float(r)) for a, r in zip(adc.tolist(), ref.tolist(), strict=True)]
    return ops


def learning_ops(params: Any, max_cycles: int = 200) -> list[tuple]:
    """A sensor sequence that drives the improved law's preload learning (rule I4) to both
    limits: a bumpless init (e_out + e_near) / 2 short of the target, then creep cycles in
    which the piston never moves (the preload rises by pre_up0, then pre_up_max per cycle,
    up to u_hi), then cycles in which every decision finds it past the target by as much
    (the move model pulls the preload down to u_lo), each continued two cycles into its
    limit; then the relaunch brake, the preload abort and a one-count move
    (:func:`relaunch_ops`). ``[]`` for the paper's law. Python runs the reference
    controller to know where the decisions fall."""
    from epid.controller import MODE_CREEP, IPDController

    if params.law != "improved":
        return []
    k = params.float32_constants()
    per_count = params.K_m * params.K_AD
    ref = float(np.float32(0.5 * params.stroke))
    adc_ref = int(round(ref * per_count))
    off = max(1, int(round(0.5 * (params.e_out + params.e_near) * per_count)))  # counts
    cycle = params.n_vent + params.n_pre + params.n_pulse + params.n_brake
    span = float(k["u_hi"] - k["u_lo"])
    step = float(k["pre_step"])
    cycles = min(max_cycles, (int(math.ceil(span / step)) if step > 0 else 0) + 3)
    c = IPDController(params)
    ops: list[tuple] = [("I", adc_ref - off)]
    c.init(adc_ref - off)
    for limit, past in ((k["u_hi"], False), (k["u_lo"], True)):
        extra, adc = 2, adc_ref - off
        for _ in range((cycles + 1) * cycle + params.n_still + 2):
            if past and c.mode == MODE_CREEP and c.phase_n == params.n_vent:
                adc = adc_ref + off * c.creep_dir  # the next decision finds it past
            decided = c.mode == MODE_CREEP and c.phase_n == params.n_vent
            ops.append(("S", adc, ref))
            c.step(adc, ref)
            if decided and c.u_learn == limit:
                extra -= 1
                if extra < 0:
                    break
    return ops + relaunch_ops(params)


def relaunch_ops(params: Any) -> list[tuple]:
    """A sensor sequence through the improved law's relaunch brake (rule I6) and preload
    abort (rule I7), which the closed loop visits only on some drives: a bumpless init
    halfway between e_near and e_far short of the target, ``n_still + 5`` samples at rest
    there (MOVE, the piston stuck), a jump to 0.9 e_coast short (I6 brakes), one count
    toward the target at each of the five decisions after the first (I4's one-count rule),
    then at rest until a creep preload has run ``n_abort_from`` samples, a move of
    ``n_abort`` counts toward the target (I7 brakes) and cycles at rest (nothing learned
    at the first decision after it).
    ``[]`` for the paper's law. Python runs the reference controller to know where the
    preload and the decisions fall."""
    from epid.controller import MODE_CREEP, IPDController

    if params.law != "improved":
        return []
    per_count = params.K_m * params.K_AD
    adc_ref = int(round(0.5 * params.stroke * per_count))
    ref = float(np.float32(adc_ref / per_count))
    far = int(round(0.5 * (params.e_near + params.e_far) * per_count))
    coast = max(1, int(0.9 * params.e_coast * per_count))
    cycle = params.n_vent + params.n_pre + params.n_pulse + params.n_brake
    c = IPDController(params)
    adc = adc_ref - far
    ops: list[tuple] = [("I", adc)]
    c.init(adc)
    seq = [adc] * (params.n_still + 5) + [adc_ref - coast]
    for a in seq:
        ops.append(("S", a, ref))
        c.step(a, ref)
    adc, moved, decisions = adc_ref - coast, False, 0
    for _ in range(9 * cycle):
        creep = c.mode == MODE_CREEP
        if creep and c.phase_n == params.n_vent:  # this step decides
            decisions += 1
            if 2 <= decisions <= 6:
                adc += c.creep_dir  # one count toward the target
        at = params.n_vent + 1 + params.n_abort_from
        if creep and decisions >= 7 and not moved and c.phase_n == at:
            adc, moved = adc + c.creep_dir * params.n_abort, True  # I7
        ops.append(("S", adc, ref))
        c.step(adc, ref)
    return ops


def settle_ops(params: Any, hold: int = 20) -> list[tuple]:
    """A piston resting on its target, so the improved law's in-position rule is compared
    whatever the closed-loop run did: a bumpless init on the target, ``n_still + hold``
    samples at rest there (the law must enter HOLD), a push one count beyond ``e_out`` for
    ``hold`` samples (it must leave HOLD), and back to rest. ``[]`` for the paper's law."""
    if params.law != "improved":
        return []
    per_count = params.K_m * params.K_AD
    adc_ref = int(round(0.5 * params.stroke * per_count))
    ref = float(np.float32(adc_ref / per_count))
    push = int(math.ceil(params.e_out * per_count)) + 1
    rest = [("S", adc_ref, ref)] * (params.n_still + hold)
    return [("I", adc_ref), *rest, *[("S", adc_ref + push, ref)] * hold, *rest]


def b2b_ops(project: Project, trajectory: Any, params: Any) -> list[tuple]:
    """The back-to-back input: the closed-loop sequence (:func:`sensor_ops`), and for the
    improved law a settle sequence (:func:`settle_ops`) and its preload-learning sequence
    (:func:`learning_ops`) after it, so every mode is compared even when the closed loop
    does not visit it."""
    return sensor_ops(project, trajectory) + settle_ops(params) + learning_ops(params)


# --------------------------------------------------------------------------- the export


def dac_range(params: Any) -> tuple[int, int]:
    """The DAC counts of u_lo and u_hi as the controller computes them (float32)."""
    k = params.float32_constants()
    half = np.float32(0.5)
    lo, hi = (int(math.floor(float(k[u] * k["inv_K_DA"] + half))) for u in ("u_lo", "u_hi"))
    return min(lo, params.dac_max), min(hi, params.dac_max)


def _readme(
    project: Project, loaded: bool, prefix: str, params: Any, common: dict[str, str]
) -> str:
    k = params.float32_constants()
    case = "loaded" if loaded else "unloaded"
    ctl, fr = f"controller.{case}", f"friction.{case}"
    rows = [
        ("K_R", f"{params.K_R:g} V/V", project.source(ctl, "K_R")),
        ("T_1", f"{params.T_1:g} s", project.source(ctl, "T_1")),
        ("T_D", f"{params.T_D:g} s", project.source(ctl, "T_D")),
        ("N (derivative filter)", f"{params.N:g}", "epid.tuning.DERIVATIVE_FILTER_N"),
        ("T (sample time)", f"{params.T * 1e3:g} ms", project.source("plant", "T")),
        ("u_co (friction offset)", f"{params.u_co:g} V", project.source(fr, "u_co")),
        ("u_lo .. u_hi", f"{params.u_lo:g} .. {params.u_hi:g} V", project.source("valve", "u_lo")),
        ("K_m", f"{params.K_m:g} V/m", project.source("plant", "K_m")),
        ("K_AD", f"{params.K_AD:g} count/V", project.source("plant", "K_AD")),
        ("K_DA", f"{params.K_DA:g} V/count", project.source("plant", "K_DA")),
        ("stroke", f"{params.stroke * 1e3:g} mm", project.source("plant", "stroke")),
        ("deadband / hysteresis", f"{params.deadband:g} / {params.hysteresis:g} V", "epid default"),
        ("controller law", params.law, "epid export-c --law (epid.controller, law=)"),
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
    numbers = "\n".join(f"| {a} | {b} | {c.replace('|', '/')} |" for a, b, c in rows)
    dac_lo = int(math.floor(float(k["u_lo"] * k["inv_K_DA"] + np.float32(0.5))))
    dac_hi = min(
        int(math.floor(float(k["u_hi"] * k["inv_K_DA"] + np.float32(0.5)))), params.dac_max
    )
    values = dict(
        common,
        state_bytes=str(STATE_BYTES[params.law]),
        ref_example=c_float(0.5 * params.stroke)[:-1],
        T_us=str(int(round(params.T * 1e6))),
        T_ms=f"{params.T * 1e3:g}",
        K_DA=f"{params.K_DA:g}",
        dac_lo=str(dac_lo),
        dac_hi=str(dac_hi),
        dac_max=str(int(params.dac_max)),
        u_lo=f"{params.u_lo:g}",
        u_hi=f"{params.u_hi:g}",
        stroke_mm=f"{params.stroke * 1e3:g}",
        adc_max=str(int(params.adc_max)),
        adc_stroke=str(int(k["adc_stroke"])),
        numbers=numbers,
    )
    return fill("README.md", values)


def check_float32(params: Any) -> None:
    """Refuse a controller whose values the float32 C cannot hold (issue 14).

    Every float field of ``params`` and the reciprocals the C multiplies by (1/K_AD,
    1/K_DA) must be zero or within float32's normal range (1.18e-38 .. 3.40e38), and every
    constant :meth:`ControllerParams.float32_constants` writes must come out finite and not
    subnormal: K_AD = 1e300 would export INV_K_AD = 0.0f, a controller that cannot see.

    Raises
    ------
    DataError
        Naming the value, the float32 limit and the project key it comes from.
    """
    import dataclasses

    tiny = float(np.finfo(np.float32).tiny)
    big = float(np.finfo(np.float32).max)
    values = {
        f.name: getattr(params, f.name)
        for f in dataclasses.fields(params)
        if isinstance(getattr(params, f.name), float)
    }
    values["1/K_AD"] = 1.0 / params.K_AD
    values["1/K_DA"] = 1.0 / params.K_DA
    with np.errstate(all="ignore"):
        consts = params.float32_constants()
    values.update({f"C constant {k}": float(v) for k, v in consts.items()
                   if isinstance(v, np.floating)})  # fmt: skip
    for name, v in values.items():
        if not math.isfinite(v) or abs(v) > big:
            raise DataError(
                f"{name} = {v!r} overflows float32 (largest {big:.4g}); the C cannot hold it: "
                "check the project's value (epid params)"
            )
        if v != 0.0 and abs(v) < tiny:
            raise DataError(
                f"{name} = {v!r} underflows float32 (smallest normal {tiny:.4g}): the C would "
                "compute with 0; check the project's value (epid params)"
            )


def export_c(
    project: Project,
    loaded: bool = False,
    prefix: str = "epid",
    *,
    experiment: Experiment | None = None,
    command: str = "epid export-c",
    project_name: str = "the paper's values",
    date: str | None = None,
    plant: Project | None = None,
    plant_config: Any = None,
    python_run: bool = True,
    **overrides: float,
) -> tuple[Export, Any]:
    """Render the whole folder for one case; also returns the Python closed-loop run
    (:class:`epid.sim.closedloop.Trajectory`) whose sensor sequence is ``b2b_input.txt``.

    The controller comes from ``project`` (and ``overrides``). The drive that the C plant
    and the Python run simulate is ``plant`` with the simulator settings ``plant_config``
    (a :class:`~epid.sim.plant.SimConfig`: its valve delay, noise and seed also reach
    ``sil_main.c``); by default the same ``project`` with ``experiment.config()``. Passing a
    rig's truth as ``plant`` runs an identified controller on the true drive
    (:mod:`epid.rigloop`). ``experiment``: anything with ``reference(project)`` (x_ref per
    sample, piecewise constant), ``config()``, ``seed`` and ``noise``, like
    :class:`Experiment`. ``python_run=False`` skips the Python closed loop: the returned
    run is None and ``b2b_input.txt`` holds only the law's mode sequences.
    """
    from epid.controller import ControllerParams
    from epid.sim.closedloop import run_loop

    prefix = validate_prefix(prefix)
    exp = experiment or Experiment()
    params = ControllerParams.from_project(project, loaded, **overrides)
    check_law(params)
    check_float32(params)
    drive = project if plant is None else plant
    ref = exp.reference(drive)
    config = exp.config() if plant_config is None else plant_config
    traj = None
    if python_run:
        traj = run_loop(drive, loaded, ref, config, x0=float(ref[0]), tuned=project, **overrides)
    sil = replace(sil_spec(exp, ref), noise=config.noise, seed=config.seed)
    if traj is None:
        ops = settle_ops(params) + learning_ops(params)
    else:
        ops = b2b_ops(project, traj, params)
    ex = render(
        project,
        loaded,
        prefix,
        params=params,
        config=config,
        sil=sil,
        b2b_ops=ops,
        command=command,
        project_name=project_name,
        date=date,
        plant=drive,
    )
    common = {
        "prefix": prefix,
        "guard": prefix.upper(),
        "version": __version__,
        "command": command,
        "date": date or _dt.date.today().isoformat(),
        "project": project_name,
        "case": "loaded" if loaded else "unloaded",
    }
    ex.files["README.md"] = _readme(project, loaded, prefix, params, common)
    ex.info.update({"params": params, "experiment": exp})
    return ex, traj
