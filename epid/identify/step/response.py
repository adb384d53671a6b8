"""The first-order response to a held (ZOH) command, exactly at the sample times.

``x(t)`` solves ``T x' + x = z(t - theta) - z_rest`` with ``x = 0`` at rest, where ``z`` is
the held command (after the play operator, :func:`play`) and ``z_rest`` the level the
plant rested at before the log. Each kernel is exact for its sampling:

- uniform sampling (step h): the ZOH recursion with a fractional delay
  ``theta = (d + f) h`` (:func:`x_uniform`)::

      x[n+1] = a x[n] + b2 w[n-d] + b1 w[n-d-1],     a = exp(-h/T),
      b1 = exp(-(1-f) h/T) - a,   b2 = 1 - exp(-(1-f) h/T),   w = z - z_rest

  run by :func:`ar1`, a chunked closed form (no scipy);
- uneven sampling and gaps: superposition of the jumps ``dz_k`` at the delayed instants
  ``s_k = t_k + theta``, ``x(t) = sum_k dz_k (1 - exp(-(t - s_k)/T))`` over ``s_k < t``
  (:func:`x_events`, a chunked exponential sum exact for every interval);
- block means on a uniform grid with few jumps (:func:`x_blocks`): the mean of the exact
  response over each block of samples, a geometric series in closed form.

Pure numpy: the fit path of ``epid fit-step`` imports no scipy.
"""

from __future__ import annotations

import math

import numpy as np

from epid.identify.step.order import distinct

__all__ = ["play", "step_model", "ar1", "x_uniform", "x_events", "x_blocks", "is_uniform"]

CHUNK = 6.0  # exponent range of one chunk of the exponential sum (e^6 ~ 400)
SETTLED = 37.0  # time constants after which a jump's exponential is below 1e-16
_AR1_RANGE = 30.0  # exponent range inside one chunk of ar1 (e^30 ~ 1e13)


def play(u: np.ndarray, width: float, z0: float | None = None) -> np.ndarray:
    """Play (backlash) operator state z for the command u (same as :class:`epid.valve.Curve`).

    Parameters
    ----------
    u : ndarray, V
        The command, held between samples.
    width : float, V
        Loop width w; the state follows u within +-w/2.
    z0 : float, V
        Initial state (default ``u[0] - w/2``).

    Returns
    -------
    ndarray, V
        The state at every sample. Loops only over the samples where u changes.
    """
    u = np.asarray(u, dtype=float)
    h = 0.5 * float(width)
    if u.size == 0 or h == 0.0:
        return u.copy()
    z = float(u[0] - h) if z0 is None else float(z0)
    change = np.flatnonzero(np.diff(u) != 0) + 1
    idx = np.concatenate([[0], change])
    zs = np.empty(idx.size)
    for i, ui in enumerate(u[idx].tolist()):
        z = min(max(z, ui - h), ui + h)
        zs[i] = z
    return np.repeat(zs, np.diff(np.concatenate([idx, [u.size]])))


def is_uniform(t: np.ndarray) -> tuple[bool, float]:
    """(uniform, mean step): uniform if every time is within 1 % of a step of its grid.

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times (at least two).

    Returns
    -------
    tuple[bool, float]
        Whether every ``t[k]`` is within 0.01 h of ``t[0] + k h``, and the mean step
        h = (t[-1] - t[0]) / (n - 1) [s].
    """
    n = t.size
    h = (t[-1] - t[0]) / (n - 1)
    # t - (t0 + h k) in chunks of 64 Ki samples: one small buffer, no array of length n
    B = 65536
    k = np.arange(min(n, B), dtype=float)
    k *= h
    dev = np.empty(k.size)
    worst = 0.0
    for a in range(0, n, B):
        m = min(n - a, B)
        d = dev[:m]
        np.add(k[:m], t[0] + a * h, out=d)
        np.subtract(t[a : a + m], d, out=d)
        worst = max(worst, float(d.max()), -float(d.min()))
    return bool(worst <= 0.01 * h), float(h)


def ar1(v: np.ndarray, a: float) -> np.ndarray:
    """``q[n] = a q[n-1] + v[n]``, ``q[-1] = 0``, for ``0 <= a < 1`` (a first-order filter).

    Chunks of L samples with ``a^L >= e^-30``: inside a chunk ``q_j = a^j sum_{k<=j}
    a^-k v_k`` (a cumulative sum; the absolute rounding error stays that of the recursion,
    eps * sum_k a^(j-k) |v_k|), and the chunk ends carry into the next chunks through
    ``a^L``, ``a^2L``, ... until below 1e-18. Exact to rounding; no Python loop over samples.

    Parameters
    ----------
    v : numpy.ndarray
        The filter's input.
    a : float
        The pole, ``0 <= a < 1`` (``a <= 0``: the input is returned, copied).

    Returns
    -------
    numpy.ndarray
        The filter's output ``q``, the length of ``v`` (a new array).
    """
    v = np.asarray(v, dtype=float)
    n = v.size
    if n == 0:
        return v.copy()
    if a <= 0.0:
        return v.copy()
    la = -math.log(a)
    L = n if la * n <= _AR1_RANGE else max(1, int(_AR1_RANGE / la))
    nc = -(-n // L)
    V = np.zeros((nc, L))
    V.flat[:n] = v
    j = np.arange(L, dtype=float)
    V *= np.exp(j * la)  # a^-k
    np.cumsum(V, axis=1, out=V)
    V *= np.exp(-j * la)  # a^j
    if nc > 1:
        ends = V[:, -1].copy()  # each chunk's last value without the carry
        E = ends.copy()  # the true end values: E_c = ends_c + a^L E_(c-1)
        f = math.exp(-L * la)
        fk, s = f, 1
        while fk > 1e-18 and s < nc:
            E[s:] += fk * ends[:-s]
            s += 1
            fk *= f
        # q[c, j] += a^(j+1) E_(c-1)
        V[1:] += np.outer(E[:-1], np.exp(-(j + 1.0) * la))
    return V.ravel()[:n]


def x_uniform(w: np.ndarray, h: float, T: float, theta: float) -> np.ndarray:
    """Exact ZOH response of 1/(T s + 1) to w (``w[-1] = 0``: at rest) delayed by theta.

    Parameters
    ----------
    w : numpy.ndarray
        The held input at every sample of a uniform grid.
    h : float, s
        The sample time.
    T : float, s
        The lag's time constant.
    theta : float, s
        The dead time (any fraction of a sample).

    Returns
    -------
    numpy.ndarray
        The lag's output at every sample, in the unit of ``w`` (0 while the delayed input
        has not arrived).
    """
    n = w.size
    q = theta / h
    d = int(math.floor(q))
    f = q - d
    if f > 1.0 - 1e-12:  # rounding: treat as the next whole sample
        d, f = d + 1, 0.0
    a = math.exp(-h / T)
    e = math.exp(-(1.0 - f) * h / T)
    b1 = e - a
    b2 = 1.0 - e
    x = np.zeros(n)
    if d + 1 >= n:
        return x
    src = w[: n - d - 1]
    v = b2 * src
    v[1:] += b1 * src[:-1]
    x[d + 1 :] = ar1(v, a)
    return x


def decay_sum(t_out: np.ndarray, s: np.ndarray, dv: np.ndarray, T: float) -> np.ndarray:
    """E(t) = sum over s_k < t of dv_k exp(-(t - s_k)/T), exact, vectorised.

    Time is cut into chunks of length ``CHUNK * T`` with reference times ``r_c``; inside a
    chunk the exponentials are taken relative to ``r_c`` (bounded by e^CHUNK), and the
    sum carried into the next chunk obeys a first-order recursion (:func:`ar1`).
    """
    if s.size == 0:
        return np.zeros(t_out.size)
    width = CHUNK * T
    t0 = min(float(s[0]), float(t_out[0]))
    cs = np.floor((s - t0) / width).astype(np.int64)
    ct = np.floor((t_out - t0) / width).astype(np.int64)
    nchunk = int(max(cs[-1], ct.max())) + 1
    r = t0 + width * np.arange(nchunk)
    w = dv * np.exp((s - r[cs]) / T)
    W = np.bincount(cs, weights=w, minlength=nchunk)
    g = math.exp(-CHUNK)
    # e_start[c] = g (W[c-1] + e_start[c-1])
    e_start = ar1(np.concatenate([[0.0], g * W[:-1]]), g)
    cw = np.concatenate([[0.0], np.cumsum(w)])
    idx = np.searchsorted(s, t_out, side="left")
    start = np.minimum(np.searchsorted(cs, ct, side="left"), idx)
    return np.exp(-(t_out - r[ct]) / T) * (e_start[ct] + cw[idx] - cw[start])


def x_events(t_out: np.ndarray, s: np.ndarray, dv: np.ndarray, T: float) -> np.ndarray:
    """x(t) = sum_{s_k < t} dv_k (1 - exp(-(t - s_k)/T)): exact for a ZOH input.

    Parameters
    ----------
    t_out : numpy.ndarray, s
        The times to evaluate x at.
    s : numpy.ndarray, s
        The (delayed) jump instants, sorted.
    dv : numpy.ndarray
        The input's jump at each.
    T : float, s
        The lag's time constant.

    Returns
    -------
    numpy.ndarray
        x at each ``t_out``, in the unit of ``dv`` (zeros without jumps).
    """
    if s.size == 0:
        return np.zeros(t_out.size)
    cv = np.concatenate([[0.0], np.cumsum(dv)])
    idx = np.searchsorted(s, t_out, side="left")
    return cv[idx] - decay_sum(t_out, s, dv, T)


_FILL_RUNS = 64  # more runs than this: np.repeat, then one copy


def x_blocks(
    a: np.ndarray, m: np.ndarray, sig: np.ndarray, dv: np.ndarray, hT: float,
    out: np.ndarray | None = None,
) -> np.ndarray:  # fmt: skip
    """Exact block means of x on a uniform grid, in sample units.

    ``x_n = sum_j dv_j (1 - q^(n - sig_j))`` over ``n > sig_j`` with ``q = exp(-hT)``
    (``sig_j``: the delayed jump instants in samples, sorted), averaged over the blocks
    ``[a_b, a_b + m_b)``. A block that starts after a jump sums a geometric series,
    ``q^(a_b - sig_j) (1 - q^m_b) / (1 - q)``; the block in which a jump lands gets its
    partial sum. No approximation, whatever the block length.

    Parameters
    ----------
    a : numpy.ndarray
        Each block's first sample (as floats), increasing.
    m : numpy.ndarray
        Each block's length in samples (as floats).
    sig : numpy.ndarray
        The delayed jump instants, in samples (fractional), sorted.
    dv : numpy.ndarray
        The input's jump at each.
    hT : float
        The sample time over the time constant, h / T.
    out : numpy.ndarray, optional
        Where to write the result (a row of a design matrix: no copy of it).

    Returns
    -------
    numpy.ndarray
        The mean of x over each block, in the unit of ``dv`` (``out`` when given).
    """
    g = -math.expm1(-hT)
    if sig.size == 0:
        if out is None:
            return np.zeros(a.size)
        out[:] = 0.0
        return out
    first = np.searchsorted(a, sig, side="right")  # the first block starting after it
    cv = np.concatenate([[0.0], np.cumsum(dv)])
    bounds = np.concatenate([[0], first, [a.size]])
    if out is None:
        xs = np.repeat(cv, np.diff(bounds))
    else:  # the same values, each run of blocks between two jumps filled in place
        xs = out
        if cv.size > _FILL_RUNS:
            xs[:] = np.repeat(cv, np.diff(bounds))
        else:
            for lo, hi, v in zip(bounds[:-1].tolist(), bounds[1:].tolist(), cv.tolist(),
                                 strict=True):  # fmt: skip
                xs[lo:hi] = v
    # each jump's exponential over the blocks that start after it, only while it is less
    # than SETTLED T old (then below 1e-16): a run of blocks, few exponentials
    last = np.searchsorted(a, sig + SETTLED / hT, side="left")
    for lo, hi, sj, dj in zip(
        first.tolist(), last.tolist(), sig.tolist(), dv.tolist(), strict=True
    ):
        if hi > lo and dj != 0.0:
            mm = m[lo:hi]
            e = np.expm1(-mm * hT)
            e *= np.exp(-(a[lo:hi] - sj) * hT)
            e *= dj / g
            e /= mm
            xs[lo:hi] += e
    # the block in which a jump lands: its partial sum
    ns = np.floor(sig) + 1.0
    b = first - 1
    c = a[b] + m[b] - ns
    ok = (b >= 0) & (c > 0)
    if ok.any():
        bo, c, d = b[ok], c[ok], sig[ok]
        part = dv[ok] * (c - np.exp(-(ns[ok] - d) * hT) * -np.expm1(-c * hT) / g)
        np.add.at(xs, bo, part / m[bo])
    return xs


def x_blocks_many(a: np.ndarray, m: np.ndarray, sig: np.ndarray, dv: np.ndarray, hT):
    """:func:`x_blocks` for many ``hT`` at once, shape ``(hT.size, a.size)``; the blocks
    must tile ``[a[0], a[-1] + m[-1])``.

    From the running sum ``S(p) = sum_{n < p} x_n = sum_j dv_j [(P_j - ns_j) -
    (q^(ns_j - sig_j) - q^(P_j - sig_j)) / (1 - q)]``, ``P_j = max(p, ns_j)``,
    ``ns_j = floor(sig_j) + 1``, at the block edges: a block's mean is
    ``(S(end) - S(start)) / m``. Every exponent is <= 0 (no overflow).
    """
    hT = np.asarray(hT, dtype=float)[:, None, None]
    edges = np.append(a, a[-1] + m[-1])[:, None]  # (edges, 1)
    ns = np.floor(sig) + 1.0
    P = np.maximum(edges, ns)  # (edges, jumps)
    lin = (P - ns) @ dv  # (edges,)
    g = -np.expm1(-hT[:, :, 0])  # (nT, 1)
    ex = (np.exp(-(ns - sig) * hT) - np.exp(-(P - sig) * hT)) @ dv  # (nT, edges)
    S = lin - ex / g
    return np.diff(S, axis=1) / m


def x_samples(lo: int, hi: int, sig: np.ndarray, dv: np.ndarray, hT: float) -> np.ndarray:
    """x at the samples ``lo..hi-1`` of a uniform grid: levels by repetition, and each
    jump's exponential only until it is below 1e-16 (``SETTLED`` time constants)."""
    out = np.zeros(hi - lo)
    add_x(out, lo, sig, dv, hT, 1.0)
    return out


def add_x(out: np.ndarray, lo: int, sig: np.ndarray, dv: np.ndarray, hT: float, scale: float):
    """``out += scale * x`` at the samples ``lo..lo+out.size-1`` (x of :func:`x_samples`)."""
    hi = lo + out.size
    span = int(SETTLED / hT) + 1
    for sj, dj in zip(sig.tolist(), dv.tolist(), strict=True):
        if dj == 0.0:
            continue
        nj = min(max(math.floor(sj) + 1, lo), hi)
        out[nj - lo :] += scale * dj
        e = min(hi, nj + span)
        if e > nj:
            out[nj - lo : e - lo] -= (scale * dj) * np.exp(-(np.arange(nj, e) - sj) * hT)


def block_starts(n: int, m: int, breaks) -> np.ndarray:
    """Starts of blocks of ``m`` samples, restarted at every break (a step, a window)."""
    br = distinct(np.clip(np.concatenate([[0], np.asarray(breaks, dtype=np.int64)]), 0, n))
    br = br[br < n]
    ends = np.append(br[1:], n)
    return np.concatenate([np.arange(a0, a1, m) for a0, a1 in zip(br, ends, strict=True)])


def step_model(
    t: np.ndarray,
    u: np.ndarray,
    T_p: float,
    K_p: float,
    dead_time: float = 0.0,
    initial_level: float = 0.0,
    play_width: float = 0.0,
    z0: float | None = None,
    u_rest: float | None = None,
) -> np.ndarray:
    """The model output ``y0 + K x(t)`` at the sample times for the command u.

    Parameters
    ----------
    t : ndarray, s
        Increasing sample times (uneven allowed).
    u : ndarray
        Command, held between samples.
    T_p : float, s
        Time constant.
    K_p : float
        Gain (output unit per input unit).
    dead_time : float, s
        theta >= 0.
    initial_level : float
        y0, the output at rest.
    play_width : float
        Loop width of the play operator applied to u (0: none).
    z0 : float
        Initial play state (default: the one that makes the first step a full step).
    u_rest : float
        The command the plant rested at before the log (default ``u[0]``: at rest).

    Returns
    -------
    ndarray
        The model output at ``t``.
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if u_rest is not None and u_rest != u[0]:
        uu = np.concatenate([[u_rest], u])
        z = play_command(uu, play_width, z0)
        z_rest, z = float(z[0]), z[1:]
    else:
        z = play_command(u, play_width, z0)
        z_rest = float(z[0])
    uni, h = is_uniform(t) if t.size > 2 else (False, 1.0)
    if uni:
        x = x_uniform(z - z_rest, h, T_p, dead_time)
    else:
        k = np.flatnonzero(np.diff(z) != 0) + 1
        s, dv = t[k], z[k] - z[k - 1]
        if z[0] != z_rest:
            s, dv = np.concatenate([[t[0]], s]), np.concatenate([[z[0] - z_rest], dv])
        x = x_events(t, s + dead_time, dv, T_p)
    return initial_level + K_p * x


def play_command(u: np.ndarray, width: float, z0: float | None) -> np.ndarray:
    """The play operator's state for u, started so that the first step is a full step."""
    if width <= 0:
        return u
    if z0 is None:
        d = np.diff(u)
        nz = np.flatnonzero(d != 0)
        first = float(np.sign(d[nz[0]])) if nz.size else 1.0
        z0 = float(u[0]) - first * 0.5 * width
    return play(u, width, z0)
