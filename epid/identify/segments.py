"""Stretches of constant velocity in a position log, and the mean friction over each.

The friction fit of :mod:`epid.identify.friction` takes the (speed, friction) pairs of the
stretches a log holds. A local straight line through ``x(t)`` gives the speed at each
sample; consecutive samples whose speed stays within ``tol`` (relative) of the stretch's
running mean form a stretch, and its ends are trimmed by ``trim`` seconds of transients.
Per stretch the speed is the slope of a line through ``x(t)`` and the friction the mean of
the given friction force.

Everything is vectorised (cumulative sums for the local lines; the running-mean test is
done on blocks that grow until the stretch ends), so a log of millions of rows takes
about as long as reading it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "find_segments", "local_slope"]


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


def local_slope(t: np.ndarray, x: np.ndarray, half: int) -> np.ndarray:
    """Slope of a least-squares line through x over samples k-half .. k+half (NaN at the
    ends), from cumulative sums of t, x, t^2 and t x (t taken from its first sample).

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    x : numpy.ndarray, m
        Position.
    half : int
        Half-width of the window, in samples (the window is 2 half + 1 samples).

    Returns
    -------
    numpy.ndarray, m/s
        The local speed per sample; NaN for the first and last ``half`` samples (all NaN
        when the log is shorter than the window).
    """
    n = len(t)
    v = np.full(n, np.nan)
    w = 2 * half + 1
    if n < w:
        return v
    tt = np.asarray(t, dtype=float) - float(t[0])
    xx = np.asarray(x, dtype=float) - float(x[0])

    def window(a: np.ndarray) -> np.ndarray:
        c = np.concatenate(([0.0], np.cumsum(a)))
        return c[w:] - c[:-w]

    s_t, s_x = window(tt), window(xx)
    s_tt, s_tx = window(tt * tt), window(tt * xx)
    den = s_tt - s_t * s_t / w
    with np.errstate(invalid="ignore", divide="ignore"):
        v[half : n - half] = (s_tx - s_t * s_x / w) / den
    return v


def _stretch_end(v: np.ndarray, start: int, tol: float, v_min: float, stop: int) -> int:
    """The first index after ``start`` whose speed leaves the stretch (exclusive end).

    A sample stays while its speed is within ``tol |m| + v_min`` of the running mean m of
    the stretch so far and has the same sign; tested on blocks that double in length.
    """
    block = 256
    total, count = 0.0, 0
    k = start
    while k < stop:
        seg = v[k : min(stop, k + block)]
        csum = total + np.cumsum(seg)
        cnt = count + np.arange(1, len(seg) + 1)
        prev_mean = np.empty(len(seg))
        prev_mean[0] = total / count if count else seg[0]
        prev_mean[1:] = csum[:-1] / cnt[:-1]
        bad = (
            ~np.isfinite(seg)
            | (np.abs(seg - prev_mean) > tol * np.abs(prev_mean) + v_min)
            | (seg * prev_mean <= 0)
        )
        if count == 0:
            bad[0] = not np.isfinite(seg[0])
        hit = np.flatnonzero(bad)
        if len(hit):
            return k + int(hit[0])
        total, count = float(csum[-1]), int(cnt[-1])
        k += len(seg)
        block *= 2
    return stop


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

    Returns
    -------
    list of Segment
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    F_f = np.asarray(F_f, dtype=float)
    n = len(t)
    dt_all = np.diff(t)
    dt = float(np.median(dt_all))
    half = max(2, int(round(0.5 * window / dt)))
    v = local_slope(t, x, half)
    if v_min is None:
        # speed noise: the scatter of v where the piston rests is dominated by the sensor
        fin = v[np.isfinite(v)]
        noise = float(np.median(np.abs(np.diff(fin)))) if len(fin) > 1 else 0.0
        v_min = max(5.0 * noise, 1e-4)
    gaps = np.flatnonzero(dt_all > 5.0 * dt) + 1  # a gap ends a stretch: starts of pieces
    with np.errstate(invalid="ignore"):
        moving = np.flatnonzero(np.abs(v) >= v_min)  # NaN compares False
    n_trim = int(round(trim / dt))
    segs: list[Segment] = []
    bounds = [0, *gaps.tolist(), n]
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        k = lo
        while k < hi:
            j = int(np.searchsorted(moving, k))  # the next moving sample from k
            if j >= len(moving) or moving[j] >= hi:
                break
            start = int(moving[j])
            stop = _stretch_end(v, start, tol, v_min, hi)
            stop = max(stop, start + 1)
            a, b = start + n_trim, stop - n_trim
            if b - a >= 5 and t[b - 1] - t[a] >= min_duration:
                segs.append(_segment(t[a:b], x[a:b], F_f[a:b]))
            k = stop
    return segs


def _segment(tt: np.ndarray, xx: np.ndarray, ff: np.ndarray) -> Segment:
    tc = tt - tt.mean()
    slope = float(tc @ (xx - xx.mean())) / float(tc @ tc)
    r = xx - xx.mean() - slope * tc
    se = math.sqrt(float(r @ r) / max(len(tt) - 2, 1) / float(tc @ tc))
    return Segment(
        t0=float(tt[0]),
        t1=float(tt[-1]),
        v=slope,
        v_se=se,
        F_f=float(np.mean(ff)),
        F_std=float(np.std(ff, ddof=1)),
        n=int(len(tt)),
    )
