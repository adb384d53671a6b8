"""Stability margins of the I-PD position loop, continuous and sampled.

Where the loop is broken
------------------------
The I-PD of Figure 4 has two paths from the measurement: the integral acts on the error
``r - y``, the proportional and derivative parts on ``-y`` alone. Both end in the one valve
command ``u``, so the loop is broken there, at the plant input, where the uncertain
parts of the plant act (the valve gain K_p, its dead time)::

    L(s) = C(s) K_m G_p(s),   C(s) = K_R (1 + 1/(T_1 s) + T_D s / (1 + T_f s)),  T_f = T_D/N

``C`` is the whole feedback path from ``y`` to ``u``; the set point's path (the integral
alone, the prefilter of the paper's Eq. 12) lies outside the loop and does not change the
margins. Breaking at the measurement ``y`` gives the same ``L`` (one loop, one input, one
output). Breaking the integral path alone, with the P-D loop closed, would give
``K_R/(T_1 s) G/(1 + K_R (1 + T_D s/(1 + T_f s)) G)``: 12.5 dB and 68.9 deg for the paper's
unloaded design, much larger, but those are margins against an error in the integral gain
only, not against the valve's gain or delay; epid does not report them.

The continuous loop (no sampling, no delay) includes the derivative filter, as the discrete
law runs it; for the paper's unloaded design it gives the 34.0 deg and 20.5 dB that issue
13 quotes. The sampled loop is the discrete law of :mod:`epid.tuning` (backward rectangle
integral, backward-Euler filtered derivative) around the zero-order-hold discretisation of
``K_m G_p(s) e^{-theta s}`` with the valve's dead time ``theta`` (:func:`zoh_plant`)::

    L(z) = C(z) G_theta(z),   C(z) = c_i z/(z - 1) + K_R + c_d (z - 1)/(z - a_d)

Margins (:func:`margins`)
-------------------------
From the frequency response on a dense logarithmic grid (up to the Nyquist frequency
pi/T for the sampled loop), every crossing refined by Brent's method:

- gain crossovers ``|L| = 1``: the phase margin is ``180 deg + arg L`` there (the smallest
  over the crossovers), ``crossover_frequency`` its frequency;
- phase crossovers ``arg L = -180 deg (mod 360)``: the loop gain may be multiplied by any
  factor between the nearest crossover values ``1/|L|`` below and above 1 (checked on the
  closed-loop poles) before the loop goes unstable. ``gain_margin`` is the upper factor;
  the loop has two integrators (plant and controller), so its phase starts at -180 deg and
  it is *conditionally stable*: ``lower_gain_margin`` is the factor below 1 at which it
  loses stability when the gain drops;
- the delay margin is ``min(PM_i / w_i)`` over the gain crossovers: the extra delay at the
  plant input that takes the phase margin to 0 (for the sampled loop, as MATLAB's
  ``allmargin`` defines it: exact for whole samples, the ZOH's aliasing aside otherwise).

A loop that is unstable as it stands has no gain or delay margins: ``stable`` is False,
they are None, the phase margin (negative) and crossover are still given, and
``stable_gain_range`` gives the gain factors (if any) that would make it stable.

Units: SI (rad, rad/s, s); gain factors are plain ratios (``gain_margin_db`` for 20 lg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from epid.tuning.loops import (
    continuous_loop,
    delta_poles,
    inside_unit_circle,
    sampled_open_loop,
    sampled_open_loop_states,
    sampled_response,
    state_response,
    zoh_delta_states,
    zoh_plant,
    zoh_states,
)

__all__ = [
    "BREAK_POINT",
    "bode",
    "bode_of",
    "LoopMargins",
    "Margins",
    "continuous_loop",
    "frequency_response",
    "loop_margins",
    "margins",
    "delta_poles",
    "inside_unit_circle",
    "sampled_open_loop",
    "sampled_open_loop_states",
    "sampled_response",
    "sampled_margins",
    "state_margins",
    "state_response",
    "zoh_delta_states",
    "zoh_plant",
    "zoh_states",
]

BREAK_POINT = "valve command u (plant input)"

_GRID = 6000  # points of the frequency grid
_SPAN = 1e4  # the grid spans the loop's corner frequencies by this factor each way


# ------------------------------------------------------------ frequency responses


def frequency_response(
    num: np.ndarray, den: np.ndarray, w: np.ndarray, T: float | None = None
) -> np.ndarray:  # noqa: E501
    """L at the frequencies ``w`` [rad/s]: ``s = j w``, or ``z = e^{j w T}`` when T is given.

    Parameters
    ----------
    num, den : ndarray
        The transfer function, descending powers of s (of z when T is given).
    w : ndarray, rad/s
        Frequencies.
    T : float | None, s
        Sampling time of a discrete loop; None for a continuous one.

    Returns
    -------
    ndarray of complex
        ``num/den`` at each ``w``.
    """
    x = 1j * np.asarray(w, dtype=float)
    if T is not None:
        x = np.exp(x * T)
    return np.polyval(num, x) / np.polyval(den, x)


def _integrators(num: np.ndarray, den: np.ndarray, T: float | None) -> int:
    """Poles at s = 0 (z = 1) minus zeros there."""
    at = 0.0 if T is None else 1.0

    def count(p: np.ndarray) -> int:
        r = np.roots(p)
        return int(np.sum(np.abs(r - at) < 1e-6 * max(1.0, float(np.abs(r).max(initial=1.0)))))

    return count(den) - count(num)


def bode(
    num: np.ndarray, den: np.ndarray, w: np.ndarray, T: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Magnitude [dB] and phase [deg] of L at ``w`` [rad/s]; the phase is unwrapped and
    starts on the branch of its low-frequency asymptote (-90 deg per integrator).

    Parameters
    ----------
    num, den : ndarray
        The open loop, descending powers of s (of z when T is given).
    w : ndarray, rad/s
        Frequencies, increasing (the phase is unwrapped along them).
    T : float | None, s
        Sampling time of a discrete loop; None for a continuous one.

    Returns
    -------
    (magnitude, phase) : ndarray
        ``20 lg |L|`` [dB] and the phase [deg] at each ``w``.
    """
    resp = frequency_response(num, den, w, T)
    n = _integrators(np.asarray(num, float), np.asarray(den, float), T)
    return bode_of(resp, n)


def bode_of(resp: np.ndarray, integrators: int) -> tuple[np.ndarray, np.ndarray]:
    """Magnitude [dB] and phase [deg] of the response ``resp``, the phase unwrapped and
    started on the branch of -90 deg per integrator (the sampled loop of a tuning: 2).

    Parameters
    ----------
    resp : ndarray of complex
        A frequency response on an increasing frequency grid.
    integrators : int
        Poles at s = 0 (z = 1) minus zeros there: sets the branch of the first phase.

    Returns
    -------
    (magnitude, phase) : ndarray
        ``20 lg |resp|`` [dB] and the phase [deg].
    """
    phase = np.degrees(np.unwrap(np.angle(resp)))
    phase -= 360.0 * np.round((phase[0] + 90.0 * integrators) / 360.0)
    return 20.0 * np.log10(np.abs(resp)), phase


# --------------------------------------------------------------------------- margins


@dataclass(frozen=True)
class Margins:
    """Stability margins of one loop (module docstring; SI units).

    stable : bool                      the closed loop as it stands
    gain_margin : float | None         factor the loop gain may grow by (None: unbounded)
    gain_margin_frequency : float | None, rad/s   its phase crossover
    lower_gain_margin : float | None   factor (< 1) it may drop to (None: down to 0)
    lower_gain_margin_frequency : float | None, rad/s
    phase_margin : float | None, rad   at the crossover (negative: unstable)
    crossover_frequency : float | None, rad/s     gain crossover |L| = 1
    delay_margin : float | None, s     extra dead time at the plant input the loop bears
    stable_gain_range : tuple | None   for an unstable loop: gain factors that stabilise it
    sampling_time : float | None, s    None for the continuous loop
    """

    stable: bool
    gain_margin: float | None
    gain_margin_frequency: float | None
    lower_gain_margin: float | None
    lower_gain_margin_frequency: float | None
    phase_margin: float | None
    crossover_frequency: float | None
    delay_margin: float | None
    stable_gain_range: tuple[float, float] | None = None
    sampling_time: float | None = None

    @property
    def gain_margin_db(self) -> float | None:
        return None if self.gain_margin is None else 20.0 * math.log10(self.gain_margin)

    @property
    def lower_gain_margin_db(self) -> float | None:
        g = self.lower_gain_margin
        return None if g is None else 20.0 * math.log10(g)

    def to_dict(self) -> dict:
        return {
            "stable": self.stable,
            "gain_margin": self.gain_margin,
            "gain_margin_db": self.gain_margin_db,
            "gain_margin_frequency": self.gain_margin_frequency,
            "lower_gain_margin": self.lower_gain_margin,
            "lower_gain_margin_db": self.lower_gain_margin_db,
            "lower_gain_margin_frequency": self.lower_gain_margin_frequency,
            "phase_margin": self.phase_margin,
            "crossover_frequency": self.crossover_frequency,
            "delay_margin": self.delay_margin,
            "stable_gain_range": (
                None if self.stable_gain_range is None else list(self.stable_gain_range)
            ),
            "sampling_time": self.sampling_time,
        }

    @staticmethod
    def units() -> dict[str, str]:
        return {
            "gain_margin": "1", "gain_margin_db": "dB", "gain_margin_frequency": "rad/s",
            "lower_gain_margin": "1", "lower_gain_margin_db": "dB",
            "lower_gain_margin_frequency": "rad/s", "phase_margin": "rad",
            "crossover_frequency": "rad/s", "delay_margin": "s", "stable_gain_range": "1",
            "sampling_time": "s",
        }  # fmt: skip


def _stable(num: np.ndarray, den: np.ndarray, k: float, T: float | None) -> bool:
    poles = np.roots(np.polyadd(den, k * num))
    if T is None:
        return bool(np.all(poles.real < 0))
    return bool(np.all(np.abs(poles) < 1.0))


def _grid(mags: np.ndarray, T: float | None) -> np.ndarray:
    """Log-spaced frequencies spanning the corner frequencies ``mags`` [rad/s] (to Nyquist
    if T)."""
    mags = np.abs(np.asarray(mags, dtype=complex))
    mags = mags[mags > 1e-6 * max(1.0, mags.max(initial=1.0))]  # integrators (s = 0, z = 1) aside
    lo = (mags.min() if mags.size else 1.0) / _SPAN
    hi = (mags.max() if mags.size else 1.0) * _SPAN
    if T is not None:
        hi = math.pi / T * (1.0 - 1e-9)
        lo = min(lo, hi / _SPAN)
    return np.geomspace(lo, hi, _GRID)


def _corners(num: np.ndarray, den: np.ndarray, T: float | None) -> np.ndarray:
    """The poles and zeros of ``num/den`` as s-plane frequencies [rad/s]."""
    roots = np.concatenate([np.roots(num), np.roots(den)]).astype(complex)
    if T is not None:
        roots = np.log(roots[np.abs(roots) > 1e-12]) / T
    return roots


def _crossings(f, w: np.ndarray, values: np.ndarray, ok: np.ndarray) -> list[float]:  # noqa: ANN001
    """Frequencies where ``values`` changes sign between neighbours that are both ``ok``."""
    from scipy.optimize import brentq

    out = []
    idx = np.nonzero((np.sign(values[:-1]) != np.sign(values[1:])) & ok[:-1] & ok[1:])[0]
    for i in idx:
        out.append(float(brentq(f, w[i], w[i + 1], xtol=1e-12 * w[i], maxiter=200)))
    return out


def margins(num: np.ndarray, den: np.ndarray, T: float | None = None) -> Margins:
    """Gain, lower gain, phase and delay margins of the loop ``num/den`` (module docstring).

    Parameters
    ----------
    num, den : array_like
        The open loop L, descending powers of s (or of z when T is given).
    T : float | None, s
        Sampling time of a discrete loop; None for a continuous one.

    Returns
    -------
    Margins

    The sampled loop of a tuning is better held in state space (:func:`state_margins`):
    a polynomial in z has its roots crowded at z = 1 when T is short, and rooting it can put
    an integrator outside the unit circle.
    """
    num, den = np.atleast_1d(np.asarray(num, float)), np.atleast_1d(np.asarray(den, float))
    return _margins(
        lambda w: frequency_response(num, den, w, T),
        lambda k: _stable(num, den, k, T),
        _grid(_corners(num, den, T), T),
        T,
    )


def state_margins(
    F: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    T: float,
    response=None,  # noqa: ANN001
) -> Margins:
    """The margins of a sampled loop in the delta form (:func:`sampled_open_loop_states`).

    The frequency response is ``C ((z - 1) I - F)^-1 B`` with ``z - 1 = expm1(j w T)``
    (or ``response(w)``, the same computed otherwise: :func:`sampled_response`), the
    closed loop with the gain scaled by k is stable when every ``lambda`` of ``F - k B C``
    has ``|1 + lambda| < 1`` (:func:`inside_unit_circle`): neither rounds z near 1, so a
    marginal integrator stays marginal and a slow pole inside (``lambda ~ -T/tau``) stays
    inside down to ``|lambda| ~ 1e-16 ||F||``. The grid spans the open and the closed
    loop's poles.

    Parameters
    ----------
    F, B, C : array_like
        The open loop in the delta form, shapes (n, n), (n, 1), (1, n).
    T : float, s
        Sampling time.
    response : callable | None
        ``response(w)`` [w in rad/s] -> the complex open-loop response at each ``w``; None:
        :func:`state_response` of ``F, B, C``.

    Returns
    -------
    Margins
        Gain factors, phase margin [rad], frequencies [rad/s], delay margin [s];
        ``sampling_time = T``.
    """
    F, B, C = (np.asarray(a, dtype=float) for a in (F, B, C))
    BC = B @ C
    lam = np.concatenate([delta_poles(F), delta_poles(F - BC)])
    return _margins(
        response or (lambda w: state_response(F, B, C, w, T)),
        lambda k: bool(np.all(inside_unit_circle(delta_poles(F - k * BC)))),
        _grid(np.log1p(lam[np.abs(1.0 + lam) > 1e-12].astype(complex)) / T, T),
        T,
    )


def _margins(response, stable_at, w: np.ndarray, T: float | None) -> Margins:  # noqa: ANN001
    """The margins from the frequency response ``response(w)`` (vectorised), the stability
    of the loop with its gain scaled by k, ``stable_at(k)``, and the grid ``w``."""

    def L(x: float) -> complex:
        return complex(response(np.array([x]))[0])

    resp = response(w)
    logmag = np.log(np.abs(resp))
    gain_x = _crossings(lambda x: math.log(abs(L(x))), w, logmag, np.ones(w.size, bool))
    # arg(-L) = 0 at a phase crossover; away from 0 it wraps at +/-pi (not a crossing)
    arg = np.angle(-resp)
    phase_x = _crossings(lambda x: float(np.angle(-L(x))), w, arg, np.abs(arg) < 0.5 * math.pi)

    stable = stable_at(1.0)
    factors = sorted({1.0 / abs(L(x)) for x in phase_x})
    freq_of = {1.0 / abs(L(x)): x for x in phase_x}
    # stability only changes at these factors: test between them
    edges = [0.0, *factors, math.inf]
    intervals = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        mid = 2.0 * a if math.isinf(b) else (0.5 * b if a == 0.0 else math.sqrt(a * b))
        if mid > 0 and stable_at(mid):
            intervals.append((a, b))
    pm_list = []
    for x in gain_x:
        ph = float(np.angle(L(x)))  # (-pi, pi]
        pm_list.append((ph + math.pi if ph <= 0 else ph - math.pi, x))
    pm, wc = min(pm_list, default=(None, None), key=lambda p: p[0])
    if not stable:
        near = min(intervals, key=_log_distance_to_one, default=None)
        return Margins(False, None, None, None, None, pm, wc, None, near, T)
    inside = [ab for ab in intervals if ab[0] <= 1.0 <= ab[1]]
    if inside:
        lo, hi = inside[0]
    else:  # stable at 1 between factors as close to it as roundoff (|L| = 1 at a phase
        # crossover): the margins are the factors around 1, about 0 dB either way
        lo = max((f for f in factors if f <= 1.0), default=0.0)
        hi = min((f for f in factors if f >= 1.0), default=math.inf)
    gm = None if math.isinf(hi) else hi
    lgm = None if lo == 0.0 else lo
    dm = min((p / x for p, x in pm_list if p > 0), default=None)
    return Margins(
        stable=True,
        gain_margin=gm,
        gain_margin_frequency=None if gm is None else freq_of[gm],
        lower_gain_margin=lgm,
        lower_gain_margin_frequency=None if lgm is None else freq_of[lgm],
        phase_margin=pm,
        crossover_frequency=wc,
        delay_margin=dm,
        sampling_time=T,
    )


def _log_distance_to_one(ab: tuple[float, float]) -> float:
    """How far the gain interval (a, b) lies from the factor 1, in |log|."""
    a, b = ab
    return math.log(a) if a >= 1.0 else (-math.log(b) if b <= 1.0 else 0.0)


@dataclass(frozen=True)
class LoopMargins:
    """The margins of the continuous and of the sampled loop of one tuning.

    continuous : Margins   no sampling, no delay, derivative filter N
    sampled : Margins      the discrete law at T, ZOH, the valve's dead time
    dead_time : float, s   theta of the sampled loop
    """

    continuous: Margins
    sampled: Margins
    dead_time: float
    break_point: str = BREAK_POINT

    def to_dict(self) -> dict:
        return {
            "break_point": self.break_point,
            "dead_time": self.dead_time,
            "continuous": self.continuous.to_dict(),
            "sampled": self.sampled.to_dict(),
        }

    @staticmethod
    def units() -> dict[str, str]:
        u = {"dead_time": "s"}
        for loop in ("continuous", "sampled"):
            u.update({f"{loop}.{k}": v for k, v in Margins.units().items()})
        return u


def loop_margins(plant, K_R: float, T_1: float, T_D: float, law, dead_time: float) -> LoopMargins:  # noqa: ANN001, E501
    """The margins of the continuous loop and of the sampled loop (``law`` at its T).

    Parameters
    ----------
    plant : epid.tuning.PlantModel
    K_R : float, V/V; T_1, T_D : float, s
        The gains.
    law : epid.tuning.DiscreteIPD
        The discrete law (its T, N, coefficients).
    dead_time : float, s
        The valve's dead time in the sampled loop.

    Returns
    -------
    LoopMargins
        The continuous loop's margins (filter N, no sampling, no delay), the sampled
        loop's (:func:`sampled_margins`) and ``dead_time``.
    """
    cont = margins(*continuous_loop(plant, K_R, T_1, T_D, law.N))
    return LoopMargins(cont, sampled_margins(plant, law, dead_time), float(dead_time))


def sampled_margins(plant, law, dead_time: float) -> Margins:  # noqa: ANN001
    """The sampled loop's margins (those of :func:`loop_margins`): the law ``law`` at its T
    around the ZOH plant with the dead time ``dead_time`` [s].

    Parameters
    ----------
    plant : epid.tuning.PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m].
    law : epid.tuning.DiscreteIPD
        The discrete law: its sampling time T [s], K_R, c_i, c_d [V/V], a_d, T_f [s].
    dead_time : float, s
        The valve's dead time theta (>= 0).

    Returns
    -------
    Margins
        As :func:`state_margins`, ``sampling_time = law.T``.
    """
    return state_margins(
        *sampled_open_loop_states(plant, law, dead_time),
        T=law.T,
        response=lambda w: sampled_response(plant, law, dead_time, w),
    )
