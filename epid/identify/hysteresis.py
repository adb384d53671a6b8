"""The E/P valve's static curve from a 0 -> 5 -> 0 V sweep (the paper's Figure 2a/2b).

The command ``u`` [V] rises slowly from 0 to 5 V and comes back (the paper: 0.01 V
increments); the outlet pressure ``p`` [Pa, relative] is logged at every step. Three things
are estimated:

1. Each branch on its own (split at the command's maximum): the rising-branch curve ``f`` of
   :mod:`epid.valve` (dead-zone end ``u_dz``, slope ``K_p``, saturation ``p_sat``, rounded
   corners ``knee_lo``, ``knee_hi``) is fitted to the branch's points. From it: the
   saturation knee ``u_knee = u_dz + p_sat / K_p`` and the linear range
   ``u_lo = u_dz + knee_lo`` .. ``u_hi = u_knee - knee_hi`` where the branch is straight
   (the paper reads 1.1-3.2 V and 0.22 MPa/V, Figure 2b).
2. A model of the whole loop, exactly :class:`epid.valve.Curve` (the play operator of width
   ``w`` followed by the saturated line with rounded corners, the model the simulator
   uses), fitted to all points in time order by ``scipy.optimize.least_squares``, with its
   fit % (NRMSE: ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``, as MATLAB's ``compare``).
3. The loop, from that model's two branches: ``width_u`` [V], the horizontal gap between
   them averaged over the pressures where both are straight, and ``gap_p`` [Pa], the
   largest vertical gap over the swept commands (slope x width where both are straight).
   Taken from the one model rather than from the two branch fits, whose independent noise
   at the corners biases the largest gap upwards (the branch fits only start the model).

The estimates are least squares on the static model; a sweep that is not quasi-static
(each step held for several pressure time constants T_p) shows a loop wider than the valve's.

Big logs: a sweep of more than ``MAX_POINTS`` samples is fitted on weighted points. Each run
of consecutive samples with the same command becomes one point (its mean pressure, weight
the run's length): the model is the same for every sample of a run, so the least-squares
estimates are exactly those of all samples, and the fit % and standard errors add the
scatter within the runs back. Only a sweep whose command changes at (nearly) every sample
and still has more than ``MAX_POINTS`` runs is averaged further, over blocks of consecutive
runs (an approximation: the command moves within a block). ``Hysteresis.u``, ``p`` and
``p_model`` are then those points.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from epid.errors import DataError, EpidWarning, FitError
from epid.valve import Curve

MIN_BRANCH_POINTS = 10
MAX_POINTS = 50_000  # a longer sweep is fitted on weighted points (module docstring)


def fit_percent(
    y: np.ndarray, yhat: np.ndarray, w: np.ndarray | None = None, ss: float = 0.0
) -> float:
    """NRMSE fit [%]: 100 (1 - ||y - yhat|| / ||y - mean(y)||).

    With weights ``w`` (the samples each point stands for) and ``ss`` (their scatter about
    the points), the same figure as on the samples themselves.
    """
    y = np.asarray(y, dtype=float)
    w = np.ones_like(y) if w is None else np.asarray(w, dtype=float)
    mean = float(np.sum(w * y) / np.sum(w))
    den = math.sqrt(float(np.sum(w * (y - mean) ** 2)) + ss)
    num = math.sqrt(float(np.sum(w * (y - yhat) ** 2)) + ss)
    return 100.0 * (1.0 - num / den) if den > 0 else float("nan")


@dataclass(frozen=True)
class _Points:
    """The sweep as weighted points (module docstring): ``n`` samples each, ``ss`` each
    point's samples' sum of squares about it, ``first`` each point's first sample."""

    u: np.ndarray
    p: np.ndarray
    n: np.ndarray
    ss: np.ndarray
    first: np.ndarray

    @property
    def samples(self) -> int:
        return int(self.n.sum())


def _points(u: np.ndarray, p: np.ndarray) -> _Points:
    """Every sample as a point while the sweep is short; runs (then blocks) beyond."""
    n = u.size
    if n <= MAX_POINTS:
        return _Points(u, p, np.ones(n), np.zeros(n), np.arange(n))
    first = np.flatnonzero(np.r_[True, u[1:] != u[:-1]])
    if first.size > MAX_POINTS:  # the command changes at nearly every sample: blocks
        per = -(-first.size // MAX_POINTS)
        first = first[::per]
    # the branches end and start at the first and the last sample of the maximum
    # (split_sweep): those two samples are points of their own
    i_top = int(np.argmax(u))
    j_top = n - 1 - int(np.argmax(u[::-1]))
    first = np.unique(np.r_[first, i_top, i_top + 1, j_top, j_top + 1])
    first = first[first < n]
    counts = np.diff(np.r_[first, n])
    u_pt = np.add.reduceat(u, first) / counts
    p_pt = np.add.reduceat(p, first) / counts
    ss = np.add.reduceat((p - np.repeat(p_pt, counts)) ** 2, first)
    return _Points(u_pt, p_pt, counts.astype(float), ss, first)


@dataclass(frozen=True)
class Branch:
    """One branch of the loop, fitted with the rising-branch curve of :mod:`epid.valve`.

    K_p : float, Pa/V      slope of the linear part
    u_dz : float, V        dead-zone end: where the linear part meets zero pressure
    u_knee : float, V      saturation knee: where the linear part meets p_sat
    p_sat : float, Pa      saturation pressure
    knee_lo, knee_hi : float, V  half-widths of the rounded corners
    u_lo, u_hi : float, V  the linear range (corners excluded)
    fit_percent : float, % NRMSE fit of the branch curve to the branch's points
    n_points : int         points on the branch
    """

    K_p: float
    u_dz: float
    u_knee: float
    p_sat: float
    knee_lo: float
    knee_hi: float
    u_lo: float
    u_hi: float
    fit_percent: float
    n_points: int

    @property
    def curve(self) -> Curve:
        """The branch as a :class:`Curve` without play (its ``rising`` is this branch)."""
        return Curve(self.u_dz, self.K_p, self.p_sat, 0.0, self.knee_lo, self.knee_hi)

    def to_dict(self) -> dict:
        return {
            "K_p": self.K_p,
            "u_lo": self.u_lo,
            "u_hi": self.u_hi,
            "p_sat": self.p_sat,
            "u_dz": self.u_dz,
            "u_knee": self.u_knee,
            "knee_lo": self.knee_lo,
            "knee_hi": self.knee_hi,
            "fit_percent": self.fit_percent,
            "n_points": self.n_points,
        }

    @staticmethod
    def units() -> dict[str, str]:
        return {
            "K_p": "Pa/V",
            "u_lo": "V",
            "u_hi": "V",
            "p_sat": "Pa",
            "u_dz": "V",
            "u_knee": "V",
            "knee_lo": "V",
            "knee_hi": "V",
            "fit_percent": "%",
            "n_points": "1",
        }


MODEL_KEYS = ("u_dz", "slope", "p_sat", "width", "knee_lo", "knee_hi")
MODEL_UNITS = {"u_dz": "V", "slope": "Pa/V", "p_sat": "Pa", "width": "V", "knee_lo": "V"}
MODEL_UNITS["knee_hi"] = "V"


@dataclass(frozen=True)
class Hysteresis:
    """Result of :func:`fit_hysteresis` (all SI).

    rising, falling : Branch   each branch's own curve
    width_u : float, V         horizontal gap between the branches (falling left of rising)
    gap_p : float, Pa          largest vertical gap between the branches
    model : Curve              the whole-loop model (play operator + saturated line)
    model_stderr : dict        standard error of each model parameter (same units)
    fit_percent : float, %     NRMSE fit of the model to all points
    u, p : ndarray, V / Pa     the sweep, in time order (its points, for a big log)
    p_model : ndarray, Pa      the model's pressure along the sweep
    i_top : int                index in ``u`` of the command's maximum (end of the rising
                               branch); the sample index unless the log was reduced
    n_samples : int            samples in the sweep
    """

    rising: Branch
    falling: Branch
    width_u: float
    gap_p: float
    model: Curve
    model_stderr: dict[str, float]
    fit_percent: float
    u: np.ndarray = field(repr=False)
    p: np.ndarray = field(repr=False)
    p_model: np.ndarray = field(repr=False)
    i_top: int = 0
    n_samples: int = 0

    def to_dict(self) -> dict:
        """JSON-ready result in SI units.

        Top level: the rising branch's ``K_p``, ``u_lo``, ``u_hi``, ``p_sat`` (also
        ``u_dz``, ``u_knee``), the loop's ``width_u`` and ``gap_p``, and ``fit_percent`` of
        the whole-loop model. ``rising`` and ``falling``: each branch's own numbers (its
        ``fit_percent`` is the branch curve's). ``model``: the :class:`Curve` parameters,
        its linear range, fit % and ``stderr``.
        """
        r = self.rising
        lo, hi = self.model.linear_range
        model = {k: getattr(self.model, k) for k in MODEL_KEYS}
        model.update(
            u_lo=lo,
            u_hi=hi,
            u_knee=self.model.u_knee,
            fit_percent=self.fit_percent,
            stderr=dict(self.model_stderr),
        )
        return {
            "K_p": r.K_p,
            "u_lo": r.u_lo,
            "u_hi": r.u_hi,
            "p_sat": r.p_sat,
            "u_dz": r.u_dz,
            "u_knee": r.u_knee,
            "width_u": self.width_u,
            "gap_p": self.gap_p,
            "fit_percent": self.fit_percent,
            "rising": r.to_dict(),
            "falling": self.falling.to_dict(),
            "model": model,
            "n_points": int(self.n_samples or self.u.size),
        }

    def units(self) -> dict[str, str]:
        """Unit of every numeric key of :meth:`to_dict` (nested keys as ``"a.b"``)."""
        b = Branch.units()
        out = {k: b[k] for k in ("K_p", "u_lo", "u_hi", "p_sat", "u_dz", "u_knee")}
        out.update(width_u="V", gap_p="Pa", fit_percent="%", n_points="1")
        for side in ("rising", "falling"):
            out.update({f"{side}.{k}": v for k, v in b.items()})
        mu = dict(MODEL_UNITS, u_lo="V", u_hi="V", u_knee="V", fit_percent="%")
        out.update({f"model.{k}": v for k, v in mu.items()})
        out.update({f"model.stderr.{k}": v for k, v in MODEL_UNITS.items()})
        return out

    def valve_values(self) -> dict[str, float]:
        """The project's ``[valve]`` keys, all from the whole-loop model.

        ``u_lo``, ``u_hi`` are the model's rising linear range (``Curve.linear_range``), so
        the saved section is consistent with :class:`Curve`; they agree with the rising
        branch's own range within its scatter and are estimated from all points (twice as
        many as one branch), hence more precisely.
        """
        vals = {k: float(getattr(self.model, k)) for k in MODEL_KEYS}
        lo, hi = self.model.linear_range
        vals.update(u_lo=float(lo), u_hi=float(hi))
        return vals


# ----------------------------------------------------------------------------- splitting


def split_sweep(
    u: np.ndarray,
    name: str = "sweep",
    sample: np.ndarray | None = None,
    n: np.ndarray | None = None,
) -> tuple[slice, slice]:
    """Slices of the rising and the falling branch of an up-and-down sweep.

    The rising branch ends at the first sample of the command's maximum, the falling
    branch starts at its last. Raises DataError if the command does not go up and come back
    (or reverses on the way by more than 5 % of its span). ``sample`` (each point's first
    sample) and ``n`` (samples per point) make the messages count samples when ``u`` holds
    a big log's points.
    """
    u = np.asarray(u, dtype=float)
    sample = np.arange(u.size) if sample is None else sample
    n = np.ones(u.size) if n is None else n
    span = float(np.ptp(u))
    how = (
        "record a sweep 0 -> 5 -> 0 V (the paper: 0.01 V increments, each held until the "
        "pressure settles)"
    )
    if span <= 0:
        raise DataError(f"{name}: the command is constant ({u[0]:.4g} V); {how}")
    top = float(u.max())
    i_top = int(np.argmax(u))
    j_top = int(u.size - 1 - np.argmax(u[::-1]))
    up = top - float(u[: i_top + 1].min())
    down = top - float(u[j_top:].min())
    if up < 0.5 * span or down < 0.5 * span or i_top < 2 or u.size - j_top < 3:
        raise DataError(
            f"{name}: the command does not go up and come back: it starts at {u[0]:.4g} V, "
            f"peaks at {top:.4g} V (sample {sample[i_top]}) and ends at {u[-1]:.4g} V; {how}"
        )
    rising, falling = u[: i_top + 1], u[j_top:]
    back = np.maximum.accumulate(rising) - rising
    fwd = falling - np.minimum.accumulate(falling)
    tol = 0.05 * span
    if back.max() > tol or fwd.max() > tol:
        if back.max() > tol:  # turns down at the running maximum before the first big drop
            k = int(np.argmax(rising[: int(np.argmax(back > tol)) + 1]))
            where = "before"
        else:  # turns up at the running minimum before the first big rise
            k = j_top + int(np.argmin(falling[: int(np.argmax(fwd > tol)) + 1]))
            where = "after"
        at = sample[i_top] if where == "before" else sample[j_top] + int(n[j_top]) - 1
        raise DataError(
            f"{name}: the command reverses at sample {sample[k]} ({u[k]:.4g} V), {where} its "
            f"maximum {top:.4g} V at sample {at}; the hysteresis fit needs one single "
            f"up-and-down sweep; {how}"
        )
    n_r, n_f = i_top + 1, u.size - j_top
    if min(n_r, n_f) < MIN_BRANCH_POINTS:
        raise DataError(
            f"{name}: {n_r} points on the rising and {n_f} on the falling branch; at least "
            f"{MIN_BRANCH_POINTS} are needed on each; {how}"
        )
    return slice(0, i_top + 1), slice(j_top, u.size)


# ------------------------------------------------------------------------------ branches


def _guess_branch(u: np.ndarray, p: np.ndarray, side: str, name: str) -> np.ndarray:
    """Data-driven start [u_dz, slope, p_sat, knee_lo, knee_hi]; checks the branch's shape."""
    order = np.argsort(u, kind="stable")
    u, p = u[order], p[order]
    span = float(u[-1] - u[0])
    top = u >= u[-1] - 0.05 * span
    p_top = float(np.median(p[top]))
    if not p_top > 0:
        raise DataError(
            f"{name}: the pressure on the {side} branch does not rise above zero "
            f"(median {p_top / 1e6:.4g} MPa at the highest commands); check the pressure "
            "column and its unit, and that the valve is supplied"
        )
    mid = (p > 0.2 * p_top) & (p < 0.8 * p_top)
    if mid.sum() < 3 or np.ptp(u[mid]) == 0:
        raise DataError(
            f"{name}: only {int(mid.sum())} points between 20 % and 80 % of the saturation "
            f"pressure on the {side} branch; the linear part cannot be seen. Record the sweep "
            "in smaller increments (the paper: 0.01 V)"
        )
    slope, icpt = np.polyfit(u[mid], p[mid], 1)
    if not slope > 0:
        raise DataError(
            f"{name}: the pressure does not increase with the command on the {side} branch; "
            "check the command and pressure columns"
        )
    u_dz = -icpt / slope
    lin = p_top / slope
    # saturation: the pressure must level off over the highest commands
    upper = u >= u[-1] - 0.1 * span
    if upper.sum() >= 3 and np.ptp(u[upper]) > 0:
        s_top = np.polyfit(u[upper], p[upper], 1)[0]
        if s_top > 0.3 * slope:
            raise DataError(
                f"{name}: the pressure still rises at the top of the {side} branch "
                f"({s_top / 1e6:.3g} MPa/V at {u[-1]:.3g} V): the valve does not reach "
                "saturation. Sweep the command high enough for the pressure to level off "
                "(0 -> 5 V)"
            )
    if u[0] > u_dz - 0.05 * lin:
        warnings.warn(
            f"{name}: the {side} branch starts at {u[0]:.3g} V, above the valve's dead zone "
            f"(~{u_dz:.3g} V); the dead-zone corner is extrapolated. Start the sweep at 0 V",
            EpidWarning,
            stacklevel=3,
        )
    return np.array([u_dz, slope, p_top, 0.05 * lin, 0.05 * lin])


# Corner half-widths at which the fits start, as fractions of the linear part's length.
# A corner narrower than the command step holds no sample, so its gradient vanishes and
# a fit that wanders there stays; starting from a few sizes and keeping the best avoids it.
_KNEE_STARTS = ((0.02, 0.02), (0.02, 0.1), (0.1, 0.02), (0.1, 0.1))


def _best_fit(resid, starts: list[np.ndarray], lb, ub, x_scale, what: str):
    """least_squares from each start (clipped into the bounds); the lowest cost wins."""
    from scipy.optimize import least_squares

    best = None
    for x0 in starts:
        sol = least_squares(resid, np.clip(x0, lb, ub), bounds=(lb, ub), x_scale=x_scale)
        if sol.success and (best is None or sol.cost < best.cost):
            best = sol
    if best is None:
        raise FitError(f"{what} did not converge from any start ({sol.message})")
    return best


def _fit_branch(
    u: np.ndarray, p: np.ndarray, side: str, name: str, w: np.ndarray, ss: float = 0.0
) -> Branch:
    """One branch's curve; ``w`` the samples each point stands for, ``ss`` their scatter."""
    x0 = _guess_branch(u, p, side, name)
    sw = np.sqrt(w)
    u_dz0, s0, ps0, _, _ = x0
    lin0 = ps0 / s0
    span = float(np.ptp(u))
    lb = [u.min() - span, s0 / 10, 0.5 * ps0, 0.0, 0.0]
    ub = [u.max(), s0 * 10, 1.5 * ps0, 0.45 * lin0, 0.45 * lin0]

    def resid(x: np.ndarray) -> np.ndarray:
        c = Curve(x[0], x[1], x[2], 0.0, x[3], x[4])
        return sw * (c.rising_array(u) - p) / ps0

    starts = [np.array([u_dz0, s0, ps0, a * lin0, b * lin0]) for a, b in _KNEE_STARTS]
    scale = [0.05, 0.05 * s0, 0.05 * ps0, 0.02, 0.02]
    sol = _best_fit(resid, starts, lb, ub, scale, f"{name}: the {side} branch fit")
    u_dz, s, ps, kl, kh = (float(v) for v in sol.x)
    c = Curve(u_dz, s, ps, 0.0, kl, kh)
    if kl + kh >= ps / s:
        raise FitError(
            f"{name}: the {side} branch has no straight part (its rounded corners overlap); "
            "the valve curve cannot be read from this sweep"
        )
    lo, hi = c.linear_range
    return Branch(
        K_p=s,
        u_dz=u_dz,
        u_knee=c.u_knee,
        p_sat=ps,
        knee_lo=kl,
        knee_hi=kh,
        u_lo=lo,
        u_hi=hi,
        fit_percent=fit_percent(p, c.rising_array(u), w, ss),
        n_points=int(w.sum()),
    )


def loop_gaps(rising: Curve, falling: Curve, u_range: tuple[float, float]) -> tuple[float, float]:
    """(width_u [V], gap_p [Pa]) between two branch curves (``rising`` functions, no play).

    width_u: the mean horizontal gap (rising minus falling command at equal pressure) over
    the pressures where both branches are straight; gap_p: the largest vertical gap
    (falling minus rising pressure) over commands in ``u_range``.
    """
    p_lo = max(rising.slope * rising.knee_lo, falling.slope * falling.knee_lo)
    p_hi = min(
        rising.p_sat - rising.slope * rising.knee_hi,
        falling.p_sat - falling.slope * falling.knee_hi,
    )
    if not p_lo < p_hi:
        p_top = min(rising.p_sat, falling.p_sat)
        p_lo, p_hi = 0.1 * p_top, 0.9 * p_top
    levels = np.linspace(p_lo, p_hi, 101)[1:-1]
    width = float(np.mean([rising.inverse_rising(q) - falling.inverse_rising(q) for q in levels]))
    grid = np.linspace(u_range[0], u_range[1], 2001)
    diff = falling.rising_array(grid) - rising.rising_array(grid)
    k = int(np.argmax(np.abs(diff)))
    return width, float(diff[k])


# ---------------------------------------------------------------------------------- loop


def fit_hysteresis(u: np.ndarray, p: np.ndarray, *, name: str = "sweep") -> Hysteresis:
    """Fit the valve's static curve and its hysteresis loop to a 0 -> 5 -> 0 V sweep.

    Parameters
    ----------
    u : array, V
        Valve command, in time order (one up-and-down sweep).
    p : array, Pa
        Outlet (chamber) pressure, relative, one per command.
    name : str
        What to call the data in messages (the file name).

    Returns
    -------
    Hysteresis

    Raises
    ------
    DataError
        Not one up-and-down sweep; too few points; no linear part or no saturation seen.
    FitError
        A least-squares fit failed.
    """
    u = np.asarray(u, dtype=float).ravel()
    p = np.asarray(p, dtype=float).ravel()
    if u.size != p.size:
        raise DataError(f"{name}: {u.size} commands but {p.size} pressures")
    bad = ~(np.isfinite(u) & np.isfinite(p))
    if bad.any():
        raise DataError(
            f"{name}: {int(bad.sum())} sample(s) are not finite numbers (first at sample "
            f"{int(np.argmax(bad))}); remove or re-record them"
        )
    if u.size < 2 * MIN_BRANCH_POINTS:
        raise DataError(
            f"{name}: {u.size} samples; a sweep needs at least {2 * MIN_BRANCH_POINTS}. "
            "Record a sweep 0 -> 5 -> 0 V in small increments (the paper: 0.01 V)"
        )
    n_samples = u.size
    pts = _points(u, p)
    u, p, w = pts.u, pts.p, pts.n
    rs, fs = split_sweep(u, name, pts.first, w)
    ss = pts.ss
    rising = _fit_branch(u[rs], p[rs], "rising", name, w[rs], float(ss[rs].sum()))
    falling = _fit_branch(u[fs], p[fs], "falling", name, w[fs], float(ss[fs].sum()))
    width_u, gap_p = loop_gaps(rising.curve, falling.curve, (float(u.min()), float(u.max())))
    if width_u < 0:
        warnings.warn(
            f"{name}: the falling branch lies to the right of the rising one by "
            f"{-width_u:.3g} V; a valve's loop runs the other way. Check that the command "
            "and pressure columns belong together and that the time order is right",
            EpidWarning,
            stacklevel=2,
        )

    # the whole loop: epid.valve.Curve (play operator + saturated line) in time order
    ps0 = 0.5 * (rising.p_sat + falling.p_sat)
    s0 = 0.5 * (rising.K_p + falling.K_p)
    lin0 = ps0 / s0
    span = float(np.ptp(u))
    lb = np.array([u.min() - span, s0 / 10, 0.5 * ps0, 0.0, 0.0, 0.0])
    ub = np.array([u.max(), s0 * 10, 1.5 * ps0, 0.5 * span, 0.45 * lin0, 0.45 * lin0])
    head = [rising.u_dz, s0, ps0, max(width_u, 0.0)]
    knees = [
        (0.5 * (rising.knee_lo + falling.knee_lo), 0.5 * (rising.knee_hi + falling.knee_hi))
    ] + [(a * lin0, b * lin0) for a, b in _KNEE_STARTS]
    starts = [np.array(head + list(k), dtype=float) for k in knees]

    # Curve.static(u) = rising_array(play(u) + w/2); the play state depends on the width
    # only, so it is kept for the widths last seen (a finite-difference Jacobian moves one
    # parameter at a time)
    states: dict[float, np.ndarray] = {}
    sw = np.sqrt(w)

    def resid(x: np.ndarray) -> np.ndarray:
        c = Curve(*(float(v) for v in x))
        z = states.get(c.width)
        if z is None:
            if len(states) > 8:
                states.clear()
            z = states[c.width] = c.play(u)
        return sw * (c.rising_array(z + 0.5 * c.width) - p) / ps0

    scale = [0.05, 0.05 * s0, 0.05 * ps0, 0.02, 0.02, 0.02]
    sol = _best_fit(resid, starts, lb, ub, scale, f"{name}: the hysteresis model fit")
    curve = Curve(*(float(v) for v in sol.x))
    if curve.knee_lo + curve.knee_hi >= curve.p_sat / curve.slope:
        raise FitError(f"{name}: the fitted valve curve has no straight part (its corners overlap)")
    # the loop's width and largest vertical gap from the whole-loop model (all points, one
    # slope and one pair of corners for both branches); the branch-by-branch figures above
    # only start the fit: their independent noise at the corners biases the gap upwards
    width_u, gap_p = loop_gaps(
        dataclasses.replace(curve, width=0.0),
        dataclasses.replace(curve, u_dz=curve.u_dz - curve.width, width=0.0),
        (float(u.min()), float(u.max())),
    )
    p_model = curve.static(u)
    # standard errors from the Jacobian (residuals scaled by ps0), over the samples
    dof = max(n_samples - sol.x.size, 1)
    s2 = (2.0 * sol.cost + float(ss.sum()) / ps0**2) / dof
    cov = np.linalg.pinv(sol.jac.T @ sol.jac) * s2
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return Hysteresis(
        rising=rising,
        falling=falling,
        width_u=width_u,
        gap_p=gap_p,
        model=curve,
        model_stderr={k: float(v) for k, v in zip(MODEL_KEYS, se, strict=True)},
        fit_percent=fit_percent(p, p_model, w, float(ss.sum())),
        u=u,
        p=p,
        p_model=p_model,
        i_top=rs.stop - 1,
        n_samples=n_samples,
    )
