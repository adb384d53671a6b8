"""The reference position controller: the paper's I-PD (Figure 4) as it runs on the rig.

Small and pure (like simple-pid): no clock, no I/O; the caller feeds one ADC sample and
the reference every sampling period T and writes the two DAC counts it returns. It is
written so that a C port reproduces it bit for bit: every state variable and every
intermediate is an IEEE-754 single (``numpy.float32``), the operations are scalar and
happen in the order written below (one rounding per operation, no fused multiply-add:
compile the C with ``-ffp-contract=off``), and the constants are the float32 roundings of
the float64 values that :meth:`IPDParams.from_project` computes (the improved law's:
:class:`ImprovedParams`, which extends them). Both laws are entries of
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

The improved law (:class:`ImprovedParams`, ``--law improved``). Steps 1-5 are
computed exactly as above (same float32 operations in the same order); the rules below
replace steps 6-7. Why: on the simulator the paper's law hunts in a stick-slip limit cycle
(docs/closed_loop.md): every breakaway from rest releases F_s - F_c that the lagging
pressure cannot take back before the piston has jumped several mm, so a correction from
rest must be a pulse whose force is already falling when the piston breaks away. Extra
state: ``mode`` (MOVE 0, HOLD 1, CREEP 2), ``still``, ``adc_anchor`` (int), ``phase_n``,
``creep_dir`` (int -1/0/+1), ``adc_cycle`` (int), ``relaunch``, ``skip`` (0/1),
``u_learn``, ``u_pre``, ``u_up``, ``u_cap`` (float32).
Constants (float32): ``e_in, e_out, e_near, e_far, e_coast, e_pre = K_m * (... [m])`` [V],
``u_pre0 = u_co - pre_drop``, ``pre_step``, ``pre_gain' = pre_gain / K_m`` [V/V],
``pre_max``, ``pre_slope`` [V per ADC count], ``pre_up0, pre_up, pre_up_max``,
``cap_drop, cap_up`` [V]; ints ``n_still, n_vent, n_pre, n_pulse, n_brake, n_abort``
(counts), ``n_abort_from`` (samples). ``ae = |e|`` (float32). The creep zone is ae <=
e_near; e_near < e_far gives it a hysteresis (no chatter at its edge)::

    I0. save I_old = I before step 5 stores Ic (the value of the previous sample)
    I1. rest detector, every sample: if |adc - adc_anchor| <= 1: still += 1
        else: adc_anchor = adc, still = 0
    I5. if mode != MOVE and ae > e_far: mode = MOVE, still = 0     (a new reference)
    MOVE: if still >= n_still and ae <= e_near:          (at rest near the target)
              I = K_R * y - D  (then u = 0; the integral is held from here on)
              relaunch = 0
              mode = HOLD if ae <= e_in else CREEP (phase_n = 0, creep_dir = 0)
              return (0, 0)
          I6. (stuck short of the creep zone: the I-PD winds up and the piston jumps)
          if ae > e_far:                 relaunch = 0
          elif still >= n_still:         relaunch = 1     (at rest, e_near < ae <= e_far)
          elif relaunch and still == 0 and ae <= e_coast:   (broke loose, nearly there)
              I = K_R * y - D, relaunch = 0, mode = CREEP, s = +1 if e > 0 else -1,
              creep_dir = s, adc_cycle = adc, skip = 1, brake (below) from this sample:
              phase_n = n_vent + n_pre + n_pulse + 1, return valve -s at u_hi
          steps 6-7 of the paper's law with this u
    HOLD, CREEP: I = I_old (I2: the integral is held), u = 0, direction = 0
    I2. HOLD (in position): both vented while ae <= e_out; else mode = CREEP
        (phase_n = 0, creep_dir = 0), return (0, 0) (hysteresis e_in < e_out)
    I3. CREEP, a cycle of n_vent + n_pre + n_pulse + n_brake samples; k = phase_n,
        phase_n = k + 1:
        k < n_vent:                    both vented (the piston comes to rest)
        k == n_vent (decision):        if ae <= e_in: mode = HOLD, return (0, 0)
                                       s = +1 if e > 0 else -1
                                       I4 (if skip: skip = 0, elif creep_dir != 0),
                                       then creep_dir = s, adc_cycle = adc,
                                       g = min(pre_gain' * (ae - e_pre), pre_max),
                                       u_pre = min(u_learn + g, u_cap)
        j = k - n_vent < n_pre:        valve s at u_pre (preload), the other vented;
                                       I7 (abort): if j >= n_abort_from and
                                       s * (adc - adc_cycle) >= n_abort (the preload
                                       itself broke the piston loose): u_cap = u_pre -
                                       cap_drop, skip = 1, brake from this sample
                                       (phase_n = n_vent + n_pre + n_pulse + 1)
        next n_pulse samples:          valve s at u_hi (pulse)
        next n_brake samples:          valve -s at u_hi, valve s vented (brake)
        then:                          both vented, phase_n = 1 (next cycle)
        "valve s at m": step 7's limits and rounding (m in [u_lo, u_hi], DAC counts),
        valve A for s = +1, B for s = -1, the other 0.
    I4. learning the preload at a decision, from the last cycle's move
        moved = creep_dir * (adc - adc_cycle) [counts] (a pulse moves the piston about
        (u_pre - u_learn) / pre_slope + 1 counts, so u_learn estimates the preload at
        which a pulse moves it one count):
        moved >= 2:  u_learn = u_pre - (moved - 1) * pre_slope, u_up = pre_up
        moved < 1:   if u_pre >= u_cap: u_cap = min(u_cap + cap_up, u_hi)
                     u_learn = u_learn + u_up, u_up = pre_up_max
        moved == 1:  u_up = pre_up; if s == creep_dir: u_learn = u_learn + pre_step
        then u_learn limited to [u_lo, u_hi]. u_learn starts at u_pre0, u_up at pre_up0,
        u_cap at u_hi (init); all are kept across steps.

Faults (bits of ``fault_flags``; sticky: once set, the outputs stay vented until
:meth:`IPDController.init` is called again):

==================  ===  =====================================================================
FAULT_REF           1    reference NaN/inf or outside [0, stroke]
FAULT_ADC_RAIL      2    ADC count at a rail (0 or adc_max = 4095): a broken potentiometer
                         wire reads 0, a short reads full scale. The end stop x = 0 reads 0
                         too; references are kept inside the stroke so the loop never
                         drives there.
FAULT_ADC_RANGE     4    count outside 0 .. adc_max (not a 12-bit reading) or beyond the
                         stroke by more than x_margin (count > adc_stroke)
FAULT_NOT_INIT      8    step() before init()
FAULT_ADC_STUCK     16   the ADC unchanged (not by one count) for ``n_stuck`` samples in a row
                         while the law drove one valve (the same one) at ``u_stuck`` or more:
                         a frozen sensor (a stuck converter, a potentiometer wiper that lost
                         its track) while the piston runs. Without it a frozen mid-range
                         reading lets the I-PD wind up and drive the piston into the end stop.
==================  ===  =====================================================================

The stuck-sensor fault (step 1b and step 9). ``n_st`` counts the samples since the ADC last
changed in which the law drove one valve (the same one) at u_stuck or more. Step 1b: if
``adc != adc_prev``: ``n_st = 0``; then ``adc_prev = adc``; ``n_st >= n_stuck`` sets the
fault. Step 9, after the valves: ``w`` = +1 if dac_a >= dac_stuck, -1 if dac_b >=
dac_stuck, else 0; if ``w != 0``: a ``w`` other than ``stuck_dir`` restarts the count
(``n_st = 0``, ``stuck_dir = w``), then ``n_st += 1`` (it stops at n_stuck). Samples
without such a drive neither count nor restart it: a law that drives in pulses (the
adaptive law's jumps, 12 samples of full drive between a preload and a brake) is caught as
one that drives without a pause.
The watched level is halfway from breakaway to full drive, ``u_stuck = (u_co + u_hi) / 2``
(``dac_stuck`` its DAC count, step 7's rounding), so that a command creeping just above the
friction offset (the I-PD's stick phase, an identified u_co a little low) is not watched,
and the time a piston needs to move a count there is finite. ``n_stuck`` is that time, from
the identified drive, times :data:`STUCK_SAFETY` (:func:`stuck_samples`): with
``F_k = F_s + A slope (u_stuck - u_co)`` the static force of the watched command,

    t_1 = theta + T_p ln(F_k / (F_k - F_s)) + sqrt(2 m c / (F_k - F_c))
    n_stuck = ceil(STUCK_SAFETY t_1 / T), limited to STUCK_N_MIN .. STUCK_N_MAX

(the valve's dead time; the lag until a chamber vented at first reaches the breakaway
force F_s; the time to move one count c = 1 / (K_m K_AD) under the force left once the
friction has dropped to F_c, viscous friction neglected). Paper's project: 0.141 s, 29
samples unloaded; 0.201 s, 41 samples loaded (T = 10 ms). On the Figure 8 experiment the
most such samples without a count are 13 (paper's law) and 11 (improved law), 5 for the
adaptive law; on the CI rigs 5000-5009 (identified controllers on the true drives, both
loads) at most 0.54 of their n_stuck (0.19 for the adaptive law).

Anti-windup: conditional integration with clamping (step 5) rather than back-calculation,
because it needs no tracking gain, never lets the integral carry the command past its limit
and is two comparisons and a max/min in C.

The derivative filter: ``N`` = :data:`epid.tuning.DERIVATIVE_FILTER_N` (20); see there.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from epid.errors import UsageError
from epid.params import Project

f32 = np.float32

FAULT_REF = 1
FAULT_ADC_RAIL = 2
FAULT_ADC_RANGE = 4
FAULT_NOT_INIT = 8
FAULT_ADC_STUCK = 16
MODE_MOVE, MODE_HOLD, MODE_CREEP = 0, 1, 2  # improved law's modes

FAULT_NAMES = {
    FAULT_REF: "reference NaN or outside the stroke",
    FAULT_ADC_RAIL: "position ADC at a rail (0 or 4095)",
    FAULT_ADC_RANGE: "position ADC out of range / beyond the stroke",
    FAULT_NOT_INIT: "step before init",
    FAULT_ADC_STUCK: "position ADC frozen while a valve drives",
}

#: The stuck-sensor fault's safety factor on the time the identified drive needs to move
#: one count beyond the watched level (:func:`stuck_samples`).
STUCK_SAFETY = 2.0
#: n_stuck's range [samples]: at least 20 (a slow sample time never decides on a few
#: samples; the checks' common fault cases drive a held piston for 15), at most 2000
#: (the C's uint16 counter; 20 s at 10 ms).
STUCK_N_MIN, STUCK_N_MAX = 20, 2000
#: n_stuck of an IPDParams made without a project (``from_project`` computes it).
STUCK_N_DEFAULT = 50

#: Direction-switch deadband and hysteresis [V of u_c], and the integration band [m].
#: The defaults (all 0) are the paper's rule exactly: the valve follows the sign of u_c.
#: On the simulator a 0.1 V / 0.1 V deadband/hysteresis quiets the loaded drive at rest
#: but does not reduce its error (see docs/closed_loop.md).
DEFAULT_DEADBAND = 0.0
DEFAULT_HYSTERESIS = 0.0
DEFAULT_E_BAND = 0.0

#: The improved law's defaults (:class:`ImprovedParams`; rules I0-I7 in the module docstring).
#: The improved law's float (>= 0) and whole-number (>= 1) parameters.
IMPROVED_FLOATS = (
    "e_in", "e_out", "e_near", "e_far", "e_coast", "pre_drop", "pre_step", "pre_gain", "e_pre",
    "pre_max", "pre_slope", "pre_up0", "pre_up", "pre_up_max", "cap_drop", "cap_up",
)  # fmt: skip
IMPROVED_INTS = ("n_still", "n_vent", "n_pre", "n_pulse", "n_brake", "n_abort", "n_abort_from")
IMPROVED_E_IN = 0.5e-3  # m, in-position window: enter (about 2 ADC counts)
IMPROVED_E_OUT = 1.0e-3  # m, in-position window: leave (about 4 counts)
IMPROVED_E_NEAR = 15e-3  # m, near zone: creep pulses instead of the I-PD
IMPROVED_E_FAR = 20e-3  # m, creep zone's outer edge (hysteresis); stuck within it: I6
IMPROVED_E_COAST = 3e-3  # m, I6: a relaunched piston is braked this far from the target
IMPROVED_N_STILL = 5  # samples within one count: the piston is at rest
IMPROVED_N_VENT = 10  # samples, creep cycle: both vented (the piston comes to rest)
IMPROVED_N_PRE = 25  # samples, creep cycle: preload on the driving valve
IMPROVED_N_PULSE = 4  # samples, creep cycle: driving valve at u_hi
IMPROVED_N_BRAKE = 6  # samples, creep cycle: driving valve vented, the other at u_hi
IMPROVED_PRE_DROP = 0.15  # V, first preload u_co - pre_drop
IMPROVED_PRE_STEP = 0.015  # V, preload raise after a pulse that moved one count short
IMPROVED_PRE_GAIN = 20.0  # V/m, extra preload per metre of error beyond e_pre
IMPROVED_E_PRE = 0.25e-3  # m, error at which the extra preload is zero
IMPROVED_PRE_MAX = 0.2  # V, largest extra preload
IMPROVED_PRE_SLOPE = 0.0087  # V of preload per ADC count a pulse moves (learning model)
IMPROVED_PRE_UP0 = 0.06  # V, first raise after a pulse that did not move
IMPROVED_PRE_UP = 0.04  # V, raise after a non-moving pulse that follows a move
IMPROVED_PRE_UP_MAX = 0.08  # V, the raise doubles while pulses do not move, up to this
IMPROVED_CAP_DROP = 0.05  # V, I7: preload limit = a preload that broke away - cap_drop
IMPROVED_CAP_UP = 0.02  # V, the limit rises by this after a capped pulse that did not move
IMPROVED_N_ABORT = 2  # ADC counts of move during the preload that abort the cycle (I7)
IMPROVED_N_ABORT_FROM = 5  # samples into the preload before I7 watches


def stuck_samples(
    T: float,
    T_p: float,
    theta: float,
    m: float,
    count: float,
    F_s: float,
    F_c: float,
    F_k: float,
) -> tuple[int, float]:
    """The stuck-sensor fault's window: (n_stuck [samples], t_1 [s]).

    t_1 is the time the drive needs to move one ADC count ``count`` [m] once its command's
    static force is ``F_k`` [N] (beyond the breakaway force F_s): the dead time ``theta``,
    the lag ``T_p`` until a vented chamber's force reaches F_s, and the move under
    ``F_k - F_c`` of the mass ``m`` (module docstring). n_stuck = ceil(STUCK_SAFETY t_1 / T)
    within STUCK_N_MIN .. STUCK_N_MAX (the largest where t_1 is not finite).
    """
    if not (F_k > F_s and F_k > F_c and m > 0 and count > 0 and T > 0):
        return STUCK_N_MAX, math.inf
    t_1 = theta + T_p * math.log(F_k / (F_k - F_s)) + math.sqrt(2.0 * m * count / (F_k - F_c))
    n = STUCK_SAFETY * t_1 / T
    if not math.isfinite(n) or n >= STUCK_N_MAX:
        return STUCK_N_MAX, t_1
    return max(STUCK_N_MIN, math.ceil(n - 1e-9)), t_1


def fault_text(flags: int) -> str:
    """The names of the set fault bits, '' for none."""
    return ", ".join(name for bit, name in FAULT_NAMES.items() if flags & bit)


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
    adc_max: int = 4095
    n_stuck: int = STUCK_N_DEFAULT
    t_stuck: float = 0.0
    F_stuck: float = 0.0

    #: the law's name in :data:`epid.laws.registry.LAWS` (a class constant, not a field)
    law: ClassVar[str] = "paper"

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
            dac_max=min(4095, int(math.floor(5.0 / pl.K_DA + 1e-9))),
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
        adc_stroke = math.floor((self.stroke + self.x_margin) * self.K_m * self.K_AD)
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
            "adc_stroke": min(int(adc_stroke), self.adc_max),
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


@dataclass(frozen=True)
class ImprovedParams(IPDParams):
    """The improved law's parameters: the paper's I-PD (:class:`IPDParams`, steps 1-5) and
    the rules I0-I7 that replace its steps 6-7 (module docstring); SI units.

    e_in, e_out : float, m      in-position window, enter and leave
    e_near, e_far : float, m    creep zone and its outer edge
    e_coast : float, m          I6: a relaunched piston is braked this far from the target
    n_still, n_vent, n_pre, n_pulse, n_brake : int   samples (rest, creep cycle parts)
    pre_drop, pre_step, pre_max, pre_up0, pre_up, pre_up_max, cap_drop, cap_up : float, V
    pre_gain : float, V/m       extra preload per metre of error beyond e_pre [m]
    pre_slope : float, V/count  preload per ADC count a pulse moves
    n_abort : int               ADC counts of move during the preload that abort it (I7)
    n_abort_from : int          samples into the preload before I7 watches
    """

    e_in: float = IMPROVED_E_IN
    e_out: float = IMPROVED_E_OUT
    e_near: float = IMPROVED_E_NEAR
    e_far: float = IMPROVED_E_FAR
    e_coast: float = IMPROVED_E_COAST
    n_still: int = IMPROVED_N_STILL
    n_vent: int = IMPROVED_N_VENT
    n_pre: int = IMPROVED_N_PRE
    n_pulse: int = IMPROVED_N_PULSE
    n_brake: int = IMPROVED_N_BRAKE
    pre_drop: float = IMPROVED_PRE_DROP
    pre_step: float = IMPROVED_PRE_STEP
    pre_gain: float = IMPROVED_PRE_GAIN
    e_pre: float = IMPROVED_E_PRE
    pre_max: float = IMPROVED_PRE_MAX
    pre_slope: float = IMPROVED_PRE_SLOPE
    pre_up0: float = IMPROVED_PRE_UP0
    pre_up: float = IMPROVED_PRE_UP
    pre_up_max: float = IMPROVED_PRE_UP_MAX
    cap_drop: float = IMPROVED_CAP_DROP
    cap_up: float = IMPROVED_CAP_UP
    n_abort: int = IMPROVED_N_ABORT
    n_abort_from: int = IMPROVED_N_ABORT_FROM

    law: ClassVar[str] = "improved"

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in IMPROVED_FLOATS:
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise UsageError(f"controller parameter {name} = {v!r} must be >= 0")
        if not self.e_in < self.e_out < self.e_near < self.e_far:
            raise UsageError(
                "improved law: the windows need e_in < e_out < e_near < e_far, got "
                f"{self.e_in}, {self.e_out}, {self.e_near}, {self.e_far} m"
            )
        if not (self.e_pre < self.e_in and self.e_coast < self.e_near):
            raise UsageError(
                f"improved law: need e_pre < e_in and e_coast < e_near, got {self.e_pre}, "
                f"{self.e_in}, {self.e_coast}, {self.e_near} m"
            )
        for name in IMPROVED_INTS:
            if int(getattr(self, name)) < 1:
                raise UsageError(f"improved law: {name} must be a whole number >= 1")

    def float32_constants(self) -> dict[str, np.float32]:
        """The paper's constants and the improved law's (windows in V of the position signal)."""
        return {
            **super().float32_constants(),
            "e_in": f32(self.e_in * self.K_m),
            "e_out": f32(self.e_out * self.K_m),
            "e_near": f32(self.e_near * self.K_m),
            "e_far": f32(self.e_far * self.K_m),
            "e_coast": f32(self.e_coast * self.K_m),
            "u_pre0": f32(self.u_co - self.pre_drop),
            "pre_step": f32(self.pre_step),
            "pre_gain": f32(self.pre_gain / self.K_m),  # V of command per V of error
            "e_pre": f32(self.e_pre * self.K_m),
            "pre_max": f32(self.pre_max),
            "pre_slope": f32(self.pre_slope),
            "pre_up0": f32(self.pre_up0),
            "pre_up": f32(self.pre_up),
            "pre_up_max": f32(self.pre_up_max),
            "cap_drop": f32(self.cap_drop),
            "cap_up": f32(self.cap_up),
        }


class IPDController:
    """The modified I-PD of Figure 4 with offset, valve selection, limits and faults.

    State (float32 unless noted): ``I`` integral [V], ``D`` filtered derivative [V],
    ``y_prev`` last measurement [V], ``direction`` (int: -1, 0, +1), ``faults`` (int),
    ``initialised`` (bool); ``u`` is the last control action u_c [V] (for logs).
    """

    def __init__(self, params: IPDParams) -> None:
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
        self._improved = isinstance(params, ImprovedParams)
        if self._improved:
            self._improved_constants(params, k)
        self._reset_improved()

    def _improved_constants(self, params: ImprovedParams, k: dict[str, np.float32]) -> None:
        """The improved law's constants (rules I0-I7)."""
        self._e_in, self._e_out, self._e_near = k["e_in"], k["e_out"], k["e_near"]
        self._u_pre0, self._pre_step, self._pre_gain = k["u_pre0"], k["pre_step"], k["pre_gain"]
        self._n_still = int(params.n_still)
        self._n_vent, self._n_pre = int(params.n_vent), int(params.n_pre)
        self._n_pulse, self._n_brake = int(params.n_pulse), int(params.n_brake)
        self._e_far, self._e_coast, self._e_pre = k["e_far"], k["e_coast"], k["e_pre"]
        self._pre_max, self._pre_slope = k["pre_max"], k["pre_slope"]
        self._pre_up0, self._pre_up, self._pre_up_max = k["pre_up0"], k["pre_up"], k["pre_up_max"]
        self._cap_drop, self._cap_up = k["cap_drop"], k["cap_up"]
        self._n_abort, self._n_abort_from = int(params.n_abort), int(params.n_abort_from)

    def _reset_improved(self) -> None:
        self.mode = MODE_MOVE
        if not self._improved:
            return
        self.still = 0  # samples at rest (within one count of adc_anchor)
        self.adc_anchor = -10  # never a reading: the first sample starts a new count
        self.phase_n = 0  # samples into the creep cycle
        self.creep_dir = 0  # +1 valve A drives, -1 valve B drives, 0 first cycle
        self.adc_cycle = 0  # ADC count at the last creep decision
        self.u_learn = self._u_pre0  # learned preload [V], float32
        self.u_pre = self._u_pre0  # this cycle's preload [V], float32
        self.u_up = self._pre_up0  # raise after a pulse that did not move [V], float32
        self.u_cap = self._u_hi  # preload limit (I7) [V], float32
        self.relaunch = 0  # I6: the piston stuck in MOVE short of the creep zone
        self.skip = 0  # no learning at the next decision (the last cycle was cut short)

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
        self._reset_improved()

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
        if self._improved:  # ---- improved law: rules I1-I6 replace steps 6-7
            return self._watch(*self._improved_step(adc, e, y, u, I_old))
        return self._watch(*self._paper_valves(e, u))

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
        n = int(np.floor(m * self._inv_K_DA + f32(0.5)))
        return min(max(n, 0), self._dac_max)

    def _drive(self, s: int, m: np.float32) -> tuple[int, int, int]:
        """Valve A (s > 0) or B (s < 0) at command m [V], the other vented."""
        n = self._dac(m)
        return (n, 0, 0) if s > 0 else (0, n, 0)

    def _hold_integral(self, y: np.float32) -> None:
        """I1/I2 entry: I = K_R y - D, so that u = 0 at this sample, and hold it there."""
        self.I = self._K_R * y - self.D
        self.u = f32(0.0)
        self.direction = 0

    def _learn(self, s: int, moved: int) -> None:
        """I4. The learned preload from the last cycle's move [counts toward its target]."""
        if moved >= 2:  # moved: the preload at which a pulse moves one count
            self.u_learn = self.u_pre - f32(moved - 1) * self._pre_slope
            self.u_up = self._pre_up
        elif moved < 1:  # did not move: raise, by pre_up_max from the next one on
            if self.u_pre >= self.u_cap:
                self.u_cap = self.u_cap + self._cap_up
                if self.u_cap > self._u_hi:
                    self.u_cap = self._u_hi
            self.u_learn = self.u_learn + self.u_up
            self.u_up = self._pre_up_max
        else:  # one count
            self.u_up = self._pre_up
            if s == self.creep_dir:  # still short: a little more
                self.u_learn = self.u_learn + self._pre_step
        if self.u_learn < self._u_lo:
            self.u_learn = self._u_lo
        elif self.u_learn > self._u_hi:
            self.u_learn = self._u_hi

    def _improved_step(
        self, adc: int, e: np.float32, y: np.float32, u: np.float32, I_old: np.float32
    ) -> tuple[int, int, int]:
        ae = abs(e)
        # I1. rest detector (every sample, all modes)
        if abs(adc - self.adc_anchor) <= 1:
            self.still += 1
        else:
            self.adc_anchor = adc
            self.still = 0
        mode = self.mode
        # I5. far from the target: back to the paper's I-PD (bumpless: I was set so u = 0)
        if mode != MODE_MOVE and ae > self._e_far:
            self.mode = mode = MODE_MOVE
            self.still = 0
        if mode == MODE_MOVE:
            if self.still >= self._n_still and ae <= self._e_near:
                self._hold_integral(y)
                self.relaunch = 0
                if ae <= self._e_in:
                    self.mode = MODE_HOLD
                    return 0, 0, 0
                self.mode = MODE_CREEP
                self.phase_n = 0
                self.creep_dir = 0
                return 0, 0, 0
            # I6. stuck short of the creep zone: brake the jump the wound-up I-PD makes
            if ae > self._e_far:
                self.relaunch = 0
            elif self.still >= self._n_still:
                self.relaunch = 1
            elif self.relaunch and self.still == 0 and ae <= self._e_coast:
                self._hold_integral(y)
                self.relaunch = 0
                self.mode = MODE_CREEP
                s = 1 if e > 0 else -1
                self.creep_dir = s
                self.adc_cycle = adc
                self.skip = 1
                self.phase_n = self._n_vent + self._n_pre + self._n_pulse + 1
                return self._drive(-s, self._u_hi)
            return self._paper_valves(e, u)
        self.I = I_old  # I2: the integral is held outside MOVE
        self.u = f32(0.0)
        self.direction = 0
        if mode == MODE_HOLD:
            # I2. in position: both vented until |e| leaves the window (hysteresis)
            if ae <= self._e_out:
                return 0, 0, 0
            self.mode = MODE_CREEP
            self.phase_n = 0
            self.creep_dir = 0
            return 0, 0, 0
        # I3/I4. creep cycle: vent (n_vent) | decide | preload (n_pre) | pulse (n_pulse) |
        # brake (n_brake), then vent again
        k = self.phase_n
        self.phase_n = k + 1
        if k < self._n_vent:
            return 0, 0, 0
        if k == self._n_vent:
            if ae <= self._e_in:
                self.mode = MODE_HOLD
                return 0, 0, 0
            s = 1 if e > 0 else -1
            # I4. learning of the preload from the last cycle's move
            if self.skip:
                self.skip = 0
            elif self.creep_dir != 0:
                self._learn(s, self.creep_dir * (adc - self.adc_cycle))
            self.creep_dir = s
            self.adc_cycle = adc
            g = self._pre_gain * (ae - self._e_pre)
            if g > self._pre_max:
                g = self._pre_max
            self.u_pre = self.u_learn + g
            if self.u_pre > self.u_cap:
                self.u_pre = self.u_cap
        s = self.creep_dir
        j = k - self._n_vent
        if j < self._n_pre:
            # I7. the preload itself broke the piston loose: brake now, lower the limit
            if j >= self._n_abort_from and s * (adc - self.adc_cycle) >= self._n_abort:
                self.u_cap = self.u_pre - self._cap_drop
                self.skip = 1
                self.phase_n = self._n_vent + self._n_pre + self._n_pulse + 1
                return self._drive(-s, self._u_hi)
            return self._drive(s, self.u_pre)
        j -= self._n_pre
        if j < self._n_pulse:
            return self._drive(s, self._u_hi)
        j -= self._n_pulse
        if j < self._n_brake:
            return self._drive(-s, self._u_hi)
        self.phase_n = 1  # the cycle's first vent sample is this one
        return 0, 0, 0
