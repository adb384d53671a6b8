"""Simulator experiments: the logs a lab DAQ would record on the rig.

Each experiment returns a :class:`SimLog`: columns keyed by their CSV header (a unit in
brackets), and ``truth``, the parameters behind the log (JSON-safe, SI units), so tests
and ``data/README.md`` can say what an estimator should find.

Open-loop experiments write the columns ``t [s], u_A [V], u_B [V], up_A [V], up_B [V],
x [m]``: the DAC voltages, the transducer voltages (Eq. 9, with chatter, noise and 12-bit
quantisation) and the potentiometer position (quantised to one ADC count, 0.244 mm).

==============  ===========================================================================
``step``        piston locked at mid-stroke; valve A steps 1.2 -> 1.7 -> 2.2 -> 2.7 -> 3.1
                and back 2.6 -> 2.1 -> 1.6 V, 2 s each (the paper's Figure 7 staircase;
                ``u_lo``, ``u_hi`` map it onto another range, for a valve whose linear part
                is elsewhere)
``sweep``       piston locked; valve A 0 -> 5 -> 0 V in 0.01 V increments, 0.4 s each, one
                row per increment taken at its end (quasi-static, Figure 2a)
``calibration`` reference pressures 0 .. 0.5 MPa up and down against the transducer
                voltage, each the mean of 100 readings (Figure 1b)
``ramp``        piston free at mid-stroke; valve A ramps at ``rate`` V/s until the piston has
                moved 20 mm, is vented, then valve B ramps the other way (Figure 5)
``friction``    an external drive moves the slider at constant speeds, both directions, through
                a load cell (column ``F [N]``); valves vented
==============  ===========================================================================

The table of experiments, their options and ranges is :mod:`epid.sim.registry` (the closed
loop ``square`` is in :mod:`epid.sim.closedloop`); :func:`run_experiment` is re-exported here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from epid.errors import UsageError
from epid.params import Project
from epid.sim import noise as _noise
from epid.sim.log import OPEN_LOOP_COLUMNS, SimLog
from epid.sim.plant import Drive, SimConfig, integration_step
from epid.sim.registry import EXPERIMENTS, MAX_SIMULATED, run_experiment
from epid.valve import Curve

__all__ = [
    "EXPERIMENTS",
    "OPEN_LOOP_COLUMNS",
    "SimLog",
    "calibration",
    "friction",
    "ramp",
    "run_experiment",
    "run_schedule",
    "step",
    "sweep",
    "volt_to_dac",
]


# ----------------------------------------------------------------------------- helpers


def volt_to_dac(u: float, K_DA: float) -> int:
    """The DAC count nearest to ``u`` volts (0..4095).

    Parameters
    ----------
    u : float, V
        The command voltage.
    K_DA : float, V/count
        The DAC's volts per count.

    Returns
    -------
    int
        ``u / K_DA`` rounded half up, clipped to the 12-bit range 0 .. 4095.
    """
    return min(max(int(math.floor(u / K_DA + 0.5)), 0), 4095)


def _record(drive: Drive, rows: list, uA: float, uB: float) -> None:
    adc, upA, upB = drive.measure()
    rows.append((drive.t, uA, uB, upA, upB, drive.adc_to_x(adc)))


def _columns(rows: list, names=OPEN_LOOP_COLUMNS) -> dict[str, np.ndarray]:
    arr = np.asarray(rows, dtype=float)
    return {n: arr[:, i] for i, n in enumerate(names)}


def _valve_truth(project: Project) -> dict[str, Any]:
    v = project.valve
    c = Curve.from_valve(v)
    lo, hi = c.linear_range
    return {
        "T_p": project.pressure.T_p,
        "K_p": v.slope,
        "valve": dataclasses.asdict(v),
        "rising_linear_range": [lo, hi],
        "falling_linear_range": [lo - v.width, hi - v.width],
        "transducer": dataclasses.asdict(project.transducer),
    }


def run_schedule(
    project: Project,
    loaded: bool,
    config: SimConfig,
    schedule: Callable[[float], tuple[float, float]],
    duration: float,
    every: int = 1,
    record_last: bool = False,
) -> tuple[Drive, list]:
    """Apply ``schedule(t) -> (u_A, u_B)`` [V] each sample for ``duration`` s and log.

    ``every``: keep one row in ``every`` samples (``record_last``: the last of each group).

    Parameters
    ----------
    project : Project
        The plant the drive simulates.
    loaded : bool
        With the load mass.
    config : SimConfig
        The simulator's settings (noise, seed, sample time, clamp).
    schedule : Callable[[float], tuple[float, float]]
        Time [s] -> the commands (u_A, u_B) [V] of valves A and B, each quantised to a DAC
        count before it is applied.
    duration : float, s
        How long to run (rounded to whole samples).
    every : int
        Keep one row in this many samples.
    record_last : bool
        Keep the last sample of each group of ``every`` rather than the first.

    Returns
    -------
    tuple[Drive, list]
        The drive at the end, and the rows kept: (t [s], u_A [V], u_B [V], up_A [V],
        up_B [V], x [m]), the commands as the DAC output them.
    """
    drive = Drive(project, loaded, config)
    K_DA = project.plant.K_DA
    rows: list = []
    n = round(duration / drive.T)
    for k in range(n):
        uA, uB = schedule(drive.t)
        dA, dB = volt_to_dac(uA, K_DA), volt_to_dac(uB, K_DA)
        vA, vB = drive.dac_to_volt(dA), drive.dac_to_volt(dB)
        keep = (k % every == every - 1) if record_last else (k % every == 0)
        if keep:
            _record(drive, rows, vA, vB)
        else:
            drive.measure()
        drive.advance(dA, dB)
    return drive, rows


# ------------------------------------------------------------------------ experiments


STEP_LEVELS = (1.2, 1.7, 2.2, 2.7, 3.1, 2.6, 2.1, 1.6)  # V, the paper's Figure 7 staircase


def step_levels(u_lo: float = 1.2, u_hi: float = 3.1) -> list[float]:
    """The staircase :data:`STEP_LEVELS` mapped linearly onto ``u_lo .. u_hi`` [V] (the
    paper's levels exactly for the default 1.2 .. 3.1 V)."""
    lo, hi = STEP_LEVELS[0], max(STEP_LEVELS)
    if (u_lo, u_hi) == (lo, hi):
        return list(STEP_LEVELS)
    if not 0.0 <= u_lo < u_hi <= 5.0:
        raise UsageError(f"step: need 0 <= u_lo < u_hi <= 5 V, got {u_lo} .. {u_hi} V")
    return [u_lo + (u - lo) * (u_hi - u_lo) / (hi - lo) for u in STEP_LEVELS]


def step(
    project: Project,
    loaded: bool,
    config: SimConfig,
    hold: float = 2.0,
    u_lo: float = 1.2,
    u_hi: float = 3.1,
) -> SimLog:
    """The ``step`` experiment (module docstring): valve A's staircase on the locked piston.

    Parameters
    ----------
    project : Project
        The plant (its valve and pressure lag are the truths).
    loaded : bool
        With the load mass.
    config : SimConfig
        The simulator's settings; the piston is clamped at mid-stroke.
    hold : float, s
        How long each level is held.
    u_lo, u_hi : float, V
        The staircase's lowest and highest level (:func:`step_levels`; the paper's for the
        default 1.2 .. 3.1 V).

    Returns
    -------
    SimLog
        The open-loop columns, with the truth (valve curve, levels, hold, dead time [s]).

    Raises
    ------
    UsageError
        ``u_lo`` .. ``u_hi`` is not an increasing range within 0 .. 5 V.
    """
    levels = step_levels(u_lo, u_hi)
    cfg = dataclasses.replace(config, clamp_x=0.5 * project.plant.stroke)

    def schedule(t: float) -> tuple[float, float]:
        i = min(int(t / hold + 1e-9), len(levels) - 1)
        return levels[i], 0.0

    _, rows = run_schedule(project, loaded, cfg, schedule, hold * len(levels))
    truth = _valve_truth(project)
    truth.update(
        {
            "levels": levels,
            "hold": hold,
            "dead_time": cfg.valve_delay,
            "note": "the first step down (3.1 -> 2.6 V) reverses the valve's play operator: "
            "its effective command change is 0.5 - width V",
        }
    )
    summary = [
        ("T_p (truth)", project.pressure.T_p, "s"),
        ("K_p (truth)", project.valve.slope, "Pa/V"),
        ("theta, dead time (truth)", cfg.valve_delay, "s"),  # in ms, as theta everywhere
    ]
    return SimLog("step", _columns(rows), truth, summary)


def sweep(
    project: Project, loaded: bool, config: SimConfig, hold: float = 0.4, increment: float = 0.01
) -> SimLog:
    """The ``sweep`` experiment (module docstring): valve A 0 -> 5 -> 0 V on the locked piston.

    Parameters
    ----------
    project : Project
        The plant (its valve curve is the truth).
    loaded : bool
        With the load mass.
    config : SimConfig
        The simulator's settings; the piston is clamped at mid-stroke.
    hold : float, s
        How long each increment is held (rounded to whole samples, at least one); one row is
        kept per increment, its last sample.
    increment : float, V
        The step between levels.

    Returns
    -------
    SimLog
        The open-loop columns, with the truth (valve curve, increment, the hold used [s]).

    Raises
    ------
    UsageError
        The sweep would simulate more than :data:`MAX_SIMULATED` seconds.
    """
    n_up = round(5.0 / increment)
    if 2 * n_up * hold > MAX_SIMULATED:
        raise UsageError(
            f"sweep: hold {hold:g} s at each of {2 * n_up} increments of {increment:g} V is "
            f"{2 * n_up * hold:.0f} s of simulated time, more than {MAX_SIMULATED:.0f} s; "
            "shorten --hold or enlarge --increment"
        )
    levels = [i * increment for i in range(n_up + 1)] + [
        (n_up - i) * increment for i in range(1, n_up + 1)
    ]
    cfg = dataclasses.replace(config, clamp_x=0.5 * project.plant.stroke)
    T = cfg.sample_time or project.plant.T
    per = max(1, round(hold / T))

    def schedule(t: float) -> tuple[float, float]:
        i = min(int(t / (per * T) + 1e-9), len(levels) - 1)
        return levels[i], 0.0

    _, rows = run_schedule(
        project, loaded, cfg, schedule, per * T * len(levels), every=per, record_last=True
    )
    truth = _valve_truth(project)
    truth.update({"increment": increment, "hold": per * T})
    lo, hi = truth["rising_linear_range"]
    summary = [
        ("slope (truth)", project.valve.slope, "Pa/V"),
        ("linear from (rising)", lo, "V"),
        ("linear to (rising)", hi, "V"),
        ("p_sat (truth)", project.valve.p_sat, "Pa"),
        ("loop width (truth)", project.valve.width, "V"),
    ]
    return SimLog("sweep", _columns(rows), truth, summary)


def calibration(project: Project, loaded: bool, config: SimConfig, readings: float = 100) -> SimLog:
    """The ``calibration`` experiment (module docstring): the transducer against reference
    pressures 0 .. 0.5 MPa in 0.05 MPa steps, up and down.

    Parameters
    ----------
    project : Project
        The plant (its transducer line and ADC gain are the truths).
    loaded : bool
        Unused (the same for both loads; kept for the experiments' common signature).
    config : SimConfig
        The simulator's settings (noise, its level and seed).
    readings : float
        Readings averaged per pressure (taken as an int).

    Returns
    -------
    SimLog
        Columns ``p_ref [MPa]`` and ``u_p [V]`` (the mean of the quantised readings), with the
        truth gain [Pa/V] and offset [Pa].
    """
    tr = project.transducer
    K_AD = project.plant.K_AD
    up_levels = [0.05 * i for i in range(11)]
    levels = up_levels + up_levels[-2::-1]  # MPa, up and down
    n = int(readings)
    rows = []
    for j, p_mpa in enumerate(levels):
        u = (p_mpa * 1e6 - tr.offset) / tr.gain
        if config.noise:
            u = u + config.up_noise * _noise.normal(config.seed, 10, j * n, n)
        else:
            u = np.full(n, u)
        q = np.clip(np.floor(K_AD * u + 0.5), 0, 4095) / K_AD
        rows.append((p_mpa, float(np.mean(q))))
    truth = {"gain": tr.gain, "offset": tr.offset, "readings": n}
    summary = [("gain (truth)", tr.gain, "Pa/V"), ("offset (truth)", tr.offset, "Pa")]
    return SimLog("calibration", _columns(rows, ("p_ref [MPa]", "u_p [V]")), truth, summary)


def ramp(
    project: Project,
    loaded: bool,
    config: SimConfig,
    rate: float = 0.05,
    u_start: float = 1.0,
    u_hold: float = -1.0,
    travel: float = 0.02,
) -> SimLog:
    """The ``ramp`` experiment (module docstring): breakaway by valve A, then by valve B.

    Parameters
    ----------
    project : Project
        The plant (its friction for the load case is the truth).
    loaded : bool
        With the load mass and the loaded friction.
    config : SimConfig
        The simulator's settings.
    rate : float, V/s
        The ramp's rate.
    u_start : float, V
        Where each ramp starts.
    u_hold : float, V
        The opposite valve's command during the ramps; negative: the default, 1.11 V loaded
        (the paper's 44 N <-> 2.25 V pair) and 0 V unloaded.
    travel : float, m
        Each ramp stops 0.3 s after the piston has moved this far (or at 5 V).

    Returns
    -------
    SimLog
        The open-loop columns, with the truth: each breakaway's time [s], command [V], F_s
        and F_c [N], and the friction, area [m^2] and moving mass [kg].

    Raises
    ------
    UsageError
        ``rate`` is not positive.
    """
    if rate <= 0:
        raise UsageError("ramp: rate must be positive (V/s)")
    if u_hold < 0:
        # The loaded default reproduces the paper's pair 44 N <-> 2.25 V: see data/README.md.
        u_hold = 1.11 if loaded else 0.0
    drive = Drive(project, loaded, config)
    K_DA = project.plant.K_DA
    rows: list = []
    events: list[dict[str, Any]] = []

    def hold(seconds: float, uA: float, uB: float) -> None:
        for _ in range(round(seconds / drive.T)):
            _record(drive, rows, uA, uB)
            drive.advance(volt_to_dac(uA, K_DA), volt_to_dac(uB, K_DA))

    def ramp(active: str) -> None:
        x_start = drive.x
        u = u_start
        moved_at = None
        t_end = None
        while True:
            uA, uB = (u, u_hold) if active == "A" else (u_hold, u)
            dA, dB = volt_to_dac(uA, K_DA), volt_to_dac(uB, K_DA)
            vA, vB = drive.dac_to_volt(dA), drive.dac_to_volt(dB)
            _record(drive, rows, vA, vB)
            was_stuck = drive.stuck
            drive.advance(dA, dB)
            if was_stuck and not drive.stuck and moved_at is None:
                # the true breakaway lies inside this sample; log the command that was held
                moved_at = drive.t - drive.T
                events.append(
                    {
                        "direction": 1 if active == "A" else -1,
                        "t_break": moved_at,
                        "u_co": vA if active == "A" else vB,
                        "F_s": project.friction(loaded).breakaway(1 if active == "A" else -1),
                        "F_c": project.friction(loaded).coulomb(1 if active == "A" else -1),
                    }
                )
            if t_end is None and abs(drive.x - x_start) >= travel:
                t_end = drive.t + 0.3
            if t_end is not None and drive.t >= t_end:
                return
            if u >= 5.0:
                return
            u = min(u + rate * drive.T, 5.0)

    hold(2.0, 0.0, u_hold)
    ramp("A")
    hold(3.0, 0.0, u_hold)
    hold(1.0, u_hold, u_hold)
    ramp("B")
    hold(3.0, u_hold, 0.0)
    fr = project.friction(loaded)
    truth = {
        "events": events,
        "F_s": fr.F_s,
        "F_c": fr.F_c,
        "F_s_asym": fr.F_s_asym,
        "F_c_asym": fr.F_c_asym,
        "rate": rate,
        "u_hold": u_hold,
        "A": project.plant.A,
        "m": project.moving_mass(loaded),
    }
    truth.update(_valve_truth(project))
    summary = [("F_s (truth)", fr.F_s, "N"), ("opposite valve held at", u_hold, "V")]
    for e in events:
        side = "A" if e["direction"] > 0 else "B"
        summary.append((f"breakaway {side}: time", e["t_break"], "s"))
        summary.append((f"breakaway {side}: command", e["u_co"], "V"))
    return SimLog("ramp", _columns(rows), truth, summary)


def _stribeck(v: float, fr, k_f: float) -> float:
    """Eq. 2 at velocity v [m/s], with the direction's F_s and F_c."""
    if v == 0.0:
        return 0.0
    av = abs(v)
    d = 1 if v > 0 else -1
    F_s, F_c = fr.breakaway(d), fr.coulomb(d)
    mag = F_c + (F_s - F_c) * math.exp(-((av / fr.v_s) ** fr.delta)) + k_f * av
    return math.copysign(mag, v)


def friction(
    project: Project, loaded: bool, config: SimConfig, load_cell_noise: float = 0.2
) -> SimLog:
    """The slider is moved kinematically (a position-controlled drive); the load cell reads
    ``F = m a + F_f(v) - A (p_A - p_B)``, the valves are vented (0 V) and the chambers follow
    the volume change (compressibility) and vent through the valves' lag.

    Parameters
    ----------
    project : Project
        The plant (its friction for the load case and k_f are the truths).
    loaded : bool
        With the load mass and the loaded friction.
    config : SimConfig
        The simulator's settings (noise, seed, integration step, dead volume).
    load_cell_noise : float, N
        Standard deviation of the load cell's noise (with ``config.noise``).

    Returns
    -------
    SimLog
        The open-loop columns and ``F [N]``, moves at seven speeds 5 .. 300 mm/s in both
        directions, with the truth: F_s, F_c [N], v_s [m/s], delta, k_f [N*s/m], the
        speeds [m/s], m [kg] and A [m^2].
    """
    pl = project.plant
    fr = project.friction(loaded)
    m = project.moving_mass(loaded)
    A, L, p0, T = pl.A, pl.stroke, pl.p_0, pl.T
    h, n_sub = integration_step(T, config.dt)
    alpha = math.exp(-h / project.pressure.T_p)
    speeds = [0.005, 0.01, 0.02, 0.04, 0.08, 0.15, 0.3]
    acc = 1.0  # m/s^2
    # the plan: for each speed a move towards +x and one back, with 0.5 s dwells
    x_lo, x_hi = 0.1, 0.4
    plan = []
    for s in speeds:
        dist = min(max(s * 4.0, 0.03), x_hi - x_lo)
        plan += [(+s, dist), (-s, dist)]
    v_list: list[float] = []  # velocity at each integration step
    for vel, dist in plan:
        v_list += [0.0] * round(0.5 / h)
        n_acc = max(1, round(abs(vel) / acc / h))
        d_acc = 0.5 * abs(vel) * n_acc * h
        v_list += [vel * (i + 1) / n_acc for i in range(n_acc)]
        v_list += [vel] * round(max(0.0, dist - 2 * d_acc) / abs(vel) / h)
        v_list += [vel * (n_acc - 1 - i) / n_acc for i in range(n_acc)]
    v_list += [0.0] * (round(0.5 / h) + (-len(v_list)) % n_sub)
    n_samples = len(v_list) // n_sub
    x = x_lo
    pA = pB = 0.0
    V_dead = config.V_dead
    if config.noise:
        lc = load_cell_noise * _noise.normal(config.seed, 20, 0, n_samples)
    else:
        lc = np.zeros(n_samples)
    drive = Drive(project, loaded, config, x0=x)  # its sensor models only
    rows = []
    for j in range(n_samples):
        k0 = j * n_sub
        drive.x, drive.p_A, drive.p_B = x, pA, pB
        adc, upA, upB = drive.measure()
        vel = v_list[k0]
        a_now = (vel - v_list[k0 - 1]) / h if k0 > 0 else 0.0
        F_load = m * a_now + _stribeck(vel, fr, pl.k_f) - A * (pA - pB) + float(lc[j])
        rows.append((j * T, 0.0, 0.0, upA, upB, drive.adc_to_x(adc), F_load))
        for k in range(k0, k0 + n_sub):
            x_new = min(max(x + h * v_list[k], 0.0), L)
            pA = (pA * alpha + p0) * (V_dead + A * x) / (V_dead + A * x_new) - p0
            pB = (pB * alpha + p0) * (V_dead + A * (L - x)) / (V_dead + A * (L - x_new)) - p0
            x = x_new
    names = OPEN_LOOP_COLUMNS + ("F [N]",)
    truth = {
        "F_s": fr.F_s,
        "F_c": fr.F_c,
        "F_s_asym": fr.F_s_asym,
        "F_c_asym": fr.F_c_asym,
        "v_s": fr.v_s,
        "delta": fr.delta,
        "k_f": pl.k_f,
        "speeds": speeds,
        "m": m,
        "A": A,
    }
    summary = [
        ("F_s (truth)", fr.F_s, "N"),
        ("F_c (truth)", fr.F_c, "N"),
        ("v_s (truth)", fr.v_s, "m/s"),
        ("delta (truth)", fr.delta, "1"),
        ("k_f (truth)", pl.k_f, "N*s/m"),
    ]
    return SimLog("friction", _columns(rows, names), truth, summary)
