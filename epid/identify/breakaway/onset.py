"""The motion onset: the resting band, the detection and the change-point trace back
(module docstring of :mod:`epid.identify.breakaway`, "Motion onset")."""

from __future__ import annotations

import math

import numpy as np

from epid.identify.breakaway.settings import _CP_POINTS, RISING_RATE

__all__ = [
    "line_fit",
    "samples_in",
    "rest_test",
    "rising_spans",
    "change_point",
    "leaves_band",
    "next_rest",
]


def line_fit(t: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares line through (t, y): (value at t[-1], slope, se at t[-1], resid std).

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times (at least two).
    y : numpy.ndarray
        The values, in their unit.

    Returns
    -------
    tuple[float, float, float, float]
        The line's value at ``t[-1]``, its slope (unit of y per s), the standard error of
        that value, and the residual standard deviation (n - 2 degrees of freedom, at
        least 1).
    """
    n = len(t)
    tc = t - t[-1]
    X = np.column_stack([np.ones(n), tc])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ coef
    dof = max(n - 2, 1)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.pinv(X.T @ X)
    return float(coef[0]), float(coef[1]), math.sqrt(max(cov[0, 0], 0.0)), math.sqrt(s2)


def samples_in(t: np.ndarray, seconds: float, minimum: int) -> int:
    """The samples in ``seconds`` at the log's median sample time, at least ``minimum``.

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times (at least two).
    seconds : float, s
        The span.
    minimum : int
        The fewest samples to return.

    Returns
    -------
    int
        ``round(seconds / median(diff(t)))``, at least ``minimum``.
    """
    dt = float(np.median(np.diff(t)))
    return max(minimum, int(round(seconds / dt)))


def rest_test(
    t: np.ndarray, x: np.ndarray, quantum: float, noise: float | None = None
) -> tuple[bool, float, float]:
    """Is the piston at rest over (t, x)? Returns (at rest, median, residual std).

    ``noise`` is the position noise found at rest before (None for the first window): a
    later window must not be noisier than that, so a slowing piston does not pass.

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times of the window.
    x : numpy.ndarray, m
        Position over the window.
    quantum : float, m
        Position quantisation step (0 if unknown).
    noise : float | None, m
        The position noise at rest found before; None: the window's own residual.

    Returns
    -------
    tuple[bool, float, float]
        Whether the drift and the span stay within the noise's bounds, the median position
        [m], and the residual standard deviation of x about its line [m].
    """
    _, slope, _, s = line_fit(t, x)
    ref = s if noise is None else noise
    drift = abs(slope) * (t[-1] - t[0])
    span = float(np.max(x) - np.min(x))
    at_rest = (
        drift <= max(2.0 * quantum, 6.0 * ref * math.sqrt(12.0 / len(t)), 1e-12)
        and span <= 2.0 * (4.0 * ref + quantum) + 1e-12
        and (noise is None or s <= 2.0 * noise + 0.5 * quantum)
    )
    return at_rest, float(np.median(x)), s


def rising_spans(t: np.ndarray, u: np.ndarray, window: int) -> np.ndarray:
    """Boolean mask: the command rises faster than RISING_RATE over the next ``window``.

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    u : numpy.ndarray, V
        A valve's command.
    window : int
        Samples ahead over which the rise is taken.

    Returns
    -------
    numpy.ndarray
        Bool per sample; False for the last ``window`` samples (all False when the log is
        not longer than ``window``).
    """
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


def change_point(
    t: np.ndarray, x: np.ndarray, t_lo: float, t_hi: float, sgn: float
) -> tuple[float, float]:
    """Onset t_0 in [t_lo, t_hi] of ``x``: constant, then ramp + parabola. (t_0, sigma_t).

    The squared error is evaluated on a grid of at most ``_CP_POINTS`` onsets, then on
    finer grids (ten times finer each) over the onsets within one residual variance of the
    best and a step either side, down to a tenth of a sample. sigma_t is half the span of
    the onsets within one residual variance of the best (the profile of the error).

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times around the onset.
    x : numpy.ndarray, m
        Position over them.
    t_lo, t_hi : float, s
        The interval searched for the onset.
    sgn : float
        The direction of the motion (+1 towards +x, -1).

    Returns
    -------
    tuple[float, float]
        The onset t_0 [s] and its standard deviation sigma_t [s] (at least a tenth of a
        sample / sqrt(12)).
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


def leaves_band(
    x: np.ndarray, x_rest: float, h: float, start: int, w_conf: int
) -> tuple[int, int, float] | None:
    """First sample from ``start`` outside the band that keeps going for 3 h.

    Returns (detection index, index where 3 h is reached, sign) or None. Scans in chunks
    so that a long log is not copied; a noisy sample that falls back into the band
    does not count.

    Parameters
    ----------
    x : numpy.ndarray, m
        Piston position.
    x_rest : float, m
        The resting position (the band's centre).
    h : float, m
        The band's half-width.
    start : int
        First sample to look at.
    w_conf : int
        Samples after leaving the band within which it must reach 3 h (staying outside).

    Returns
    -------
    tuple[int, int, float] | None
        The first sample outside the band, the sample where 3 h is reached, and the sign of
        the motion (+1.0 towards +x); None when the piston never leaves for good.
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


def next_rest(t, x, start: int, w_rest: int, quantum: float, noise_x: float) -> int:
    """The start of the next resting window from ``start`` (len(x) if none).

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    x : numpy.ndarray, m
        Piston position.
    start : int
        First sample to look from (windows are tried every quarter window).
    w_rest : int
        Samples in a resting window.
    quantum : float, m
        Position quantisation step.
    noise_x : float, m
        The position noise at rest found before (:func:`rest_test`'s ``noise``).

    Returns
    -------
    int
        The first sample of the next window at rest, or ``len(x)``.
    """
    n = len(x)
    s = start
    while s + w_rest < n:
        if rest_test(t[s : s + w_rest], x[s : s + w_rest], quantum, noise_x)[0]:
            return s
        s += max(1, w_rest // 4)
    return n
