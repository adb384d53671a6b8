"""What the command and the output of a step log show before any fit: the steps, the
reversals, the levels outside the valve's linear range, a PRBS-like input, a saturated
sensor and a start that is not at rest.

Decisions (where the paper is silent):

- A *step* is a change of the command by more than ``min_size`` (default: 2 % of the
  command's range and at least 8 robust standard deviations of the sample-to-sample
  change); changes on up to 3 consecutive samples are one step.
- A *reversal* is a step in the other direction than the step before it.
- A level is *outside the linear range* when it lies outside ``[u_lo, u_hi]`` (the
  valve's range, when the project's was identified), or when the data show a plateau:
  the settled output's slope between two neighbouring levels (of the same direction) is
  less than 3/4 of the steepest such slope (the valve saturated, or sits in its dead
  zone).
- The input is *PRBS-like* when it has more than 20 steps and their median hold is
  shorter than 3 time constants (no step settles: per-step fits mean nothing).
- The sensor is *saturated* when the output sits exactly at its extreme value for at
  least a quarter of a step's window while that step pushes it towards the extreme (a
  step away from it may wait out a dead time at the extreme: that is no saturation), or
  when it reaches a limit of the sensor's range given by the caller.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from epid.errors import DataError
from epid.identify.step.order import distinct, median

__all__ = [
    "Step", "find_steps", "level_text", "noise_level", "plateau_levels", "prbs_like",
    "start_drift",
]  # fmt: skip


@dataclass(frozen=True)
class Step:
    """One step found in the command.

    Attributes
    ----------
    index : int
        First sample at the new command level (0 when the log starts at the step).
    t : float, s
        Time of that sample (the command changes there, ZOH).
    t_end : float, s
        End of the step's window (the next step, or the end of the log).
    u_before, u_after : float, input unit
        Command levels either side.
    size : float, input unit
        ``u_after - u_before``.
    reversal : bool
        The step goes the other way than the step before it.
    du_effective : float, input unit
        The change of the play operator's state (``size`` less the loop width on a
        reversal; equal to ``size`` without hysteresis).
    outside : str
        Why the level after the step is outside the valve's linear range ("" if inside).
    """

    index: int
    t: float
    t_end: float
    u_before: float
    u_after: float
    size: float
    reversal: bool = False
    du_effective: float = float("nan")
    outside: str = ""

    @property
    def duration(self) -> float:
        """Data after the step, s."""
        return self.t_end - self.t

    def to_dict(self) -> dict:
        return {
            "t": self.t,
            "t_end": self.t_end,
            "u_before": self.u_before,
            "u_after": self.u_after,
            "size": self.size,
            "reversal": self.reversal,
            "du_effective": self.du_effective,
            "outside_linear_range": self.outside,
        }


def find_steps(
    t: np.ndarray, u: np.ndarray, min_size: float | None = None, u_rest: float | None = None
) -> list[Step]:
    """Steps in the command: start, size and window until the next step.

    Parameters
    ----------
    t : ndarray, s
        Sample times.
    u : ndarray
        The command.
    min_size : float
        Smallest change counted as a step (default: automatic, module docstring).
    u_rest : float
        The command before the log (``--u-before``): a step at the first sample when it
        differs from ``u[0]``.

    Returns
    -------
    list of Step
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if u.size < 3:
        return []
    d = np.diff(u)
    return _find_steps(t, u, min_size, d, np.flatnonzero(d != 0), u_rest)


def _find_steps(t, u, min_size, d, nzi, u_rest=None) -> list[Step]:
    """:func:`find_steps` given ``d = diff(u)`` and ``nzi``, where ``d != 0``."""
    levels = u[np.concatenate([[0], nzi + 1])]
    rest = None if u_rest is None or u_rest == u[0] else float(u_rest)
    rng = float(np.ptp(levels if rest is None else np.append(levels, rest)))
    if rng == 0.0:
        return []
    nz = d[nzi]
    noise = 1.4826 * median(np.abs(nz - median(nz))) if nz.size > 20 else 0.0
    if noise > 0 and nz.size < 0.2 * d.size:
        noise = 0.0  # a clean staircase: the few changes are the steps themselves
    thr = max(0.02 * rng, 8.0 * noise) if min_size is None else float(min_size)
    big = nzi[np.abs(nz) > thr] if thr >= 0 else np.flatnonzero(np.abs(d) > thr)
    steps: list[Step] = []
    n = u.size
    if rest is not None and abs(float(u[0]) - rest) > thr:
        nxt = int(big[0]) + 1 if big.size else n
        t_end = float(t[nxt]) if nxt < n else float(t[-1])
        steps.append(Step(0, float(t[0]), t_end, rest, float(u[0]), float(u[0]) - rest))
    if big.size == 0:
        return steps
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
    for i, (a, b) in enumerate(groups):
        idx = a + 1
        nxt = groups[i + 1][0] + 1 if i + 1 < len(groups) else n
        lo = max(0, a - 2) if noise > 0 else a
        before = median(u[max(0, lo - 20) : a + 1]) if noise > 0 else float(u[a])
        hi = min(nxt, b + 1 + 21)
        after = median(u[b + 1 : hi]) if noise > 0 else float(u[b + 1])
        t_end = float(t[nxt]) if nxt < n else float(t[-1])
        steps.append(Step(idx, float(t[idx]), t_end, before, after, after - before))
    return steps


def mark_reversals(steps: list[Step], width: float) -> list[Step]:
    """Flag the reversals and set each step's ``du_effective`` for a play of ``width``."""
    out = []
    prev = 0.0
    for i, s in enumerate(steps):
        rev = i > 0 and np.sign(s.size) != np.sign(prev)
        eff = s.size
        if rev and width > 0:
            eff = math.copysign(max(abs(s.size) - width, 0.0), s.size)
        out.append(dataclasses.replace(s, reversal=bool(rev), du_effective=eff))
        prev = s.size
    return out


def windows(steps: list[Step], t: np.ndarray) -> list[tuple[int, int]]:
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
        out.append((max(0, min(a, st.index - 1)), b))
    return out


def settled_levels(t: np.ndarray, y: np.ndarray, steps: list[Step]) -> np.ndarray:
    """The output's mean over the last fifth of each step's level (NaN if too short)."""
    out = np.full(len(steps), np.nan)
    for i, st in enumerate(steps):
        b = steps[i + 1].index if i + 1 < len(steps) else t.size
        a = int(np.searchsorted(t, st.t_end - 0.2 * st.duration))
        a = max(a, st.index)
        if b - a >= 3:
            out[i] = float(y[a:b].mean())
    return out


def plateau_levels(u_levels: np.ndarray, y_levels: np.ndarray) -> dict[int, str]:
    """Levels (indices) where the settled output stops following the command.

    Sorted by command, each secant slope between neighbouring levels is compared with the
    steepest one (a saturating valve is steepest on its linear part); from the top, and
    from the bottom, the levels whose secant to their inner neighbour is below 3/4 of the
    steepest are a plateau (saturation, dead zone). Returns index -> reason. Needs at
    least 3 distinct levels with a settled output. (The 3/4 was set on the saturating
    valve of tests/test_fit_step_files.py, 0.70 there, and checked not to flag the
    shipped staircase, whose secants agree within 1 %.)

    Parameters
    ----------
    u_levels : numpy.ndarray
        The command of each level (input unit); NaN: skipped.
    y_levels : numpy.ndarray
        The settled output at each level (output unit); NaN: not settled.

    Returns
    -------
    dict[int, str]
        Index into ``u_levels`` -> the reason (``"output plateau above ..."`` or
        ``"... below ..."``); empty when none, or with fewer than 3 distinct settled levels.
    """
    ok = np.isfinite(y_levels)
    uu = np.asarray(u_levels, dtype=float)
    levels = distinct(uu[ok])
    if levels.size < 3:
        return {}
    ymean = np.array([y_levels[ok][uu[ok] == v].mean() for v in levels])
    slopes = np.diff(ymean) / np.diff(levels)
    ref = float(slopes[np.argmax(np.abs(slopes))])
    if ref == 0.0:
        return {}
    rel = slopes / ref
    out: dict[int, str] = {}
    hi = levels.size  # levels[hi:] are a plateau at the top
    while hi >= 3 and rel[hi - 2] < 0.75:
        hi -= 1
    lo = 0  # levels[:lo] are a plateau at the bottom
    while lo <= hi - 3 and rel[lo] < 0.75:
        lo += 1
    for i, v in enumerate(uu):
        if not np.isfinite(v):
            continue
        if hi < levels.size and v >= levels[hi]:
            out[i] = f"output plateau above {levels[hi - 1]:.4g}"
        elif lo > 0 and v <= levels[lo - 1]:
            out[i] = f"output plateau below {levels[lo]:.4g}"
    return out


def prbs_like(steps: list[Step], T: float) -> bool:
    """More than 20 steps whose median hold is shorter than 3 time constants.

    Parameters
    ----------
    steps : list[Step]
        The command's steps.
    T : float, s
        The time constant.

    Returns
    -------
    bool
        True for a PRBS-like command (many short holds).
    """
    if len(steps) <= 20:
        return False
    return median([s.duration for s in steps]) < 3.0 * T


def level_text(value: float, names: dict[str, str], digits: int = 4) -> str:
    """An output value for a message, in the engineering unit of ``names["y_unit"]`` (the
    output's SI unit, e.g. Pa -> MPa: a transducer-voltage column is fitted in Pa), or
    bare when the unit is not known.

    Parameters
    ----------
    value : float
        The output value, in its SI unit.
    names : dict[str, str]
        The messages' names; ``"y_unit"`` is the output's SI unit (missing or empty: none).
    digits : int
        Significant digits.

    Returns
    -------
    str
        The value with its engineering unit (``"0.35 MPa"``), or the bare number.
    """
    from epid.units import to_display

    unit = names.get("y_unit", "")
    if not unit:
        return f"{value:.{digits}g}"
    v, shown = to_display(value, unit)
    return f"{v:.{digits}g} {shown}"


def noise_level(y: np.ndarray) -> float:
    """The white-noise standard deviation of ``y`` from its first differences (robust).

    Parameters
    ----------
    y : numpy.ndarray
        The samples (any unit).

    Returns
    -------
    float
        1.4826 * the median absolute deviation of the differences / sqrt(2), in the unit of
        ``y``; 0 for fewer than 3 samples.
    """
    if y.size < 3:
        return 0.0
    d = np.diff(y)
    return float(1.4826 * median(np.abs(d - median(d))) / math.sqrt(2.0))


def start_drift(t: np.ndarray, y: np.ndarray, steps: list[Step], noise: float) -> float | None:
    """How far the output moves before the first step, when that is more than noise.

    The first and last quarter of the samples before the first step (at least 40) are
    compared; a change of more than 4 standard errors of their difference (from the
    noise level), 3 times the noise and 2 % of the output's range is returned (output
    units), else None.

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times (not used).
    y : numpy.ndarray
        The output (output unit).
    steps : list[Step]
        The command's steps (the first one's index bounds the stretch).
    noise : float
        The output's noise standard deviation (:func:`noise_level`, output unit).

    Returns
    -------
    float | None
        The mean of the last quarter less that of the first (output unit); None when it is
        within the noise, or fewer than 40 samples precede the first step.
    """
    if not steps or steps[0].index < 40:
        return None
    k = steps[0].index
    q = k // 4
    d = float(y[k - q : k].mean() - y[:q].mean())
    se = noise * math.sqrt(2.0 / q)
    if abs(d) > 4.0 * se and abs(d) > 3.0 * noise and abs(d) > 0.02 * float(np.ptp(y)):
        return d
    return None


def check_saturation(
    t: np.ndarray,
    y: np.ndarray,
    steps: list[Step],
    names: dict[str, str],
    sign: float,
    sensor_range: tuple[float, float] | None = None,
) -> None:
    """A DataError when the output is clipped (module docstring); ``sign`` is the sign
    of the gain (the direction a rising command pushes the output)."""
    if sensor_range is not None:
        lo, hi = sensor_range
        for st, (_, b) in zip(steps, windows(steps, t), strict=True):
            seg = y[st.index : b]
            at = (seg >= hi) | (seg <= lo)
            if seg.size and at.mean() >= 0.25:
                raise DataError(
                    f"the {names['y']} reaches the sensor's range {level_text(lo, names, 6)} "
                    f".. {level_text(hi, names, 6)} after the step at t = {st.t:g} s for "
                    f"{100 * at.mean():.0f} % of that step: the sensor is saturated; record "
                    "again with commands that keep the output inside it"
                )
        return
    ends = ((float(np.max(y)), "maximum", 1.0), (float(np.min(y)), "minimum", -1.0))
    for extreme, word, towards in ends:
        flat = [st for st in steps if y[st.index] == extreme and np.sign(st.size) * sign == towards]
        if not flat:
            continue  # no step pushes into the extreme (the usual case: no pass over y)
        at = y == extreme
        if at.sum() < 5:
            continue
        for st in flat:
            k = st.index
            rest = at[k:]
            j = int(np.argmin(rest)) if not rest.all() else rest.size
            flat_end = float(t[k + j - 1]) if j > 0 else st.t
            if flat_end - st.t >= 0.25 * st.duration:
                raise DataError(
                    f"the {names['y']} stays at its {word} {level_text(extreme, names, 6)} "
                    f"from the step at t = {st.t:g} s until t = {flat_end:g} s while the "
                    f"{names['u']} pushes it "
                    "further: the sensor or its ADC is saturated; record again with commands "
                    "that keep the output inside the sensor's range"
                )
