"""The improved law of epid 0.1: the paper's I-PD with a rest detector, an in-position window
and creep pulses with a learned preload (``--law improved``).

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

Faults are the paper's law's (:mod:`epid.laws.common`): the rules run after its steps 1-5,
and the stuck-sensor fault watches the valves they drive (step 9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from epid.errors import UsageError
from epid.laws.paper.law import IPDController, IPDParams

f32 = np.float32

MODE_MOVE, MODE_HOLD, MODE_CREEP = 0, 1, 2  # the improved law's modes
#: What the improved law does at a step (after it): its mode, and in CREEP the part of the
#: cycle (the decision sample counts as preload, the sample that ends a cycle as vent).
PHASES = ("MOVE", "HOLD", "vent", "preload", "pulse", "brake")
#: sizeof the C state on the Cortex-M4F [byte]: the paper's 24 (ctrl.h) and the improved
#: law's u_learn, u_pre, u_up, u_cap (4 floats), adc_anchor, adc_cycle, still, phase_n
#: (4 x 16 bit), mode, creep_dir, relaunch, skip (4 bytes).
STATE_BYTES = 52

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
    rules: ClassVar[str] = "improved"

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


class ImprovedController(IPDController):
    """The improved law's reference: the paper's steps 1-5 (:class:`IPDController`), then
    rules I0-I7 (module docstring). Extra state: ``mode``, ``still``, ``adc_anchor``,
    ``phase_n``, ``creep_dir``, ``adc_cycle``, ``relaunch``, ``skip`` (ints), ``u_learn``,
    ``u_pre``, ``u_up``, ``u_cap`` (float32)."""

    rules: ClassVar[str] = "improved"

    def _law_constants(self, params: ImprovedParams, k: dict[str, np.float32]) -> None:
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

    def _reset_law(self) -> None:
        """The state of rules I0-I7 at init."""
        self.mode = MODE_MOVE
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

    def _valves(
        self, adc: int, e: np.float32, y: np.float32, u: np.float32, I_old: np.float32
    ) -> tuple[int, int, int]:
        """Rules I1-I6 replace the paper's steps 6-7."""
        return self._improved_step(adc, e, y, u, I_old)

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
        """Rules I1-I7 after the paper's steps 1-5 (``I_old``: the integral before them)."""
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
            return self._move(adc, e, ae, y, u)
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
        return self._creep(adc, e, ae)

    def _move(
        self, adc: int, e: np.float32, ae: np.float32, y: np.float32, u: np.float32
    ) -> tuple[int, int, int]:
        """MODE_MOVE: the paper's steps 6-7, until the piston rests near the target (then
        HOLD or CREEP) or I6 brakes a relaunched piston."""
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

    def _creep(self, adc: int, e: np.float32, ae: np.float32) -> tuple[int, int, int]:
        """I3/I4. The creep cycle: vent (n_vent) | decide | preload (n_pre) | pulse
        (n_pulse) | brake (n_brake), then vent again."""
        k = self.phase_n
        self.phase_n = k + 1
        if k < self._n_vent:
            return 0, 0, 0
        if k == self._n_vent and self._decide(adc, e, ae):
            return 0, 0, 0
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

    def _decide(self, adc: int, e: np.float32, ae: np.float32) -> bool:
        """The creep cycle's decision: True when in position (mode HOLD, both vented);
        else the direction, I4's learning from the last cycle and this cycle's preload."""
        if ae <= self._e_in:
            self.mode = MODE_HOLD
            return True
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
        return False
