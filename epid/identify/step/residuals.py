"""Residual analysis and validation of a step fit, as MATLAB's ``resid`` and ``compare``.

Whiteness (``resid``)
---------------------
The normalised autocorrelation of the joint fit's residual ``r = y - yhat`` (the samples
fitted, in log order; a level left out of the linear range is simply skipped) at lags
1..``LAGS`` samples, ``rho_k = sum r_i r_(i+k) / sum r_i^2`` (mean removed; a log of more
than ``MAX_N`` = 262,144 fitted samples: its middle ``MAX_N``, and N is that), with the
99 % band ``+- 2.58 / sqrt(N)`` that white residuals stay inside (MATLAB ``resid``'s
default band). The verdict is the Ljung-Box statistic ``Q = N (N + 2) sum_k rho_k^2 /
(N - k)`` over those lags against chi-square with ``LAGS`` degrees of freedom (no
parameters subtracted: the model is output-error, not an ARMA model of the noise), at the
same 1 % level: "white" when ``p >= 0.01``, else "correlated". The share of lags outside
the band is reported beside it (white residuals leave about 1 % of the lags out).

What "correlated" means here (the decision). E/P valve chatter is band-limited noise of
tens of Hz, so the residuals of a good fit to a real valve log are correlated (the
shipped ``data/step.csv``'s are). That is not a failed fit: the estimates are still least
squares, and the standard errors then come from batch means (:mod:`.uncertainty`), which
the CLI says beside the verdict; it raises no warning. Correlation from a wrong model (not
first order, the valve outside its linear range) shows as structure after each step in
the residual plot (``--plot``) and a lower fit %; the verdict alone cannot tell the two
apart, so the CLI names both.

Validation (``compare``)
------------------------
:func:`validate` simulates the identified model on another log's command and compares it
with that log's output: fit % is ``100 (1 - ||y - yhat|| / ||y - mean(y)||)`` (README,
"Definitions of the metrics"). Nothing is taken from the other log's output: the model
starts at rest at its own equilibrium for the other log's first command,
``y0 + K_p (z_0' - z_0)`` (``z`` the play state, ``z_0`` the fitted log's rest state), so
an offset between the logs counts against the fit, as a change of the plant would. The
other log must start at rest (as the fitted one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["LAGS", "Validation", "Whiteness", "validate", "whiteness"]

#: Lags of the autocorrelation (samples), MATLAB ``resid``'s default.
LAGS = 25
#: The two-sided 99 % normal quantile of the band.
Z99 = 2.5758293035489004
#: The level of the verdict.
ALPHA = 0.01
#: At most this many residual samples (the middle of a longer log) enter the figures:
#: 25 lags of 1,000,000 samples took 25 ms, a 6 % of fit-step on such a log.
MAX_N = 262144


@dataclass(frozen=True)
class Whiteness:
    """The residual's autocorrelation and the whiteness verdict.

    Attributes
    ----------
    acf : tuple of float
        Normalised autocorrelation at lags 1..len(acf) samples.
    lag_time : float, s
        One lag (the sample time; the median interval of an uneven log).
    band : float
        Half-width of the 99 % band, 2.58 / sqrt(n).
    outside : int
        Lags outside the band.
    ljung_box : float
        Ljung-Box Q over the lags.
    p_value : float
        P(chi2(len(acf)) > Q).
    n : int
        Residual samples used (at most ``MAX_N``, the middle of a longer log).
    white : bool
        ``p_value >= 0.01``.
    """

    acf: tuple[float, ...]
    lag_time: float
    band: float
    outside: int
    ljung_box: float
    p_value: float
    n: int
    white: bool

    @property
    def share_outside(self) -> float:
        return self.outside / max(len(self.acf), 1)

    @property
    def verdict(self) -> str:
        """The verdict and its figures, e.g. "white (0 of 25 lags outside the 99 % band,
        Ljung-Box p = 0.41)"."""
        k = len(self.acf)
        p = "p < 1e-4" if self.p_value < 1e-4 else f"p = {self.p_value:.2g}"
        figs = f"{self.outside} of {k} lags outside the 99 % band, Ljung-Box {p}"
        return f"{'white' if self.white else 'correlated'} ({figs})"

    def to_dict(self) -> dict[str, Any]:
        return {
            "lags": len(self.acf),
            "lag_time": self.lag_time,
            "acf": list(self.acf),
            "band": self.band,
            "outside": self.outside,
            "share_outside": self.share_outside,
            "ljung_box": self.ljung_box,
            "p_value": self.p_value,
            "n": self.n,
            "white": self.white,
            "verdict": "white" if self.white else "correlated",
        }

    @staticmethod
    def units(prefix: str = "residuals.") -> dict[str, str]:
        keys = {"lags": "1", "lag_time": "s", "acf": "1", "band": "1", "outside": "1",
                "share_outside": "1", "ljung_box": "1", "p_value": "1", "n": "1"}  # fmt: skip
        return {prefix + k: v for k, v in keys.items()}


def whiteness(r: np.ndarray, lag_time: float, lags: int = LAGS) -> Whiteness:
    """The autocorrelation of the residual ``r`` at lags 1..``lags`` and its verdict.

    Parameters
    ----------
    r : numpy.ndarray
        The residual (output unit); a log longer than ``MAX_N`` is judged on its middle.
    lag_time : float, s
        One lag (the sample time; the median interval of an uneven log).
    lags : int
        Lags tested (at most a quarter of the samples, at least 1).

    Returns
    -------
    Whiteness
        The autocorrelation, the 99 % band, the lags outside it, Ljung-Box Q and its
        p-value; white when p >= 0.01.
    """
    from epid.identify.step.varpro import dot

    r = np.asarray(r, dtype=float)
    if r.size > MAX_N:  # a long log: its middle (speed; the band is that segment's)
        a = (r.size - MAX_N) // 2
        r = r[a : a + MAX_N]
    n = r.size
    lags = max(1, min(lags, n // 4))
    v = r - r.mean()
    c0 = dot(v, v)
    if c0 <= 0.0:
        acf = np.zeros(lags)
    else:
        acf = np.array([dot(v[:-k], v[k:]) / c0 for k in range(1, lags + 1)])
    band = Z99 / math.sqrt(n)
    k = np.arange(1, lags + 1)
    q = float(n * (n + 2) * np.sum(acf**2 / (n - k)))
    p = chi2_sf(q, lags)
    return Whiteness(
        acf=tuple(float(a) for a in acf),
        lag_time=float(lag_time),
        band=band,
        outside=int(np.sum(np.abs(acf) > band)),
        ljung_box=q,
        p_value=p,
        n=n,
        white=p >= ALPHA,
    )


def chi2_sf(x: float, k: int) -> float:
    """P(chi2(k) > x) for an integer k >= 1, in closed form (no scipy in this package):
    a Poisson sum for even k, the normal tail plus a finite sum for odd k; terms in logs,
    so a large x gives 0, not an overflow."""
    if x <= 0.0:
        return 1.0
    half = 0.5 * x
    if k % 2 == 0:
        terms = [-half + j * math.log(half) - math.lgamma(j + 1) for j in range(k // 2)]
        return min(1.0, sum(math.exp(a) for a in terms))
    s = math.erfc(math.sqrt(half))
    # sqrt(2x/pi) e^(-x/2) sum_(j=1)^((k-1)/2) x^(j-1) / (1 3 5 ... (2j-1))
    log_c = 0.5 * math.log(2.0 * x / math.pi) - half
    log_odd = 0.0
    for j in range(1, (k - 1) // 2 + 1):
        log_odd += math.log(2 * j - 1)
        s += math.exp(log_c + (j - 1) * math.log(x) - log_odd)
    return min(1.0, s)


@dataclass(frozen=True)
class Validation:
    """The identified model on a log it was not fitted to (MATLAB ``compare``).

    Attributes
    ----------
    fit_percent : float, %
        NRMSE fit on the other log.
    rms : float
        Residual RMS (output unit).
    n : int
        Samples compared.
    initial_level : float
        The model's output at rest at the other log's first command (output unit).
    start_drift : float or None
        How far the other log's output moves before its first step when that is more than
        its noise (it did not start at rest, and the start-up counts against the fit),
        else None (output unit).
    command_range : (float, float), input unit
        The levels of the command the model was fitted on (the joint fit's steps).
    outside_share : float
        The share of the other log's samples whose command is outside that range: the
        linear lag extrapolates there (a valve's dead zone and saturation are not in it).
    """

    fit_percent: float
    rms: float
    n: int
    initial_level: float
    start_drift: float | None = None
    command_range: tuple[float, float] = (float("nan"), float("nan"))
    outside_share: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "fit_percent": self.fit_percent,
            "rms": self.rms,
            "n": self.n,
            "initial_level": self.initial_level,
            "start_drift": self.start_drift,
            "command_range": list(self.command_range),
            "outside_share": self.outside_share,
        }

    @staticmethod
    def units(y_unit: str = "Pa", u_unit: str = "V", prefix: str = "validation.") -> dict[str, str]:
        keys = {"fit_percent": "%", "rms": y_unit, "n": "1", "initial_level": y_unit,
                "start_drift": y_unit, "command_range": u_unit, "outside_share": "1"}  # fmt: skip
        return {prefix + k: v for k, v in keys.items()}


def simulate(result: Any, t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, float]:
    """The identified model's output on the command ``u`` (at rest at ``u[0]``) and its
    initial level."""
    from epid.identify.step.response import play_command, step_model

    w = result.play_width
    z = play_command(np.asarray(u, dtype=float), w, None)
    y0 = result.initial_level + result.K_p * (float(z[0]) - result.z_initial)
    y = step_model(t, u, result.T_p, result.K_p, result.dead_time, y0, w, z0=float(z[0]))
    return y, y0


def validate(result: Any, t: np.ndarray, u: np.ndarray, y: np.ndarray) -> Validation:
    """Fit % of the identified model (a :class:`.StepFitResult`) on another log.

    Parameters
    ----------
    result : StepFitResult
        The identified model.
    t : numpy.ndarray, s
        The other log's sample times.
    u : numpy.ndarray
        Its command (input unit).
    y : numpy.ndarray
        Its output (output unit).

    Returns
    -------
    Validation
        Fit % and residual RMS, the model's initial level, the drift before the first step,
        the command range fitted on and the share of samples outside it.
    """
    from epid.identify.step import detection as det
    from epid.identify.step.uncertainty import fit_stats

    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    yhat, y0 = simulate(result, t, u)
    fp, rms = fit_stats(y, y - yhat)
    steps = det.find_steps(t, u)
    k = steps[0].index if steps else 0
    drift = det.start_drift(t, y, steps, det.noise_level(y[:k])) if k >= 40 else None
    kept = [s for s in result.all_steps if not s.outside] or list(result.all_steps)
    levels = [result.u_rest] + [s.u_after for s in kept]
    lo, hi = min(levels), max(levels)
    tol = 1e-9 * max(abs(lo), abs(hi), 1.0)
    share = float(np.mean((u < lo - tol) | (u > hi + tol))) if u.size else 0.0
    return Validation(
        fit_percent=fp, rms=rms, n=int(y.size), initial_level=float(y0), start_drift=drift,
        command_range=(float(lo), float(hi)), outside_share=share,
    )  # fmt: skip
