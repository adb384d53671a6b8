"""What every controller law shares: the fault bits, the stuck-sensor window, the converters.

The paper's I-PD (:mod:`epid.laws.paper.law`), the improved law
(:mod:`epid.laws.improved.law`) and the adaptive law (:mod:`epid.laws.adaptive.law`) set
the same fault bits and size their stuck-sensor fault with :func:`stuck_samples`; their
C writes the same bits (``NAME_FAULT_*``). The rig's converters are 12 bit: the ADC reads
0 .. :data:`ADC_MAX`, the DAC writes 0 .. :data:`DAC_MAX` (the simulator's
:mod:`epid.sim.plant` reads both here).

Faults (bits of ``fault_flags``; sticky: once set, the outputs stay vented until
the law's ``init`` is called again):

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

"""

from __future__ import annotations

import math

#: Full-scale count of the position ADC (12 bit).
ADC_MAX = 4095
#: Full-scale count of the valves' DAC (12 bit).
DAC_MAX = 4095
#: The valves' command input is 0 .. U_MAX [V]: the largest DAC count a law writes.
U_MAX = 5.0

FAULT_REF = 1
FAULT_ADC_RAIL = 2
FAULT_ADC_RANGE = 4
FAULT_NOT_INIT = 8
FAULT_ADC_STUCK = 16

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
#: The adaptive laws' watched force is at most this many times F_s (:attr:`epid.laws.
#: adaptive.params.AdaptiveParams.F_stuck`). Halfway to full drive, (F_s + F_max) / 2, is
#: 1.13-2.58 F_s on the rig family's design and validation rigs (0-199, 1000-1099) and 1.75
#: / 1.49 F_s on the paper's drive, where the cap does not act. A big bore makes F_max
#: hundreds of times F_s ([plant] A = 0.1 m^2: 49.5 kN against 35 N): halfway, 24.8 kN,
#: was then a force no MOVE asks (3.9 kN), and a frozen ADC drove the piston unwatched.
#: 3 F_s is a force that breaks the piston away with twice F_s to spare.
STUCK_FORCE_MAX = 3.0


#: The highest count the stroke may read (epid.spans.check_sensor_span): below the rail
#: (ADC_MAX, the rail fault) and below the count that reads beyond the stroke.
STROKE_COUNT_MAX = ADC_MAX - 2


#: The longest ADC count [m] the laws use (epid.spans.check_sensor_span): the improved law's
#: creep zone, e_near = 15 mm (IMPROVED_E_NEAR), the laws' finest zone in metres (the
#: combined law's d_move is 20 mm). On a longer count no piston position lies in the creep
#: zone and the improved law never creeps (issue 23, measured on a 0.5 m stroke at 0.5 V/m:
#: CREEP's preload, pulse and brake "not reached" at 15.6 mm a count, reached at 14.7
#: mm; the combined law's MOVE never ends at rest at 31 mm, does at 20.8 mm). The paper's
#: rig reads 0.24 mm a count.
COUNT_LENGTH_MAX = 15e-3


def adc_stroke(stroke: float, x_margin: float, K_m: float, K_AD: float) -> int:
    """The range fault's limit ``adc_stroke`` [count]: the stroke and ``x_margin`` [m]
    beyond it, floor((stroke + x_margin) K_m K_AD), at most :data:`STROKE_COUNT_MAX`, so
    that a reading beyond it (``count > adc_stroke``) is a count below the rail: the margin
    shrinks where the ADC cannot show all of it (a 10 mm stroke at 4000 counts; before,
    ``adc_stroke`` was the rail itself and the C's ``adc > ADC_STROKE`` could never hold,
    issue 23)."""
    return min(int(math.floor((stroke + x_margin) * K_m * K_AD)), STROKE_COUNT_MAX)


def dac_limit(K_DA: float) -> int:
    """The largest DAC count a law writes: the valves' 5 V input, floor(5 V / K_DA), at
    most :data:`DAC_MAX`."""
    return min(DAC_MAX, int(math.floor(U_MAX / K_DA + 1e-9)))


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
