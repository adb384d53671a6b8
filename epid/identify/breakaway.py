r"""Breakaway (static) friction from a ramp log: the paper's Figure 5 made repeatable.

One valve's command ramps slowly while the other is held and the piston rests. The
pressure difference grows until the applied force exceeds the static friction and the
piston breaks away. At that instant (the piston still at rest, Eq. 1 with ``a = 0``)

    F_s = A (p_A - p_B)            (valve A drives, direction +1)
    F_s = A (p_B - p_A)            (valve B drives, direction -1)

so ``F_s`` is reported as a positive force, with the direction beside it; the command of
the active valve at that instant is ``u_co``.

Motion onset
------------
The position is noisy (potentiometer noise) and quantised (12 bit: one count is
``1/(K_m K_AD)`` = 0.244 mm at 20 V/m), so the first sample over a threshold is late by an
unknown amount and easily fooled by one noisy count. Instead:

1. *Resting band*: in a window where the piston rests, ``x_rest`` is the median and the
   band half-width is ``h = 4 sigma_x + q`` (``sigma_x`` the residual standard deviation of a
   line through the window, ``q`` the quantisation step).
2. *Detection*: a sample outside the band counts only if the position then keeps going the
   same way: it reaches ``3 h`` from rest within ``confirm`` seconds without re-entering
   the band.
3. *Trace back*: a change-point fit of the position around the detection,

       x(t) = c                                   t <= t_0
       x(t) = c + b (t - t_0) + a (t - t_0)^2      t >  t_0

   by linear least squares in (c, b, a) for every ``t_0`` on a grid of a tenth of a sample,
   keeping the ``t_0`` of least squared error. Its standard deviation comes from the
   profile of the squared error (the ``t_0`` where it grows by one residual variance).

At ``t_0`` a straight line through ``A (p_A - p_B)`` over the last ``force_window`` seconds
of rest gives the force (the valve's chatter averages out); its uncertainty combines the
line's standard error with the force's slope times the onset's standard deviation::

    sigma_F = sqrt(se_F^2 + (dF/dt * sigma_t)^2),   sigma_u = du/dt * sigma_t

A log with ramps in both directions (or several ramps) gives one event per ramp: after an
event the search waits until the piston rests again, and a new event counts only when the
active valve's ramp started after the previous event.

Static-equivalent offset
------------------------
The command in the log leads the chamber pressure by the valve's lag (about ``rate * T_p``
on a ramp) and the force also depends on the pressure held in the other chamber. The
static equivalent ``u_static`` is the steady command whose pressure on the valve's rising
static curve equals ``F_s / A`` with the opposite chamber vented:
``Curve.inverse_rising(F_s / A)``. That is what a controller that vents the passive valve
and acts quasi-statically near rest needs (see ``epid breakaway --help``).

Bad input raises :class:`~epid.errors.DataError` (no motion, motion from the first sample,
piston at an end stop, both valves ramping at once, a stuck transducer); a ramp too fast
for the valve lag gives an :class:`~epid.errors.EpidWarning`.

Stuck transducer
----------------
A chamber's transducer that does not move while its valve's command ramps (stuck, not
powered, the wrong A/D channel) leaves the force to the other chamber alone: issue 23's
log with ``up_A`` frozen gave F_s = 0.17 N and only a warning about the direction of x.
So for each valve whose command and chamber pressure are both logged, the pressure's rise
from the lowest tenth of the command's range to its highest (medians) is compared with
the rise the valve's static curve gives over that range: under :data:`STUCK_SHARE` (a
quarter) of it is a :class:`~epid.errors.DataError` naming the column (the result would be
wrong whatever is saved). The check is made only when the curve says the command should
raise the pressure by :data:`STUCK_MIN_RISE` (50 kPa, 18 sigma of a single reading) or
more, and not without a curve (a force sensor's log). The share was chosen on
``data/ramp.csv`` (both chambers rise by 0.89 of the curve's 0.206 MPa; frozen: 0), and
validated on ``data/ramp_loaded.csv`` (0.90 and 0.89 of 0.293 MPa), on the first 25
validation rigs of :mod:`epid.sim.rigs` unloaded and loaded (0.82 to 0.92 of their own
curve's rise; 0.62 to 1.14 of the paper's default curve, as before ``epid hysteresis
--save``), on simulated ramps of other seeds and rates, on a frozen chamber B and on a
transducer that reads only its noise (both flagged). The rise falls short of the curve's
by the valve's play (half the loop width on the rising branch).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from epid.errors import DataError, EpidWarning
from epid.identify.runaway import (
    Asymmetry,
    Runaway,
    Slide,
    asymmetry,
    combine,
    coulomb_from_runaway,
)
from epid.valve import Curve

REST_WINDOW = 0.2  # s, length of the window that tests for rest
CONFIRM = 1.0  # s, time within which a motion must reach 3 h
FORCE_WINDOW = 0.3  # s, line through the force before the onset
RATE_WINDOW = 0.3  # s, line through the commands before the onset
RISING_RATE = 0.005  # V/s, a command rising faster than this is "ramping"
LAG_WARN = 0.02  # V, warn when rate * T_p exceeds this
STUCK_SHARE = 0.25  # a chamber pressure rising by less than this share of the curve's: stuck
STUCK_MIN_RISE = 5e4  # Pa, the curve's rise over the ramp from which the check is made
END_MARGIN = 1e-3  # m, closer than this to 0 or the stroke is "at the end stop"
_CP_POINTS = 200  # onsets on the first grid of the change-point search


@dataclass(frozen=True)
class BreakawayEvent:
    """One breakaway (all SI).

    t_break : float, s        motion onset (change-point fit)
    direction : int           +1 valve A drives (towards +x), -1 valve B drives
    F_s : float, N            breakaway force, direction * A (p_A - p_B) at t_break
    u_co : float or None, V   the active valve's logged command at t_break (None: no commands)
    u_static : float or None, V  static-equivalent command (rising branch, other chamber vented)
    rate : float or None, V/s  the active command's ramp rate before the onset
    lag : float, V            rate * T_p, how far the logged command leads the pressure
    sigma_t : float, s        standard deviation of t_break
    sigma_F : float, N        standard uncertainty of F_s
    sigma_u : float or None, V  standard uncertainty of u_co (rate * sigma_t)
    F_noise : float, N        standard deviation of A (p_A - p_B) about its line at rest
    x_rest : float, m         resting position before the breakaway
    band : float, m           half-width of the resting band used for the detection
    index : int               first sample after t_break
    runaway : Runaway or None  F_c from the slide after the onset (None: not estimated)
    """

    t_break: float
    direction: int
    F_s: float
    u_co: float | None
    u_static: float | None
    rate: float | None
    lag: float
    sigma_t: float
    sigma_F: float
    sigma_u: float | None
    F_noise: float
    x_rest: float
    band: float
    index: int
    runaway: Runaway | None = None

    def to_dict(self) -> dict:
        return {
            "F_s": self.F_s,
            "u_co": self.u_co,
            "u_static": self.u_static,
            "t_break": self.t_break,
            "direction": self.direction,
            "rate": self.rate,
            "lag": self.lag,
            "x_rest": self.x_rest,
            "band": self.band,
            "uncertainties": {
                "F_s": self.sigma_F,
                "u_co": self.sigma_u,
                "t_break": self.sigma_t,
                "F_noise": self.F_noise,
            },
            "runaway": None if self.runaway is None else self.runaway.to_dict(),
        }

    @staticmethod
    def units() -> dict[str, str]:
        return {
            "F_s": "N",
            "u_co": "V",
            "u_static": "V",
            "t_break": "s",
            "direction": "1",
            "rate": "V/s",
            "lag": "V",
            "x_rest": "m",
            "band": "m",
            "uncertainties.F_s": "N",
            "uncertainties.u_co": "V",
            "uncertainties.t_break": "s",
            "uncertainties.F_noise": "N",
            **{f"runaway.{k}": v for k, v in Runaway.units().items()},
        }


@dataclass(frozen=True)
class Breakaway:
    """Result of :func:`find_breakaways`: the events in time order (at least one).

    ``F_s``, ``u_co``, ``u_static``, ``t_break`` and ``direction`` are those of the first
    event; :meth:`mean` averages F_s and the offsets over all events (both directions).
    """

    events: tuple[BreakawayEvent, ...]
    noise_x: float  # m, position noise (standard deviation) in the first resting window

    @property
    def first(self) -> BreakawayEvent:
        return self.events[0]

    @property
    def F_s(self) -> float:
        return self.first.F_s

    @property
    def u_co(self) -> float:
        return self.first.u_co

    @property
    def t_break(self) -> float:
        return self.first.t_break

    @property
    def direction(self) -> int:
        return self.first.direction

    def mean(self, key: str) -> float | None:
        """Mean of ``key`` ("F_s", "u_co" or "u_static") over the events (None if missing)."""
        vals = [getattr(e, key) for e in self.events]
        if any(v is None for v in vals):
            return None
        return float(np.mean(vals))

    def directions(self) -> list[int]:
        """The directions with an event: +1, -1 or both, in that order."""
        return [d for d in (1, -1) if any(e.direction == d for e in self.events)]

    def breakaway_force(self, direction: int) -> float | None:
        """Mean F_s of one direction's events [N] (None without one)."""
        vals = [e.F_s for e in self.events if e.direction == direction]
        return float(np.mean(vals)) if vals else None

    def coulomb(self, direction: int) -> Runaway | None:
        """F_c of one direction from its run-aways (None if none gave one)."""
        runs = [e.runaway for e in self.events if e.direction == direction and e.runaway]
        return combine(runs)

    @property
    def F_c(self) -> float | None:
        """F_c [N]: the mean of both directions' (or the one direction's), None if none."""
        vals = [r.F_c for r in (self.coulomb(1), self.coulomb(-1)) if r is not None]
        return float(np.mean(vals)) if vals else None

    def asymmetry(self) -> Asymmetry | None:
        """(F_c(+x) - F_c(-x)) / 2 with its interval (None without both directions)."""
        return asymmetry(self.coulomb(1), self.coulomb(-1))

    def breakaway_asymmetry(self) -> Asymmetry | None:
        """(F_s(+x) - F_s(-x)) / 2 with its 95 % interval from the events' sigma_F."""
        by = {d: [e for e in self.events if e.direction == d] for d in (1, -1)}
        if not by[1] or not by[-1]:
            return None
        mean = {d: float(np.mean([e.F_s for e in ev])) for d, ev in by.items()}
        se = {d: math.sqrt(sum(e.sigma_F**2 for e in ev)) / len(ev) for d, ev in by.items()}
        asym = 0.5 * (mean[1] - mean[-1])
        half = 1.96 * 0.5 * math.hypot(se[1], se[-1])
        return Asymmetry(F_c=0.5 * (mean[1] + mean[-1]), asym=asym, ci=(asym - half, asym + half))

    def to_dict(self) -> dict:
        coulomb = {}
        for key, d in (("pos", 1), ("neg", -1)):
            r = self.coulomb(d)
            coulomb[key] = None if r is None else r.to_dict()
        asym = self.asymmetry()
        coulomb["asymmetry"] = None if asym is None else asym.to_dict()
        brk = self.breakaway_asymmetry()
        return {
            "F_s": self.F_s,
            "u_co": self.u_co,
            "u_static": self.first.u_static,
            "t_break": self.t_break,
            "direction": self.direction,
            "F_c": self.F_c,
            "F_s_by_direction": {"pos": self.breakaway_force(1), "neg": self.breakaway_force(-1)},
            "F_s_asymmetry": None if brk is None else brk.to_dict(),
            "mean": {k: self.mean(k) for k in ("F_s", "u_co", "u_static")},
            "coulomb": coulomb,
            "noise_x": self.noise_x,
            "events": [e.to_dict() for e in self.events],
        }

    @staticmethod
    def units() -> dict[str, str]:
        u = {
            "F_s": "N",
            "u_co": "V",
            "u_static": "V",
            "t_break": "s",
            "direction": "1",
            "mean.F_s": "N",
            "mean.u_co": "V",
            "mean.u_static": "V",
            "F_c": "N",
            "F_s_by_direction.pos": "N",
            "F_s_by_direction.neg": "N",
            "noise_x": "m",
        }
        u.update({f"F_s_asymmetry.{k}": v for k, v in Asymmetry.units().items()})
        for key in ("pos", "neg"):
            u.update({f"coulomb.{key}.{k}": v for k, v in Runaway.units().items()})
        u.update({f"coulomb.asymmetry.{k}": v for k, v in Asymmetry.units().items()})
        u.update({f"events.{k}": v for k, v in BreakawayEvent.units().items()})
        return u


# ----------------------------------------------------------------------------- helpers


def _line(t: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares line through (t, y): (value at t[-1], slope, se at t[-1], resid std)."""
    n = len(t)
    tc = t - t[-1]
    X = np.column_stack([np.ones(n), tc])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ coef
    dof = max(n - 2, 1)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.pinv(X.T @ X)
    return float(coef[0]), float(coef[1]), math.sqrt(max(cov[0, 0], 0.0)), math.sqrt(s2)


def _samples(t: np.ndarray, seconds: float, minimum: int) -> int:
    dt = float(np.median(np.diff(t)))
    return max(minimum, int(round(seconds / dt)))


def _rest_test(
    t: np.ndarray, x: np.ndarray, quantum: float, noise: float | None = None
) -> tuple[bool, float, float]:
    """Is the piston at rest over (t, x)? Returns (at rest, median, residual std).

    ``noise`` is the position noise found at rest before (None for the first window): a
    later window must not be noisier than that, so a slowing piston does not pass.
    """
    _, slope, _, s = _line(t, x)
    ref = s if noise is None else noise
    drift = abs(slope) * (t[-1] - t[0])
    span = float(np.max(x) - np.min(x))
    at_rest = (
        drift <= max(2.0 * quantum, 6.0 * ref * math.sqrt(12.0 / len(t)), 1e-12)
        and span <= 2.0 * (4.0 * ref + quantum) + 1e-12
        and (noise is None or s <= 2.0 * noise + 0.5 * quantum)
    )
    return at_rest, float(np.median(x)), s


def _rising_spans(t: np.ndarray, u: np.ndarray, window: int) -> np.ndarray:
    """Boolean mask: the command rises faster than RISING_RATE over the next ``window``."""
    n = len(u)
    m = np.zeros(n, dtype=bool)
    if n <= window:
        return m
    du = u[window:] - u[:-window]
    dt = t[window:] - t[:-window]
    m[:-window] = du > RISING_RATE * dt
    return m


def _sse(t: np.ndarray, x: np.ndarray, grid: np.ndarray, sgn: float) -> np.ndarray:
    """Squared error of the change-point model at each onset of ``grid`` (vectorised).

    For each t_0: least squares of x on [1, tau, tau^2], tau = max(t - t_0, 0), by the
    normal equations from the sums of tau^k and tau^k x (SSE = x'x - b'X'x); where the
    fitted initial speed points against the motion the model without the linear term is
    used instead (zero initial speed).
    """
    tc = t - t[0]
    xc = x - np.mean(x)
    xx = float(xc @ xc)
    out = np.empty(len(grid))
    batch = max(1, 4_000_000 // max(len(t), 1))
    for a in range(0, len(grid), batch):
        tau = np.maximum(tc[None, :] - (grid[a : a + batch, None] - t[0]), 0.0)
        tau2 = tau * tau
        S = [np.full(len(tau), float(len(t))), tau.sum(1), tau2.sum(1),
             (tau2 * tau).sum(1), (tau2 * tau2).sum(1)]  # fmt: skip
        T = [np.full(len(tau), float(xc.sum())), tau @ xc, tau2 @ xc]
        M = np.stack([np.stack([S[i + j] for j in range(3)], -1) for i in range(3)], -2)
        y = np.stack(T, -1)
        coef = np.linalg.solve(M + 1e-300 * np.eye(3), y[..., None])[..., 0]
        sse = xx - np.sum(coef * y, axis=1)
        back = coef[:, 1] * sgn < 0  # a start against the motion: zero initial speed
        if back.any():
            M2 = M[back][:, [0, 2]][:, :, [0, 2]]
            y2 = y[back][:, [0, 2]]
            c2 = np.linalg.solve(M2 + 1e-300 * np.eye(2), y2[..., None])[..., 0]
            sse[back] = xx - np.sum(c2 * y2, axis=1)
        out[a : a + batch] = sse
    return np.maximum(out, 0.0)


def _change_point(
    t: np.ndarray, x: np.ndarray, t_lo: float, t_hi: float, sgn: float
) -> tuple[float, float]:
    """Onset t_0 in [t_lo, t_hi] of ``x``: constant, then ramp + parabola. (t_0, sigma_t).

    The squared error is evaluated on a grid of at most ``_CP_POINTS`` onsets, then on
    finer grids (ten times finer each) over the onsets within one residual variance of the
    best and a step either side, down to a tenth of a sample. sigma_t is half the span of
    the onsets within one residual variance of the best (the profile of the error).
    """
    dt = float(np.median(np.diff(t)))
    n = len(t)
    step = max(dt, (t_hi - t_lo) / _CP_POINTS)
    grid = np.arange(t_lo, t_hi + 0.5 * step, step)
    if len(grid) == 0:
        grid = np.array([t_hi])
    sse = _sse(t, x, grid, sgn)
    while True:
        k = int(np.argmin(sse))
        s2 = max(sse[k] / max(n - 4, 1), 1e-30)
        if step <= 0.1 * dt * 1.0001:
            break
        near = grid[sse <= sse[k] + 2.0 * s2]
        lo, hi = max(t_lo, float(near.min()) - step), min(t_hi, float(near.max()) + step)
        step = max(0.1 * dt, step / 10.0)
        fine = np.arange(lo, hi + 0.5 * step, step)
        grid, sse = np.r_[grid, fine], np.r_[sse, _sse(t, x, fine, sgn)]
    inside = grid[sse <= sse[k] + s2]
    sigma = max(0.5 * float(inside.max() - inside.min()), 0.1 * dt / math.sqrt(12.0))
    return float(grid[k]), sigma


# --------------------------------------------------------------------------- the core


def _leaves_band(
    x: np.ndarray, x_rest: float, h: float, start: int, w_conf: int
) -> tuple[int, int, float] | None:
    """First sample from ``start`` outside the band that keeps going for 3 h.

    Returns (detection index, index where 3 h is reached, sign) or None. Scans in chunks
    so that a long log is not copied; a noisy sample that falls back into the band
    does not count.
    """
    n = len(x)
    chunk = max(4 * w_conf, 65536)
    i0 = start
    while i0 < n:
        i1 = min(n, i0 + chunk)
        for i in (np.flatnonzero(np.abs(x[i0:i1] - x_rest) > h) + i0).tolist():
            sgn = 1.0 if x[i] > x_rest else -1.0
            seg = sgn * (x[i : min(n, i + w_conf)] - x_rest)
            outside = seg > h
            j_in = int(np.argmin(outside)) if not outside.all() else len(seg)
            far = np.flatnonzero(seg[:j_in] >= 3.0 * h)
            if len(far):
                return i, i + int(far[0]), sgn
        i0 = i1
    return None


def _check_moves(
    given: dict[str, np.ndarray], side: str, curve: Curve, where: str, names: dict[str, str]
) -> None:
    """A DataError if chamber ``side``'s pressure does not follow its valve's ramp (module
    docstring, "Stuck transducer")."""
    u, p = given.get(f"u_{side}"), given.get(f"p_{side}")
    if u is None or p is None:
        return
    lo, hi = float(np.min(u)), float(np.max(u))
    expected = curve.rising(hi) - curve.rising(lo)
    if expected < STUCK_MIN_RISE:
        return
    span = hi - lo
    p_lo = float(np.median(p[u <= lo + 0.1 * span]))
    p_hi = float(np.median(p[u >= hi - 0.1 * span]))
    if p_hi - p_lo >= STUCK_SHARE * expected:
        return
    col_p = names.get(f"p_{side}", f"p_{side}")
    col_u = names.get(f"u_{side}", f"u_{side}")
    flat = "stays at" if np.ptp(p) == 0 else "barely moves from"
    raise DataError(
        f"{where}: the pressure of chamber {side} (column {col_p}) {flat} "
        f"{p_lo / 1e6:.4g} MPa while valve {side}'s command (column {col_u}) ramps from "
        f"{lo:.3g} to {hi:.3g} V: it rises by {(p_hi - p_lo) / 1e3:.3g} kPa, where the valve "
        f"curve gives {expected / 1e6:.3g} MPa. Chamber {side}'s transducer looks stuck or "
        "disconnected: check its supply, wiring and A/D channel, and that the column is the "
        f"right one (--col p_{side}=COLUMN)"
    )


def _next_rest(t, x, start: int, w_rest: int, quantum: float, noise_x: float) -> int:
    """The start of the next resting window from ``start`` (len(x) if none)."""
    n = len(x)
    s = start
    while s + w_rest < n:
        if _rest_test(t[s : s + w_rest], x[s : s + w_rest], quantum, noise_x)[0]:
            return s
        s += max(1, w_rest // 4)
    return n


def _ramp_start(u_act: np.ndarray | None, drive: np.ndarray, k_on: int, F_at: float) -> int:
    """Where this event's ramp began: the last fall of the active command before the
    onset, or (no commands) the last time the driving force was under half of F_at."""
    if u_act is not None:
        falls = np.flatnonzero(np.diff(u_act[: k_on + 1]) < -1e-9)
        return int(falls[-1]) + 1 if len(falls) else 0
    low = np.flatnonzero(drive[: k_on + 1] < 0.5 * abs(F_at))
    return int(low[-1]) + 1 if len(low) else 0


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
    n = len(t)
    named = {"u_A": u_A, "u_B": u_B, "p_A": p_A, "p_B": p_B, "F": F_ext}
    given = {k: np.asarray(v, dtype=float) for k, v in named.items() if v is not None}
    if not {"p_A", "p_B", "F"} & set(given):
        raise DataError(f"{where}: no force: give a chamber pressure or a force sensor column")
    if len(x) != n or any(len(a) != n for a in given.values()):
        raise DataError(f"{where}: the columns have different lengths")
    w_rest = _samples(t, REST_WINDOW, 10) if n > 1 else 10
    if n < 3 * w_rest:
        raise DataError(
            f"{where}: only {n} samples; a ramp log needs the piston at rest, the ramp and "
            "the breakaway (at least a few seconds)"
        )
    dtk = np.diff(t)
    if np.any(dtk <= 0):
        k = int(np.argmax(dtk <= 0)) + 1
        raise DataError(f"{where}: time does not increase at row {k + 1} (t = {t[k]:g} s)")
    del dtk
    for name, a in {"t": t, **given, "x": x}.items():
        if not np.all(np.isfinite(a)):
            k = int(np.argmax(~np.isfinite(a)))
            raise DataError(f"{where}: column {name} is not a finite number at row {k + 1}")
    u_A, u_B = given.get("u_A"), given.get("u_B")
    if curve is not None:
        for side in ("A", "B"):
            _check_moves(given, side, curve, where, names or {})
    F = np.zeros(n)
    if "p_A" in given:
        F += A * given["p_A"]
    if "p_B" in given:
        F -= A * given["p_B"]
    if "F" in given:
        F += given["F"]

    # both valves ramping at once (sustained over a rest window)
    if u_A is not None and u_B is not None:
        both = _rising_spans(t, u_A, w_rest) & _rising_spans(t, u_B, w_rest)
        if np.count_nonzero(both) >= w_rest:
            k0 = int(np.argmax(both))
            raise DataError(
                f"{where}: both valves' commands rise together from t = {t[k0]:.3g} s; "
                "ramp one valve at a time with the other held (vented or constant)"
            )
        del both

    at_rest, _, noise_x = _rest_test(t[:w_rest], x[:w_rest], quantum)
    if not at_rest:
        dx = float(x[w_rest - 1] - x[0])
        raise DataError(
            f"{where}: the piston moves from the first sample (x changes by {dx * 1e3:.3g} mm "
            f"in the first {t[w_rest - 1] - t[0]:.2g} s); start the log with the piston at rest"
        )

    h = max(4.0 * noise_x + quantum, 1e-9)  # half-width of the resting band
    w_conf = _samples(t, CONFIRM, 5)
    w_force = _samples(t, FORCE_WINDOW, 8)
    w_rate = _samples(t, RATE_WINDOW, 5)
    events: list[BreakawayEvent] = []
    last_ramp_start = {+1: -1, -1: -1}
    s = 0  # start of the current resting window
    while s + w_rest < n:
        ok, x_rest, _ = _rest_test(t[s : s + w_rest], x[s : s + w_rest], quantum, noise_x)
        if not ok:
            s += max(1, w_rest // 4)
            continue
        # detection: leaves the band and keeps going for 3 h
        found = _leaves_band(x, x_rest, h, s + w_rest, w_conf)
        if found is None:
            break
        i, j, sgn = found
        # the resting window is everything from s up to the detection
        lo = max(s, i - max(w_force, 3 * w_rest))
        x_rest = float(np.median(x[lo:i]))
        # post-onset samples: until 6 h from rest (at least 4 samples after the detection)
        post = sgn * (x[i : min(n, j + w_conf)] - x_rest)
        k6 = np.flatnonzero(post >= 6.0 * h)
        hi = i + (int(k6[0]) if len(k6) else j - i) + 1
        hi = min(max(hi, i + 4), n)
        t0, sigma_t = _change_point(t[lo:hi], x[lo:hi], t[max(lo, i - w_rest)], t[i], sgn)
        k_on = int(np.searchsorted(t, t0, side="right"))  # first sample after t0
        k_on = min(max(k_on, 1), n - 1)

        # force at t0: a line through the last FORCE_WINDOW of rest
        f_lo = max(s, k_on - w_force)
        F_val, F_slope, F_se, F_noise = _line(t[f_lo:k_on], F[f_lo:k_on])
        F_at = F_val + F_slope * (t0 - t[k_on - 1])
        valve = 1 if F_at >= 0 else -1
        u_act = u_A if valve > 0 else u_B
        u_other = u_B if valve > 0 else u_A
        r_lo = max(0, k_on - w_rate)
        rate = _line(t[r_lo:k_on], u_act[r_lo:k_on])[1] if u_act is not None else None
        if rate is not None and u_other is not None:
            rate_other = _line(t[r_lo:k_on], u_other[r_lo:k_on])[1]
            if rate > RISING_RATE and rate_other > RISING_RATE:
                raise DataError(
                    f"{where}: both valves' commands rise together before the breakaway at "
                    f"t = {t0:.3g} s; ramp one valve at a time with the other held"
                )
        # wait for the piston to rest again
        s_next = _next_rest(t, x, j, w_rest, quantum, noise_x)
        # the ramp of this event: since the last fall of the active command (or force)
        ramp_start = _ramp_start(u_act, valve * F, k_on, F_at)
        if ramp_start > last_ramp_start[valve]:
            if stroke is not None and (x_rest < END_MARGIN or x_rest > stroke - END_MARGIN):
                end = "0" if x_rest < END_MARGIN else f"the stroke ({stroke * 1e3:.4g} mm)"
                raise DataError(
                    f"{where}: the piston rests at the end stop x = {x_rest * 1e3:.4g} mm "
                    f"(at {end}) before the breakaway at t = {t0:.3g} s; the stop takes part "
                    "of the force, so start each ramp with the piston away from the ends"
                )
            F_s = valve * F_at
            events.append(
                _event(
                    t, x, F, u_act, t0, sigma_t, k_on, valve, sgn, F_s, F_se, F_slope,
                    F_noise, rate, x_rest, h, s_next, (max(s, k_on - 4 * w_rest), k_on),
                    A=A, curve=curve, T_p=T_p, slide=slide, stroke=stroke, where=where,
                )
            )  # fmt: skip
            last_ramp_start[valve] = ramp_start
        s = s_next

    if not events:
        # the largest force, smoothed over 5 samples so that one chatter peak does not count
        Fs = np.convolve(np.abs(F), np.ones(5) / 5.0, mode="same")
        k = int(np.argmax(Fs))
        if stroke is not None and (x[0] < END_MARGIN or x[0] > stroke - END_MARGIN):
            raise DataError(
                f"{where}: no motion, and the piston rests at the end stop x = "
                f"{x[0] * 1e3:.4g} mm (the stop holds it); start the ramp with the piston "
                "away from the ends"
            )
        raise DataError(
            f"{where}: no motion: the position stayed within its resting band "
            f"(+-{h * 1e3:.2g} mm); the largest force reached was {Fs[k]:.3g} N at "
            f"t = {t[k]:.3g} s; use a longer ramp (to a higher command)"
        )
    return Breakaway(events=tuple(events), noise_x=float(noise_x))


def _event(
    t, x, F, u_act, t0, sigma_t, k_on, valve, sgn, F_s, F_se, F_slope, F_noise, rate,
    x_rest, h, stop, rest, *, A, curve, T_p, slide, stroke, where,
) -> BreakawayEvent:  # fmt: skip
    """One event's offsets, warnings and run-away (the checks of :func:`find_breakaways`)."""
    u_at = float(np.interp(t0, t, u_act)) if u_act is not None else None
    u_static = None
    if curve is not None and u_act is not None:
        try:
            u_static = float(curve.inverse_rising(F_s / A))
        except ValueError:
            warnings.warn(
                f"{where}: the breakaway pressure {F_s / A * 1e-6:.3g} MPa at "
                f"t = {t0:.3g} s is outside the valve's static curve; no u_static",
                EpidWarning,
                stacklevel=3,
            )
    lag = max(rate or 0.0, 0.0) * (T_p or 0.0)
    if T_p is not None and lag > LAG_WARN:
        warnings.warn(
            f"{where}: the ramp at t = {t0:.3g} s rises at {rate:.3g} V/s, so the "
            f"logged command leads the pressure by about {lag:.3g} V (rate * T_p, "
            f"T_p = {T_p:g} s); ramp slower than {LAG_WARN / T_p:.2g} V/s for u_co "
            "or use u_static",
            EpidWarning,
            stacklevel=3,
        )
    if valve * sgn < 0:
        drives = f"valve {'A' if valve > 0 else 'B'}" if u_act is not None else "the force"
        warnings.warn(
            f"{where}: at t = {t0:.3g} s the position moves {'-' if sgn < 0 else '+'}x "
            f"while {drives} drives {'+' if valve > 0 else '-'}x; does x point the other "
            "way in this log?",
            EpidWarning,
            stacklevel=3,
        )
    runaway = None
    if slide is not None:
        runaway = coulomb_from_runaway(
            t, F, x, direction=valve, index=k_on, x_rest=x_rest, F_s=F_s, m=slide.m,
            k_f=slide.k_f, v_s=slide.v_s, delta=slide.delta, v_s_range=slide.v_s_range,
            k_f_range=slide.k_f_range,
            stop=stop, stroke=stroke, rest=rest,
        )  # fmt: skip
    return BreakawayEvent(
        t_break=t0,
        direction=valve,
        F_s=float(F_s),
        u_co=u_at,
        u_static=u_static,
        rate=None if rate is None else float(rate),
        lag=float(lag),
        sigma_t=float(sigma_t),
        sigma_F=float(math.hypot(F_se, F_slope * sigma_t)),
        sigma_u=None if rate is None else float(abs(rate) * sigma_t),
        F_noise=float(F_noise),
        x_rest=float(x_rest),
        band=float(h),
        index=k_on,
        runaway=runaway,
    )
