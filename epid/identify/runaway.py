r"""Coulomb friction F_c from the run-away after a breakaway, in the same ramp log.

No force sensor is needed: the log of ``epid breakaway`` already holds the position, both
chamber pressures and the commands while the piston slides after it broke away.

Model and estimator
-------------------
Along the direction of motion ``d`` (+1 or -1), with the speed ``w = d v >= 0``, the
distance ``s = d (x - x_rest)`` and the driving force ``f = d A (p_A - p_B)`` (plus a
force sensor's reading when the log has one), Eq. 1 with the friction of Eq. 2 reads::

    m dw/dt = f - F_c - (F_s - F_c) S(w) - k_f w,      S(w) = exp(-(w / v_s)^delta)

Integrated over a stretch ``[t_a, t_b]`` of the slide (``T = t_b - t_a``) the
acceleration and the viscous term need only the end points::

    F_c = ( int f dt - k_f (s_b - s_a) - m (w_b - w_a) - F_s int S dt ) / (T - int S dt)

``m`` is the project's moving mass (m_p, plus m_L loaded: the user weighed them), ``k_f``
the project's viscous coefficient, ``F_s`` the breakaway force just measured, ``v_s`` and
``delta`` the project's. ``s`` and ``w`` at the two ends come from a least-squares parabola
through the position over +-``HALF_WINDOW`` around each end (inside the slide).

Which stretch: the slide runs from the onset until the piston rests again (the next
resting window that :func:`~epid.identify.breakaway.find_breakaways` finds) or comes within
``END_MARGIN`` of an end stop. Its speed is sampled every ``WINDOW``; the stretch is
the run of those samples at or above ``PLATEAU`` times the slide's peak speed. That
leaves out the start (where the onset's timing error and the Stribeck drop weigh most)
and the final stop, so the remaining Stribeck term is small when the run-away is fast
(``w >> v_s``) and is then corrected with the project's ``v_s``.

Interval
--------
The statistical part combines the mean force's standard error with the end points'
parabola errors (the position noise pooled over every parabola of the slide)::

    se^2 = se_f^2 + (m^2 (se_wa^2 + se_wb^2) + k_f^2 (se_sa^2 + se_sb^2)) / T_S^2

``se_f`` is the measurement noise of the force averaged over the stretch: the scatter of
block means (``WINDOW`` long, so the valve's correlated chatter is counted) of the force
about a parabola in time over the rest before the onset (``rest``; the true force is
smooth there), over the number of blocks in the stretch. Over the stretch itself the
force also varies for real (the chamber's air spring), which is signal, not noise; the
stretch is used only when no rest is given. The interval is ``F_c +- t_{0.975} se``
(Student's t on the blocks' degrees of freedom).

Neither the Stribeck speed nor k_f is identified by a ramp log (a joint fit of F_c and
k_f was tried: the slide's speed varies too little, k_f came back +-16 N s/m rms on the
tuning rigs). So the estimate is repeated at the corners of ``v_s_range`` x
``k_f_range`` and the interval is the union of the statistical interval at each corner.
The ranges come from whether the project's value was set (identified by ``epid friction``,
or typed by the user; :meth:`Slide.for_values`): a default v_s 0.25 to 2 times it (5-40
mm/s for 20 mm/s), a set one 1/1.25 to 1.25 times it; a default k_f 0.5 to 2 times it, a
set one 1/1.1 to 1.1 times it (``epid friction`` finds k_f within 10 % on simulated logs).
A slow run-away (speeds near v_s) or an unidentified k_f therefore gets a wide interval
rather than a confident wrong value. The point estimate is at the project's values: with
them it reproduces the measured force balance at the run-away speed (F_c + k_f w), which
is what a controller that uses both needs.

Assumptions and validity
------------------------
- The moving mass is right, and k_f within ``k_f_range``: an error dk_f moves F_c by
  ``-dk_f * w_mean`` (the result reports ``w_mean``), an error dm by
  ``-dm * (w_b - w_a) / T``.
- The chamber pressures are measured at the piston (no lag between the measured pressure
  and the force); no other external force acts (horizontal drive, no spring, no cable)
  except what a force sensor in the log measures.
- delta is the project's (2 by default); v_s within ``v_s_range``.
- F_s is the breakaway force just measured (the Stribeck term starts from it).
- The slide holds at least ``MIN_WINDOWS`` windows at or above the plateau speed;
  shorter run-aways give no F_c (None, with a note).

Constants: ``WINDOW``, ``HALF_WINDOW`` and ``PLATEAU`` were chosen on simulated rigs of
seeds 0-19 (``tests/test_runaway.py``'s rig family, both loads, ``tuning`` range) and
validated on seeds 100-139 (``validation`` range), which the tests and
``bench/runaway_accuracy.py`` report separately.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Slide", "Runaway", "coulomb_from_runaway", "combine", "Asymmetry", "asymmetry"]

WINDOW = 0.05  # s, spacing of the speed samples and the blocks of the force's mean
HALF_WINDOW = 0.03  # s, half-length of the parabola through x at the stretch's ends
PLATEAU = 0.5  # the stretch: speeds at or above this fraction of the slide's peak
MIN_WINDOWS = 3  # windows needed in the stretch
END_MARGIN = 1e-3  # m, the slide ends this close to an end stop
DEFAULT_VS_RANGE = (0.25, 2.0)  # v_s range for a default v_s, as factors of it
IDENTIFIED_VS_RANGE = (1 / 1.25, 1.25)  # for a v_s identified by epid friction
DEFAULT_KF_RANGE = (0.5, 2.0)  # k_f range for a default k_f, as factors of it
IDENTIFIED_KF_RANGE = (1 / 1.1, 1.1)  # for a k_f identified (epid friction: within 10 %)


@dataclass(frozen=True)
class Slide:
    """What the run-away estimator takes from the project (SI).

    m : float, kg          moving mass (m_p, + m_L loaded)
    k_f : float, N*s/m     viscous coefficient
    v_s : float, m/s       Stribeck speed
    delta : float          Stribeck exponent
    v_s_range : (float, float), m/s      the Stribeck speeds the interval covers
    k_f_range : (float, float), N*s/m    the viscous coefficients it covers
    """

    m: float
    k_f: float
    v_s: float
    delta: float
    v_s_range: tuple[float, float]
    k_f_range: tuple[float, float]

    @classmethod
    def for_values(
        cls, m: float, k_f: float, v_s: float, delta: float, *, vs_known: bool, kf_known: bool
    ) -> Slide:
        """The ranges from whether v_s and k_f were identified (module docstring)."""
        a, b = IDENTIFIED_VS_RANGE if vs_known else DEFAULT_VS_RANGE
        c, e = IDENTIFIED_KF_RANGE if kf_known else DEFAULT_KF_RANGE
        return cls(m, k_f, v_s, delta, (a * v_s, b * v_s), (c * k_f, e * k_f))


@dataclass(frozen=True)
class Runaway:
    """F_c from one run-away (SI). ``F_c`` is None when the slide is too short.

    direction : int          +1 (towards +x) or -1
    F_c : float or None, N   at the project's v_s
    ci : (float, float), N   95 % interval (statistical, united over the corners)
    stderr : float, N        statistical standard error at the project's v_s and k_f
    corners : tuple of 4 float, N  F_c at (v_s, k_f) = (lo, lo), (lo, hi), (hi, lo), (hi, hi)
                             of the ranges
    t_a, t_b : float, s      the stretch used
    w_mean : float, m/s      mean speed over it (dF_c/dk_f = -w_mean)
    w_peak : float, m/s      the slide's peak speed
    n_windows : int          windows of WINDOW in the stretch
    dof : int                degrees of freedom of the statistical part
    note : str               why there is no F_c, or a caveat ("" if none)
    """

    direction: int
    F_c: float | None
    ci: tuple[float, float]
    stderr: float
    corners: tuple[float, ...]
    t_a: float
    t_b: float
    w_mean: float
    w_peak: float
    n_windows: int
    dof: int
    note: str = ""

    def to_dict(self) -> dict:
        return {
            "direction": self.direction,
            "F_c": self.F_c,
            "ci": list(self.ci),
            "stderr": self.stderr,
            "corners": list(self.corners),
            "t_a": self.t_a,
            "t_b": self.t_b,
            "w_mean": self.w_mean,
            "w_peak": self.w_peak,
            "n_windows": self.n_windows,
            "dof": self.dof,
            "note": self.note,
        }

    @staticmethod
    def units() -> dict[str, str]:
        return {
            "direction": "1",
            "F_c": "N",
            "ci": "N",
            "stderr": "N",
            "corners": "N",
            "t_a": "s",
            "t_b": "s",
            "w_mean": "m/s",
            "w_peak": "m/s",
            "n_windows": "1",
            "dof": "1",
        }


def _quantile(dof: int) -> float:
    """Student's t 97.5 % quantile (scipy.special: scipy.stats takes seconds to import)."""
    from scipy.special import stdtrit

    return float(stdtrit(max(dof, 1), 0.975))


def _interval(F_c: float, corners: tuple[float, ...], se: float, dof: int) -> tuple[float, float]:
    """The statistical interval at F_c and at every corner of the ranges, united."""
    q = _quantile(dof)
    return (min(F_c, *corners) - q * se, max(F_c, *corners) + q * se)


def _none(direction: int, note: str, w_peak: float = 0.0) -> Runaway:
    nan = math.nan
    return Runaway(direction, None, (nan, nan), nan, (nan,) * 4, nan, nan, nan, w_peak, 0, 0, note)


def _parabola(t: np.ndarray, s: np.ndarray, k: int, lo: int, hi: int, half: int):
    """A parabola through s over k +- half (within lo..hi), centred at t[k].

    Returns (value, slope, the diagonal of (X^T X)^-1 for both, residual sum of squares,
    degrees of freedom): the caller pools the residual variance over all its parabolas.
    """
    a, b = max(lo, k - half), min(hi, k + half + 1)
    tt = t[a:b] - t[k]
    X = np.column_stack([np.ones_like(tt), tt, tt * tt])
    coef, *_ = np.linalg.lstsq(X, s[a:b], rcond=None)
    r = s[a:b] - X @ coef
    diag = np.diag(np.linalg.pinv(X.T @ X))[:2]
    return float(coef[0]), float(coef[1]), diag, float(r @ r), max(len(tt) - 3, 0)


def coulomb_from_runaway(
    t: np.ndarray,
    F: np.ndarray,
    x: np.ndarray,
    *,
    direction: int,
    index: int,
    x_rest: float,
    F_s: float,
    m: float,
    k_f: float,
    v_s: float,
    delta: float,
    v_s_range: tuple[float, float] | None = None,
    k_f_range: tuple[float, float] | None = None,
    stop: int | None = None,
    stroke: float | None = None,
    rest: tuple[int, int] | None = None,
) -> Runaway:
    """F_c from the slide that follows one breakaway (see the module docstring).

    Parameters
    ----------
    t : array, s           sample times
    F : array, N           the force that drives the slider, + towards +x
                           (A (p_A - p_B), plus a force sensor's reading)
    x : array, m           position
    direction : int        +1 or -1, the breakaway's direction of motion
    index : int            first sample after the onset
                           (:class:`~epid.identify.breakaway.BreakawayEvent`)
    x_rest : float, m      resting position before the onset
    F_s : float, N         the breakaway force
    m : float, kg          moving mass
    k_f : float, N*s/m     viscous coefficient
    v_s : float, m/s       Stribeck speed (the project's)
    delta : float          Stribeck exponent (the project's)
    v_s_range : (float, float) or None, m/s   the v_s the interval covers (None: v_s only)
    k_f_range : (float, float) or None, N*s/m  the k_f it covers (None: k_f only)
    stop : int or None     the slide ends before this sample (where the piston rests again);
                           None: the log's end
    stroke : float or None, m  for the end-stop cut
    rest : (int, int) or None  samples where the piston rested before the onset, for the
                           force's noise (None: the stretch itself, which overstates it)

    Returns
    -------
    Runaway
    """
    d = 1 if direction > 0 else -1
    n = len(t)
    stop = n if stop is None else min(stop, n)
    if index >= stop - 3:
        return _none(d, "the log ends at the breakaway")
    sl = _slide(t, x, index, stop, x_rest, d, stroke)
    if isinstance(sl, str):
        return _none(d, sl)
    tt, s, half, step = sl
    f = d * np.asarray(F[index : index + len(s)], dtype=float)
    st = _stretch(tt, s, half, step, d)
    if isinstance(st, Runaway):
        return st
    seg = slice(st.ka, st.kb + 1)
    tf, ff = tt[seg], f[seg]
    # the speed along the stretch for the Stribeck term: linear between the speed samples
    w_line = np.interp(tf, tt[st.ks[st.ia : st.ib + 1]], st.w[st.ia : st.ib + 1])
    bal = _Balance(tf, float(np.trapezoid(ff, tf)), w_line, st, m, F_s, delta)
    F_c, T_S = bal.estimate(v_s, k_f)
    # the mean force's standard error: block means of the force's noise
    if rest is not None and rest[1] - rest[0] >= 4 * step:
        tr = np.asarray(t[rest[0] : rest[1]], dtype=float)
        fr = np.asarray(F[rest[0] : rest[1]], dtype=float)
    else:
        tr, fr = tf, ff
    se_f, dof = _force_noise(tr, fr, len(ff), step)
    ends_var = m**2 * (st.v_wa + st.v_wb) + k_f**2 * (st.v_sa + st.v_sb)
    se = math.sqrt(se_f**2 + ends_var / T_S**2)
    q = _quantile(dof)
    vs_lo, vs_hi = v_s_range if v_s_range is not None else (v_s, v_s)
    kf_lo, kf_hi = k_f_range if k_f_range is not None else (k_f, k_f)
    corners = tuple(bal.estimate(a, b)[0] for a in (vs_lo, vs_hi) for b in (kf_lo, kf_hi))
    ci = _interval(F_c, corners, se, dof)
    w_mean = float((st.s_b - st.s_a) / st.T)
    note = _note(F_c, corners, w_mean, (vs_lo, vs_hi), (kf_lo, kf_hi), q * se)
    return Runaway(
        direction=d,
        F_c=float(F_c),
        ci=(float(ci[0]), float(ci[1])),
        stderr=float(se),
        corners=tuple(float(c) for c in corners),
        t_a=float(tt[st.ka]),
        t_b=float(tt[st.kb]),
        w_mean=w_mean,
        w_peak=st.w_peak,
        n_windows=int(st.ib - st.ia),
        dof=dof,
        note=note,
    )


def _slide(t, x, index: int, stop: int, x_rest: float, d: int, stroke):
    """The slide from ``index``: (times, distance from rest, parabola half-width and
    speed-sample step in samples), cut at an end stop; a note when it is too short."""
    dt = float(np.median(np.diff(t[max(0, index - 10) : stop])))
    tt = np.asarray(t[index:stop], dtype=float)
    xx = np.asarray(x[index:stop], dtype=float)
    s = d * (xx - x_rest)
    end = len(s)
    if stroke is not None:
        near = np.nonzero((xx < END_MARGIN) | (xx > stroke - END_MARGIN))[0]
        if len(near):
            end = int(near[0])
    half = max(3, int(round(HALF_WINDOW / dt)))
    step = max(2, int(round(WINDOW / dt)))
    if end < 2 * half + 2 * step:
        return f"the slide lasts only {end * dt:.2g} s; no F_c from it"
    return tt[:end], s[:end], half, step


@dataclass(frozen=True, eq=False)
class _Stretch:
    """The run-away's stretch: speed samples ``w`` at ``ks``, the stretch's first and last
    (``ia``, ``ib``; samples ``ka``, ``kb``), their distances, speeds and variances, its
    duration ``T`` and the slide's peak speed."""

    ks: np.ndarray
    w: np.ndarray
    w_peak: float
    ia: int
    ib: int
    ka: int
    kb: int
    s_a: float
    w_a: float
    v_sa: float
    v_wa: float
    s_b: float
    w_b: float
    v_sb: float
    v_wb: float
    T: float


def _stretch(tt, s, half: int, step: int, d: int) -> _Stretch | Runaway:
    """The longest run of speed samples at or above PLATEAU times the peak (a Runaway
    without F_c when there is none long enough)."""
    end = len(s)
    # speed samples every `step`, parabolas inside the slide
    ks = np.arange(half, end - half, step)
    fits = [_parabola(tt, s, int(k), 0, end, half) for k in ks]
    w = np.array([p[1] for p in fits])
    w_peak = float(w.max())
    if not w_peak > 0:
        return _none(d, "the piston does not run away after the breakaway", w_peak)
    fast = np.nonzero(w >= PLATEAU * w_peak)[0]
    # the longest run of consecutive fast samples (a stick-slip slide has several)
    runs = np.split(fast, np.nonzero(np.diff(fast) > 1)[0] + 1)
    run = max(runs, key=len)
    if len(run) - 1 < MIN_WINDOWS:
        return _none(
            d,
            f"the run-away at {w_peak * 1e3:.3g} mm/s lasts {len(run) - 1} window(s) of "
            f"{WINDOW:g} s; F_c needs {MIN_WINDOWS}",
            w_peak,
        )
    ia, ib = int(run[0]), int(run[-1])
    ka, kb = int(ks[ia]), int(ks[ib])
    # the position noise, pooled over every parabola of the slide
    s2_x = sum(p[3] for p in fits) / max(sum(p[4] for p in fits), 1)
    s_a, w_a, (v_sa, v_wa) = fits[ia][0], fits[ia][1], s2_x * fits[ia][2]
    s_b, w_b, (v_sb, v_wb) = fits[ib][0], fits[ib][1], s2_x * fits[ib][2]
    T = float(tt[kb] - tt[ka])
    return _Stretch(ks, w, w_peak, ia, ib, ka, kb, s_a, w_a, v_sa, v_wa, s_b, w_b, v_sb, v_wb, T)


@dataclass(frozen=True, eq=False)
class _Balance:
    """The force balance over the stretch (module docstring), for a v_s and k_f."""

    tf: np.ndarray
    int_f: float
    w_line: np.ndarray
    st: _Stretch
    m: float
    F_s: float
    delta: float

    def estimate(self, vs: float, kf: float) -> tuple[float, float]:
        """(F_c, T_S): F_c and the duration less the Stribeck term's integral."""
        st = self.st
        S = np.exp(-((np.maximum(self.w_line, 0.0) / vs) ** self.delta))
        int_S = float(np.trapezoid(S, self.tf))
        T_S = st.T - int_S
        F_c = (
            self.int_f - kf * (st.s_b - st.s_a) - self.m * (st.w_b - st.w_a) - self.F_s * int_S
        ) / T_S
        return F_c, T_S


def _force_noise(tr, fr, n_stretch: int, step: int) -> tuple[float, int]:
    """The mean force's standard error over ``n_stretch`` samples, from block means of the
    force's scatter about a parabola over (tr, fr), and its degrees of freedom."""
    tc = tr - tr.mean()
    X = np.column_stack([np.ones_like(tc), tc, tc * tc])
    coef, *_ = np.linalg.lstsq(X, fr, rcond=None)
    r = fr - X @ coef
    n_blk = max(len(r) // step, 1)
    blocks = r[: n_blk * step].reshape(n_blk, -1).mean(axis=1) if n_blk > 1 else r
    n_plateau = max(n_stretch // step, 1)
    se_f = float(np.std(blocks, ddof=1)) / math.sqrt(n_plateau) if len(blocks) > 1 else 0.0
    return se_f, max(len(blocks) - 1, 1)


def _note(F_c, corners, w_mean, vs, kf, half) -> str:  # noqa: ANN001
    """Which unknown widens the interval, when the corners spread it by more than the noise."""
    by_vs = max(abs(corners[2] - corners[0]), abs(corners[3] - corners[1]))
    by_kf = max(abs(corners[1] - corners[0]), abs(corners[3] - corners[2]))
    parts = []
    if by_vs > 2.0 * half and by_vs > 0.02 * abs(F_c):
        parts.append(
            f"the run-away ({w_mean * 1e3:.3g} mm/s) is not fast enough to separate F_c from "
            f"the Stribeck term (v_s {vs[0] * 1e3:.3g}..{vs[1] * 1e3:.3g} mm/s moves F_c by "
            f"{by_vs:.2g} N)"
        )
    if by_kf > 2.0 * half and by_kf > 0.02 * abs(F_c):
        parts.append(
            f"k_f {kf[0]:.3g}..{kf[1]:.3g} N s/m moves F_c by {by_kf:.2g} N at "
            f"{w_mean * 1e3:.3g} mm/s (identify k_f with 'epid friction' to narrow it)"
        )
    return "; ".join(parts)


def combine(runs: list[Runaway]) -> Runaway | None:
    """One direction's run-aways averaged (weights 1/se^2); None if none has an F_c.

    The interval is the weighted mean's statistical interval united over the corners
    (each corner moves every run-away the same way).

    Parameters
    ----------
    runs : list[Runaway]
        One direction's run-aways (those without an F_c are left out).

    Returns
    -------
    Runaway | None
        The weighted mean (F_c [N], its standard error and 95 % interval, the corners, the
        span t_a .. t_b [s], the summed windows and degrees of freedom); the run-away itself
        when only one has an F_c; None when none has.
    """
    ok = [r for r in runs if r.F_c is not None]
    if not ok:
        return None
    if len(ok) == 1:
        return ok[0]
    wts = np.array([1.0 / max(r.stderr, 1e-12) ** 2 for r in ok])
    wts /= wts.sum()

    def mean(vals) -> float:
        return float(np.dot(wts, vals))

    F_c = mean([r.F_c for r in ok])
    se = math.sqrt(float(np.sum((wts * np.array([r.stderr for r in ok])) ** 2)))
    dof = sum(r.dof for r in ok)
    corners = tuple(mean([r.corners[i] for r in ok]) for i in range(4))
    ci = _interval(F_c, corners, se, dof)
    return Runaway(
        direction=ok[0].direction,
        F_c=F_c,
        ci=ci,
        stderr=se,
        corners=corners,
        t_a=min(r.t_a for r in ok),
        t_b=max(r.t_b for r in ok),
        w_mean=mean([r.w_mean for r in ok]),
        w_peak=max(r.w_peak for r in ok),
        n_windows=sum(r.n_windows for r in ok),
        dof=dof,
        note="; ".join(dict.fromkeys(r.note for r in ok if r.note)),
    )


@dataclass(frozen=True)
class Asymmetry:
    """Half the difference of the two directions' force (SI): F_c here, F_s in breakaway.

    F_c : float, N            the mean of both directions
    asym : float, N           (F(+x) - F(-x)) / 2
    ci : (float, float), N    95 % interval of asym
    """

    @property
    def significant(self) -> bool:
        """Does the 95 % interval exclude zero?"""
        return self.ci[0] > 0 or self.ci[1] < 0

    F_c: float
    asym: float
    ci: tuple[float, float]

    def to_dict(self) -> dict:
        return {"F_c": self.F_c, "asym": self.asym, "ci": list(self.ci)}

    @staticmethod
    def units() -> dict[str, str]:
        return {"F_c": "N", "asym": "N", "ci": "N"}


def asymmetry(pos: Runaway | None, neg: Runaway | None) -> Asymmetry | None:
    """The direction asymmetry of F_c with its interval (None without both directions).

    The corners of the v_s and k_f ranges shift both directions alike, so the asymmetry is
    taken at each corner and at the project's values; its interval is their union widened
    by the statistical part.

    Parameters
    ----------
    pos, neg : Runaway | None
        The combined run-aways towards +x and towards -x (:func:`combine`).

    Returns
    -------
    Asymmetry | None
        The mean F_c [N], the asymmetry (F_c(+x) - F_c(-x)) / 2 [N] and its 95 % interval
        [N]; None when either direction has no F_c.
    """
    if pos is None or neg is None or pos.F_c is None or neg.F_c is None:
        return None
    asym = 0.5 * (pos.F_c - neg.F_c)
    corners = tuple(0.5 * (pos.corners[i] - neg.corners[i]) for i in range(4))
    se = 0.5 * math.hypot(pos.stderr, neg.stderr)
    ci = _interval(asym, corners, se, min(pos.dof, neg.dof))
    return Asymmetry(F_c=0.5 * (pos.F_c + neg.F_c), asym=asym, ci=ci)
