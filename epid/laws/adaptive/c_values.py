"""The adaptive law's C: its constants (literals with their sources), template values and
the size of its C state.

The constants are :meth:`epid.laws.adaptive.params.AdaptiveParams.float32_constants` bit
for bit, each with where it came from: a project key (``[valve] slope`` ...) or the law's
default (chosen on the rig family's design seeds, ``epid/laws/adaptive/params.py``; the C
comments name the module it had before issue 20, ``epid/laws/adaptive.py``, so that the
exported C stays bit-identical).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from epid.codegen.literals import Const, _src, c_float, comment

if TYPE_CHECKING:
    from epid.laws.adaptive.params import AdaptiveParams
    from epid.params import Project

__all__ = ["C_NAMES", "constants", "state_bytes", "template_values"]

#: C name -> (float32_constants key, C type, meaning and unit, project key or None)
C_NAMES: dict[str, tuple[str, str, str, tuple[str, str] | None]] = {
    "COUNT": ("count", "float", "one ADC count [m], 1/(K_m K_AD)", ("plant", "K_AD")),
    "INV_T": ("inv_T", "float", "1/T [1/s]", ("plant", "T")),
    "T_S": ("T", "float", "sampling time T [s]", ("plant", "T")),
    "REF_MAX": ("ref_max", "float", "largest reference [m] (the stroke)", ("plant", "stroke")),
    "INV_K_DA": ("inv_K_DA", "float", "DAC counts per volt", ("plant", "K_DA")),
    "AREA": ("A", "float", "piston area A [m^2]", ("plant", "A")),
    "LEN": ("L", "float", "stroke [m], the chambers' length", ("plant", "stroke")),
    "V_DEAD": ("V_dead", "float", "dead volume of each chamber [m^3] (epid default)", None),
    "P_0": ("p_0", "float", "ambient pressure [Pa]", ("plant", "p_0")),
    "SLOPE": ("slope", "float", "valve curve slope [Pa/V]", ("valve", "slope")),
    "INV_SLOPE": ("inv_slope", "float", "1/slope [V/Pa]", ("valve", "slope")),
    "U_DZ": ("u_dz", "float", "dead-zone end of the rising branch [V]", ("valve", "u_dz")),
    "HALF_W": ("half_w", "float", "half the loop width [V] (play)", ("valve", "width")),
    "U_LO": ("u_lo", "float", "usable range, lower end [V]", ("valve", "u_lo")),
    "U_HI": ("u_hi", "float", "usable range, upper end [V]", ("valve", "u_hi")),
    "P_HI": ("p_hi", "float", "set pressure at u_hi [Pa]", ("valve", "u_hi")),
    "P_LO": ("p_lo", "float", "lowest falling-branch set pressure [Pa]", ("valve", "width")),
    "P_LO_RISE": (
        "p_lo_rise",
        "float",
        "lowest rising-branch set pressure [Pa]",
        ("valve", "u_lo"),
    ),  # fmt: skip
    "P_B": ("p_b", "float", "the valves' bias pressure [Pa]", ("valve", "u_hi")),
    "INV_A": ("inv_A", "float", "1/A [1/m^2]", ("plant", "A")),
    "A_F": (
        "a_f",
        "float",
        "lag over the dead time's fraction of a sample",
        ("pressure", "theta"),
    ),  # fmt: skip
    "A_R": ("a_r", "float", "lag over the rest of the sample", ("pressure", "T_p")),
    "A_T": ("a_T", "float", "lag over one sample, exp(-T/T_p)", ("pressure", "T_p")),
    "INV_1M_AT": (
        "inv_1m_aT",
        "float",
        "1/(1 - exp(-T/T_p)): deadbeat gain",
        ("pressure", "T_p"),
    ),  # fmt: skip
    "TOL_P": (
        "tol_p",
        "float",
        "deadbeat: static command within this of the goal [Pa]",
        None,
    ),  # fmt: skip
    "F_C": ("F_c", "float", "Coulomb force F_c [N]", ("friction", "F_c")),
    "F_PRE": (
        "F_pre",
        "float",
        "preload of a jump [N], F_s (1 - gap) - gap_abs",
        ("friction", "F_s"),
    ),  # fmt: skip
    "F_B": ("F_b", "float", "brake goal [N], brake F_s", ("friction", "F_s")),
    "F_MAX": ("F_max", "float", "full drive [N], A p_hi", ("valve", "u_hi")),
    "F_TOL": ("F_tol", "float", "the preload is settled within this [N]", None),
    "F_STUCK": (
        "F_stuck",
        "float",
        "stuck-sensor fault: a force asked of this or more drives [N], "
        "min((F_s + F_max) / 2, 3 F_s)",
        ("friction", "F_s"),
    ),  # fmt: skip
    "INV_M": ("inv_m", "float", "1/m [1/kg]", ("plant", "m_p")),
    "THETA": ("theta", "float", "valve dead time [s]", ("pressure", "theta")),
    "K_F": ("k_f", "float", "viscous friction k_f [N s/m] (the brake guard's)", ("plant", "k_f")),
    "A_V": ("a_v", "float", "velocity filter pole", None),
    "B_V": ("b_v", "float", "velocity filter gain, 1 - a_v", None),
    "V_MIN": ("v_min", "float", "moving: speed above this [m/s]", None),
    "SIM_DT": ("sim_dt", "float", "brake prediction step [s]", None),
    "A_SIM": ("a_sim", "float", "lag over a prediction step", ("pressure", "T_p")),
    "E_IN0": ("e_in0", "float", "HOLD window at first [counts]", None),
    "E_OUT": ("e_out", "float", "HOLD is left beyond at least this [counts]", None),
    "T_RELAX": (
        "t_relax",
        "float",
        "the HOLD window grows from this [s] after a new reference",
        None,
    ),  # fmt: skip
    "RELAX": ("relax", "float", "the HOLD window grows by this [counts/s]", None),
    "E_IN_MAX": ("e_in_max", "float", "largest HOLD window [counts]", None),
    "ALLOW": ("allow", "float", "a jump may land this far beyond the target [m]", None),
    "CLIFF": ("cliff", "float", "a table segment steeper than this is a cliff [m]", None),
    "JUMP_AIM": ("jump_aim", "float", "aim of a jump, fraction of the distance", None),
    "JUMP_AIM_BIG": ("jump_aim_big", "float", "aim beyond D_BIG", None),
    "D_BIG": ("D_big", "float", "distance above which jumps aim shorter [m]", None),
    "AIM_UNSEEN": ("aim_unseen", "float", "aim where the table was not observed", None),
    "GIVE_F": (
        "give_f",
        "float",
        "nearer: a landing error below this fraction of the error",
        None,
    ),  # fmt: skip
    "PRE_GO": ("pre_go", "float", "a knob this long goes on when the preload slips", None),
    "G_MAX": ("g_max", "float", "largest ratio carried to the unseen knots", None),
    "G_MIN": ("g_min", "float", "smallest ratio carried, 1/G_MAX", None),
    "SUS_SAFETY": ("sus_safety", "float", "safety of the brake guard in a jump", None),
    "ETA": ("eta", "float", "jump table learning gain", None),
    "ETA_SMALL": ("eta_small", "float", "for jumps below SMALL", None),
    "SMALL": ("small", "float", "a small jump [m], 3 counts", ("plant", "K_AD")),
    "J_UNIT": ("J_unit", "float", "the jump table's unit [m]", None),
    "J_FLOOR": ("J_floor", "float", "floor of the table's ratios [m]", None),
    "P_UNIT": ("P_unit", "float", "the stored set pressures' unit [Pa]", None),
    "INV_P_UNIT": ("inv_P_unit", "float", "1/P_UNIT", None),
}

#: integer constants: C name -> (attribute of the params or constant key, meaning)
INTS: dict[str, tuple[str, str, str]] = {
    "ADC_MAX": ("uint16_t", "adc_max", "full-scale ADC count"),
    "ADC_STROKE": ("uint16_t", "adc_stroke", "ADC count of the stroke plus margin"),
    "DAC_MAX": ("uint16_t", "dac_max", "largest DAC count (5 V)"),
    "CODE_MAX": ("uint16_t", "code_max", "largest stored set pressure [10 Pa] (uint16)"),
    "ND": ("int", "n_delay", "whole samples of the valves' dead time"),
    "N_REST": ("uint8_t", "n_rest", "samples within a count: at rest (ends a jump's brake)"),
    "N_PRE_MAX": ("uint8_t", "n_pre_max", "longest preload [samples]"),
    "SIM_N": ("int", "sim_n", "steps of the brake prediction"),
    "N_GIVE": ("uint8_t", "n_give", "jumps in a row under a count before one is given up"),
    "N_STUCK": ("uint16_t", "n_stuck", "stuck-sensor fault: samples of drive without a count "
                "(2 x the time the identified drive needs to move a count at F_stuck)"),
}  # fmt: skip


#: the combined law's MOVE (epid/laws/adaptive/combined.py): C name -> as C_NAMES
MOVE_NAMES: dict[str, tuple[str, str, str, tuple[str, str] | None]] = {
    "K_R": ("K_R", "float", "the I-PD's proportional gain K_R [V/V]", ("controller", "K_R")),
    "C_I": ("c_i", "float", "integral increment per sample and volt, K_R T / T_1 (T_1 the "
            "I-PD's integral time [s])",
            ("controller", "T_1")),
    "A_D": ("a_d", "float", "derivative filter pole, T_f / (T_f + T), T_f = T_D / N",
            ("controller", "T_D")),
    "C_D": ("c_d", "float", "derivative gain, K_R T_D / (T_f + T)", ("controller", "T_D")),
    "INV_K_AD": ("inv_K_AD", "float", "volts of the position signal per count",
                 ("plant", "K_AD")),
    "K_M": ("K_m", "float", "position measuring gain [V/m]", ("plant", "K_m")),
    "F_U": ("F_u", "float", "force of a volt of the I-PD, A K_p [N/V] (Eq. 11)",
            ("pressure", "K_p")),
    "U_SPAN": ("u_span", "float", "anti-windup span of the I-PD, F_MAX / F_U [V]",
               ("pressure", "K_p")),
    "U_PRE": ("u_pre", "float", "the I-PD's start, F_PRE / F_U [V]", ("friction", "F_s")),
    "D_MOVE": ("d_move", "float", "moves longer than this start with the I-PD [m]", None),
    "MV_SAFETY": ("mv_safety", "float", "safety of the brake guard in MOVE", None),
    "MV_ALLOW": ("mv_allow", "float", "MOVE brakes this far beyond the target [m]", None),
}  # fmt: skip


def _source(project: Project, loaded: bool, key: tuple[str, str] | None) -> str:
    if key is None:
        return "the law's default (epid/laws/adaptive.py, chosen on the rig family's design seeds)"
    section, name = key
    if section in ("friction", "controller"):
        section += ".loaded" if loaded else ".unloaded"
    return _src(project, section, name)


def constants(project: Project, loaded: bool, params: AdaptiveParams) -> list[Const]:
    """The ``static const`` lines of NAME_ctrl.c for the adaptive law.

    Parameters
    ----------
    project : Project
        The project the parameters came from (each constant's source).
    loaded : bool
        The load case (the ``friction.*`` section named as source).
    params : AdaptiveParams
        The law's parameters (SI); their ``float32_constants`` are written bit for bit.

    Returns
    -------
    list[Const]
        The integer constants (:data:`INTS`), then the float ones (:data:`C_NAMES`), each
        with its doc (unit in brackets) and source.
    """
    k = params.float32_constants()
    out = []
    for name, (ctype, key, doc) in INTS.items():
        v = int(k[key]) if key in k else int(getattr(params, key))
        out.append(Const(ctype, name, f"{v}u" if ctype != "int" else str(v), f"{doc}: {v}",
                         "the export (epid/codegen/adaptive.py)"))  # fmt: skip
    names = {**C_NAMES, **MOVE_NAMES} if "move" in k else C_NAMES
    for name, (key, ctype, doc, src) in names.items():
        out.append(Const(ctype, name, c_float(k[key]), f"{doc}: {float(k[key]):.6g}",
                         _source(project, loaded, src)))  # fmt: skip
    return out


def template_values(project: Project, loaded: bool, params: AdaptiveParams) -> dict[str, str]:
    """The values the adaptive templates take besides the common ones.

    Parameters
    ----------
    project : Project
        The project the parameters came from (the constants' sources).
    loaded : bool
        The load case.
    params : AdaptiveParams
        The law's parameters, with their prior (:func:`epid.laws.adaptive.prior.with_prior`).

    Returns
    -------
    dict[str, str]
        ``constants`` (the C lines, the knots and the prior's bytes), ``n_buf``,
        ``n_knots``, ``n_stuck`` and ``law``, as ``string.Template`` fills them.
    """
    k = params.float32_constants()
    knots = ", ".join(c_float(u) for u in k["knots"])
    prior = ", ".join(f"{c}u" for c in k["prior_code"])
    lines = "\n".join(c.render() for c in constants(project, loaded, params))
    lines += (
        "\n/* the knots of the jump table [samples of full drive] */\n"
        f"static const float KNOTS[{len(k['knots'])}] = {{{knots}}};\n"
        "/* the table's prior: the law's own jumps on the identified drive, simulated at\n"
        " *   export (epid/laws/twin.py), one byte a knot (encode_jump) */\n"
        f"static const uint8_t PRIOR[{len(k['knots'])}] = {{{prior}}};"
    )
    return {
        "constants": lines,
        "n_buf": str(int(k["n_delay"]) + 1),
        "n_knots": str(len(k["knots"])),
        "n_stuck": str(int(k["n_stuck"])),
        "law": comment(params.law),
        "move": "1" if "move" in k else "0",
    }


def state_bytes(params: AdaptiveParams) -> int:
    """sizeof the C state on the Cortex-M4F [byte], from ``ctrl_adaptive.h``'s layout:
    8 floats and a uint32 (36 B), the delayed set pressures (2 x NBUF uint16), 5 uint16,
    the table (one byte a knot) and 10 bytes (phase, k_ph, still, rest_n, ok, dir,
    stuck_dir, faults, ready, nulls), padded to 4 (the footprint check measures the
    compiler's; a test compares the two).

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (``n_delay``, ``knots``).

    Returns
    -------
    int
        The size in bytes, a multiple of 4.
    """
    n_buf = int(params.n_delay) + 1
    size = 36 + 4 * n_buf + 10 + len(params.knots) + 10
    if getattr(params, "law", "") == "combined":  # MOVE: 4 floats and the byte ``moved``
        size += 4 * 4 + 1
    return 4 * math.ceil(size / 4)
