"""The reference position controller: the paper's I-PD (Figure 4) as it runs on the rig.

Small and pure (like simple-pid): no clock, no I/O; the caller feeds one ADC sample and
the reference every sampling period T and writes the two DAC counts it returns. It is
written so that a C port reproduces it bit for bit: every state variable and every
intermediate is an IEEE-754 single (``numpy.float32``), the operations are scalar and
happen in the order written below (one rounding per operation, no fused multiply-add:
compile the C with ``-ffp-contract=off``), and the constants are the float32 roundings of
the float64 values that :meth:`IPDParams.from_project` computes. The improved law
(:mod:`epid.laws.improved.law`) extends both classes; both laws are entries of
:mod:`epid.laws.registry`.

Interface (mirrors the C)::

    c = IPDController(IPDParams.from_project(project, loaded=False))
    c.init(adc)                                  # bumpless start at the current position
    dac_a, dac_b, faults = c.step(adc, ref_m)    # once per sample T

Signals. The loop works in volts of the position signal, as the paper's design does:
``y = adc * (1/K_AD)`` [V] (K_m x quantised; one count = 4.88 mV = 0.244 mm) and
``r = K_m * ref`` [V]; the command ``u_c`` [V] is the valve voltage above the friction
offset.

The step, in order (``f32`` everywhere; names as in the code and the C)::

    1. faults (latched, see below); if any: both valves vented, return (0, 0, flags)
    2. y  = f32(adc) * inv_K_AD                      V
       r  = f32(ref_m) * K_m                         V
       e  = r - y
    3. derivative on the measurement, first-order filter T_D s / (1 + T_D s / N),
       backward Euler (epid.tuning, "discrete time"):
       t  = y - y_prev
       D  = a_d * D - c_d * t                        (a_d * D first, then c_d * t)
    4. integral (set point on the integral only: the I-PD), candidate:
       Ic = I + c_i * e                              (c_i * e, then the sum)
       if |e| <= e_band: Ic = I                      (integration band; 0 = off)
       u  = (Ic - K_R * y) + D
    5. anti-windup by conditional integration with clamping: the integral may grow only
       until the command reaches its limit u_span = u_hi - u_co (the largest |u_c| the
       valve range can express), and is never pulled back by the clamp:
       if u > u_span and e > 0:    Ic = max(I, Ic - (u - u_span));  u = (Ic - K_R*y) + D
       if u < -u_span and e < 0:   Ic = min(I, Ic - (u + u_span));  u = (Ic - K_R*y) + D
       I  = Ic
       (A plain "skip the update when saturated" would freeze the integral for ever after a
       large step: the first candidate already exceeds the limit.)
    6. direction (which valve) from the switching variable w with the thresholds
       s_off < s_on: by default w = u, s_off = u_db (deadband), s_on = u_db + u_hy
       (hysteresis) [V]; with ``by_error`` w = e, s_off = K_m e_band,
       s_on = K_m (e_band + e_hysteresis) (the paper's literal "sign of the error"):
       idle (0):  w > s_on -> +1;   w < -s_on -> -1
       +1:        w < -s_on -> -1;  else w < s_off -> 0 (idle)
       -1:        w > s_on -> +1;   else w > -s_off -> 0 (idle)
    7. valve command: the friction offset in the direction of the action,
       m = u_co + u  (dir +1)   or   m = u_co - u  (dir -1),
       limited to [u_lo, u_hi] (the valve's usable range), then
       n = (int) floor(m * inv_K_DA + 0.5), limited to 0 .. dac_max;
       dir +1: (dac_a, dac_b) = (n, 0);  dir -1: (0, n);  idle: (0, 0).
       Valve A pressurises chamber A and drives +x; the other valve gets 0 V (vented).
    8. y_prev = y

The direction rule. The paper says "which valve is activated depends on the sign of the
control error"; we choose it by the sign of the control action u_c (what the I-PD asks
for), which differs from the error's sign while braking (P and D act on the measurement).
Around zero the rule has a deadband (|u| < u_db: both vented, the piston held by
stiction) and a hysteresis (a valve is switched on only when |u| exceeds u_db + u_hy), so
the one-count flicker of the ADC does not toggle the valves.

Faults and the stuck-sensor fault (step 1b and step 9) are the laws' common ones
(:mod:`epid.laws.common`: the bits, and ``n_stuck`` from :func:`~epid.laws.common.stuck_samples`).

Anti-windup: conditional integration with clamping (step 5) rather than back-calculation,
because it needs no tracking gain, never lets the integral carry the command past its limit
and is two comparisons and a max/min in C.

The derivative filter: ``N`` = :data:`epid.tuning.DERIVATIVE_FILTER_N` (20); see there.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from epid.errors import UsageError
from epid.laws.common import (
    ADC_MAX,
    FAULT_ADC_RAIL,
    FAULT_ADC_RANGE,
    FAULT_ADC_STUCK,
    FAULT_NOT_INIT,
    FAULT_REF,
    STUCK_N_DEFAULT,
    STUCK_N_MAX,
    adc_stroke,
    dac_limit,
    stuck_samples,
)
from epid.params import Project

f32 = np.float32

#: The law's phases (one: the I-PD), named in the fault check's figure.
PHASES = ("I-PD",)
#: sizeof the C state on the Cortex-M4F [byte] (ctrl.h without the improved law's part):
#: I, D, y_prev, u (4 floats), adc_prev, n_stuck (2 uint16), stuck_dir, direction,
#: faults, ready (4 bytes).
STATE_BYTES = 24

#: Direction-switch deadband and hysteresis [V of u_c], and the integration band [m].
#: The defaults (all 0) are the paper's rule exactly: the valve follows the sign of u_c.
#: On the simulator a 0.1 V / 0.1 V deadband/hysteresis quiets the loaded drive at rest
#: but does not reduce its error (see docs/closed_loop.md).
DEFAULT_DEADBAND = 0.0
DEFAULT_HYSTERESIS = 0.0
DEFAULT_E_BAND = 0.0


@dataclass(frozen=True)
class IPDParams:
    """Everything the paper's I-PD needs, in SI units (floats rounded to float32 on use).

    K_R : float, V/V        proportional gain (on the measurement)
    c_i : float, V/V        integral increment per sample and volt of error, K_R T / T_1
    a_d : float, 1          derivative filter pole, T_f / (T_f + T), T_f = T_D / N
    c_d : float, V/V        derivative gain, K_R T_D / (T_f + T)
    T, T_1, T_D : float, s  sampling time and the continuous gains (for the record)
    N : float, 1            derivative filter ratio
    K_m : float, V/m        position measuring gain
    K_AD : float, count/V   ADC gain
    K_DA : float, V/count   DAC gain
    u_co : float, V         friction offset (breakaway command)
    u_lo, u_hi : float, V   usable valve command range
    deadband : float, V     direction switch deadband on u_c
    hysteresis : float, V   extra |u_c| needed to switch a valve on
    e_band : float, m       no integration while |x_ref - x| <= e_band (0: off)
    e_hysteresis : float, m  with by_error: extra |e| needed to switch a valve on
    by_error : bool         choose the valve by the sign of the error, not of u_c
    stroke : float, m       reference range is [0, stroke]
    x_margin : float, m     positions beyond stroke + x_margin are a sensor fault
    dac_max : int           largest DAC count (the valves' 5 V input: 5 / K_DA)
    adc_max : int           full-scale ADC count
    n_stuck : int           stuck-sensor fault: samples without a count at u_stuck or more
                            (:func:`stuck_samples` in ``from_project``)
    t_stuck : float, s      the drive's time to move one count at u_stuck (its source)
    F_stuck : float, N      the static force of u_stuck (0: not computed)
    """

    K_R: float
    c_i: float
    a_d: float
    c_d: float
    T: float
    T_1: float
    T_D: float
    N: float
    K_m: float
    K_AD: float
    K_DA: float
    u_co: float
    u_lo: float
    u_hi: float
    deadband: float = DEFAULT_DEADBAND
    hysteresis: float = DEFAULT_HYSTERESIS
    e_band: float = DEFAULT_E_BAND
    e_hysteresis: float = 0.0
    by_error: bool = False
    stroke: float = 0.5
    x_margin: float = 0.01
    dac_max: int = 2049
    adc_max: int = ADC_MAX
    n_stuck: int = STUCK_N_DEFAULT
    t_stuck: float = 0.0
    F_stuck: float = 0.0

    #: the law's name in :data:`epid.laws.registry.LAWS` (a class constant, not a field)
    law: ClassVar[str] = "paper"
    #: the rules after steps 1-5 (the controller class that runs them checks it)
    rules: ClassVar[str] = "paper"

    def __post_init__(self) -> None:
        for name in ("K_R", "c_i", "T", "T_1", "N", "K_m", "K_AD", "K_DA", "stroke"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise UsageError(f"controller parameter {name} = {v!r} must be positive")
        for name in ("c_d", "T_D", "u_co", "deadband", "hysteresis", "e_band", "x_margin"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise UsageError(f"controller parameter {name} = {v!r} must be zero or positive")
        if not 0.0 <= self.a_d < 1.0:
            raise UsageError(f"derivative filter pole a_d = {self.a_d!r} must be in [0, 1)")
        if not (0.0 <= self.u_lo < self.u_hi):
            raise UsageError(f"usable range u_lo = {self.u_lo} .. u_hi = {self.u_hi} V is empty")
        if self.u_co >= self.u_hi:
            raise UsageError(
                f"friction offset u_co = {self.u_co} V is not below u_hi = {self.u_hi} V: "
                "the controller would have no command range left"
            )
        if int(self.n_stuck) != self.n_stuck or not 1 <= self.n_stuck <= STUCK_N_MAX:
            raise UsageError(
                f"controller parameter n_stuck = {self.n_stuck!r} must be a whole number "
                f"1 .. {STUCK_N_MAX}"
            )

    @classmethod
    def from_project(cls, project: Project, loaded: bool, **overrides: float) -> IPDParams:
        """Gains from ``[controller.*]`` (K_R, T_1, T_D), the law of :mod:`epid.tuning`.

        ``overrides`` replace any field (deadband, hysteresis, e_band, N, ...); N is applied
        before the discrete coefficients are computed.
        """
        from epid.tuning import DERIVATIVE_FILTER_N, discrete_ipd

        pl, ctl, fr, va = (
            project.plant,
            project.controller(loaded),
            project.friction(loaded),
            (project.valve),
        )
        N = float(overrides.pop("N", DERIVATIVE_FILTER_N))
        law = discrete_ipd(ctl.K_R, ctl.T_1, ctl.T_D, pl.T, N)
        values = dict(
            K_R=law.K_R, c_i=law.c_i, a_d=law.a_d, c_d=law.c_d, T=pl.T, T_1=ctl.T_1,
            T_D=ctl.T_D, N=N, K_m=pl.K_m, K_AD=pl.K_AD, K_DA=pl.K_DA, u_co=fr.u_co,
            u_lo=va.u_lo, u_hi=va.u_hi, stroke=pl.stroke,
            dac_max=dac_limit(pl.K_DA),
        )  # fmt: skip
        values.update(overrides)
        if "n_stuck" not in overrides:
            # the stuck-sensor window: the static force at u_stuck = (u_co + u_hi) / 2 is
            # F_s plus the valve curve's A slope (u_stuck - u_co)
            u_co, u_hi = float(values["u_co"]), float(values["u_hi"])
            F_k = fr.F_s + pl.A * va.slope * 0.5 * (u_hi - u_co)
            count = 1.0 / (float(values["K_m"]) * float(values["K_AD"]))
            pr = project.pressure
            m = project.moving_mass(loaded)
            n, t_1 = stuck_samples(float(values["T"]), pr.T_p, pr.theta, m, count, fr.F_s,
                                   fr.F_c, F_k)  # fmt: skip
            values.update(n_stuck=n, t_stuck=t_1, F_stuck=F_k)
        return cls(**values)

    def to_dict(self) -> dict:
        """Every field (SI) and the law's name."""
        return {"law": self.law, **asdict(self)}

    def float32_constants(self) -> dict[str, np.float32]:
        """The float32 constants the step uses (what the C export writes as literals)."""
        return {
            "K_R": f32(self.K_R),
            "c_i": f32(self.c_i),
            "a_d": f32(self.a_d),
            "c_d": f32(self.c_d),
            "K_m": f32(self.K_m),
            "inv_K_AD": f32(1.0 / self.K_AD),
            "inv_K_DA": f32(1.0 / self.K_DA),
            "u_co": f32(self.u_co),
            "u_lo": f32(self.u_lo),
            "u_hi": f32(self.u_hi),
            "u_span": f32(self.u_hi - self.u_co),
            "u_on": f32(self.deadband + self.hysteresis),
            "u_off": f32(self.deadband),
            "e_band": f32(self.e_band * self.K_m),  # V of the position signal
            "e_on": f32((self.e_band + self.e_hysteresis) * self.K_m),
            "ref_min": f32(0.0),
            "ref_max": f32(self.stroke),
            "adc_stroke": min(
                adc_stroke(self.stroke, self.x_margin, self.K_m, self.K_AD), self.adc_max
            ),
            "dac_stuck": self.dac_stuck,
            "n_stuck": int(self.n_stuck),
        }

    @property
    def u_stuck(self) -> float:
        """The stuck-sensor fault's watched command [V]: halfway from u_co to u_hi."""
        return 0.5 * (self.u_co + self.u_hi)

    @property
    def stuck_watch(self) -> str:
        """What the stuck-sensor fault watches, in words (the generated README's)."""
        return (
            f"a valve driven at u_stuck = (u_co + u_hi) / 2 = {self.u_stuck:.4g} V or more "
            f"(DAC {self.dac_stuck}), counted since the ADC last changed (samples without "
            "such a drive pause the count, the other valve restarts it)"
        )

    @property
    def dac_stuck(self) -> int:
        """The DAC count of :attr:`u_stuck` (step 7's float32 rounding)."""
        n = math.floor(float(f32(self.u_stuck) * f32(1.0 / self.K_DA) + f32(0.5)))
        return int(min(max(n, 1), self.dac_max))


#: The name of epid 0.1 for the paper's parameters.
ControllerParams = IPDParams


class IPDController:
    """The modified I-PD of Figure 4 with offset, valve selection, limits and faults (the
    improved law's controller, :class:`epid.laws.improved.law.ImprovedController`, extends it).

    State (float32 unless noted): ``I`` integral [V], ``D`` filtered derivative [V],
    ``y_prev`` last measurement [V], ``direction`` (int: -1, 0, +1), ``faults`` (int),
    ``initialised`` (bool); ``u`` is the last control action u_c [V] (for logs).
    """

    #: the rules after steps 1-5 it runs (:attr:`IPDParams.rules`)
    rules: ClassVar[str] = "paper"

    def __init__(self, params: IPDParams) -> None:
        if params.rules != self.rules:
            raise TypeError(
                f"{type(self).__name__} runs the {self.rules} rules, not {params.rules}'s: "
                "make the controller with the law's registry entry (make_controller)"
            )
        self.params = params
        k = params.float32_constants()
        self._K_R, self._c_i, self._a_d, self._c_d = k["K_R"], k["c_i"], k["a_d"], k["c_d"]
        self._K_m, self._inv_K_AD, self._inv_K_DA = k["K_m"], k["inv_K_AD"], k["inv_K_DA"]
        self._u_co, self._u_lo, self._u_hi, self._u_span = (
            k["u_co"], k["u_lo"], k["u_hi"], k["u_span"],
        )  # fmt: skip
        self._u_on, self._u_off, self._e_band = k["u_on"], k["u_off"], k["e_band"]
        self._by_error = bool(params.by_error)
        if self._by_error:
            self._s_on, self._s_off = k["e_on"], k["e_band"]
        else:
            self._s_on, self._s_off = k["u_on"], k["u_off"]
        self._ref_min, self._ref_max = k["ref_min"], k["ref_max"]
        self._adc_stroke = k["adc_stroke"]
        self._adc_max = int(params.adc_max)
        self._dac_max = int(params.dac_max)
        self._n_stuck, self._dac_stuck = int(k["n_stuck"]), int(k["dac_stuck"])
        self.adc_prev = 0  # stuck-sensor fault: the last ADC count,
        self.n_st = 0  # samples of drive since the last count (saturates at n_stuck),
        self.stuck_dir = 0  # the valve they drove at u_stuck or more
        self.I = f32(0.0)
        self.D = f32(0.0)
        self.y_prev = f32(0.0)
        self.u = f32(0.0)
        self.direction = 0
        self.faults = FAULT_NOT_INIT
        self.initialised = False
        self._law_constants(params, k)
        self._reset_law()

    def _law_constants(self, params: Any, k: dict[str, Any]) -> None:
        """A law that extends the I-PD takes its own constants here (the paper's: none)."""

    def _reset_law(self) -> None:
        """A law that extends the I-PD resets its own state here (at init; the paper's: none)."""

    # -------------------------------------------------------------------------------
    def _adc_faults(self, adc: int) -> int:
        if adc < 0 or adc > self._adc_max:
            return FAULT_ADC_RANGE
        if adc == 0 or adc == self._adc_max:
            return FAULT_ADC_RAIL
        if adc > self._adc_stroke:
            return FAULT_ADC_RANGE
        return 0

    def init(self, adc_pos: int) -> None:
        """Bumpless start at the current position: I = K_R y, D = 0, y_prev = y, idle.

        Clears the latched faults (a bad reading here sets them again).
        """
        adc = int(adc_pos)
        self.faults = self._adc_faults(adc)
        y = f32(adc) * self._inv_K_AD if self.faults == 0 else f32(0.0)
        self.I = self._K_R * y
        self.D = f32(0.0)
        self.y_prev = y
        self.u = f32(0.0)
        self.direction = 0
        self.adc_prev = adc
        self.n_st = 0
        self.stuck_dir = 0
        self.initialised = self.faults == 0
        self._reset_law()

    def step(self, adc_pos: int, ref_m: float) -> tuple[int, int, int]:
        """One sample: the position ADC count and the reference [m] -> (dac_a, dac_b, faults)."""
        adc = int(adc_pos)
        # 1. faults (sticky)
        flags = self.faults
        flags |= self._adc_faults(adc)
        r_m = f32(ref_m)
        if not (r_m >= self._ref_min and r_m <= self._ref_max):  # NaN fails both
            flags |= FAULT_REF
        # 1b. the stuck sensor: n_stuck samples of drive at u_stuck or more, and no count
        if adc != self.adc_prev:
            self.n_st = 0
        self.adc_prev = adc
        if self.n_st >= self._n_stuck:
            flags |= FAULT_ADC_STUCK
        if flags:
            self.faults = flags
            self.direction = 0
            self.u = f32(0.0)
            return 0, 0, flags
        # 2. measurement and error, volts of the position signal
        y = f32(adc) * self._inv_K_AD
        r = r_m * self._K_m
        e = r - y
        # 3. filtered derivative on the measurement
        t = y - self.y_prev
        D = self._a_d * self.D - self._c_d * t
        # 4. integral candidate (set point on I only)
        Ic = self.I + self._c_i * e
        if abs(e) <= self._e_band:
            Ic = self.I
        u = (Ic - self._K_R * y) + D
        # 5. anti-windup: the integral may not carry u beyond the usable span
        if u > self._u_span and e > 0:
            Ic = max(self.I, Ic - (u - self._u_span))
            u = (Ic - self._K_R * y) + D
        elif u < -self._u_span and e < 0:
            Ic = min(self.I, Ic - (u + self._u_span))
            u = (Ic - self._K_R * y) + D
        I_old = self.I  # (improved law: I is held outside MOVE)
        self.I = Ic
        self.D = D
        self.y_prev = y
        self.u = u
        return self._watch(*self._valves(adc, e, y, u, I_old))

    def _valves(
        self, adc: int, e: np.float32, y: np.float32, u: np.float32, I_old: np.float32
    ) -> tuple[int, int, int]:
        """Steps 6-7 (the improved law replaces them with its rules I1-I6)."""
        return self._paper_valves(e, u)

    def _watch(self, dac_a: int, dac_b: int, flags: int) -> tuple[int, int, int]:
        """Step 9: a sample of drive at u_stuck or more counts; another valve restarts."""
        w = 1 if dac_a >= self._dac_stuck else (-1 if dac_b >= self._dac_stuck else 0)
        if w != 0:
            if w != self.stuck_dir:
                self.n_st = 0
                self.stuck_dir = w
            if self.n_st < self._n_stuck:
                self.n_st += 1
        return dac_a, dac_b, flags

    def _paper_valves(self, e: np.float32, u: np.float32) -> tuple[int, int, int]:
        """Steps 6-7: the valve from the direction rule, the offset command, DAC counts."""
        # 6. direction with deadband and hysteresis, on u (paper) or on e (by_error)
        w = e if self._by_error else u
        d = self.direction
        if d == 0:
            if w > self._s_on:
                d = 1
            elif w < -self._s_on:
                d = -1
        elif d > 0:
            if w < -self._s_on:
                d = -1
            elif w < self._s_off:
                d = 0
        else:
            if w > self._s_on:
                d = 1
            elif w > -self._s_off:
                d = 0
        self.direction = d
        if d == 0:
            return 0, 0, 0
        # 7. valve command: offset in the direction of the action, limits, DAC counts
        m = self._u_co + u if d > 0 else self._u_co - u
        if m < self._u_lo:
            m = self._u_lo
        elif m > self._u_hi:
            m = self._u_hi
        n = int(np.floor(m * self._inv_K_DA + f32(0.5)))
        n = min(max(n, 0), self._dac_max)
        return (n, 0, 0) if d > 0 else (0, n, 0)

    # ------------------------------------------------------------ improved law only
    def _dac(self, m: np.float32) -> int:
        """Step 7's conversion: limit to [u_lo, u_hi], round to a DAC count, limit."""
        if m < self._u_lo:
            m = self._u_lo
        elif m > self._u_hi:
            m = self._u_hi
