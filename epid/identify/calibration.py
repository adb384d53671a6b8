"""The pressure transducer line p = gain * u_p + offset (the paper's Figure 1b, Eq. 9).

A calibration log holds pairs of a reference pressure ``p_ref`` [Pa] (a dead-weight tester
or a reference gauge) and the transducer's output voltage ``u_p`` [V]. The line is fitted
by the classical calibration estimator: the reference is taken as exact and the voltage as
the noisy quantity, so the straight line ``u_p = a * p_ref + b`` is fitted by ordinary
least squares and inverted,

    gain = 1 / a,   offset = -b / a        (Eq. 9: p [MPa] = 0.248 u_p [V] - 0.273)

Regressing p on u_p instead would bias the gain towards zero by the voltage noise
(errors in the regressor); for a good transducer the two agree to many digits.
Standard errors of gain and offset come from the covariance of (a, b) by the delta method;
the 95 % intervals use Student's t with n - 2 degrees of freedom.

Checks: at least 3 points on at least 2 pressure levels; finite numbers; a transducer
that is clipped (the voltage flat at its largest or smallest value while the reference
pressure still changes) is reported with an :class:`~epid.errors.EpidWarning` and the
clipped points are left out of the fit; a narrow band of reference pressures (span under
20 % of the largest) and an implausible line (:func:`implausible`: falling, positive at
0 V, or reference pressures beyond the rig's supply: swapped columns?) are warned about,
with the options that swap the columns.

Outliers and plausibility
-------------------------
One bad point (a 0 V dropout, a reading taken before the pressure settled, a typo) pulls
the least-squares line far off: a dropout at 0.5 MPa among the 21 points of
``data/calibration.csv`` moved the gain by 72 % (R^2 0.25). So the points are first
checked against a robust line, the Theil-Sen line of ``u_p`` on ``p_ref`` (the median of
the slopes of all pairs; it tolerates up to 29 % bad points): a point further from it
than :data:`OUTLIER_FS` (5 %) of the reference span is an outlier, reported with its data
row and values (an :class:`~epid.errors.EpidWarning`) and left out of the least-squares
fit, as long as the outliers are a minority (at most a quarter of the points) and 3 points
on 2 levels remain. Without outliers the fit is exactly the least-squares fit above.

The calibration is then judged (:attr:`Calibration.problems`, empty when plausible): an
outlier, an R^2 of the points used under :data:`R2_MIN` (0.99), or a point of those used
further than :data:`MAX_DEV_FS` (5 %) of the span from the line. ``epid calibrate --save``
refuses an implausible calibration unless ``--force``. The thresholds: the shipped
calibration deviates by 0.04 % of the span at most (rms 0.025 %); single unaveraged samples
of the paper's transducers scatter by about 2.8 kPa (sigma at rest in ``data/ramp.csv``),
0.6 % of a 0.5 MPa span, so a point 5 % off is 9 sigma of even an unaveraged reading,
and R^2 < 0.99 means an rms scatter of about 3 % of the span (1 - R^2 ~ sigma^2 / var(p),
var(p) = 0.11 span^2 for levels spread evenly): both fail only at scatter 100 times the
shipped calibration's. They were chosen on ``data/calibration.csv`` with a dropout at
each of its 21 rows and validated on other data: 400 simulated calibrations with 2 mV
noise (none flagged), the NIST Norris calibration (certified line, none flagged) and a
point 10 % off at every level of Eq. 9 (all flagged).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from epid.errors import DataError, EpidWarning, FitError

MIN_POINTS = 3
OUTLIER_FS = 5.0  # %, a point further than this from the robust line is an outlier
MAX_DEV_FS = 5.0  # %, the largest deviation of the points used that is still plausible
R2_MIN = 0.99  # the smallest plausible R^2 of the points used
MAX_PAIRS = 50_000  # pairs of points whose slopes the robust line takes the median of


@dataclass(frozen=True)
class Outlier:
    """A calibration point left out of the fit: its data row (1-based, as read), its
    voltage [V] and reference pressure [Pa], and its distance from the robust line in %
    of the reference span."""

    row: int
    u_p: float
    p_ref: float
    deviation_fs_percent: float

    def to_dict(self) -> dict:
        return {
            "row": self.row,
            "u_p": self.u_p,
            "p_ref": self.p_ref,
            "deviation_fs_percent": self.deviation_fs_percent,
        }

    def describe(self) -> str:
        return (
            f"data row {self.row} (u_p = {self.u_p:.4g} V at p_ref = {self.p_ref / 1e6:.4g} MPa, "
            f"{self.deviation_fs_percent:.3g} % of the span off the line)"
        )


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`fit_calibration` (all SI).

    gain : float, Pa/V              slope of p = gain * u_p + offset
    offset : float, Pa              offset of the line
    stderr_gain : float, Pa/V       standard error of gain
    stderr_offset : float, Pa       standard error of offset
    ci_gain : (float, float), Pa/V  95 % interval of gain
    ci_offset : (float, float), Pa  95 % interval of offset
    r2 : float, 1                   coefficient of determination (squared correlation)
    full_scale : float, Pa          span of the reference pressures used (max - min)
    max_error_fs_percent : float, % largest |residual| in % of full_scale
    rms_error : float, Pa           root mean square of the residuals
    residuals : ndarray, Pa         p_ref - (gain * u_p + offset) per point used
    u_p, p_ref : ndarray, V / Pa    the points used in the fit
    n_points : int                  number of points used
    n_clipped : int                 points left out because the transducer was clipped
    outliers : tuple of Outlier     points left out as outliers (module docstring)
    problems : tuple of str         why the calibration is implausible (empty: plausible)
    """

    gain: float
    offset: float
    stderr_gain: float
    stderr_offset: float
    ci_gain: tuple[float, float]
    ci_offset: tuple[float, float]
    r2: float
    full_scale: float
    max_error_fs_percent: float
    rms_error: float
    residuals: np.ndarray = field(repr=False)
    u_p: np.ndarray = field(repr=False)
    p_ref: np.ndarray = field(repr=False)
    n_points: int = 0
    n_clipped: int = 0
    outliers: tuple[Outlier, ...] = ()
    problems: tuple[str, ...] = ()

    @property
    def plausible(self) -> bool:
        """No outlier, R^2 and the largest deviation within their thresholds."""
        return not self.problems

    def pressure(self, u_p: np.ndarray | float) -> np.ndarray | float:
        """The pressure [Pa] that this line gives for a transducer voltage [V]."""
        return self.gain * np.asarray(u_p, dtype=float) + self.offset

    def to_dict(self) -> dict:
        """JSON-ready result in SI units (see :meth:`units`)."""
        return {
            "gain": self.gain,
            "offset": self.offset,
            "stderr": {"gain": self.stderr_gain, "offset": self.stderr_offset},
            "ci95": {"gain": list(self.ci_gain), "offset": list(self.ci_offset)},
            "r2": self.r2,
            "full_scale": self.full_scale,
            "max_error_fs_percent": self.max_error_fs_percent,
            "rms_error": self.rms_error,
            "n_points": self.n_points,
            "n_clipped": self.n_clipped,
            "outliers": [o.to_dict() for o in self.outliers],
            "plausible": self.plausible,
            "problems": list(self.problems),
            "thresholds": {
                "r2_min": R2_MIN,
                "max_error_fs_percent": MAX_DEV_FS,
                "outlier_fs_percent": OUTLIER_FS,
            },
        }

    def units(self) -> dict[str, str]:
        """Unit of every numeric key of :meth:`to_dict` (nested keys as ``"a.b"``)."""
        return {
            "gain": "Pa/V",
            "offset": "Pa",
            "stderr.gain": "Pa/V",
            "stderr.offset": "Pa",
            "ci95.gain": "Pa/V",
            "ci95.offset": "Pa",
            "r2": "1",
            "full_scale": "Pa",
            "max_error_fs_percent": "%",
            "rms_error": "Pa",
            "n_points": "1",
            "n_clipped": "1",
            "outliers.row": "1",
            "outliers.u_p": "V",
            "outliers.p_ref": "Pa",
            "outliers.deviation_fs_percent": "%",
            "thresholds.r2_min": "1",
            "thresholds.max_error_fs_percent": "%",
            "thresholds.outlier_fs_percent": "%",
        }


def _line(x: np.ndarray, y: np.ndarray) -> tuple[float, float, np.ndarray]:
    """OLS of y = a x + b: (a, b, 2x2 covariance of (a, b))."""
    n = x.size
    xm, ym = x.mean(), y.mean()
    sxx = float(np.sum((x - xm) ** 2))
    a = float(np.sum((x - xm) * (y - ym)) / sxx)
    b = float(ym - a * xm)
    ssr = float(np.sum((y - a * x - b) ** 2))
    s2 = ssr / (n - 2)
    var_a = s2 / sxx
    var_b = s2 * (1.0 / n + xm * xm / sxx)
    cov_ab = -xm * s2 / sxx
    return a, b, np.array([[var_a, cov_ab], [cov_ab, var_b]])


def _clipped(u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Mask of points where the voltage sits flat at an extreme while the pressure moves.

    A point is on a flat extreme if its voltage is within 0.1 % of the voltage span of the
    largest (or smallest) voltage. The run is a clipped transducer if the pressures on it
    differ by so much that the line fitted to the other points would need a voltage change
    ten times that tolerance.
    """
    span_u = float(np.ptp(u))
    tol = 1e-3 * span_u
    mask = np.zeros(u.size, dtype=bool)
    for end in (u.max(), u.min()):
        on = np.abs(u - end) <= tol
        if on.sum() < 2 or np.ptp(p[on]) == 0:
            continue
        rest = ~on
        if np.unique(p[rest]).size < 2 or np.ptp(u[rest]) == 0:
            mask |= on  # nearly every point at one voltage, on several pressures
            continue
        pr, ur = p[rest], u[rest]
        with np.errstate(all="ignore"):  # slope [V/Pa] of the unclipped points
            a = np.sum((pr - pr.mean()) * (ur - ur.mean())) / np.sum((pr - pr.mean()) ** 2)
        if np.isfinite(a) and abs(a) * np.ptp(p[on]) > 10 * tol:
            mask |= on
    return mask


def _robust_deviation(u: np.ndarray, p: np.ndarray) -> np.ndarray | None:
    """Each point's distance [Pa] from the Theil-Sen line of u on p, in pressure
    (None when that line is flat or not finite). Over :data:`MAX_PAIRS` pairs (a long
    log), the slopes of that many pairs drawn at random (a fixed seed) stand for all."""
    n = u.size
    if n * (n - 1) // 2 <= MAX_PAIRS:
        i, j = np.triu_indices(n, 1)
    else:
        rng = np.random.default_rng(0)
        i, j = rng.integers(0, n, MAX_PAIRS), rng.integers(0, n, MAX_PAIRS)
    dp = p[j] - p[i]
    keep = dp != 0
    if not keep.any():
        return None
    with np.errstate(all="ignore"):
        a = float(np.median((u[j] - u[i])[keep] / dp[keep]))
        b = float(np.median(u - a * p))
        dev = p - (u - b) / a
    if a == 0 or not np.isfinite(dev).all():
        return None
    return dev


def _judge(r2: float, max_fs: float, outliers: tuple[Outlier, ...]) -> tuple[str, ...]:
    """Why the calibration is implausible (module docstring, "Outliers and plausibility")."""
    out = []
    if outliers:
        out.append(
            f"{len(outliers)} outlier(s) left out: " + "; ".join(o.describe() for o in outliers)
        )
    if r2 < R2_MIN:
        out.append(f"R^2 {r2:.4g} of the points used is under {R2_MIN:g}")
    if max_fs > MAX_DEV_FS:
        out.append(
            f"a point used is {max_fs:.3g} % of the span off the line (more than {MAX_DEV_FS:g} %)"
        )
    return tuple(out)


def implausible(
    gain: float, offset: float, p_ref: np.ndarray, p_supply: float | None = None
) -> list[str]:
    """Why a fitted transducer line is implausible (empty if it is not).

    - a falling line (gain < 0): a pressure transducer's voltage rises with the pressure;
    - a line that reads a clearly positive pressure at 0 V (more than 5 % of the reference
      span and 10 kPa): a transducer's output at zero pressure is 0 V or a live zero above
      it, so p(0 V) is at most about zero. Swapped columns give exactly this (the issue's
      p = 4.03 u + 1.10 MPa);
    - reference pressures above twice the supply pressure ``p_supply`` (+0.1 MPa): more
      than the rig can hold, a wrong unit or the voltages read as pressures.
    """
    out = []
    if gain < 0:
        out.append(
            f"the transducer voltage falls as the pressure rises (gain {gain / 1e6:.4g} MPa/V)"
        )
    span = float(np.ptp(p_ref))
    if offset > max(0.05 * span, 1e4):
        out.append(
            f"the line p = {gain / 1e6:.4g} u_p + {offset / 1e6:.4g} MPa reads "
            f"{offset / 1e6:.4g} MPa at 0 V, where a transducer reads zero pressure or less"
        )
    top = float(np.max(p_ref))
    if p_supply is not None and top > 2.0 * p_supply + 1e5:
        out.append(
            f"the reference pressures reach {top / 1e6:.4g} MPa, over twice the supply "
            f"pressure ([plant] p_s = {p_supply / 1e6:.4g} MPa): a wrong --pressure-unit, or "
            "voltages read as pressures"
        )
    return out


def fit_calibration(
    u_p: np.ndarray,
    p_ref: np.ndarray,
    *,
    name: str = "calibration",
    p_supply: float | None = None,
    swap_hint: str | None = None,
) -> Calibration:
    """Fit the transducer line p = gain * u_p + offset (Eq. 9) to calibration pairs.

    Parameters
    ----------
    u_p : array, V
        Transducer output voltages.
    p_ref : array, Pa
        Reference pressures, one per voltage (relative, as Eq. 9).
    name : str
        What to call the data in messages (the file name).
    p_supply : float or None, Pa
        The rig's supply pressure, for the plausibility check of the reference pressures.
    swap_hint : str or None
        The options that swap the two columns, named in the warning of an implausible
        line (:func:`implausible`).

    Returns
    -------
    Calibration

    Raises
    ------
    DataError
        Fewer than 3 points, a single pressure level, a single voltage, or non-finite values.
    """
    from scipy.special import stdtrit  # scipy.stats takes seconds to import

    u, p = _checked(u_p, p_ref, name)
    rows = np.arange(1, u.size + 1)  # the data row of each point, for messages
    u, p, rows, n_clipped = _without_clipped(u, p, rows, name)
    u, p, rows, outliers = _without_outliers(u, p, rows, name)
    gain, offset, se_gain, se_offset = _inverse_line(u, p, name)
    tq = float(stdtrit(u.size - 2, 0.975))  # u.size >= 3
    with np.errstate(all="ignore"):
        fitted = gain * u + offset
        res = p - fitted
        # R^2 = squared correlation of u_p and p_ref: the same for either regression
        # direction (and what a spreadsheet's trend line shows)
        r2 = float(np.corrcoef(u, p)[0, 1] ** 2)
    if not (np.isfinite(res).all() and np.isfinite([gain, offset, se_gain, se_offset, r2]).all()):
        raise FitError(
            f"{name}: the fitted line is not finite (numbers out of range); check the "
            "columns and their units"
        )
    fs = float(np.ptp(p))
    max_fs = 100.0 * float(np.max(np.abs(res))) / fs
    problems = _judge(r2, max_fs, outliers)
    _warn_after(name, p, gain, offset, p_supply, swap_hint, problems, len(outliers))
    return Calibration(
        gain=gain,
        offset=offset,
        stderr_gain=se_gain,
        stderr_offset=se_offset,
        ci_gain=(gain - tq * se_gain, gain + tq * se_gain),
        ci_offset=(offset - tq * se_offset, offset + tq * se_offset),
        r2=r2,
        full_scale=fs,
        max_error_fs_percent=max_fs,
        rms_error=float(np.sqrt(np.mean(res**2))),
        residuals=res,
        u_p=u,
        p_ref=p,
        n_points=int(u.size),
        n_clipped=n_clipped,
        outliers=outliers,
        problems=problems,
    )


def _checked(u_p, p_ref, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The pairs as float arrays; a DataError for pairs no line can be fitted to."""
    u = np.asarray(u_p, dtype=float).ravel()
    p = np.asarray(p_ref, dtype=float).ravel()
    if u.size != p.size:
        raise DataError(f"{name}: {u.size} voltages but {p.size} reference pressures")
    bad = ~(np.isfinite(u) & np.isfinite(p))
    if bad.any():
        raise DataError(
            f"{name}: {int(bad.sum())} point(s) are not finite numbers (first at point "
            f"{int(np.argmax(bad))}); remove or re-record them"
        )
    if u.size < MIN_POINTS:
        raise DataError(
            f"{name}: {u.size} calibration point(s); at least {MIN_POINTS} are needed. "
            "Record the transducer voltage at 3 or more reference pressures spread over "
            "the working range (e.g. 0, 0.1, ..., 0.5 MPa)"
        )
    if np.unique(p).size < 2:
        raise DataError(
            f"{name}: every point has the same reference pressure ({p[0] / 1e6:.4g} MPa), "
            "so no slope can be fitted. Record the voltage at 3 or more different reference "
            "pressures spread over the working range"
        )
    if np.ptp(u) == 0:
        raise DataError(
            f"{name}: the transducer voltage is {u[0]:.4g} V at every pressure; check the "
            "transducer's supply and wiring, and that the voltage column is the right one"
        )
    return u, p


def _without_clipped(u, p, rows, name: str):
    """The points without those of a saturated transducer (:func:`_clipped`), with a
    warning, and how many were left out."""
    clip = _clipped(u, p)
    n_clipped = int(clip.sum())
    if not n_clipped:
        return u, p, rows, 0
    level = float(u[clip][0])
    warnings.warn(
        f"{name}: the transducer voltage is flat at {level:.4g} V for {n_clipped} points "
        f"whose reference pressures span {np.ptp(p[clip]) / 1e6:.4g} MPa: the transducer "
        "(or its A/D input) is saturated there. Those points are left out; record the "
        "calibration within the transducer's range",
        EpidWarning,
        stacklevel=3,  # the caller of fit_calibration
    )
    u, p, rows = u[~clip], p[~clip], rows[~clip]
    if u.size < MIN_POINTS or np.unique(p).size < 2:
        raise DataError(
            f"{name}: only {u.size} point(s) on {np.unique(p).size} pressure level(s) "
            "remain below the saturated voltage; record 3 or more reference pressures "
            "inside the transducer's range"
        )
    return u, p, rows, n_clipped


def _without_outliers(u, p, rows, name: str):
    """The points without the outliers against the robust line (module docstring), when
    they are a minority, with a warning; and the outliers."""
    dev = _robust_deviation(u, p)
    if dev is None:
        return u, p, rows, ()
    far = np.abs(dev) > OUTLIER_FS / 100.0 * float(np.ptp(p))
    n_far = int(far.sum())
    rest = ~far
    if not (
        0 < n_far <= u.size // 4
        and rest.sum() >= MIN_POINTS
        and np.unique(p[rest]).size >= 2
        and np.ptp(u[rest]) > 0
    ):
        return u, p, rows, ()
    span = float(np.ptp(p))
    outliers = tuple(
        Outlier(int(rows[k]), float(u[k]), float(p[k]), 100.0 * abs(float(dev[k])) / span)
        for k in np.flatnonzero(far)
    )
    shown = "; ".join(o.describe() for o in outliers[:5])
    more = f" and {n_far - 5} more" if n_far > 5 else ""
    warnings.warn(
        f"{name}: {n_far} point(s) far off the line of the others, left out of the "
        f"fit: {shown}{more}; a dropout or a reading before the pressure settled? "
        "Check those rows and re-record them",
        EpidWarning,
        stacklevel=3,  # the caller of fit_calibration
    )
    return u[rest], p[rest], rows[rest], outliers


def _inverse_line(u, p, name: str) -> tuple[float, float, float, float]:
    """Classical calibration: u_p = a p_ref + b, then inverted (module docstring):
    (gain, offset, their standard errors by the delta method)."""
    with np.errstate(all="ignore"):
        sxx = float(np.sum((p - p.mean()) ** 2))
        a, b, cov = _line(p, u) if sxx > 0 and np.isfinite(sxx) else (0.0, 0.0, None)
    if a == 0 or not np.isfinite(a) or not np.isfinite(cov).all():
        raise FitError(
            f"{name}: no line can be fitted (the voltages or pressures do not vary, or their "
            "numbers are out of range); check the columns and their units"
        )
    a, b = np.float64(a), np.float64(b)  # out-of-range numbers give inf, checked below
    with np.errstate(all="ignore"):
        gain = float(1.0 / a)
        offset = float(-b / a)
        # delta method: d(gain)/d(a, b) = (-1/a^2, 0); d(offset)/d(a, b) = (b/a^2, -1/a)
        jg = np.array([-1.0 / a**2, 0.0])
        jo = np.array([b / a**2, -1.0 / a])
        se_gain = float(np.sqrt(max(jg @ cov @ jg, 0.0)))
        se_offset = float(np.sqrt(max(jo @ cov @ jo, 0.0)))
    return gain, offset, se_gain, se_offset


def _warn_after(name, p, gain, offset, p_supply, swap_hint, problems, n_outliers) -> None:
    """The warnings on the fitted line: a narrow band of pressures, an implausible line,
    points that scatter about it (the caller of fit_calibration is named)."""
    fs = float(np.ptp(p))
    top = float(np.max(np.abs(p)))
    if fs < 0.2 * top:
        warnings.warn(
            f"{name}: the reference pressures span only {fs / 1e6:.4g} MPa "
            f"({p.min() / 1e6:.4g} to {p.max() / 1e6:.4g} MPa), under 20 % of the largest; "
            "the line is extrapolated outside that band. Record reference pressures over the "
            "whole working range (e.g. 0 to 0.5 MPa)",
            EpidWarning,
            stacklevel=3,
        )
    for reason in implausible(gain, offset, p, p_supply):
        fix = f"columns swapped? try {swap_hint}" if swap_hint else "columns swapped?"
        warnings.warn(f"{name}: {reason}; {fix}", EpidWarning, stacklevel=3)
    scatter = [x for x in problems if not x.startswith(f"{n_outliers} outlier")]
    if scatter:
        warnings.warn(
            f"{name}: the points scatter about the line: {'; '.join(scatter)}; check the "
            "reference, that each reading settled, and the transducer",
            EpidWarning,
            stacklevel=3,
        )
