r"""The Stribeck friction curve (Eq. 2) from constant-velocity moves.

Model (Eq. 2 of the paper, with the viscous term written with ``|v|`` so that it is odd
like the rest)::

    F_f(v) = [F_c + (F_s - F_c) exp(-|v / v_s|^delta) + k_f |v|] sgn(v)

Data
----
A log in which the slider is moved at constant speeds, both ways (the simulator's
``friction`` experiment: an external drive pushes through a load cell). The force
balance of Eq. 1 with the drive's force ``F`` (+ towards +x) is
``m a = F + A (p_A - p_B) - F_f``, so on a stretch of constant velocity (``a = 0``)::

    F_f = F + A (p_A - p_B)

:func:`find_segments` finds those stretches from the position alone: a local straight
line through ``x(t)`` gives the speed at each sample; consecutive samples whose speed
stays within ``tol`` (relative) of the stretch's mean form a segment, and its ends are
trimmed by a quarter of a second of transients. Per segment the speed is the slope of a
line through ``x(t)`` and the friction the mean of ``F + A (p_A - p_B)``.

Fit
---
:func:`fit_stribeck` fits the five parameters to the segments' (v, F_f) by bounded
nonlinear least squares (``scipy.optimize.least_squares``), started from a small grid of
Stribeck speeds and exponents. The 95 % intervals come from the Jacobian at the optimum,
``cov = s^2 (J^T J)^-1`` with Student's t on n - p degrees of freedom. With an optional
constant ``bias`` (a force-sensor or pressure zero error, identifiable when both
directions are present) the model is ``F_f(v) + bias``.

The velocity dependence is only identifiable when the speeds span the Stribeck region:
at least three distinct speed levels each way, and the lowest well below the highest.
With fewer, the fit falls back to Coulomb + viscous (two speed levels or more) or to
Coulomb alone (one), says so with an :class:`~epid.errors.EpidWarning` and leaves the
parameters it could not identify as None.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from epid.errors import DataError, EpidWarning, FitError

NAMES = ("F_c", "F_s", "v_s", "delta", "k_f")
UNITS = {"F_c": "N", "F_s": "N", "v_s": "m/s", "delta": "1", "k_f": "N*s/m", "bias": "N"}


def stribeck(v: np.ndarray, F_c: float, F_s: float, v_s: float, delta: float, k_f: float):
    """Eq. 2: the friction force [N] at velocity ``v`` [m/s] (0 at v = 0)."""
    v = np.asarray(v, dtype=float)
    av = np.abs(v)
    return np.sign(v) * (F_c + (F_s - F_c) * np.exp(-((av / v_s) ** delta)) + k_f * av)


@dataclass(frozen=True)
class Segment:
    """One stretch of constant velocity (SI).

    t0, t1 : float, s      start and end of the stretch used
    v : float, m/s         velocity (slope of a line through x(t))
    v_se : float, m/s      its standard error
    F_f : float, N         mean friction F + A (p_A - p_B)
    F_std : float, N       standard deviation of the friction over the stretch
    n : int                samples
    """

    t0: float
    t1: float
    v: float
    v_se: float
    F_f: float
    F_std: float
    n: int


@dataclass(frozen=True)
class StribeckFit:
    """Result of :func:`fit_stribeck` (SI). Parameters not identified are None.

    F_c, F_s : float, N; v_s : float, m/s; delta : float, 1; k_f : float, N*s/m
    ci : dict name -> (lo, hi), the 95 % intervals
    bias : float or None, N      fitted constant force offset (None when not fitted)
    rms : float, N               root mean square residual over the segments
    model : str                  "stribeck", "coulomb+viscous" or "coulomb"
    segments : tuple of Segment  the data fitted
    """

    F_c: float
    F_s: float | None
    v_s: float | None
    delta: float | None
    k_f: float | None
    ci: dict
    bias: float | None
    rms: float
    model: str
    segments: tuple[Segment, ...]

    def value(self, name: str) -> float | None:
        return getattr(self, name)

    def curve(self, v: np.ndarray) -> np.ndarray:
        """The fitted friction force [N] at ``v`` [m/s] (bias included)."""
        F_s = self.F_s if self.F_s is not None else self.F_c
        v_s = self.v_s if self.v_s is not None else 1.0
        delta = self.delta if self.delta is not None else 1.0
        k_f = self.k_f if self.k_f is not None else 0.0
        return stribeck(v, self.F_c, F_s, v_s, delta, k_f) + (self.bias or 0.0)

    def to_dict(self) -> dict:
        d: dict = {k: getattr(self, k) for k in NAMES}
        d["bias"] = self.bias
        d["ci"] = {k: list(v) for k, v in self.ci.items()}
        d["rms"] = self.rms
        d["model"] = self.model
        d["segments"] = [
            {"v": s.v, "F_f": s.F_f, "F_std": s.F_std, "t0": s.t0, "t1": s.t1, "n": s.n}
            for s in self.segments
        ]
        return d

    def units(self) -> dict[str, str]:
        u = dict(UNITS)
        u.update({f"ci.{k}": UNITS[k] for k in self.ci})
        u.update(
            {
                "rms": "N",
                "segments.v": "m/s",
                "segments.F_f": "N",
                "segments.F_std": "N",
                "segments.t0": "s",
                "segments.t1": "s",
                "segments.n": "1",
            }
        )
        return u


# ---------------------------------------------------------------------------- segments


def _local_slope(t: np.ndarray, x: np.ndarray, half: int) -> np.ndarray:
    """Slope of a least-squares line through x over samples k-half .. k+half."""
    n = len(t)
    v = np.full(n, np.nan)
    for k in range(half, n - half):
        tt = t[k - half : k + half + 1]
        xx = x[k - half : k + half + 1]
        tc = tt - tt.mean()
        v[k] = float(tc @ (xx - xx.mean())) / float(tc @ tc)
    return v


def find_segments(
    t: np.ndarray,
    x: np.ndarray,
    F_f: np.ndarray,
    *,
    v_min: float | None = None,
    tol: float = 0.1,
    min_duration: float = 0.15,
    trim: float = 0.05,
    window: float = 0.1,
) -> list[Segment]:
    """Stretches of constant velocity in ``x(t)`` and the mean friction over each.

    Parameters
    ----------
    t : array, s; x : array, m; F_f : array, N   samples (F_f = F + A (p_A - p_B))
    v_min : float or None, m/s   slowest speed counted as motion (None: 5 times the median
                                 sample-to-sample change of the local speed, >= 0.1 mm/s)
    tol : float                  relative speed variation allowed inside a stretch
    min_duration : float, s      shortest stretch kept (after trimming)
    trim : float, s              cut from both ends of a stretch (transients)
    window : float, s            length of the local lines that give the speed
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    F_f = np.asarray(F_f, dtype=float)
    dt = float(np.median(np.diff(t)))
    half = max(2, int(round(0.5 * window / dt)))
    v = _local_slope(t, x, half)
    if v_min is None:
        # speed noise: the scatter of v where the piston rests is dominated by the sensor
        dv = np.abs(np.diff(v[np.isfinite(v)]))
        noise = float(np.median(dv)) if len(dv) else 0.0
        v_min = max(5.0 * noise, 1e-4)
    gap = np.append(np.diff(t) > 5.0 * dt, False)  # a gap ends a stretch
    segs: list[Segment] = []
    n = len(t)
    k = 0
    n_trim = int(round(trim / dt))
    while k < n:
        if not np.isfinite(v[k]) or abs(v[k]) < v_min:
            k += 1
            continue
        start = k
        total = v[k]
        count = 1
        k += 1
        while k < n and np.isfinite(v[k]) and not gap[k - 1]:
            mean = total / count
            if abs(v[k] - mean) > tol * abs(mean) + v_min or v[k] * mean <= 0:
                break
            total += v[k]
            count += 1
            k += 1
        stop = k  # exclusive
        a, b = start + n_trim, stop - n_trim
        if b - a >= 5 and t[b - 1] - t[a] >= min_duration:
            tt, xx = t[a:b], x[a:b]
            tc = tt - tt.mean()
            slope = float(tc @ (xx - xx.mean())) / float(tc @ tc)
            r = xx - xx.mean() - slope * tc
            se = math.sqrt(float(r @ r) / max(len(tt) - 2, 1) / float(tc @ tc))
            ff = F_f[a:b]
            segs.append(
                Segment(
                    t0=float(tt[0]),
                    t1=float(tt[-1]),
                    v=slope,
                    v_se=se,
                    F_f=float(np.mean(ff)),
                    F_std=float(np.std(ff, ddof=1)),
                    n=int(b - a),
                )
            )
    return segs


# --------------------------------------------------------------------------------- fit


def _levels(speeds: np.ndarray, ratio: float = 1.3) -> int:
    """Number of distinct speed levels (clusters wider apart than ``ratio``)."""
    s = np.sort(np.abs(speeds))
    if len(s) == 0:
        return 0
    return 1 + int(np.count_nonzero(s[1:] > ratio * s[:-1]))


def fit_stribeck(segments: list[Segment], *, bias: bool = False) -> StribeckFit:
    """Fit Eq. 2 to the segments' (v, F_f).

    Parameters
    ----------
    segments : list of Segment     from :func:`find_segments`
    bias : bool                    also fit a constant force offset (sensor zero error)

    Raises
    ------
    DataError
        Fewer than two segments, or (with ``bias``) only one direction.
    FitError
        The least-squares problem did not converge.
    """
    from scipy import optimize, stats

    if len(segments) < 2:
        raise DataError(
            f"only {len(segments)} stretch(es) of constant velocity found; the log needs "
            "constant-speed moves at several speeds, both ways"
        )
    v = np.array([s.v for s in segments])
    F = np.array([s.F_f for s in segments])
    pos, neg = v > 0, v < 0
    if bias and not (pos.any() and neg.any()):
        raise DataError("a force bias needs moves in both directions; drop --bias")
    levels = min(_levels(v[pos]), _levels(v[neg])) if pos.any() and neg.any() else _levels(v)
    av = np.abs(v)
    spread = float(av.max() / av.min())
    n = len(v)
    nb = 1 if bias else 0

    if levels >= 3 and spread >= 5.0 and n >= 5 + nb + 1:
        model = "stribeck"
    elif levels >= 2 and n >= 2 + nb + 1:
        model = "coulomb+viscous"
    else:
        model = "coulomb"
    if model != "stribeck":
        warnings.warn(
            f"the speeds ({av.min() * 1e3:.3g} .. {av.max() * 1e3:.3g} mm/s, {levels} level(s) "
            "each way) do not span the Stribeck region: fitted "
            f"{'F_c and k_f' if model == 'coulomb+viscous' else 'F_c only'}; "
            "F_s, v_s and delta need moves at three or more speeds from well below to well "
            "above the Stribeck speed",
            EpidWarning,
            stacklevel=2,
        )

    sgn = np.sign(v)

    if model == "stribeck":
        names = list(NAMES)

        def f(p: np.ndarray) -> np.ndarray:
            out = stribeck(v, *p[:5])
            return out + (p[5] if bias else 0.0)

        # start: Coulomb + viscous through the faster half, F_s from the slowest
        fast = av >= np.median(av)
        m = F * sgn - (np.mean(F) if bias else 0.0) * sgn
        k0, c0 = np.polyfit(av[fast], m[fast], 1) if fast.sum() >= 2 else (0.0, np.mean(m))
        k0 = max(float(k0), 0.0)
        c0 = max(float(c0), 1e-3)
        s0 = max(float(m[np.argmin(av)]), c0)
        lo = [0.0, 0.0, 1e-5, 0.3, 0.0] + ([-np.inf] if bias else [])
        hi = [np.inf, np.inf, 10.0 * av.max(), 10.0, np.inf] + ([np.inf] if bias else [])
        best = None
        for vs0 in np.geomspace(max(av.min(), 1e-4), av.max(), 5):
            for d0 in (1.0, 2.0):
                p0 = [c0, s0, float(vs0), d0, k0] + ([0.0] if bias else [])
                p0 = np.clip(p0, np.array(lo) + 1e-12, np.array(hi) - 1e-12)
                try:
                    res = optimize.least_squares(
                        lambda p: f(p) - F, p0, bounds=(lo, hi), x_scale="jac", max_nfev=2000
                    )
                except (ValueError, np.linalg.LinAlgError):
                    continue
                if best is None or res.cost < best.cost:
                    best = res
        if best is None or not np.all(np.isfinite(best.x)):
            raise FitError("the Stribeck fit did not converge; check the segments (--plot)")
        p = best.x
        J = best.jac
        r = best.fun
    else:
        # linear models in (F_c, k_f[, bias]) : F = sgn (F_c + k_f |v|) + bias
        cols = [sgn]
        names = ["F_c"]
        if model == "coulomb+viscous":
            cols.append(v)
            names.append("k_f")
        if bias:
            cols.append(np.ones(n))
        J = np.column_stack(cols)
        p, *_ = np.linalg.lstsq(J, F, rcond=None)
        r = J @ p - F
        if bias:
            names.append("bias")
    if bias and "bias" not in names:
        names.append("bias")

    dof = n - len(p)
    rms = float(np.sqrt(np.mean(r * r)))
    ci: dict[str, tuple[float, float]] = {}
    if dof > 0:
        s2 = float(r @ r) / dof
        JTJ = J.T @ J
        try:
            cov = s2 * np.linalg.inv(JTJ)
        except np.linalg.LinAlgError:
            cov = np.full((len(p), len(p)), np.inf)
        tq = float(stats.t.ppf(0.975, dof))
        for i, name in enumerate(names):
            var = float(cov[i, i])
            half = tq * math.sqrt(max(var, 0.0)) if math.isfinite(var) else math.inf
            ci[name] = (float(p[i] - half), float(p[i] + half))
    else:
        for name in names:
            ci[name] = (-math.inf, math.inf)
    vals = dict(zip(names, (float(x) for x in p), strict=True))
    out = StribeckFit(
        F_c=vals["F_c"],
        F_s=vals.get("F_s"),
        v_s=vals.get("v_s"),
        delta=vals.get("delta"),
        k_f=vals.get("k_f"),
        ci=ci,
        bias=vals.get("bias"),
        rms=rms,
        model=model,
        segments=tuple(segments),
    )
    if model == "stribeck":
        for name in NAMES:
            lo_, hi_ = ci[name]
            val = vals[name]
            if not math.isfinite(hi_ - lo_) or (val != 0 and (hi_ - lo_) > 2.0 * abs(val)):
                warnings.warn(
                    f"{name} = {val:.4g} {UNITS[name]} is poorly determined "
                    f"(95 % interval {lo_:.4g} .. {hi_:.4g}); add speeds near the Stribeck "
                    "speed",
                    EpidWarning,
                    stacklevel=2,
                )
    return out


def friction_from_log(
    t: np.ndarray,
    x: np.ndarray,
    F: np.ndarray,
    p_A: np.ndarray,
    p_B: np.ndarray | None,
    *,
    A: float,
    force_sign: float = 1.0,
    bias: bool = False,
    where: str = "the log",
    **segment_opts: float,
) -> StribeckFit:
    """Segments and fit in one call: ``F_f = force_sign * F + A (p_A - p_B)``.

    ``p_B`` None means a single chamber (or a vented B). ``force_sign`` -1 is for a load
    cell that reads the slider's push on it (the real Delft rig: friction = p A - F).
    """
    t = np.asarray(t, dtype=float)
    p_L = np.asarray(p_A, dtype=float) - (0.0 if p_B is None else np.asarray(p_B, dtype=float))
    F_f = force_sign * np.asarray(F, dtype=float) + A * p_L
    if len(t) < 20:
        raise DataError(f"{where}: only {len(t)} samples; a friction log needs moves")
    segs = find_segments(t, x, F_f, **segment_opts)
    if len(segs) < 2:
        raise DataError(
            f"{where}: found {len(segs)} stretch(es) of constant velocity; the log needs "
            "constant-speed moves (at least 0.15 s each) at several speeds, both ways"
        )
    return fit_stribeck(segs, bias=bias)
