"""find_breakaways: every breakaway in a ramp log (module docstring of
:mod:`epid.identify.breakaway`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epid.errors import DataError
from epid.identify.breakaway import checks
from epid.identify.breakaway.event import make_event
from epid.identify.breakaway.onset import (
    change_point,
    leaves_band,
    line_fit,
    next_rest,
    rest_test,
    samples_in,
)  # fmt: skip
from epid.identify.breakaway.result import Breakaway, BreakawayEvent
from epid.identify.breakaway.settings import CONFIRM, FORCE_WINDOW, RATE_WINDOW, RISING_RATE
from epid.identify.runaway import Slide
from epid.valve import Curve

__all__ = ["find_breakaways"]


def find_breakaways(
    t: np.ndarray,
    u_A: np.ndarray | None,
    u_B: np.ndarray | None,
    p_A: np.ndarray | None,
    p_B: np.ndarray | None,
    x: np.ndarray,
    *,
    A: float,
    F_ext: np.ndarray | None = None,
    curve: Curve | None = None,
    T_p: float | None = None,
    quantum: float = 0.0,
    stroke: float | None = None,
    slide: Slide | None = None,
    where: str = "the log",
    names: dict[str, str] | None = None,
) -> Breakaway:
    """Find every breakaway in a ramp log.

    The force that drives the slider is ``A (p_A - p_B) + F_ext`` (+ towards +x): both
    pressures, one (the other None: vented), or none with a force sensor ``F_ext``.

    Parameters
    ----------
    t : array, s              sample times, increasing
    u_A, u_B : array or None, V  the two valves' commands (None: not logged; then u_co
                              and u_static are None)
    p_A, p_B : array or None, Pa  chamber pressures (relative); None: not logged (vented)
    x : array, m              piston position
    A : float, m^2            piston area
    F_ext : array or None, N  a force sensor's reading of the force on the slider
    curve : Curve or None     the valve's static curve, for ``u_static`` (None: not computed)
    T_p : float or None, s    valve lag, for the too-fast-ramp warning (None: no check)
    quantum : float, m        position quantisation step (0 if unknown)
    stroke : float or None, m  the stroke, for the end-stop check (None: no check)
    slide : Slide or None     mass, k_f and Stribeck terms: each event then also gets F_c
                              from its run-away (:mod:`epid.identify.runaway`)
    where : str               names the data in messages (the file name)
    names : dict or None      role -> the log's column name, for messages (default: roles)

    Returns
    -------
    Breakaway
        Events in time order.

    Raises
    ------
    DataError
        No motion, motion from the first sample, piston at an end stop, both valves
        ramping at once, no force, too few samples, or a chamber's transducer that does not
        move while its valve's command ramps (module docstring, "Stuck transducer").
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    named = {"u_A": u_A, "u_B": u_B, "p_A": p_A, "p_B": p_B, "F": F_ext}
    given = {k: np.asarray(v, dtype=float) for k, v in named.items() if v is not None}
    w_rest = checks.check_log(t, x, given, where)
    if curve is not None:
        for side in ("A", "B"):
            checks.check_moves(given, side, curve, where, names or {})
    F = _driving_force(given, A, len(t))
    u_A, u_B = given.get("u_A"), given.get("u_B")
    checks.check_one_valve(t, u_A, u_B, w_rest, where)
    noise_x = checks.first_rest(t, x, w_rest, quantum, where)
    log = _Log(
        t, x, F, u_A, u_B, quantum, noise_x, max(4.0 * noise_x + quantum, 1e-9), w_rest,
        samples_in(t, CONFIRM, 5), samples_in(t, FORCE_WINDOW, 8), samples_in(t, RATE_WINDOW, 5),
    )  # fmt: skip
    events = _scan(log, _Given(A, curve, T_p, slide, stroke, where))
    if not events:
        raise checks.no_motion(t, x, F, log.h, stroke, where)
    return Breakaway(events=tuple(events), noise_x=float(noise_x))


@dataclass(frozen=True, eq=False)
class _Log:
    """The checked log and the search's windows (samples)."""

    t: np.ndarray
    x: np.ndarray
    F: np.ndarray  # the driving force, N (+ towards +x)
    u_A: np.ndarray | None
    u_B: np.ndarray | None
    quantum: float
    noise_x: float
    h: float  # half-width of the resting band, m
    w_rest: int
    w_conf: int
    w_force: int
    w_rate: int

    @property
    def n(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class _Given:
    """What :func:`make_event` needs beyond the log."""

    A: float
    curve: Curve | None
    T_p: float | None
    slide: Slide | None
    stroke: float | None
    where: str


@dataclass(frozen=True)
class _Onset:
    """A motion onset: the change point t0 (sigma_t), the first sample after it, the
    direction of motion, the resting position, and where 3 h is reached."""

    t0: float
    sigma_t: float
    k_on: int
    sgn: float
    x_rest: float
    j: int


def _driving_force(given: dict[str, np.ndarray], A: float, n: int) -> np.ndarray:
    """``A (p_A - p_B) + F_ext`` from the columns given (a missing pressure: vented)."""
    F = np.zeros(n)
    if "p_A" in given:
        F += A * given["p_A"]
    if "p_B" in given:
        F -= A * given["p_B"]
    if "F" in given:
        F += given["F"]
    return F


def _scan(g: _Log, opts: _Given) -> list[BreakawayEvent]:
    """Every event: from each resting window, the next motion that leaves the band; one
    event per ramp of the active valve, then wait for the piston to rest again."""
    t, x = g.t, g.x
    events: list[BreakawayEvent] = []
    last_ramp_start = {+1: -1, -1: -1}
    s = 0  # start of the current resting window
    while s + g.w_rest < g.n:
        ok, x_rest, _ = rest_test(t[s : s + g.w_rest], x[s : s + g.w_rest], g.quantum, g.noise_x)
        if not ok:
            s += max(1, g.w_rest // 4)
            continue
        # detection: leaves the band and keeps going for 3 h
        found = leaves_band(x, x_rest, g.h, s + g.w_rest, g.w_conf)
        if found is None:
            break
        on = _onset(g, s, found)
        # force at t0: a line through the last FORCE_WINDOW of rest
        f_lo = max(s, on.k_on - g.w_force)
        F_val, F_slope, F_se, F_noise = line_fit(t[f_lo : on.k_on], g.F[f_lo : on.k_on])
        F_at = F_val + F_slope * (on.t0 - t[on.k_on - 1])
        valve = 1 if F_at >= 0 else -1
        u_act = g.u_A if valve > 0 else g.u_B
        rate = _rate(g, on, u_act, g.u_B if valve > 0 else g.u_A, opts.where)
        # wait for the piston to rest again
        s_next = next_rest(t, x, on.j, g.w_rest, g.quantum, g.noise_x)
        # the ramp of this event: since the last fall of the active command (or force)
        ramp_start = _ramp_start(u_act, valve * g.F, on.k_on, F_at)
        if ramp_start > last_ramp_start[valve]:
            checks.check_end_stop(on.x_rest, opts.stroke, on.t0, opts.where)
            events.append(
                make_event(
                    t, x, g.F, u_act, on.t0, on.sigma_t, on.k_on, valve, on.sgn, valve * F_at,
                    F_se, F_slope, F_noise, rate, on.x_rest, g.h, s_next,
                    (max(s, on.k_on - 4 * g.w_rest), on.k_on),
                    A=opts.A, curve=opts.curve, T_p=opts.T_p, slide=opts.slide,
                    stroke=opts.stroke, where=opts.where,
                )
            )  # fmt: skip
            last_ramp_start[valve] = ramp_start
        s = s_next
    return events


def _onset(g: _Log, s: int, found: tuple[int, int, float]) -> _Onset:
    """The change point of a detected motion (module docstring, "Motion onset")."""
    t, x, n = g.t, g.x, g.n
    i, j, sgn = found
    # the resting window is everything from s up to the detection
    lo = max(s, i - max(g.w_force, 3 * g.w_rest))
    x_rest = float(np.median(x[lo:i]))
    # post-onset samples: until 6 h from rest (at least 4 samples after the detection)
    post = sgn * (x[i : min(n, j + g.w_conf)] - x_rest)
    k6 = np.flatnonzero(post >= 6.0 * g.h)
    hi = i + (int(k6[0]) if len(k6) else j - i) + 1
    hi = min(max(hi, i + 4), n)
    t0, sigma_t = change_point(t[lo:hi], x[lo:hi], t[max(lo, i - g.w_rest)], t[i], sgn)
    k_on = int(np.searchsorted(t, t0, side="right"))  # first sample after t0
    k_on = min(max(k_on, 1), n - 1)
    return _Onset(t0, sigma_t, k_on, sgn, x_rest, j)


def _rate(g: _Log, on: _Onset, u_act, u_other, where: str) -> float | None:
    """The active command's ramp rate before the onset (None without commands); a
    DataError when the other command rises too."""
    t, k_on = g.t, on.k_on
    r_lo = max(0, k_on - g.w_rate)
    rate = line_fit(t[r_lo:k_on], u_act[r_lo:k_on])[1] if u_act is not None else None
    if rate is not None and u_other is not None:
        rate_other = line_fit(t[r_lo:k_on], u_other[r_lo:k_on])[1]
        if rate > RISING_RATE and rate_other > RISING_RATE:
            raise DataError(
                f"{where}: both valves' commands rise together before the breakaway at "
                f"t = {on.t0:.3g} s; ramp one valve at a time with the other held"
            )
    return rate


def _ramp_start(u_act: np.ndarray | None, drive: np.ndarray, k_on: int, F_at: float) -> int:
    """Where this event's ramp began: the last fall of the active command before the
    onset, or (no commands) the last time the driving force was under half of F_at."""
    if u_act is not None:
        falls = np.flatnonzero(np.diff(u_act[: k_on + 1]) < -1e-9)
        return int(falls[-1]) + 1 if len(falls) else 0
    low = np.flatnonzero(drive[: k_on + 1] < 0.5 * abs(F_at))
    return int(low[-1]) + 1 if len(low) else 0
