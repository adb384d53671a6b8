"""Fit the pressure lag K_p / (T_p s + 1) with a dead time to a step log (Eq. 8, Figures 1a, 7).

Pure core: arrays in, frozen result dataclasses out. No files, no printing.

Model
-----
The logged command ``u`` is held between samples (zero-order hold) and delayed by the dead
time ``theta >= 0``. Optionally a play (backlash) operator of width ``w`` is applied first,
``z = play_w(u)`` (the E/P valve's hysteresis, :mod:`epid.valve`); with ``w = 0``,
``z = u``. The output is::

    y(t) = y0 + K * x(t),      T x'(t) + x(t) = z(t - theta) - z(t_0)      x(t_0) = 0

so ``y0`` is the initial output level (estimated, not taken from the first sample) and
``K`` the incremental gain dy/dz (K_p in Pa/V for pressure logs; output units per input
unit for ``raw`` logs). The plant is assumed to be at rest at the start of the log.

``x`` is computed exactly at the sample times, never by differentiating data:

- uniform sampling (step h): the exact ZOH recursion with a fractional delay
  ``theta = (d + f) h``, which splits each interval at ``f h``::

      x[n+1] = a x[n] + b2 w[n-d] + b1 w[n-d-1],     a = exp(-h/T),
      b1 = exp(-(1-f) h/T) - a,   b2 = 1 - exp(-(1-f) h/T),   w = z - z[0]

  run by :func:`scipy.signal.lfilter`;
- uneven sampling and gaps: superposition of the command's jumps ``dz_k`` at the delayed
  instants ``s_k = t_k + theta``, ``x(t) = sum_k dz_k (1 - exp(-(t - s_k)/T))`` over
  ``s_k < t``, evaluated by a chunked exponential sum that is exact for every interval.

Estimator
---------
Least squares on the samples. For fixed (T, theta) the model is linear in (y0, K), which
are solved by linear least squares (variable projection), so only T and theta are searched:
(1) a profile grid over log T and theta on block means of the data (a few thousand blocks),
(2) a bounded least-squares refinement of (T, theta) on those block means, then
Gauss-Newton on finer block means (block length <= T/20), (3) Gauss-Newton steps on all
samples with the exact model, which also give the Jacobian (logs longer than 200,000
samples: on block means of T/100, whose model error is ~1e-5 of the response's curvature,
so a million rows cost a few 10^4 points; fit % and RMS always use every sample).
theta is continuous (sub-sample): the exact fractional-delay model makes the residual a
continuous function of theta. ``dead_time=False`` fixes theta = 0.

Long uniform logs with few command changes (at least 50,000 samples, at most 64 jumps of
z): the command is piecewise constant, so x is a sum of a few shifted exponentials and
its mean over any block of samples is a geometric series in closed form
(:func:`_x_blocks`), exact for every block length; no recursion over all samples. Stages
(1)-(2) run on ~1000 such block means, (3) on blocks of T/20 restarted at every step and
window edge (no model error; the information lost inside a block is of relative order
(1/20)^2/12), the per-step fits on the same blocks. Only the final residual (fit %, RMS,
every sample) is evaluated at the full rate, each exponential only over the 37 T in
which it is above 1e-16.

Hysteresis (the decision)
-------------------------
In a staircase that reverses direction, the first step after a reversal moves the valve's
internal state by only ``|du| - w``, so its apparent gain dp/du is lower. Two things are
reported:

- the *joint* fit applies the play operator of width ``play_width`` (the project's
  ``[valve] width`` for pressure logs, 0 for raw logs) to the command, so its K_p is the
  slope of the linear part, the same K_p a non-reversal step shows. The play starts in
  the state that makes the first step a full step (the command is assumed to have
  approached its initial level from the direction of the first step);
- each *step's own* fit uses the raw command step, so its ``K_p`` is the apparent gain of
  that step; reversal steps carry ``reversal=True`` and ``du_effective = |du| - w`` (signed).

Per-step fits use the data from half way through the previous level (or the log start)
to the next step; the response to all other steps, taken from the joint fit, is
subtracted and a free level is fitted, so an unsettled tail of the previous step does not
bias the step's own T_p and K_p.

Uncertainty (what the intervals assume)
---------------------------------------
Standard errors come from the Jacobian J of the residual at the optimum. With white
residuals: ``cov = s^2 (J^T J)^-1``, ``s^2 = RSS / (n - p)``. E/P valve chatter is coloured
(band-limited, tens of Hz), which makes that formula wrong (too narrow or too wide,
depending on how the noise spectrum overlaps the model's sensitivities). So the residual's
autocorrelation is measured; if it is significant up to lag ``L0`` the covariance is the
batch-means sandwich ``(J^T J)^-1 (sum_b g_b g_b^T) (J^T J)^-1`` with ``g_b`` the score
``J^T r`` summed over contiguous blocks of ``L = 4 L0`` samples (consistent for noise whose
correlation dies out within a block). ``stderr_method`` says which was used. The 95 %
intervals are ``estimate +- 1.96 stderr`` (normal approximation), theta's lower end
clipped at 0. They do not include model error (a plant that is not first order, valve
nonlinearity outside the linear range), which the fit % and the residual plot show.
Fit % is MATLAB ``compare``'s NRMSE fit: ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from epid.errors import DataError, FitError

__all__ = [
    "Step",
    "StepFit",
    "StepFitResult",
    "find_steps",
    "fit_step",
    "play",
    "step_model",
]

#: Data needed after each step, in time constants.
MIN_SETTLE_TP = 3.0
_Z95 = 1.959963984540054
_CHUNK = 6.0  # exponent range of one chunk of the exponential sum (e^6 ~ 400)
_SETTLED = 37.0  # time constants after which a jump's exponential is below 1e-16
_BLOCK_MIN_N = 50_000  # uniform logs this long with few command changes: exact block means
_BLOCK_MAX_EVENTS = 64


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Step:
    """One step found in the command.

    index : int        first sample at the new command level
    t : float, s       time of that sample (the command changes there, ZOH)
    t_end : float, s   end of the step's window (the next step, or the end of the log)
    u_before, u_after : float, input unit   command levels either side
    size : float       u_after - u_before
    reversal : bool    the step goes the other way than the step before it
    du_effective : float   the change of the play operator's state (size, less the
        loop width on a reversal; equal to ``size`` without hysteresis)
    """

    index: int
    t: float
    t_end: float
    u_before: float
    u_after: float
    size: float
    reversal: bool = False
    du_effective: float = float("nan")

    @property
    def duration(self) -> float:
        """Data after the step, s."""
        return self.t_end - self.t


@dataclass(frozen=True)
class StepFit:
    """The fit of one step's window (apparent gain of that step)."""

    step: Step
    T_p: float
    K_p: float
    dead_time: float
    initial_level: float
    stderr: dict[str, float]
    fit_percent: float
    rms: float
    n: int
    t_start: float
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        s = self.step
        return {
            "t": s.t,
            "t_end": s.t_end,
            "t_start": self.t_start,
            "u_before": s.u_before,
            "u_after": s.u_after,
            "size": s.size,
            "reversal": s.reversal,
            "du_effective": s.du_effective,
            "T_p": self.T_p,
            "K_p": self.K_p,
            "dead_time": self.dead_time,
            "initial_level": self.initial_level,
            "stderr": dict(self.stderr),
            "fit_percent": self.fit_percent,
            "rms": self.rms,
            "n": self.n,
            "note": self.note,
        }


@dataclass(frozen=True)
class StepFitResult:
    """The joint fit over all steps, and each step's own fit.

    T_p : float, s          time constant
    K_p : float             gain dy/dz (Pa/V for pressure logs), play operator applied
    dead_time : float, s    theta
    initial_level : float   y0, output unit
    stderr, ci95            per parameter (keys T_p, K_p, dead_time, initial_level)
    fit_percent : float, %  NRMSE fit (MATLAB ``compare``)
    rms : float             residual RMS, output unit
    steps : tuple[StepFit]  per-step fits (apparent gains)
    play_width : float      loop width applied to the command in the joint fit
    dead_time_fixed : bool  theta was fixed at 0
    stderr_method : str     "white" or "batch means (L samples)"
    """

    T_p: float
    K_p: float
    dead_time: float
    initial_level: float
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    fit_percent: float
    rms: float
    n: int
    steps: tuple[StepFit, ...]
    play_width: float = 0.0
    dead_time_fixed: bool = False
    stderr_method: str = "white"
    u_initial: float = 0.0
    z_initial: float = 0.0
    sample_time: float = float("nan")
    uniform: bool = True
    warnings: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (SI for pressure logs; the log's units for raw logs)."""
        return {
            "T_p": self.T_p,
            "K_p": self.K_p,
            "dead_time": self.dead_time,
            "initial_level": self.initial_level,
            "stderr": dict(self.stderr),
            "ci95": {k: list(v) for k, v in self.ci95.items()},
            "fit_percent": self.fit_percent,
            "rms": self.rms,
            "n": self.n,
            "play_width": self.play_width,
            "dead_time_fixed": self.dead_time_fixed,
            "stderr_method": self.stderr_method,
            "sample_time": self.sample_time,
            "uniform_sampling": self.uniform,
            "steps": [s.to_dict() for s in self.steps],
        }

    @staticmethod
    def units(y_unit: str = "Pa", u_unit: str = "V") -> dict[str, str]:
        """Unit of every numeric key of :meth:`to_dict` (nested keys as ``"a.b"``).

        ``steps.*`` are the keys of each object of the ``steps`` list.
        """
        k_unit = f"{y_unit}/{u_unit}"
        per = {"T_p": "s", "K_p": k_unit, "dead_time": "s", "initial_level": y_unit}
        out: dict[str, str] = dict(per)
        for k, v in per.items():
            out[f"stderr.{k}"] = v
            out[f"ci95.{k}"] = v
        out.update(
            {
                "fit_percent": "%",
                "rms": y_unit,
                "n": "1",
                "play_width": u_unit,
                "sample_time": "s",
            }
        )
        for k, v in per.items():
            out[f"steps.{k}"] = v
            out[f"steps.stderr.{k}"] = v
        out.update(
            {
                "steps.t": "s",
                "steps.t_end": "s",
                "steps.t_start": "s",
                "steps.u_before": u_unit,
                "steps.u_after": u_unit,
                "steps.size": u_unit,
                "steps.du_effective": u_unit,
                "steps.fit_percent": "%",
                "steps.rms": y_unit,
                "steps.n": "1",
            }
        )
        return out


# --------------------------------------------------------------------------- helpers


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """The dot product of two vectors, without BLAS.

    OpenBLAS splits a dot product of more than 10,000 elements between threads; on a
    machine whose other cores are busy, waking them costs milliseconds per call (measured:
    a 13,000-element ``a @ b`` 2 us median, 1.3 ms mean). einsum runs in this thread.
    """
    return float(np.einsum("i,i->", a, b))


def _norm(v: np.ndarray) -> float:
    return math.sqrt(_dot(v, v))


def _centred_norm(y: np.ndarray) -> float:
    """``||y - mean(y)||`` in chunks of 64 Ki samples (no array of y's length)."""
    c = float(y.mean())
    B = 65536
    buf = np.empty(min(y.size, B))
    acc = 0.0
    for a in range(0, y.size, B):
        d = buf[: min(y.size - a, B)]
        np.subtract(y[a : a + d.size], c, out=d)
        acc += _dot(d, d)
    return math.sqrt(acc)


def _fit_stats(y: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """(fit %, RMS) of the residual ``r = y - yhat`` (one norm of r for both)."""
    rn = _norm(r)
    den = _centred_norm(y)
    fp = float("nan") if den == 0.0 else 100.0 * (1.0 - rn / den)
    return fp, rn / math.sqrt(r.size)


def _add_x(out: np.ndarray, lo: int, sig: np.ndarray, dv: np.ndarray, hT: float, scale: float):
    """``out += scale * x`` at the samples ``lo..lo+out.size-1`` (x of :func:`_x_samples`):
    each jump's level over the rest, its exponential only while above 1e-16."""
    hi = lo + out.size
    span = int(_SETTLED / hT) + 1
    for sj, dj in zip(sig.tolist(), dv.tolist(), strict=True):
        nj = min(max(math.floor(sj) + 1, lo), hi)
        out[nj - lo :] += scale * dj
        e = min(hi, nj + span)
        if e > nj:
            out[nj - lo : e - lo] -= (scale * dj) * np.exp(-(np.arange(nj, e) - sj) * hT)


def _fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    """MATLAB ``compare`` NRMSE fit in %."""
    den = _norm(y - y.mean())
    if den == 0.0:
        return float("nan")
    return 100.0 * (1.0 - _norm(y - yhat) / den)


def play(u: np.ndarray, width: float, z0: float | None = None) -> np.ndarray:
    """Play (backlash) operator state z for the command u (same as :class:`epid.valve.Curve`).

    Loops only over the samples where the command changes, so a step log of a million
    samples costs a few operations.
    """
    u = np.asarray(u, dtype=float)
    h = 0.5 * float(width)
    z_start = float(u[0] - h) if z0 is None else float(z0)
    if u.size == 0:
        return u.copy()
    if h == 0.0:
        return u.copy()
    change = np.flatnonzero(np.diff(u) != 0) + 1
    idx = np.concatenate([[0], change])
    vals = u[idx]
    zs = np.empty(vals.size)
    z = z_start
    for i, ui in enumerate(vals.tolist()):
        z = min(max(z, ui - h), ui + h)
        zs[i] = z
    counts = np.diff(np.concatenate([idx, [u.size]]))
    return np.repeat(zs, counts)


def _uniform(t: np.ndarray) -> tuple[bool, float]:
    """(uniform, mean step): uniform if every time is within 1 % of a step of its grid."""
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


def _x_uniform(w: np.ndarray, h: float, T: float, theta: float) -> np.ndarray:
    """Exact ZOH response of 1/(T s + 1) to w (w[0] = 0, at rest) delayed by theta."""
    from scipy.signal import lfilter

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
    qv = lfilter([b2, b1], [1.0, -a], w[: n - d - 1])
    x[d + 1 :] = qv
    return x


def _decay_sum(t_out: np.ndarray, s: np.ndarray, dv: np.ndarray, T: float) -> np.ndarray:
    """E(t) = sum over s_k < t of dv_k exp(-(t - s_k)/T), exact, vectorised.

    Time is cut into chunks of length ``_CHUNK * T`` with reference times ``r_c``; inside a
    chunk the exponentials are taken relative to ``r_c`` (bounded by e^_CHUNK), and the
    sum carried into the next chunk obeys a constant-coefficient recursion (lfilter).
    """
    from scipy.signal import lfilter

    out = np.zeros(t_out.size)
    if s.size == 0:
        return out
    width = _CHUNK * T
    t0 = min(float(s[0]), float(t_out[0]))
    cs = np.floor((s - t0) / width).astype(np.int64)
    ct = np.floor((t_out - t0) / width).astype(np.int64)
    nchunk = int(max(cs[-1], ct.max())) + 1
    r = t0 + width * np.arange(nchunk)
    w = dv * np.exp((s - r[cs]) / T)
    W = np.bincount(cs, weights=w, minlength=nchunk)
    g = math.exp(-_CHUNK)
    e_start = lfilter([0.0, g], [1.0, -g], W)
    cw = np.concatenate([[0.0], np.cumsum(w)])
    idx = np.searchsorted(s, t_out, side="left")
    start = np.searchsorted(cs, ct, side="left")
    start = np.minimum(start, idx)
    out = np.exp(-(t_out - r[ct]) / T) * (e_start[ct] + cw[idx] - cw[start])
    return out


def _x_events(t_out: np.ndarray, s: np.ndarray, dv: np.ndarray, T: float) -> np.ndarray:
    """x(t) = sum_{s_k < t} dv_k (1 - exp(-(t - s_k)/T)): exact for a ZOH input."""
    if s.size == 0:
        return np.zeros(t_out.size)
    cv = np.concatenate([[0.0], np.cumsum(dv)])
    idx = np.searchsorted(s, t_out, side="left")
    return cv[idx] - _decay_sum(t_out, s, dv, T)


def _events(t: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Instants where the held command z changes and the jumps there."""
    k = np.flatnonzero(np.diff(z) != 0) + 1
    return t[k], z[k] - z[k - 1]


def _x_blocks(a: np.ndarray, m: np.ndarray, sig: np.ndarray, dv: np.ndarray, hT: float):
    """Exact block means of x on a uniform grid, in sample units.

    ``x_n = sum_j dv_j (1 - q^(n - sig_j))`` over ``n > sig_j`` with ``q = exp(-hT)``
    (``sig_j``: the delayed jump instants in samples, sorted), averaged over the blocks
    ``[a_b, a_b + m_b)``. A block that starts after a jump sums a geometric series,
    ``q^(a_b - sig_j) (1 - q^m_b) / (1 - q)`` (the exponential sum :func:`_decay_sum`
    at the block starts); the block in which a jump lands gets its partial sum. No
    approximation: the block mean of the ZOH-exact response, whatever the block length.
    """
    g = -math.expm1(-hT)
    if sig.size == 1:
        # one jump (a step's own fit): the same sums without the search, over every block
        # blocks before the jump are 0, blocks starting _SETTLED T after it at the level
        ns = math.floor(sig[0]) + 1.0
        lo = max(int(np.searchsorted(a, ns, side="right")) - 1, 0)
        hi = max(int(np.searchsorted(a, sig[0] + _SETTLED / hT, side="left")), lo)
        out = np.zeros(a.size)
        out[hi:] = float(dv[0])
        a, m = a[lo:hi], m[lo:hi]
        p0 = np.maximum(a, ns)  # the block's first sample after the jump
        c = np.maximum(a + m, ns) - p0  # its samples after the jump
        part = np.expm1(-c * hT)
        part *= np.exp(-(p0 - sig[0]) * hT)
        part /= g
        part += c
        part *= float(dv[0])
        part /= m
        out[lo:hi] = part
        return out
    # the level of the jumps before each block start: sig is sorted, so the blocks after
    # each jump are a run from ``first`` on
    first = np.searchsorted(a, sig, side="right")  # the first block starting after it
    cv = np.concatenate([[0.0], np.cumsum(dv)])
    xs = np.repeat(cv, np.diff(np.concatenate([[0], first, [a.size]])))
    # each jump's exponential over the blocks that start after it, only while it is less
    # than _SETTLED T old (then below 1e-16): a run of blocks, few exponentials
    last = np.searchsorted(a, sig + _SETTLED / hT, side="left")
    for lo, hi, sj, dj in zip(
        first.tolist(), last.tolist(), sig.tolist(), dv.tolist(), strict=True
    ):
        if hi > lo:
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


def _x_blocks_many(a: np.ndarray, m: np.ndarray, sig: np.ndarray, dv: np.ndarray, hT):
    """:func:`_x_blocks` for many ``hT`` at once, shape ``(hT.size, a.size)``; the blocks
    must tile ``[a[0], a[-1] + m[-1])``.

    From the running sum ``S(p) = sum_{n < p} x_n = sum_j dv_j [(P_j - ns_j) -
    (q^(ns_j - sig_j) - q^(P_j - sig_j)) / (1 - q)]``, ``P_j = max(p, ns_j)``,
    ``ns_j = floor(sig_j) + 1`` (the first sample after the jump), at the block edges: a
    block's mean is ``(S(end) - S(start)) / m``. Every exponent is <= 0 (no overflow); a
    few jumps and edges cost one exponential each per ``hT``, with no Python loop.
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


def _x_samples(lo: int, hi: int, sig: np.ndarray, dv: np.ndarray, hT: float) -> np.ndarray:
    """The same x at the samples ``lo..hi-1``: levels by repetition, and each jump's
    exponential only until it is below 1e-16 (``_SETTLED`` time constants)."""
    ns = np.clip(np.floor(sig).astype(np.int64) + 1, lo, hi)
    x = np.empty(hi - lo)
    edges = [lo, *ns.tolist(), hi]
    level = 0.0
    for j in range(len(edges) - 1):
        x[edges[j] - lo : edges[j + 1] - lo] = level
        level += float(dv[j]) if j < dv.size else 0.0
    span = int(_SETTLED / hT) + 1
    for nj, sj, dj in zip(ns.tolist(), sig.tolist(), dv.tolist(), strict=True):
        e = min(hi, nj + span)
        if e > nj:
            x[nj - lo : e - lo] -= dj * np.exp(-(np.arange(nj, e) - sj) * hT)
    return x


def _block_starts(n: int, m: int, breaks) -> np.ndarray:
    """Starts of blocks of ``m`` samples, restarted at every break (a step, a window)."""
    br = np.unique(np.clip(np.concatenate([[0], np.asarray(breaks, dtype=np.int64)]), 0, n))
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
) -> np.ndarray:
    """The model output y(t) at the sample times for the command u (module docstring).

    Parameters
    ----------
    t : ndarray, s         increasing sample times (uneven allowed)
    u : ndarray            command, held between samples
    T_p : float, s         time constant
    K_p : float            gain (output unit per input unit)
    dead_time : float, s   theta >= 0
    initial_level : float  y0
    play_width : float     loop width of the play operator applied to u (0: none)
    z0 : float             initial play state (default: u[0] - w/2 or + w/2, whichever
                           makes the first step a full step)
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    z = _play_command(u, play_width, z0)
    uni, h = _uniform(t) if t.size > 2 else (False, 1.0)
    if uni:
        x = _x_uniform(z - z[0], h, T_p, dead_time)
    else:
        s, dv = _events(t, z)
        x = _x_events(t, s + dead_time, dv, T_p)
    return initial_level + K_p * x


class _Held:
    """A held (piecewise constant) command stored by its levels: ``z[k] = vals[i]`` for
    ``idx[i] <= k < idx[i + 1]``; the play operator applied (:func:`_play_command`), from
    ``u``'s change positions ``ku`` (where ``u[k] != u[k - 1]``), so a million samples with
    a few steps cost a few operations."""

    def __init__(self, u: np.ndarray, ku: np.ndarray, width: float):
        self.n = u.size
        self.u = u
        self.width = width
        idx = np.concatenate([[0], ku])
        vals = u[idx]
        if width > 0:
            first = float(np.sign(vals[1] - vals[0])) if vals.size > 1 else 1.0
            hw = 0.5 * float(width)
            z = float(u[0]) - first * hw
            zs = np.empty(vals.size)
            for i, ui in enumerate(vals.tolist()):
                z = min(max(z, ui - hw), ui + hw)
                zs[i] = z
            vals = zs
        self.idx, self.vals = idx, vals
        jump = np.flatnonzero(np.diff(vals) != 0) + 1
        self.k_ev = idx[jump]  # samples at which z changes
        self.dv = vals[jump] - vals[jump - 1]  # its jumps there

    def at(self, k: int) -> float:
        return float(self.vals[int(np.searchsorted(self.idx, k, side="right")) - 1])

    def full(self) -> np.ndarray:
        """z at every sample (the command itself without play)."""
        if self.width <= 0:
            return self.u
        return np.repeat(self.vals, np.diff(np.append(self.idx, self.n)))


def _play_command(u: np.ndarray, width: float, z0: float | None) -> np.ndarray:
    if width <= 0:
        return u
    if z0 is None:
        d = np.diff(u)
        nz = np.flatnonzero(d != 0)
        first = float(np.sign(d[nz[0]])) if nz.size else 1.0
        z0 = float(u[0]) - first * 0.5 * width
    return play(u, width, z0)


# ----------------------------------------------------------------------- find steps


def find_steps(t: np.ndarray, u: np.ndarray, min_size: float | None = None) -> list[Step]:
    """Steps in the command: start, size and window until the next step.

    A step is a change of the command by more than ``min_size`` (default: 2 % of the
    command's range, and at least 8 robust standard deviations of the sample-to-sample
    change, so a noisy measured command is not a staircase). Changes on consecutive samples
    (a command that needs 2-3 samples to move) are merged into one step at the first.
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if u.size < 3:
        return []
    d = np.diff(u)
    return _find_steps(t, u, min_size, d, np.flatnonzero(d != 0))


def _find_steps(t, u, min_size, d, nzi) -> list[Step]:
    """:func:`find_steps` given ``d = diff(u)`` and ``nzi``, where ``d != 0``."""
    # u is constant between its changes: its range is that of the levels
    rng = float(np.ptp(u[np.concatenate([[0], nzi + 1])]))
    if rng == 0.0:
        return []
    nz = d[nzi]
    noise = 1.4826 * float(np.median(np.abs(nz - np.median(nz)))) if nz.size > 20 else 0.0
    if noise > 0 and nz.size < 0.2 * d.size:
        noise = 0.0  # a clean staircase: the few changes are the steps themselves
    thr = max(0.02 * rng, 8.0 * noise) if min_size is None else float(min_size)
    big = nzi[np.abs(nz) > thr] if thr >= 0 else np.flatnonzero(np.abs(d) > thr)
    if big.size == 0:
        return []
    # group consecutive changes (within 3 samples) into one step
    groups: list[tuple[int, int]] = []
    g0 = g1 = int(big[0])
    for k in big[1:].tolist():
        if k - g1 <= 3 and np.sign(d[k]) == np.sign(d[g0]):
            g1 = k
        else:
            groups.append((g0, g1))
            g0 = g1 = k
    groups.append((g0, g1))
    steps: list[Step] = []
    n = u.size
    for i, (a, b) in enumerate(groups):
        idx = a + 1
        nxt = groups[i + 1][0] + 1 if i + 1 < len(groups) else n
        lo = max(0, a - 2) if noise > 0 else a
        before = float(np.median(u[max(0, lo - 20) : a + 1])) if noise > 0 else float(u[a])
        hi = min(nxt, b + 1 + 21)
        after = float(np.median(u[b + 1 : hi])) if noise > 0 else float(u[b + 1])
        t_end = float(t[nxt]) if nxt < n else float(t[-1])
        steps.append(Step(idx, float(t[idx]), t_end, before, after, after - before))
    return steps


def _mark_reversals(steps: list[Step], zc: _Held) -> list[Step]:
    import dataclasses

    out = []
    prev = 0.0
    for i, s in enumerate(steps):
        rev = i > 0 and np.sign(s.size) != np.sign(prev)
        end = steps[i + 1].index if i + 1 < len(steps) else zc.n
        dz = zc.at(end - 1) - zc.at(s.index - 1)
        out.append(dataclasses.replace(s, reversal=bool(rev), du_effective=dz))
        prev = s.size
    return out


# --------------------------------------------------------------------- the fitter


class _Problem:
    """A variable-projection least-squares problem y ~ base + c + K x(T, theta).

    ``xfun(T, theta, which)`` returns x on the full data (``which="full"``) or at the
    reduced times (block means, ``which`` = a reduction key).
    """

    def __init__(self, t, y, base, xfull, xat, fix_theta, T_bounds, theta_max):
        self.t = t
        self.y = y if base is None else y - base
        self.xfull = xfull  # (T, theta) -> x at t
        self.xat = xat  # (T, theta, t_out) -> x at t_out
        self.fix_theta = fix_theta
        self.T_lo, self.T_hi = T_bounds
        self.theta_max = theta_max
        self._red: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._rstats: dict[int, tuple] = {}
        self._fstats: tuple | None = None

    # block means of the data
    def reduced(self, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if m not in self._red:
            n = self.t.size
            nb = n // m
            tt = self.t[: nb * m].reshape(nb, m).mean(1)
            yy = self.y[: nb * m].reshape(nb, m).mean(1)
            ww = np.full(nb, float(m))
            if nb * m < n:
                tt = np.append(tt, self.t[nb * m :].mean())
                yy = np.append(yy, self.y[nb * m :].mean())
                ww = np.append(ww, float(n - nb * m))
            self._red[m] = (tt, yy, ww)
            self._rstats[m] = self._stats(yy, ww)
        return self._red[m]

    @staticmethod
    def _stats(y: np.ndarray, w: np.ndarray | None):
        """Sums of the data that every (c, K) solve reuses."""
        if w is None:
            return (float(y.size), float(y.sum()), _dot(y, y), y)
        wy = w * y
        return (float(w.sum()), float(wy.sum()), _dot(wy, y), wy)

    @staticmethod
    def solve(x: np.ndarray, y: np.ndarray, w: np.ndarray | None = None, stats=None):
        """(c, K, rss) of the weighted linear LS y ~ c + K x (normal equations, centred)."""
        sw, sy, syy, wy = stats if stats is not None else _Problem._stats(y, w)
        if w is None:
            sx = float(x.sum())
            sxx = _dot(x, x)
        else:
            wx = w * x
            sx = float(wx.sum())
            sxx = _dot(wx, x)
        sxy = _dot(wy, x)
        mx, my = sx / sw, sy / sw
        cxx = sxx - sx * mx
        cxy = sxy - sx * my
        cyy = syy - sy * my
        if cxx <= 1e-12 * max(sxx, 1e-300):
            return my, 0.0, max(cyy, 0.0)
        K = cxy / cxx
        return my - K * mx, K, max(cyy - K * cxy, 0.0)

    def rss_reduced(self, m: int, T: float, theta: float) -> float:
        tt, yy, ww = self.reduced(m)
        x = self.xat(T, theta, tt)
        return self.solve(x, yy, ww, self._rstats[m])[2]

    def rss_full(self, T: float, theta: float) -> tuple[float, float, float, np.ndarray]:
        x = self.xfull(T, theta)
        if self._fstats is None:
            self._fstats = self._stats(self.y, None)
        c, K, rss = self.solve(x, self.y, None, self._fstats)
        return c, K, rss, x

    def fit(
        self,
        T_guess: float | None,
        h: float,
        start: tuple[float, float] | None = None,
        m: int = 1,
    ) -> dict[str, Any]:
        """Minimise the residual over (T, theta); (c, K) by linear least squares.

        ``start`` (T, theta) skips the grid and the block-mean stage (per-step fits start
        from the joint fit).
        """
        n = self.t.size
        span = float(self.t[-1] - self.t[0])
        if start is None:
            T1, th1 = self._coarse(h)
            if n > 40000:
                # the block-mean optimum is within ~1e-4 of the full one: quadratic
                # convergence makes one or two steps enough. A very long log is polished
                # on block means of T/100 (model error ~ (1/100)^2/24 of the curvature,
                # far below any noise), so a million rows cost a few 10^4 points.
                mf = max(1, int(math.floor(T1 / 100.0 / h))) if n > 200000 else 1
                return self._polish(T1, th1, span, mf, iters=3, tol=1e-4)
        else:
            T1, th1 = start
            th1 = 0.0 if self.fix_theta else min(max(th1, 0.0), self.theta_max)
            T1 = min(max(T1, self.T_lo), self.T_hi)
        return self._polish(T1, th1, span, m)

    def _coarse(self, h: float) -> tuple[float, float]:
        n = self.t.size
        # (1) profile grid on coarse block means
        m1 = max(1, n // 2000)
        Ts = np.geomspace(self.T_lo, self.T_hi, 18)
        if self.fix_theta:
            ths = np.array([0.0])
        else:
            ths = np.concatenate(
                [[0.0], np.geomspace(max(h, self.theta_max / 100), self.theta_max, 6)]
            )
        best = (math.inf, Ts[0], 0.0)
        for th in ths:
            for T in Ts:
                r = self.rss_reduced(m1, T, th)
                if r < best[0]:
                    best = (r, T, th)
        _, T0, th0 = best
        T0, th0 = self._refine_lsq(m1, T0, th0, h)
        # (3) Gauss-Newton on finer block means (block <= T/20), when those are finer
        m2 = int(max(1, min(math.floor(T0 / 20.0 / h), n // 2000)))
        if m2 >= m1:
            return T0, th0
        sol = self._polish(T0, th0, 0.0, m=m2, iters=10, tol=1e-6)
        return sol["T"], sol["theta"]

    def _refine_lsq(self, m: int, T0: float, th0: float, h: float) -> tuple[float, float]:
        """(2) Bounded trust-region least squares over (log T, theta) on block means."""
        from scipy.optimize import least_squares

        tt, yy, ww = self.reduced(m)
        sw = np.sqrt(ww)
        st = self._rstats[m]

        def resid(p):
            T = math.exp(p[0])
            th = 0.0 if self.fix_theta else p[1]
            x = self.xat(T, th, tt)
            c, K, _ = self.solve(x, yy, ww, st)
            return sw * (yy - c - K * x)

        lo = [math.log(self.T_lo)]
        hi = [math.log(self.T_hi)]
        p0 = [math.log(T0)]
        if not self.fix_theta:
            lo.append(0.0)
            hi.append(self.theta_max)
            p0.append(min(max(th0, 0.0), self.theta_max))
        p0 = np.clip(p0, np.array(lo) + 1e-12, np.array(hi) - 1e-12)
        sol = least_squares(
            resid,
            p0,
            bounds=(lo, hi),
            x_scale=[0.1] + ([max(h, 0.01 * T0)] if not self.fix_theta else []),
            xtol=1e-8,
            ftol=1e-10,
            gtol=1e-10,
            max_nfev=40,
        )
        return math.exp(sol.x[0]), (0.0 if self.fix_theta else float(sol.x[1]))

    def _polish(
        self, T1: float, th1: float, span: float, m: int = 1, iters: int = 20, tol: float = 1e-7
    ) -> dict[str, Any]:
        """(3) Gauss-Newton on all samples (m = 1) or on block means of m samples.

        Stops when a step changes T and theta by less than ``tol`` (relative to T); from
        the block-mean optimum one step on all samples is usually enough.
        """
        if m != 1:
            tt, yy, ww = self.reduced(m)
            stats = self._rstats[m]

            def model(T, th):
                return self.xat(T, th, tt)

        else:
            tt, yy, ww = self.t, self.y, None
            if self._fstats is None:
                self._fstats = self._stats(self.y, None)
            stats = self._fstats
            model = self.xfull

        def evaluate(T, th):
            x = model(T, th)
            c, K, rss = self.solve(x, yy, ww, stats)
            return c, K, rss, x

        T, th = T1, th1
        c, K, rss, x = evaluate(T, th)
        for _ in range(iters):
            cols, _ = self._jac(model, T, th, K, x)
            r = yy - c - K * x
            try:
                A, g = _gram(cols, r, ww)
                sc = np.sqrt(np.diag(A))
                sc[sc == 0] = 1.0
                A = A / np.outer(sc, sc)
                step = np.linalg.solve(A + 1e-12 * np.eye(A.shape[0]), g / sc) / sc
            except np.linalg.LinAlgError:
                break
            lam = 1.0
            improved = False
            for _ in range(8):
                Tn = min(max(T + lam * step[2], T / 3, self.T_lo), 3 * T, self.T_hi)
                thn = 0.0 if self.fix_theta else min(max(th + lam * step[3], 0.0), self.theta_max)
                cn, Kn, rn, xn = evaluate(Tn, thn)
                if rn <= rss:
                    improved = True
                    break
                lam *= 0.5
            if not improved:
                break
            rel = abs(Tn - T) / T + abs(thn - th) / T
            T, th, c, K, rss, x = Tn, thn, cn, Kn, rn, xn
            if rel < tol:
                break
        cols, names = self._jac(model, T, th, K, x)
        return {
            "T": T,
            "theta": th,
            "c": c,
            "K": K,
            "rss": rss,
            "x": x,
            "cols": cols,
            "w": ww,
            "r": yy - c - K * x,
            "names": names,
            "span": span,
        }

    def _jac(self, model, T: float, th: float, K: float, x: np.ndarray):
        """Rows d yhat / d(c, K, T, theta), shape (p, n) (finite differences in T, theta)."""
        p = 3 if self.fix_theta else 4
        C = np.empty((p, x.size))
        C[0] = 1.0
        C[1] = x
        dT = 1e-5 * T
        np.subtract(model(T + dT, th), x, out=C[2])
        C[2] *= K / dT
        names = ["initial_level", "K_p", "T_p"]
        if not self.fix_theta:
            dth = 1e-4 * T
            if th + dth <= self.theta_max:
                np.subtract(model(T, th + dth), x, out=C[3])
            else:
                np.subtract(x, model(T, th - dth), out=C[3])
            C[3] *= K / dth
            names.append("dead_time")
        return C, names


class _BlockProblem(_Problem):
    """The least squares of :class:`_Problem` on sets of exact block means (uniform
    sampling, few command changes): ``reduced(key)`` is a set of blocks, weighted by
    their lengths, and its model the block means of x (:func:`_x_blocks`)."""

    def __init__(self, y, sig0, dv, h, fix_theta, T_bounds, theta_max, base=None):
        self.y = y if base is None else y - base
        self.n = y.size
        self.sig0, self.dv, self.h = sig0, dv, h
        self.fix_theta = fix_theta
        self.T_lo, self.T_hi = T_bounds
        self.theta_max = theta_max
        self._red: dict = {}
        self._rstats: dict = {}
        self._blocks: dict = {}
        self._fstats = None

    def add(self, key: str, starts: np.ndarray) -> None:
        m = np.diff(np.append(starts, self.n)).astype(float)
        yb = np.add.reduceat(self.y, starts) / m
        self._blocks[key] = (starts.astype(float), m)
        self._red[key] = (key, yb, m)
        self._rstats[key] = self._stats(yb, m)

    def reduced(self, m):
        return self._red[m]

    def xat(self, T: float, theta: float, key) -> np.ndarray:
        a, m = self._blocks[key]
        return _x_blocks(a, m, self.sig0 + theta / self.h, self.dv, self.h / T)

    def grid(self, key: str) -> tuple[float, float]:
        """(1) the profile grid of :meth:`_Problem._coarse` on the blocks ``key``."""
        h = self.h
        Ts = np.geomspace(self.T_lo, self.T_hi, 18)
        if self.fix_theta:
            ths = np.array([0.0])
        else:
            ths = np.concatenate(
                [[0.0], np.geomspace(max(h, self.theta_max / 100), self.theta_max, 6)]
            )
        # every grid point at once: the block means of x as a (T, block) matrix per
        # theta, (c, K) by the centred normal equations of :meth:`solve`, vectorised
        a, m = self._blocks[key]
        _, yb, wb = self._red[key]
        sw, sy, syy, wy = self._rstats[key]
        my = sy / sw
        cyy = syy - sy * my
        rss = np.full((ths.size, Ts.size), np.inf)
        for i, th in enumerate(ths.tolist()):
            X = _x_blocks_many(a, m, self.sig0 + th / h, self.dv, h / Ts)
            sx = np.einsum("tb,b->t", X, wb)
            sxx = np.einsum("tb,tb,b->t", X, X, wb)
            sxy = np.einsum("tb,b->t", X, wy)
            cxx = sxx - sx * (sx / sw)
            cxy = sxy - sx * my
            flat = cxx <= 1e-12 * np.maximum(sxx, 1e-300)
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(flat, cyy, cyy - cxy / cxx * cxy)
            rss[i] = np.where(np.isfinite(r), np.maximum(r, 0.0), np.inf)
        k = int(np.argmin(rss))  # the first minimum, theta-major as a loop would find it
        if not np.isfinite(rss.flat[k]):
            return float(Ts[0]), 0.0
        i, j = divmod(k, Ts.size)
        return float(Ts[j]), float(ths[i])


def _gram(C: np.ndarray, r: np.ndarray, w: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """J^T W J and J^T W r from the rows C = J^T (one BLAS pass each)."""
    if w is None:
        return C @ C.T, C @ r
    Cw = C * w
    return Cw @ C.T, Cw @ r


def _covariance(C: np.ndarray, r: np.ndarray, w: np.ndarray | None) -> tuple[np.ndarray, str]:
    """Parameter covariance: white-noise formula or batch-means sandwich (module docstring).

    ``w``: weights of block means (None: samples); a block mean of m samples weighs m.
    """
    p = C.shape[0]
    n = r.size
    A, _ = _gram(C, r, w)
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(A)
    wr = r if w is None else w * r
    s2 = _dot(wr, r) / max(n - p, 1)
    L0 = _correlation_length(r)
    if L0 == 0:
        return s2 * inv, "white"
    L = 4 * L0
    nb = n // L
    if nb < 10 * p:
        L = max(1, n // (10 * p))
        nb = n // L
    S = C * wr
    G = S[:, : nb * L].reshape(p, nb, L).sum(2)
    if nb * L < n:
        G = np.concatenate([G, S[:, nb * L :].sum(1, keepdims=True)], axis=1)
    G = G.T
    meat = G.T @ G
    cov = inv @ meat @ inv * n / max(n - p, 1)
    return cov, f"batch means ({L} samples)"


def _correlation_length(r: np.ndarray) -> int:
    """The last lag at which the residual's autocorrelation is significant (0: white)."""
    n = r.size
    seg = r
    if n > 65536:
        a = (n - 65536) // 2
        seg = r[a : a + 65536]
    m = seg.size
    if m < 50:
        return 0
    v = seg - seg.mean()
    nfft = 1 << int(math.ceil(math.log2(2 * m)))
    f = np.fft.rfft(v, nfft)
    ac = np.fft.irfft(f * np.conj(f), nfft)[: m // 8]
    if ac[0] <= 0:
        return 0
    rho = ac / ac[0]
    thr = max(0.1, 5.0 / math.sqrt(m))
    sig = np.flatnonzero(np.abs(rho[1:]) > thr)
    return int(sig[-1] + 1) if sig.size else 0


# ------------------------------------------------------------------- public fit


def fit_step(
    t: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    *,
    dead_time: bool = True,
    play_width: float = 0.0,
    T_hint: float | None = None,
    per_step: bool = True,
    min_step: float | None = None,
    names: dict[str, str] | None = None,
    warn_reversals: bool = True,
) -> StepFitResult:
    """Fit K/(T s + 1) e^(-theta s) to a log with one step or many.

    Parameters
    ----------
    t : ndarray, s        sample times, strictly increasing (uneven sampling and gaps allowed)
    u : ndarray           command (V for a valve), held between samples
    y : ndarray           output (Pa, or any unit for a raw log)
    dead_time : bool      estimate theta >= 0 (True) or fix it at 0
    play_width : float    loop width [input unit] of the play operator applied to the command
                          in the joint fit (the valve's hysteresis); 0 for none
    T_hint : float, s     a time constant known beforehand (the project's), used only in the
                          error message when the fit cannot find one
    per_step : bool       also fit each step on its own window
    min_step : float      smallest command change counted as a step (default: automatic)
    names : dict          {"u": ..., "y": ...} column names for error messages
    warn_reversals : bool warn when steps reverse and no play operator is applied (a valve
                          log); False for plants without hysteresis (a heater)

    Returns
    -------
    StepFitResult

    Raises
    ------
    DataError
        No step in the command; less than 3 T_p of data after the first step (steps of a
        staircase may be shorter: the joint fit uses them all, their own fits get a
        note); a saturated
        output (flat at its extreme across a command step); non-finite values.
    FitError
        The optimum is at the bound of the time constant (no first-order response seen).
    """
    names = {"u": "command", "y": "output", **(names or {})}
    t = np.ascontiguousarray(t, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    if not (t.shape == u.shape == y.shape) or t.ndim != 1:
        raise DataError("time, command and output must be 1-D arrays of the same length")
    n = t.size
    if n < 10:
        raise DataError(f"only {n} samples; record at least a few time constants of data")
    for arr, nm in ((t, "time"), (u, names["u"]), (y, names["y"])):
        # a finite sum: every value finite (an overflowing sum: look at the values)
        if not math.isfinite(float(arr.sum())) and not np.all(np.isfinite(arr)):
            k = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise DataError(f"{nm} is not finite at sample {k}; remove or fill that row")
    # uniform: every time within 1 % of a step of its grid, so strictly increasing, and
    # the sample time is the grid's step
    uni, h = _uniform(t)
    if uni:
        hmed = h
    else:
        dt = np.diff(t)
        if np.any(dt <= 0):
            raise DataError("time must be strictly increasing")
        hmed = float(np.median(dt))
        del dt

    d_u = np.diff(u)
    nzi = np.flatnonzero(d_u != 0)
    steps = _find_steps(t, u, min_step, d_u, nzi)
    del d_u
    if not steps:
        raise DataError(
            f"no step in the {names['u']} column (it varies by {np.ptp(u):.4g} at most); "
            "record a log in which the command jumps at least once and is then held"
        )
    zc = _Held(u, nzi + 1, play_width)
    steps = _mark_reversals(steps, zc)
    _check_saturation(t, y, steps, names)

    k_ev, dv_ev = zc.k_ev, zc.dv
    s_ev = t[k_ev]
    # the full-rate command only when the fit is not on block means
    z = None if uni and n >= _BLOCK_MIN_N and 0 < k_ev.size <= _BLOCK_MAX_EVENTS else zc.full()
    w = None if z is None else z - z[0]
    if uni:

        def xfull(T, th):
            return _x_uniform(w, h, T, th)

    else:

        def xfull(T, th):
            return _x_events(t, s_ev + th, dv_ev, T)

    def xat(T, th, tt):
        return _x_events(tt, s_ev + th, dv_ev, T)

    span = float(t[-1] - t[0])
    longest = max(s.duration for s in steps)
    T_lo = max(0.25 * hmed, 1e-3 * longest)
    T_hi = 5.0 * longest
    theta_max = max(min(0.5 * min(s.duration for s in steps), span / 4), 2 * hmed)
    blocks = None
    if z is None:
        sig0 = k_ev.astype(float)
        blocks = _BlockProblem(y, sig0, dv_ev, h, not dead_time, (T_lo, T_hi), theta_max)

        def xfull(T, th):
            return _x_samples(0, n, sig0 + th / h, dv_ev, h / T)

        sol = _fit_blocks(blocks, steps, t, h)
    else:
        prob = _Problem(t, y, None, xfull, xat, not dead_time, (T_lo, T_hi), theta_max)
        sol = prob.fit(T_hint, hmed)
    T, th, K, c = sol["T"], sol["theta"], sol["K"], sol["c"]
    if T >= 0.999 * T_hi or T <= 1.001 * T_lo:
        what = "slower than the log" if T >= 0.999 * T_hi else "faster than the sampling"
        raise FitError(
            f"no first-order response found in the {names['y']} column (the time constant "
            f"would be {what}); record a log that holds each step for at least "
            f"{MIN_SETTLE_TP:g} time constants" + (f" (T_p = {T_hint:g} s)" if T_hint else "")
        )
    after = float(t[-1]) - steps[0].t
    if after < MIN_SETTLE_TP * T:
        s = steps[0]
        raise DataError(
            f"the step at t = {s.t:g} s has only {after:.4g} s of data after it, less "
            f"than {MIN_SETTLE_TP:g} T_p = {MIN_SETTLE_TP * T:.4g} s (T_p = {T:.4g} s from "
            f"the fit); hold the command for at least {MIN_SETTLE_TP * T:.3g} s after the "
            f"step (better {5 * T:.3g} s), or record a longer log"
        )
    if th < 1e-9 * T:
        th = 0.0  # a bound reached numerically: print 0, not 1e-23
    cov, method = _covariance(sol["cols"], sol["r"], sol["w"])
    if sol["w"] is None:
        r = sol["r"]
    else:  # the residual at every sample, y - c - K x, in one array
        r = xfull(T, th)
        r *= -K
        r += y
        r -= c
    se = {nm: float(math.sqrt(max(cov[i, i], 0.0))) for i, nm in enumerate(sol["names"])}
    if not dead_time:
        se["dead_time"] = 0.0
    if not abs(K) > 4.0 * se["K_p"]:
        raise FitError(
            f"the {names['y']} does not respond to the steps of the {names['u']} (gain "
            f"{K:.4g} +- {se['K_p']:.2g}, fit {_fit_stats(y, r)[0]:.1f} %); check the "
            "columns, or record with larger command steps"
        )
    est = {"T_p": T, "K_p": K, "dead_time": th, "initial_level": c}
    ci = {}
    for k, v in est.items():
        lo, hi = v - _Z95 * se[k], v + _Z95 * se[k]
        if k == "dead_time":
            lo = max(lo, 0.0)
        ci[k] = (float(lo), float(hi))
    fit_pc, rms = _fit_stats(y, r)
    warn: list[str] = []
    rev = [s for s in steps if s.reversal]
    if rev and play_width == 0 and warn_reversals:
        warn.append(
            f"{len(rev)} step(s) reverse the command's direction; with valve hysteresis "
            "their apparent gain is lower (see the per-step K_p), and no play operator was "
            "applied to the joint fit"
        )
    fits: list[StepFit] = []
    if per_step and blocks is not None:
        fits = _per_step_blocks(blocks, t, y, r, steps, T, th, K, c, dead_time)
    elif per_step:
        fits = _per_step(t, u, y, steps, z, T, th, K, c, dead_time, hmed, uni, h)
    return StepFitResult(
        T_p=T,
        K_p=K,
        dead_time=th,
        initial_level=c,
        stderr=se,
        ci95=ci,
        fit_percent=fit_pc,
        rms=rms,
        n=n,
        steps=tuple(fits),
        play_width=float(play_width),
        dead_time_fixed=not dead_time,
        stderr_method=method,
        u_initial=float(u[0]),
        z_initial=float(zc.vals[0]),
        sample_time=hmed,
        uniform=uni,
        warnings=tuple(warn),
    )


def _windows(steps: list[Step], t: np.ndarray) -> list[tuple[int, int]]:
    """Each step's own window [a, b): from half way through the previous level (the
    first: one step length before it, or the log start) to the next step."""
    out = []
    for i, st in enumerate(steps):
        if i == 0:
            a = max(0, int(np.searchsorted(t, st.t - st.duration)))
        else:
            prev = steps[i - 1]
            a = int(np.searchsorted(t, prev.t + 0.5 * (st.t - prev.t)))
        b = steps[i + 1].index if i + 1 < len(steps) else t.size
        out.append((min(a, st.index - 1), b))
    return out


def _fit_blocks(prob: _BlockProblem, steps: list[Step], t: np.ndarray, h: float):
    """The joint fit of a long uniform log on exact block means (module docstring)."""
    n = prob.n
    win = _windows(steps, t)
    breaks = [*prob.sig0.astype(np.int64).tolist(), *[a for a, _ in win], *[b for _, b in win]]
    # (1)-(2) grid and bounded refinement on ~1000 blocks
    prob.add("coarse", _block_starts(n, max(1, n // 1000), breaks))
    T0, th0 = prob.grid("coarse")
    T0, th0 = prob._refine_lsq("coarse", T0, th0, h)
    # (3) Gauss-Newton on blocks of T/20 (exact block means: no model error; the
    # information lost inside a block is ~(1/20)^2/12 of the curvature's, negligible)
    prob.add("fine", _block_starts(n, max(1, int(math.floor(T0 / 20.0 / h))), breaks))
    return prob._polish(T0, th0, float(t[-1] - t[0]), m="fine", iters=10, tol=1e-7)


def _step_note(st: Step, T_own: float, T_hi: float, dur: float, T: float) -> str:
    """The note of a step's own fit: a reversal step (the valve's play), a time constant
    at its upper bound (no settled response), or a window shorter than MIN_SETTLE_TP T_p."""
    note = ""
    if st.reversal and abs(st.du_effective) < 1e-12:
        note = "reversal step inside the valve's dead band: no response expected"
    elif st.reversal and abs(st.du_effective - st.size) > 1e-12:
        note = "reversal: apparent gain lowered by the valve's hysteresis"
    if T_own >= 0.999 * T_hi:
        note = (note + "; " if note else "") + "no settled response in the window"
    elif dur < MIN_SETTLE_TP * T:
        note = (note + "; " if note else "") + (
            f"window {dur / T:.1f} T_p < {MIN_SETTLE_TP:g} T_p: own fit uncertain"
        )
    return note


def _per_step_blocks(prob, t, y, r_joint, steps, T, th, K, c, dead_time) -> list[StepFit]:
    """:func:`_per_step` on the exact block means of the joint fit's fine blocks; fit %
    and RMS on every sample of the window (from the joint residual ``r_joint``: the
    step's own part of the joint model replaced by its own fit). ``c`` is the joint fit's
    initial level: the window's model is ``K x_other + ci + Ki x_step`` with the step's
    own constant ``ci`` in place of ``c``."""
    h, n = prob.h, prob.n
    a_all, m_all = prob._blocks["fine"]
    yb_all = prob._red["fine"][1]
    out: list[StepFit] = []
    sig0, dv = prob.sig0, prob.dv
    for i, (st, (a, b)) in enumerate(zip(steps, _windows(steps, t), strict=True)):
        nxt = steps[i + 1].index if i + 1 < len(steps) else n
        own = (sig0 >= st.index) & (sig0 < nxt)
        b0, b1 = np.searchsorted(a_all, [a, b])
        starts = a_all[b0:b1].astype(np.int64) - a
        yw = y[a:b]
        # the joint model of every other jump, subtracted
        # (windows start and end at block starts: their blocks are the joint fit's)
        sub = _BlockProblem(yw, sig0[~own] - a, dv[~own], h, True, (T, T), 0.0)
        m = m_all[b0:b1]
        sub._blocks["fine"] = (starts.astype(float), m)
        base_b = K * sub.xat(T, th, "fine")
        dur = st.duration
        ywb = yb_all[b0:b1] - base_b
        bounds = (max(0.25 * h, 1e-3 * dur), 5.0 * dur)
        step = _BlockProblem(
            yw,
            np.array([float(st.index - a)]),
            np.array([st.size]),
            h,
            not dead_time,
            bounds,
            max(min(0.5 * dur, 4 * T), 2 * h),
        )
        step._blocks["fine"] = (starts.astype(float), m)
        step._red["fine"] = ("fine", ywb, m)
        step._rstats["fine"] = step._stats(ywb, m)
        T1 = min(max(T, step.T_lo), step.T_hi)
        th1 = 0.0 if step.fix_theta else min(max(th, 0.0), step.theta_max)
        sol = step._polish(T1, th1, 0.0, m="fine")
        cov, _ = _covariance(sol["cols"], sol["r"], sol["w"])
        se = {nm: float(math.sqrt(max(cov[j, j], 0.0))) for j, nm in enumerate(sol["names"])}
        if not dead_time:
            se["dead_time"] = 0.0
        Ti, Ki, thi, ci = sol["T"], sol["K"], sol["theta"], sol["c"]
        # every sample: the joint model (c + K x_all) with the level and this step's own
        # part replaced, i.e. the residual yw - yh = r_joint + (c - ci) + K x_own - Ki x_step
        sj = sig0[own] + th / h
        r = r_joint[a:b] + (c - ci)
        _add_x(r, a, sj, dv[own], h / T, K)
        _add_x(r, a, np.array([st.index + thi / h]), np.array([st.size]), h / Ti, -Ki)
        # the level just before the step: K x_other(k) + ci = (c + K x_all(k)) - c
        # - K x_own(k) + ci, with c + K x_all(k) = y[k] - r_joint[k]
        k = st.index
        yhat_k = float(y[k] - r_joint[k])
        level = float(yhat_k - c - K * _x_samples(k, k + 1, sj, dv[own], h / T)[0] + ci)
        fp, rms = _fit_stats(yw, r)
        note = _step_note(st, Ti, step.T_hi, dur, T)
        out.append(
            StepFit(
                step=st,
                T_p=Ti,
                K_p=Ki,
                dead_time=thi,
                initial_level=level,
                stderr=se,
                fit_percent=fp,
                rms=rms,
                n=int(b - a),
                t_start=float(t[a]),
                note=note,
            )
        )
    return out


def _per_step(t, u, y, steps, z, T, th, K, c, dead_time, hmed, uni, h) -> list[StepFit]:
    """Each step on its own window, the joint model of the other steps subtracted."""
    s_ev, dv_ev = _events(t, z)
    out: list[StepFit] = []
    for i, st in enumerate(steps):
        if i == 0:
            a = max(0, int(np.searchsorted(t, st.t - st.duration)))
        else:
            prev = steps[i - 1]
            a = int(np.searchsorted(t, prev.t + 0.5 * (st.t - prev.t)))
        b = steps[i + 1].index if i + 1 < len(steps) else t.size
        a = min(a, st.index - 1)
        tw, yw = t[a:b], y[a:b]
        # joint model of every other jump of z (those outside this step's own group)
        own = (s_ev >= st.t) & (s_ev < (steps[i + 1].t if i + 1 < len(steps) else np.inf))
        base = c + K * _x_events(tw, s_ev[~own] + th, dv_ev[~own], T)
        t_s = st.t
        size = st.size

        def xw(Tq, thq, tt, t_s=t_s, size=size):
            return size * -np.expm1(-np.clip(tt - t_s - thq, 0.0, None) / Tq)

        def xfw(Tq, thq, tw=tw, xw=xw):
            return xw(Tq, thq, tw)

        dur = st.duration
        prob = _Problem(
            tw,
            yw,
            base,
            xfw,
            xw,
            not dead_time,
            (max(0.25 * hmed, 1e-3 * dur), 5.0 * dur),
            max(min(0.5 * dur, 4 * T), 2 * hmed),
        )
        try:
            m = max(1, int(math.floor(T / 20.0 / hmed))) if tw.size > 4000 else 1
            sol = prob.fit(T, hmed, start=(T, th), m=m)
            cov, _ = _covariance(sol["cols"], sol["r"], sol["w"])
            se = {nm: float(math.sqrt(max(cov[j, j], 0.0))) for j, nm in enumerate(sol["names"])}
            if not dead_time:
                se["dead_time"] = 0.0
            Ti, Ki, thi, ci = sol["T"], sol["K"], sol["theta"], sol["c"]
            yhat = base + ci + Ki * xw(Ti, thi, tw)
            level = float(base[st.index - a] + ci)
            r = yw - yhat
            fp = _fit_percent(yw, yhat)
            rms = float(np.sqrt(np.mean(r * r)))
            note = _step_note(st, Ti, prob.T_hi, dur, T)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:  # pragma: no cover
            Ti = Ki = thi = level = fp = rms = float("nan")
            se = {
                "T_p": math.nan,
                "K_p": math.nan,
                "dead_time": math.nan,
                "initial_level": math.nan,
            }
            note = f"fit failed: {exc}"
        out.append(
            StepFit(
                step=st,
                T_p=Ti,
                K_p=Ki,
                dead_time=thi,
                initial_level=level,
                stderr=se,
                fit_percent=fp,
                rms=rms,
                n=int(b - a),
                t_start=float(t[a]),
                note=note,
            )
        )
    return out


def _check_saturation(t, y, steps, names) -> None:
    """A flat output at its extreme across a command step: a saturated sensor or ADC."""
    for extreme, word in ((float(np.max(y)), "maximum"), (float(np.min(y)), "minimum")):
        flat = [st for st in steps if y[st.index - 1] == extreme and y[st.index] == extreme]
        if not flat:
            continue  # no step starts at the extreme (the usual case: no pass over y)
        at = y == extreme
        if at.sum() < 5:
            continue
        for st in flat:
            k = st.index
            # length of the flat run after the step
            rest = at[k:]
            j = int(np.argmin(rest)) if not rest.all() else rest.size
            flat_end = float(t[k + j - 1]) if j > 0 else st.t
            if flat_end - st.t >= 0.25 * st.duration:
                raise DataError(
                    f"the {names['y']} stays at its {word} {extreme:.6g} from before the step "
                    f"at t = {st.t:g} s until t = {flat_end:g} s while the {names['u']} moves: "
                    "the sensor or its ADC is saturated; record again with commands that keep "
                    "the output inside the sensor's range"
                )
