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
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from epid.errors import DataError, EpidWarning, FitError

MIN_POINTS = 3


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

    clip = _clipped(u, p)
    n_clipped = int(clip.sum())
    if n_clipped:
        level = float(u[clip][0])
        warnings.warn(
            f"{name}: the transducer voltage is flat at {level:.4g} V for {n_clipped} points "
            f"whose reference pressures span {np.ptp(p[clip]) / 1e6:.4g} MPa: the transducer "
            "(or its A/D input) is saturated there. Those points are left out; record the "
            "calibration within the transducer's range",
            EpidWarning,
            stacklevel=2,
        )
        u, p = u[~clip], p[~clip]
        if u.size < MIN_POINTS or np.unique(p).size < 2:
            raise DataError(
                f"{name}: only {u.size} point(s) on {np.unique(p).size} pressure level(s) "
                "remain below the saturated voltage; record 3 or more reference pressures "
                "inside the transducer's range"
            )

    # classical calibration: u_p = a p_ref + b, then invert (module docstring)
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
    top = float(np.max(np.abs(p)))
    if fs < 0.2 * top:
        warnings.warn(
            f"{name}: the reference pressures span only {fs / 1e6:.4g} MPa "
            f"({p.min() / 1e6:.4g} to {p.max() / 1e6:.4g} MPa), under 20 % of the largest; "
            "the line is extrapolated outside that band. Record reference pressures over the "
            "whole working range (e.g. 0 to 0.5 MPa)",
            EpidWarning,
            stacklevel=2,
        )
    for reason in implausible(gain, offset, p, p_supply):
        fix = f"columns swapped? try {swap_hint}" if swap_hint else "columns swapped?"
        warnings.warn(f"{name}: {reason}; {fix}", EpidWarning, stacklevel=2)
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
    )
