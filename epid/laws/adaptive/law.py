r"""The adaptive law: model-based force control, learned jumps and a predictive brake guard.

Why a new law. The paper's I-PD hunts in a stick-slip cycle on the simulator, and the
improved law of epid 0.1 holds +/-1 mm only on the drive its constants were tuned on
(docs/closed_loop.md). Both drive the valves as if the force followed the command at once;
it does not: every valve adds a dead time and a lag T_p, has a play of its loop width, and
the piston's friction drops from F_s to F_c once it moves, so each breakaway runs away for
as long as the force cannot fall. This law is built on what the identification measured
(the valve curve, T_p, the dead time theta, F_s, F_c, the moving mass) and learns on line
what it cannot know: how far a given push moves this drive.

Every move is made of jumps from rest. A jump is a force pulse of a size (the knob u)
read from a learned table of how far each size moves the drive; between jumps the piston
rests, and the law holds with both valves vented once it is close enough. The pieces, in
the order of a step (:meth:`AdaptiveController.step`; the C port in
``templates/ctrl_adaptive.c`` does the same float32 operations in the same
order, compiled with -ffp-contract=off)::

  1. faults: as the paper's law (latched, both valves vented), with its stuck-sensor
     fault (FAULT_ADC_STUCK, :mod:`epid.laws.common`) on the force the law asks of its two
     valves (the force allocation's F, step 3): the ADC unchanged while F was ``F_k`` or
     more toward the jump's target in ``n_stuck`` samples since it last changed. Only a
     jump's drive (SUS, full drive) asks that much: its preload (F_s (1 - gap), deadbeat),
     its last sample's reverse and its brake (-brake F_s) neither count nor restart the
     count, so jumps that push a frozen sensor's piston add up; a jump the other way
     restarts it. F_k is
     halfway from the breakaway force F_s to full drive (F_k = (F_s + F_max) / 2, F_max =
     A slope (u_hi - u_dz)), at most 3 F_s (:data:`epid.laws.common.STUCK_FORCE_MAX`: a
     big bore). n_stuck is :func:`epid.laws.common.stuck_samples`: 2 x (theta
     + T_p ln(F_k / (F_k - F_s)) + sqrt(2 m c / (F_k - F_c))) / T, within 20 .. 2000
     samples: the time the identified drive needs to move one count c with such a
     command, from vented chambers (paper's project: 0.141 s, 29 samples unloaded;
     0.184 s, 37 loaded).
  2. the pressure model of each valve: the commands issued, delayed by theta (whole
     samples and a fraction), through the play operator and the linear static curve,
     then the lag T_p, exact for a command held over a sample; the chambers' isothermal
     volume change from the measured position (V_dead + A x, V_dead + A (L - x)). The
     controller has no pressure input: the model is its pressure sensor.
  3. the force allocation: a force F is made by both valves around a bias p_b, the low
     side no lower than its falling branch reaches (else vented), the high side F/A above
     it. A command is the play operator's inverse of the set pressure (rising or falling
     branch), limited to u_lo .. u_hi or 0 V. "Deadbeat": the set pressure that brings the
     chamber to its goal one sample after the command acts (through the dead time).
  4. the rest detector: the position within one count for ``n_rest`` samples, and the
     mean of the ADC over the rest (the noise dithers it below one count).
  5. the phases:

     HOLD   both valves vented. Entered when the rest position is within ``e_in`` of the
            reference; ``e_in`` starts at ``e_in0`` counts and, from ``t_relax`` s after
            the reference changed, grows by ``relax`` counts/s up to ``e_in_max``: a drive
            that cannot get closer in time stops trying (quiet at rest, no limit cycle).
            Left when the error exceeds e_in + 2 counts (at least ``e_out``). Also
            entered, once ``n_give`` jumps in a row since the reference changed moved
            less than a count, when no jump is worth making: the knob would be the lower
            end of a cliff of the table that was seen to move less than a count, and the
            upper end would not land nearer than ``give_f`` of the error, or beyond the
            target by more than ``allow`` (a drive whose smallest slip is larger than the
            error stops trying instead of pushing against its friction for ever). A count
            of failed jumps, not a time: a time-based rule (2.5 s after the reference)
            gave up good loaded moves that were merely slow (design seeds 50-99 loaded:
            92.0 % within 1 mm against 95.0 % with the count).
     PRE    the jump's preload: deadbeat to F_pre = F_s (1 - gap) - gap_abs toward the
            target, until the model has settled there (two samples within ``f_tol``).
            A piston that breaks loose on the preload (2 counts) is braked, unless the
            knob is ``pre_go`` samples or more: then its pulse starts at once (a drive
            whose friction fell below the identified F_s would otherwise end every jump
            after the slip: 110-130 mm short in the robustness table at F_s -30 %).
     SUS    the knob u = n + a: n samples of full drive, then one sample a of the way from
            full reverse to full forward. Each sample of it the brake guard predicts the
            distance S to rest of a brake issued now (the force holds for the dead time,
            then falls at the full-reversal rate down to -F_b; m v' = F - F_c - k_f v)
            and brakes at once where ``sus_safety`` S reaches the distance to the target
            plus ``allow``: long moves are jumps with a large knob, ended by the guard.
     BRK    deadbeat toward -F_b = -``brake`` F_s until the piston rests again; the jump
            moved is learned, and the next jump (or HOLD) is decided.

The jump J(u) [m] is read from a table at ``knots`` of u, linear between them, learned
from every jump (both directions share it); its prior comes from the identified drive
simulated at export time (the twin, :mod:`epid.laws.adaptive.prior`). The knob is the largest whose
predicted jump lands within ``allow`` beyond the target, aiming at ``jump_aim``
(``jump_aim_big`` above ``D_big``) of the distance, ``aim_unseen`` where the table has not
been observed; a cliff in the table (a segment steeper than 2 ``allow``: the outcome is
either end) is used only at its ends. Learning (:meth:`AdaptiveController._learn`): the
two knots around the knob move toward the observed jump (``eta``, ``eta_small`` for jumps
under 3 counts) and the nearer is marked seen; the unseen knots beyond it, up to the next
seen one each way, take its ratio (J + J_floor) / (prior + J_floor); the table is kept
non-decreasing.

Constants and where they come from. Physical ones from the identified project (valve
curve, T_p, theta, F_s, F_c, m, k_f). The others (gap, brake, the aims, the margins, the
learning rates, the HOLD schedule, the knots, the give-up count) were chosen on the rig
family's DESIGN seeds 0-49 (:mod:`epid.sim.rigs`), checked on design seeds 50-99, and are
validated on its VALIDATION seeds 1000-1099 (``bench/bench_rigs.py``), which no choice
looked at; the CI floor (tests/test_rig_floor.py) runs the CI seeds 5000-5009.

Storage (what keeps the C state within 96 bytes): the table as one byte per knot, a small
float (:func:`encode_jump`); the delayed set pressures as uint16 in ``P_UNIT`` (10 Pa);
the rest's ADC sum as uint16 over at most :data:`REST_N_MAX` samples. The reference
quantises them the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from epid.laws.adaptive.params import (
    CODE_MAX,
    KNOTS,
    PH_BRK,
    PH_HOLD,
    PH_MBRK,
    PH_MOVE,
    PH_PRE,
    PH_SUS,
    REST_N_MAX,
    AdaptiveParams,
    decode_jump,
    encode_jump,
)
from epid.laws.adaptive.table import JumpTable
from epid.laws.common import (
    FAULT_ADC_RAIL,
    FAULT_ADC_RANGE,
    FAULT_ADC_STUCK,
    FAULT_NOT_INIT,
    FAULT_REF,
)

f32 = np.float32

__all__ = [
    "KNOTS",
    "AdaptiveController",
    "AdaptiveParams",
    "decode_jump",
    "encode_jump",
]


def _floor(x: np.float32) -> int:
    """floor of a float32 as an int, as the C's floor_i (no libm)."""
    i = int(x)
    return i - 1 if float(i) > float(x) else i


@dataclass
class _Valve:
    """One valve's model state: the chamber pressure p [Pa], the play state z [V] of the
    commands issued, and the set pressures of the last n_delay + 1 commands (newest
    first) in P_UNIT, as the C stores them."""

    p: np.float32 = f32(0.0)
    z: np.float32 = f32(0.0)
    buf: list[int] = field(default_factory=list)


class AdaptiveController(JumpTable):
    """The adaptive law's reference (float32, the C's order). Interface as
    :class:`epid.laws.paper.law.IPDController`: ``init(adc)``, ``step(adc, ref_m)``."""

    def __init__(self, params: AdaptiveParams) -> None:
        self.params = params
        self.k = params.float32_constants()
        self.nk = len(params.knots)
        self.faults = FAULT_NOT_INIT
        self.initialised = False
        self._reset(0)

    # ------------------------------------------------------------------ state
    def _reset(self, adc: int) -> None:
        k = self.k
        nd = k["n_delay"]
        self.va = [_Valve(f32(0.0), f32(-k["half_w"]), [0] * (nd + 1)) for _ in range(2)]
        self.phase = PH_HOLD
        self.dir = 1
        self.k_ph = 0
        self.still = 0
        self.ok = 0
        self.anchor = adc
        self.x_prev = adc
        self.rest_sum = adc
        self.rest_n = 1
        self.rest0 = f32(adc)
        self.n_ref = 0
        self.ref_last = f32(-1.0)
        self.vf = f32(0.0)
        self.u = f32(0.0)
        self.table = list(k["prior_code"])
        self.seen = 0
        self.nulls = 0
        self.n_st = 0  # stuck sensor: samples of drive since the last count (saturates)
        self.stuck_dir = 0  # the way they drove (a force asked of F_stuck or more)
        # the combined law's MOVE (epid.laws.adaptive.combined): the I-PD's integral, its
        # filtered derivative, the last measurement [V], the move's reference [m], and
        # whether this reference had its MOVE
        self.I = f32(0.0)
        self.D = f32(0.0)
        self.y_prev = f32(0.0)
        self.r_move = f32(0.0)
        self.moved = 0

    # ------------------------------------------------------------------ faults
    def _adc_faults(self, adc: int) -> int:
        if adc < 0 or adc > self.params.adc_max:
            return FAULT_ADC_RANGE
        if adc == 0 or adc == self.params.adc_max:
            return FAULT_ADC_RAIL
        if adc > self.k["adc_stroke"]:
            return FAULT_ADC_RANGE
        return 0

    def init(self, adc_pos: int) -> None:
        """Start at rest at the current position, both valves taken as vented: the law
        holds (vented) until the reference moves away."""
        adc = int(adc_pos)
        self.faults = self._adc_faults(adc)
        self.initialised = self.faults == 0
        self._reset(adc if self.faults == 0 else 0)

    # ------------------------------------------------------------------ valve model
    def _predict(self, v: _Valve) -> np.float32:
        """The chamber pressure when a command issued now starts acting (t + theta)."""
        k = self.k
        a_f, a_r = k["a_f"], k["a_r"]
        p = v.p
        nd = k["n_delay"]
        P = k["P_unit"]
        for j in range(nd):
            s0 = f32(v.buf[nd - j]) * P
            p = s0 + (p - s0) * a_f
            s1 = f32(v.buf[nd - j - 1]) * P
            p = s1 + (p - s1) * a_r
        s0 = f32(v.buf[0]) * P
        return s0 + (p - s0) * a_f

    def _issue_set(self, v: _Valve, ps: np.float32) -> np.float32:
        """The command [V] for set pressure ps: the play's inverse, limited to u_lo..u_hi
        (0 V below what the rising branch reaches). Advances the model one sample."""
        k = self.k
        h = k["half_w"]
        if ps <= f32(0.0):
            u = f32(0.0)
        else:
            zt = ps * k["inv_slope"] + k["u_dz"] - h
            u = zt + h if zt >= v.z else zt - h
            if u > k["u_hi"]:
                u = k["u_hi"]
            elif u < k["u_lo"]:
                u = k["u_lo"] if ps >= k["p_lo_rise"] else f32(0.0)
        z = v.z
        if z < u - h:
            z = u - h
        elif z > u + h:
            z = u + h
        v.z = z
        q = z + h
        real = f32(0.0) if q < k["u_lo"] else k["slope"] * (q - k["u_dz"])
        code = real * k["inv_P_unit"] + f32(0.5)  # limited to the uint16 code first
        code = CODE_MAX if code >= f32(CODE_MAX) else int(code)
        nd = k["n_delay"]
        P = k["P_unit"]
        oldest = f32(v.buf[nd]) * P
        v.buf = [code, *v.buf[:nd]]
        newer = f32(v.buf[nd]) * P
        p = oldest + (v.p - oldest) * k["a_f"]
        v.p = newer + (p - newer) * k["a_r"]
        return u

    def _issue_goal(self, v: _Valve, goal: np.float32) -> np.float32:
        """Deadbeat toward a chamber pressure goal (static command within tol_p of it)."""
        k = self.k
        p0 = self._predict(v)
        d = p0 - goal
        if -k["tol_p"] < d < k["tol_p"]:
            return self._issue_set(v, goal)
        return self._issue_set(v, (goal - p0 * k["a_T"]) * k["inv_1m_aT"])

    def _force(self, F: np.float32, goal: bool) -> tuple[int, int]:
        """The force F [N] by both valves around the bias p_b: the low side no lower than
        p_lo (else vented), the high side F/A above it."""
        k = self.k
        w = 1 if F >= k["F_stuck"] else (-1 if F <= -k["F_stuck"] else 0)
        if w != 0 and w == self.dir:  # the stuck sensor: a jump's drive counts (not its
            # reverse, which brakes); a jump the other way restarts the count
            if w != self.stuck_dir:
                self.n_st = 0
                self.stuck_dir = w
            if self.n_st < k["n_stuck"]:
                self.n_st += 1
        d = abs(F) * k["inv_A"]
        lo = k["p_b"] - d * f32(0.5)
        if lo < k["p_lo"]:
            lo = k["p_lo"]
        hi = lo + d
        if hi > k["p_hi"]:
            hi = k["p_hi"]
            lo = hi - d
            if lo < k["p_lo"]:
                lo = f32(0.0)
                hi = d if d < k["p_hi"] else k["p_hi"]
        pa, pb = (hi, lo) if F >= f32(0.0) else (lo, hi)
        issue = self._issue_goal if goal else self._issue_set
        return self._dac(issue(self.va[0], pa)), self._dac(issue(self.va[1], pb))

    def _vent(self) -> tuple[int, int]:
        self._issue_set(self.va[0], f32(0.0))
        self._issue_set(self.va[1], f32(0.0))
        return 0, 0

    def _dac(self, u: np.float32) -> int:
        n = int(u * self.k["inv_K_DA"] + f32(0.5))
        return min(n, self.params.dac_max)

    def F_hat(self) -> np.float32:
        """The model's force now [N]."""
        return self.k["A"] * (self.va[0].p - self.va[1].p)

    def _F_pred(self) -> np.float32:
        return self.k["A"] * (self._predict(self.va[0]) - self._predict(self.va[1]))

    # ------------------------------------------------------------------ the table
    def _stop_distance(self, v: np.float32, F0: np.float32) -> np.float32:
        """Distance [m] to rest if the brake is issued now (module docstring, SUS)."""
        k = self.k
        inv_m, F_c, k_f = k["inv_m"], k["F_c"], k["k_f"]
        th = k["theta"]
        dt = k["sim_dt"]
        a = k["a_sim"]
        F_b, F_t = k["F_b"], k["F_max"]
        v1 = (v + th * (F0 - F_c) * inv_m) / (f32(1.0) + th * k_f * inv_m)
        if v1 < f32(0.0):
            v1 = f32(0.0)
        x = f32(0.5) * (v + v1) * th
        v = v1
        F = F0
        den = f32(1.0) / (f32(1.0) + dt * k_f * inv_m)
        for _ in range(self.params.sim_n):
            F = (F + F_t) * a - F_t
            if F < -F_b:
                F = -F_b
            v1 = (v + dt * (F - F_c) * inv_m) * den
            if v1 <= f32(0.0):
                return x + f32(0.5) * v * v * dt / (v - v1)
            x = x + f32(0.5) * (v + v1) * dt
            v = v1
        return x + f32(2.0) * v * dt

    # ------------------------------------------------------------------ the step
    def step(self, adc_pos: int, ref_m: float) -> tuple[int, int, int]:
        """One sample: ADC count, reference [m] -> (dac_a, dac_b, fault flags)."""
        k = self.k
        adc = int(adc_pos)
        flags = self.faults | self._adc_faults(adc)
        r = f32(ref_m)
        if not (r >= f32(0.0) and r <= k["ref_max"]):
            flags |= FAULT_REF
        if adc != self.x_prev:  # the stuck sensor: a count restarts it
            self.n_st = 0
        if self.n_st >= k["n_stuck"]:
            flags |= FAULT_ADC_STUCK
        if flags:
            self.faults = flags
            self._vent()
            return 0, 0, flags
        a, b = self._phases(adc, r)
        return a, b, 0

    def _phases(self, adc: int, r: np.float32) -> tuple[int, int]:
        """Steps 2-5 (no fault): the model, the rest detector, the phases."""
        k = self.k
        x = f32(adc) * k["count"]
        if r != self.ref_last:
            self.ref_last = r
            self.n_ref = 0
            self.nulls = 0
            self.moved = 0
        if self.n_ref < 65535:
            self.n_ref += 1
        xp = f32(self.x_prev) * k["count"]
        if adc != self.x_prev:  # the chambers' volume change (isothermal)
            A, L, V0, p0 = k["A"], k["L"], k["V_dead"], k["p_0"]
            va, vb = self.va
            va.p = (va.p + p0) * ((V0 + A * xp) / (V0 + A * x)) - p0
            vb.p = (vb.p + p0) * ((V0 + A * (L - xp)) / (V0 + A * (L - x))) - p0
        self.vf = k["a_v"] * self.vf + k["b_v"] * ((x - xp) * k["inv_T"])
        self.x_prev = adc
        if abs(adc - self.anchor) <= 1:  # the rest detector
            if self.still < 255:
                self.still += 1
            if self.rest_n < REST_N_MAX:
                self.rest_sum += adc
                self.rest_n += 1
        else:
            self.anchor = adc
            self.still = 0
            self.rest_sum = adc
            self.rest_n = 1
        if self.phase == PH_HOLD:
            lim = self._e_in() + f32(2.0)
            if lim < k["e_out"]:
                lim = k["e_out"]
            if abs(r - x) <= lim * k["count"]:
                return self._vent()
            return self._decide(adc, x, r)
        if self.phase == PH_MOVE:
            return self._move(adc, x, r)
        if self.phase == PH_MBRK and self.still >= self.params.n_rest and self.k_ph >= 3:
            return self._decide(adc, x, r)  # the MOVE braked: nothing to learn
        if self.phase == PH_BRK and self.still >= self.params.n_rest and self.k_ph >= 3:
            rest = self._rest()
            M = _floor(f32(self.dir) * (rest - self.rest0) + f32(0.5))
            self.nulls = 0 if M > 0 else min(self.nulls + 1, 255)
            self._learn(self.u, f32(M if M > 0 else 0) * k["count"])
            return self._decide(adc, x, r)
        return self._jump(adc, x, r)

    def _e_in(self) -> np.float32:
        k = self.k
        t = f32(self.n_ref) * k["T"] - k["t_relax"]
        e_in = k["e_in0"]
        if t > f32(0.0):
            e_in = e_in + t * k["relax"]
        return e_in if e_in < k["e_in_max"] else k["e_in_max"]

    def _rest(self) -> np.float32:
        return f32(self.rest_sum) / f32(self.rest_n)

    def _decide(self, adc: int, x: np.float32, r: np.float32) -> tuple[int, int]:
        """At rest: HOLD, or the next jump (direction and knob), which starts now."""
        k = self.k
        rest = self._rest()
        e = r - rest * k["count"]
        ae = abs(e)
        if "move" in k and self.moved == 0 and ae > k["d_move"]:
            return self._start_move(adc, x, r, e, rest)
        if ae <= self._e_in() * k["count"]:
            self.phase = PH_HOLD
            return self._vent()
        self.dir = 1 if e > f32(0.0) else -1
        self.rest0 = rest
        limit = ae + k["allow"]
        d = (k["jump_aim"] if ae < k["D_big"] else k["jump_aim_big"]) * ae
        if limit < d:
            d = limit
        late = self.nulls >= self.params.n_give
        u = self._u_for(d, limit, late)
        if u >= f32(0.0) and not self._seen(u):  # an unseen part of the table: aim shorter
            u = self._u_for(k["aim_unseen"] * ae, limit, late)
        if u < f32(0.0):  # nothing worth a jump: give up (vented)
            self.phase = PH_HOLD
            return self._vent()
        self.u = u
        self.phase = PH_PRE
        self.k_ph = 0
        self.ok = 0
        return self._jump(adc, x, r)

    def _brake(self) -> tuple[int, int]:
        self.phase = PH_BRK
        self.k_ph = 0
        return self._force(f32(-self.dir) * self.k["F_b"], True)

    def _jump(self, adc: int, x: np.float32, r: np.float32) -> tuple[int, int]:
        k = self.k
        s = f32(self.dir)
        if self.k_ph < 255:
            self.k_ph += 1
        if self.phase == PH_PRE:
            if s * (f32(adc) - self.rest0) >= f32(2.0):  # broke loose on the preload
                if self.u >= k["pre_go"]:  # a pulse of pre_go samples or more was
                    self.phase = PH_SUS  # asked for: it starts now (the friction is
                    # lower than identified; braking here ends every jump after a slip)
                    self.k_ph = 1
                    return self._force(s * k["F_max"], False)
                return self._brake()
            err = s * self._F_pred() - k["F_pre"]
            self.ok = self.ok + 1 if (-k["F_tol"] < err < k["F_tol"]) else 0
            if self.ok >= 2 or self.k_ph > self.params.n_pre_max:
                self.phase = PH_SUS
                self.k_ph = 0
            return self._force(s * k["F_pre"], True)
        if self.phase == PH_SUS:
            n = int(self.u)
            j = self.k_ph - 1
            v = s * self.vf
            if v > k["v_min"]:  # the brake guard
                S = k["sus_safety"] * self._stop_distance(v, s * self._F_pred())
                if S >= abs(r - x) + k["allow"]:
                    self.u = f32(j)  # what was issued
                    return self._brake()
            if j < n:
                return self._force(s * k["F_max"], False)
            self.phase = PH_BRK
            self.k_ph = 0
            a = self.u - f32(n)
            return self._force(s * (a * f32(2.0) * k["F_max"] - k["F_max"]), False)
        return self._force(-s * k["F_b"], True)  # PH_BRK (and PH_MBRK) until at rest

    # ------------------------------------------------------------------ the combined law
    def _start_move(self, adc: int, x: np.float32, r: np.float32, e: np.float32,
                    rest: np.float32) -> tuple[int, int]:  # fmt: skip
        """MOVE from rest: the I-PD's integral at the preload toward the target."""
        k = self.k
        self.dir = 1 if e > f32(0.0) else -1
        self.rest0 = rest
        self.r_move = r
        self.moved = 1
        y = f32(adc) * k["inv_K_AD"]
        self.I = k["K_R"] * y + f32(self.dir) * k["u_pre"]
        self.D = f32(0.0)
        self.y_prev = y
        self.phase = PH_MOVE
        self.k_ph = 0
        return self._move(adc, x, r)

    def _move(self, adc: int, x: np.float32, r: np.float32) -> tuple[int, int]:
        """One sample of MOVE: the end at rest, the brake guard, else the I-PD's force."""
        k = self.k
        if self.k_ph < 255:
            self.k_ph += 1
        s = f32(self.dir)
        if self.still >= self.params.n_rest and s * (f32(adc) - self.rest0) >= f32(2.0):
            return self._decide(adc, x, r)  # it moved and rests: the jumps end it
        dist = s * (r - x)
        brk = dist < -k["mv_allow"] or r != self.r_move
        v = s * self.vf
        if not brk and v > k["v_min"]:
            S = k["mv_safety"] * self._stop_distance(v, s * self._F_pred())
            brk = S >= dist + k["mv_allow"]
        if brk:
            self.phase = PH_MBRK
            self.k_ph = 0
            return self._force(-s * k["F_b"], True)
        y = f32(adc) * k["inv_K_AD"]
        e = r * k["K_m"] - y
        D = k["a_d"] * self.D - k["c_d"] * (y - self.y_prev)
        Ic = self.I + k["c_i"] * e
        u = (Ic - k["K_R"] * y) + D
        span = k["u_span"]
        if u > span and e > f32(0.0):
            c = Ic - (u - span)
            Ic = c if c > self.I else self.I
            u = (Ic - k["K_R"] * y) + D
        elif u < -span and e < f32(0.0):
            c = Ic - (u + span)
            Ic = c if c < self.I else self.I
            u = (Ic - k["K_R"] * y) + D
        self.I = Ic
        self.D = D
        self.y_prev = y
        F = u * k["F_u"]
        if F > k["F_max"]:
            F = k["F_max"]
        elif F < -k["F_max"]:
            F = -k["F_max"]
        return self._force(F, False)
