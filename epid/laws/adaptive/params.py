"""The adaptive law's parameters: the identified drive's values and the law's constants.

What each constant does and where it comes from: :mod:`epid.laws.adaptive.law` (the
law's docstring). :meth:`AdaptiveParams.from_project` needs no simulator; the jump
table's prior is the twin's (:mod:`epid.laws.adaptive.prior`), a step after it. The phases
(:data:`PHASES`, numbered ``PH_*``) are defined here once: the controller, the checks and
the registry read them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.errors import UsageError
from epid.laws.common import ADC_MAX, STUCK_FORCE_MAX, adc_stroke, dac_limit

if TYPE_CHECKING:
    from epid.params import Project

f32 = np.float32

__all__ = [
    "COMBINED_PHASES",
    "KNOTS",
    "PHASES",
    "AdaptiveParams",
    "decode_jump",
    "decode_units",
    "encode_jump",
]

#: The knob values [samples of full drive] at which the jump table is kept.
KNOTS = (0.0, 0.5, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 8.0, 12.0,
         24.0, 40.0, 64.0)  # fmt: skip
MAX_KNOTS = 32  # the C keeps the seen knots as the bits of a uint32
J_UNIT = 50e-6  # m, the jump table's unit
J_FLOOR = 1e-4  # m, added to both sides of a table ratio (a jump of 0 has a ratio)
P_UNIT = 10.0  # Pa, the delayed set pressures' unit
CODE_MAX = 65535  # the largest stored set pressure [P_UNIT] (uint16; 655 kPa): a valve
# curve that reaches more (u_hi = 24 V, slope = 1e8 Pa/V, u_dz = -5 V) is held there
MAX_DELAY = 4  # whole samples of valve dead time the C state can hold
REST_N_MAX = 16  # samples in the rest's sum (16 x 4095 fits a uint16)

PH_HOLD, PH_PRE, PH_SUS, PH_BRK = 0, 1, 2, 3

#: The phases by their number (``AdaptiveController.phase``, the C's ``PH_*``).
PHASES = ("HOLD", "PRE", "SUS", "BRK")
#: the combined law's (epid.laws.adaptive.combined): the I-PD's move and its brake
PH_MOVE, PH_MBRK = 4, 5
COMBINED_PHASES = (*PHASES, "MOVE", "MBRK")


def encode_jump(j_m: float) -> int:
    """The byte of a jump [m] (float32 and integer steps, as the C). q = round(j / J_UNIT)
    units; 0..31 are q itself; above, q is shifted right by h, rounding half up, to
    32..63, and the byte is ``(h + 1) << 5 | (q - 32)``: a 5-bit mantissa and a 3-bit
    exponent, linear to 1.55 mm in 50 um steps, then within 1.6 %, up to 0.2 m.

    Parameters
    ----------
    j_m : float, m
        The jump; zero, negative or NaN encodes as 0.

    Returns
    -------
    int
        The byte, 0 .. 255 (255 for a jump at or beyond the largest code, 0.2 m).
    """
    j = f32(j_m)
    if not j > f32(0.0):
        return 0
    qf = j / f32(J_UNIT) + f32(0.5)
    if qf >= f32(8064.0):
        return 255
    q = int(qf)
    if q < 32:
        return q
    h = 0
    while (q >> h) >= 64:
        h += 1
    q = (q + ((1 << h) >> 1)) >> h
    if q >= 64:
        q >>= 1
        h += 1
    return 255 if h > 6 else (h + 1) << 5 | (q - 32)


def decode_units(code: int) -> int:
    """The jump of a byte in J_UNIT (:func:`encode_jump`).

    Parameters
    ----------
    code : int
        A byte of :func:`encode_jump`.

    Returns
    -------
    int
        The jump in J_UNIT.
    """
    e, m = code >> 5, code & 31
    return m if e == 0 else (32 + m) << (e - 1)


def decode_jump(code: int) -> float:
    """The jump [m] of a byte (:func:`encode_jump`).

    Parameters
    ----------
    code : int
        A byte of :func:`encode_jump`.

    Returns
    -------
    float
        The jump in m.
    """
    return decode_units(code) * J_UNIT


@dataclass(frozen=True)
class AdaptiveParams:
    """Everything the adaptive law needs, SI units (floats rounded to float32 on use).

    Sensors and sampling: T [s], K_m [V/m], K_AD [count/V], K_DA [V/count], stroke [m],
    x_margin [m], dac_max, adc_max. Air and piston: A [m^2], V_dead [m^3] (each chamber's
    dead volume), p_0 [Pa], m [kg]. Valve (identified by ``epid hysteresis``): slope
    [Pa/V], u_dz, width, u_lo, u_hi [V]; T_p [s], theta [s] (``epid fit-step``).
    Friction (``epid breakaway``): F_s, F_c [N]; k_f [N s/m] (the project's, for the brake
    prediction). ``prior``: the jump table's prior at ``knots`` [m] (the twin's).
    The rest are the law's constants (module docstring; chosen on DESIGN seeds).
    """

    T: float
    K_m: float
    K_AD: float
    K_DA: float
    A: float
    p_0: float
    m: float
    slope: float
    u_dz: float
    width: float
    u_lo: float
    u_hi: float
    T_p: float
    theta: float
    F_s: float
    F_c: float
    k_f: float
    prior: tuple[float, ...]
    stroke: float = 0.5
    x_margin: float = 0.01
    dac_max: int = 2049
    adc_max: int = ADC_MAX
    V_dead: float = 5e-6
    law: str = "adaptive"
    # the law's constants: chosen on the rig family's DESIGN seeds 0-49 (epid.sim.rigs),
    # checked on design seeds 50-99; the VALIDATION seeds (1000-1099) judge them in
    # bench/bench_rigs.py (docs/closed_loop.md says which of its runs led to a change)
    gap: float = 0.06
    gap_abs: float = 0.5
    brake: float = 0.3
    tol_p: float = 1000.0
    f_tol: float = 0.15
    a_v: float = 0.5
    v_min: float = 0.02
    n_rest: int = 3
    n_pre_max: int = 100
    e_in0: float = 0.5
    e_out: float = 2.5
    t_relax: float = 2.0
    relax: float = 1.5
    e_in_max: float = 4.0
    allow: float = 0.5e-3
    jump_aim: float = 0.9
    jump_aim_big: float = 0.8
    D_big: float = 4e-3
    aim_unseen: float = 0.6
    n_give: int = 4  # design 0-49, checked on 50-99 (a time-based rule: 92.0 % loaded)
    g_max: float = 2.0  # design 0-99 (the fix of validation rig 1060's runaway table)
    pre_go: float = 12.0  # design 0-99 and the robustness table (bench_robustness.py)
    give_f: float = 0.8
    sus_safety: float = 2.0
    eta: float = 0.8
    eta_small: float = 0.4
    sim_n: int = 10
    sim_dt: float = 0.02
    knots: tuple[float, ...] = KNOTS

    def __post_init__(self) -> None:
        for name in ("T", "K_m", "K_AD", "K_DA", "A", "p_0", "m", "slope", "T_p", "F_s",
                     "stroke", "V_dead", "k_f"):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise UsageError(f"adaptive law: {name} = {v!r} must be positive")
        if not 0.0 <= self.theta <= MAX_DELAY * self.T:
            raise UsageError(
                f"adaptive law: the valve dead time theta = {self.theta * 1e3:g} ms must be "
                f"within 0 .. {MAX_DELAY * self.T * 1e3:g} ms (the C state holds "
                f"{MAX_DELAY} samples); sample faster or shorten the tubing"
            )
        if not 0.0 <= self.u_lo < self.u_hi:
            raise UsageError(f"usable range u_lo = {self.u_lo} .. u_hi = {self.u_hi} V is empty")
        if self.u_lo <= self.u_dz:
            raise UsageError(
                f"adaptive law: u_lo = {self.u_lo} V must be above the dead-zone end u_dz = "
                f"{self.u_dz} V (the model's static curve is the straight part)"
            )
        if not 0.0 < self.F_c <= self.F_s:
            raise UsageError(f"adaptive law: need 0 < F_c = {self.F_c} N <= F_s = {self.F_s} N")
        if self.F_pre <= 0 or self.F_max <= self.F_s:
            raise UsageError(
                f"adaptive law: the valves reach {self.F_max:.4g} N, not more than F_s = "
                f"{self.F_s:.4g} N: this drive cannot break away within u_lo .. u_hi"
            )
        if len(self.prior) != len(self.knots) or not 2 <= len(self.knots) <= MAX_KNOTS:
            raise UsageError(
                f"adaptive law: 2 .. {MAX_KNOTS} knots, and the prior needs one jump per knot"
            )

    # ------------------------------------------------------------------ derived
    @property
    def F_pre(self) -> float:
        return self.F_s * (1.0 - self.gap) - self.gap_abs

    @property
    def p_hi(self) -> float:
        return self.slope * (self.u_hi - self.u_dz)

    @property
    def F_max(self) -> float:
        return self.A * self.p_hi

    @property
    def F_stuck(self) -> float:
        """The stuck-sensor fault's watched force [N]: halfway from F_s to F_max, at most
        :data:`epid.laws.common.STUCK_FORCE_MAX` F_s (a big bore's F_max)."""
        return min(0.5 * (self.F_s + self.F_max), STUCK_FORCE_MAX * self.F_s)

    @property
    def stuck(self) -> tuple[int, float]:
        """(n_stuck [samples], t_1 [s]): :func:`epid.laws.common.stuck_samples` at F_stuck."""
        from epid.laws.common import stuck_samples

        return stuck_samples(self.T, self.T_p, self.theta, self.m, self.count, self.F_s,
                             self.F_c, self.F_stuck)  # fmt: skip

    @property
    def n_stuck(self) -> int:
        return self.stuck[0]

    @property
    def t_stuck(self) -> float:
        return self.stuck[1]

    @property
    def stuck_watch(self) -> str:
        """What the stuck-sensor fault watches, in words (the generated README's)."""
        return (
            f"the force asked of the valves, F_stuck = min((F_s + F_max) / 2, "
            f"{STUCK_FORCE_MAX:g} F_s) = "
            f"{self.F_stuck:.4g} N or more (a jump's full drive), counted over the jumps "
            "since the ADC last changed (a drive the other way restarts the count)"
        )

    @property
    def n_delay(self) -> int:
        return int(math.floor(self.theta / self.T + 1e-9))

    @property
    def count(self) -> float:
        """One ADC count [m]."""
        return 1.0 / (self.K_m * self.K_AD)

    @classmethod
    def from_project(cls, project: Project, loaded: bool, prior: Sequence[float] | None = None,
                     **overrides: Any) -> AdaptiveParams:  # fmt: skip
        """The law for ``project``'s identified drive, without the simulator: ``prior`` (one
        jump per knot, m) is the jump table's prior, zeros unless given. The twin's prior
        (:func:`epid.laws.adaptive.prior.with_prior`) is the next step of the registry's
        ``make_params`` (the export, the closed loop)."""
        pl, fr, va = project.plant, project.friction(loaded), project.valve
        values: dict[str, Any] = dict(
            T=pl.T, K_m=pl.K_m, K_AD=pl.K_AD, K_DA=pl.K_DA, A=pl.A, p_0=pl.p_0,
            m=project.moving_mass(loaded), slope=va.slope, u_dz=va.u_dz, width=va.width,
            u_lo=va.u_lo, u_hi=va.u_hi, T_p=project.pressure.T_p,
            theta=project.pressure.theta, F_s=fr.F_s, F_c=fr.F_c, k_f=pl.k_f,
            stroke=pl.stroke, dac_max=dac_limit(pl.K_DA),
            prior=tuple([0.0] * len(overrides.get("knots", KNOTS))),
        )  # fmt: skip
        values.update(overrides)
        p = cls(**values)
        if prior is None:
            return p
        return replace(p, prior=tuple(float(j) for j in prior))

    def to_dict(self) -> dict:
        return asdict(self)

    def float32_constants(self) -> dict[str, Any]:
        """The constants the step uses, float32 (ints as int): what the C writes."""
        T, T_p = self.T, self.T_p
        nd = self.n_delay
        f = self.theta / T - nd
        a_f = math.exp(-f * T / T_p)
        a_r = math.exp(-(1.0 - f) * T / T_p)
        w = self.width
        p_lo = self.slope * (self.u_lo + w - self.u_dz)
        k = {
            "count": f32(self.count),
            "inv_T": f32(1.0 / T),
            "T": f32(T),
            "ref_max": f32(self.stroke),
            "adc_stroke": min(
                adc_stroke(self.stroke, self.x_margin, self.K_m, self.K_AD), self.adc_max
            ),
            "inv_K_DA": f32(1.0 / self.K_DA),
            "A": f32(self.A),
            "L": f32(self.stroke),
            "V_dead": f32(self.V_dead),
            "p_0": f32(self.p_0),
            "slope": f32(self.slope),
            "inv_slope": f32(1.0 / self.slope),
            "u_dz": f32(self.u_dz),
            "half_w": f32(0.5 * w),
            "u_lo": f32(self.u_lo),
            "u_hi": f32(self.u_hi),
            "p_hi": f32(self.p_hi),
            "p_lo": f32(p_lo),
            "p_lo_rise": f32(self.slope * (self.u_lo - self.u_dz)),
            "p_b": f32(0.5 * (self.p_hi + p_lo)),
            "inv_A": f32(1.0 / self.A),
            "n_delay": nd,
            "a_f": f32(a_f),
            "a_r": f32(a_r),
            "a_T": f32(a_f * a_r),
            "inv_1m_aT": f32(1.0 / (1.0 - a_f * a_r)),
            "tol_p": f32(self.tol_p),
            "F_c": f32(self.F_c),
            "F_pre": f32(self.F_pre),
            "F_b": f32(self.brake * self.F_s),
            "F_max": f32(self.F_max),
            "F_tol": f32(self.f_tol),
            "inv_m": f32(1.0 / self.m),
            "theta": f32(self.theta),
            "k_f": f32(self.k_f),
            "a_v": f32(self.a_v),
            "b_v": f32(1.0 - self.a_v),
            "v_min": f32(self.v_min),
            "sim_dt": f32(self.sim_dt),
            "a_sim": f32(math.exp(-self.sim_dt / T_p)),
            "e_in0": f32(self.e_in0),
            "e_out": f32(self.e_out),
            "t_relax": f32(self.t_relax),
            "relax": f32(self.relax),
            "e_in_max": f32(self.e_in_max),
            "allow": f32(self.allow),
            "cliff": f32(2.0 * self.allow),
            "jump_aim": f32(self.jump_aim),
            "jump_aim_big": f32(self.jump_aim_big),
            "D_big": f32(self.D_big),
            "aim_unseen": f32(self.aim_unseen),
            "give_f": f32(self.give_f),
            "sus_safety": f32(self.sus_safety),
            "eta": f32(self.eta),
            "eta_small": f32(self.eta_small),
            "small": f32(3.0 * self.count),
            "J_unit": f32(J_UNIT),
            "J_floor": f32(J_FLOOR),
            "pre_go": f32(self.pre_go),
            "g_max": f32(self.g_max),
            "g_min": f32(1.0 / self.g_max),
            "P_unit": f32(P_UNIT),
            "inv_P_unit": f32(1.0 / P_UNIT),
            "code_max": CODE_MAX,
            "n_stuck": self.n_stuck,
            "F_stuck": f32(self.F_stuck),
        }
        k["knots"] = [f32(u) for u in self.knots]
        k["prior_code"] = [encode_jump(j) for j in self.prior]
        return k
