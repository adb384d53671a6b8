"""Tuning of the I-PD position controller by the damping optimum (paper, Eq. 10-16).

Plant (Eq. 10-11), from the command voltage u [V] to the piston position x [m]::

    G_p(s) = A K_p / (s (m s + k_f) (T_p s + 1)) = b0 / (s (1 + a1 s + a2 s^2))
    b0 = A K_p / k_f   [m/(V*s)],   a1 = m / k_f + T_p   [s],   a2 = m T_p / k_f   [s^2]

The controller works in volts of the position signal: ``y = K_m x`` and ``r = K_m x_ref``
(K_m = 20 V/m), so ``K_m`` is part of the loop gain and K_R is in V/V. The modified I-PD
(set-point on the integral only, Figure 4)::

    u = K_R [ (r - y) / (T_1 s) - y - T_D s y ]

gives the closed loop of Eq. 12 and its characteristic polynomial (Eq. 14, normalised so
that the constant term is 1)::

    A(s) = 1 + T_1 s + T_1 (1 + K_R K_m b0 T_D) / (K_R K_m b0) s^2
             + T_1 a1 / (K_R K_m b0) s^3 + T_1 a2 / (K_R K_m b0) s^4

Equating it with the damping-optimum polynomial (Eq. 13)::

    A(s) = 1 + T_e s + D2 T_e^2 s^2 + D2^2 D3 T_e^3 s^3 + D2^3 D3^2 D4 T_e^4 s^4

gives the gains of Eq. 15 (T_1 = T_e)::

    T_e = T_1 = a2 / (a1 D2 D3 D4)
    K_R = a1 / (K_m b0 T_e^2 D2^2 D3)
    T_D = D2 T_e (1 - D2 D3 T_e / a1)

Eq. 16, ``D4 = a2 / (K_R K_m b0 D2^3 D3^2 T_e^3)``, is a check rather than a design
equation: T_1 was computed with the chosen D4, so Eq. 16 returns the chosen D4 exactly
(to rounding) when the exact gains are used. We report it computed from the gains, and
also from the gains as printed (rounded) in the paper, where it is "around 0.5".

The prefilter. The I-PD equals a textbook PID ``K_R (1 + 1/(T_1 s) + T_D s)`` acting on
the error ``r_f - y`` with the set point filtered by::

    G_f(s) = 1 / (1 + T_1 s + T_1 T_D s^2)

The paper prints ``1/(1 + T_1 s + T_1 T_D s)``: the last term must be ``T_1 T_D s^2``
(multiply the PID out: ``K_R (T_1 T_D s^2 + T_1 s + 1) / (T_1 s)``). That is a typo in the
paper; the code uses s^2.

The paper's loaded gains. With m = m_p + m_L = 0.91 + 3.8 = 4.71 kg the equations give
K_R = 0.974, T_1 = 0.528 s, T_D = 0.110 s, within 1 % of the printed 0.98 / 0.525 / 0.109.
The printed values fit a moving mass of about 4.67 kg instead (each printed gain alone
gives 4.68, 4.67 and 4.65 kg; the least-squares fit of the three relative errors gives
4.674 kg, see :func:`mass_fitting_gains`), i.e. a load of about 3.76 kg. The Table 1 load of
3.98 kg (m = 4.89 kg) fits worse (0.938 / 0.542 / 0.111). The difference is in the
paper's numbers, not in the equations.

Parallel form. ``K_R (1 + 1/(T_1 s) + T_D s) = Kp + Ki/s + Kd s`` with
``Kp = K_R``, ``Ki = K_R / T_1``, ``Kd = K_R T_D``. :func:`damping_optimum_pid` designs a
parallel PID for a general plant ``n / den(s)`` with the same polynomial matching.

Discrete time (the law that :mod:`epid.controller` and the C export run at T)::

    e_k = r_k - y_k
    I_k = I_{k-1} + c_i e_k                      c_i = K_R T / T_1     (backward rectangle)
    D_k = a_d D_{k-1} - c_d (y_k - y_{k-1})      T_f = T_D / N,
                                                 a_d = T_f / (T_f + T),
                                                 c_d = K_R T_D / (T_f + T)   (backward Euler)
    u_k = I_k - K_R y_k + D_k

i.e. the derivative on the measurement through the first-order filter
``T_D s / (1 + T_D s / N)``, discretised by backward Euler (stable for every N and T).
The sampled loop is this law around the zero-order-hold discretisation of ``K_m G_p(s)``
(the DAC holds u for one period, no extra computation delay); with the valve's dead time
``theta`` (``[pressure] theta``, which fit-step identifies) the plant is that of
``K_m G_p(s) e^{-theta s}``. :func:`tune` gives the sampled step with and without it, and
the stability margins (:mod:`epid.margins`) of the continuous loop and of the sampled loop
with it. The sampled loop's poles (:func:`sampled_poles`) and margins are those of its
state space in the delta form (``z = 1 + lambda``), not the roots of its polynomial in z,
which crowd z = 1 when T is short against T_e. For the paper's unloaded design the dead
time matters: the sampled loop has 14 deg of phase margin without it and is unstable with
10 ms (-7.7 deg), while the loaded design keeps 33 deg.

Step-response metrics (:func:`step_metrics`) are defined here, for the linear loop and the
simulator alike, on a step from ``y0`` to ``y_final`` of size ``h = y_final - y0``:

- overshoot: ``max(0, max over the run of s (y - y_final)) / |h| * 100`` in %, where
  ``s = sign(h)``;
- t_100: first time ``y`` reaches ``y_final`` (100 %), linearly interpolated; None if it
  never passes ``y_final`` by more than ``1e-6 |h|`` (an aperiodic response creeps up to
  the final value, and the time of a 1e-12 crossing would be numerical noise); below that
  floor the overshoot is reported as 0;
- rise time: from the first crossing of 10 % to the first crossing of 90 % of ``h``,
  linearly interpolated between samples;
- settling time: the last time ``|y - y_final|`` exceeds 2 % of ``|h|`` (the end of the
  last excursion, interpolated), measured from the step; 0 if it never leaves the band.

python-control's ``step_info`` uses a band of 2 % of ``|y_final|`` (not of the step size)
and returns the first sample after the last excursion without interpolation; MATLAB's
``stepinfo`` also differs in its details (its band and its reference value). For a step from
0 and a fine time grid, ours and python-control's agree to the grid spacing.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from epid.errors import EpidWarning, UsageError
from epid.margins import LoopMargins
from epid.params import Project

#: Derivative filter: the D term is T_D s / (1 + T_D s / N). N = 20 rather than the usual
#: 10: at T = 0.01 s the sampled unloaded loop has a lightly damped pair near 40 rad/s whose
#: damping improves with N (largest |z| 0.957 at N = 10, 0.937 at N = 20; sampled-step
#: overshoot 1.3 % -> 0.4 %), while the noise gain K_R T_D / (T_f + T), bounded by
#: K_R T_D / T, grows only 17 %. The sampling, not N, limits the D bandwidth here.
DERIVATIVE_FILTER_N = 20.0

#: The most instants the predicted step of the sampled loop is computed at (every k-th
#: sample beyond; see _sampled_step).
STEP_POINTS = 20001

#: Warn when T > T_e / MIN_TE_OVER_T (at least 10 samples per equivalent time constant).
MIN_TE_OVER_T = 10.0

#: The paper's printed gains (Section "Controller design"): (K_R, T_1, T_D).
PAPER_GAINS = {False: (10.45, 0.138, 0.043), True: (0.98, 0.525, 0.109)}


# ------------------------------------------------------------------------------ plant


@dataclass(frozen=True)
class PlantModel:
    """The plant of Eq. 11 and the numbers it came from (SI).

    b0 : float, m/(V*s)   A K_p / k_f
    a1 : float, s         m / k_f + T_p
    a2 : float, s^2       m T_p / k_f
    m : float, kg         moving mass used
    K_m : float, V/m      position measuring gain (part of the loop gain)
    """

    b0: float
    a1: float
    a2: float
    m: float
    K_m: float


def plant_model(A: float, K_p: float, k_f: float, T_p: float, m: float, K_m: float) -> PlantModel:
    """Eq. 10-11: b0, a1, a2 from the physical parameters (SI: m^2, Pa/V, N*s/m, s, kg, V/m)."""
    for name, v in (("A", A), ("K_p", K_p), ("k_f", k_f), ("T_p", T_p), ("m", m), ("K_m", K_m)):
        if not (math.isfinite(v) and v > 0):
            raise UsageError(f"{name} = {v!r} must be a positive number for the plant of Eq. 10")
    return PlantModel(b0=A * K_p / k_f, a1=m / k_f + T_p, a2=m * T_p / k_f, m=m, K_m=K_m)


def plant_from_project(
    project: Project, loaded: bool, load_mass: float | None = None
) -> PlantModel:
    """The plant of Eq. 11 for the project; ``load_mass`` [kg] replaces m_L (implies loaded)."""
    pl = project.plant
    if load_mass is not None:
        if not (math.isfinite(load_mass) and load_mass >= 0):
            raise UsageError(f"--load-mass {load_mass!r} must be zero or a positive mass in kg")
        m = pl.m_p + load_mass
    else:
        m = project.moving_mass(loaded)
    return plant_model(pl.A, project.pressure.K_p, pl.k_f, project.pressure.T_p, m, pl.K_m)


# -------------------------------------------------------------------------- the design


def _check_ratios(D2: float, D3: float, D4: float) -> None:
    for name, d in (("D2", D2), ("D3", D3), ("D4", D4)):
        if not (math.isfinite(d) and 0.0 < d < 1.0):
            raise UsageError(
                f"characteristic ratio {name} = {d!r} is outside (0, 1); choose {name} "
                "between 0 and 1 (0.5 is the damping optimum, 0.37 for D2 is aperiodic)"
            )
    # Hurwitz test of Eq. 13 (4th order): c1 c2 c3 > c3^2 + c1^2 c4  <=>  D3 (D2 + D4) < 1
    if D3 * (D2 + D4) >= 1.0:
        raise UsageError(
            f"D3 * (D2 + D4) = {D3 * (D2 + D4):.3g} >= 1: the damping-optimum polynomial "
            "of Eq. 13 would be unstable; reduce D3 (or D2, D4)"
        )


def damping_optimum_gains(
    plant: PlantModel, D2: float = 0.37, D3: float = 0.5, D4: float = 0.5
) -> tuple[float, float, float]:
    """Eq. 15: (K_R [V/V], T_1 [s], T_D [s]) of the I-PD; T_e = T_1.

    Raises
    ------
    UsageError
        When a ratio is outside (0, 1), Eq. 13 is unstable, or T_D < 0 (which happens when
        D4 < a2 / a1^2); the message names the ratio to change.
    """
    _check_ratios(D2, D3, D4)
    b0, a1, a2, K_m = plant.b0, plant.a1, plant.a2, plant.K_m
    T_e = a2 / (a1 * D2 * D3 * D4)
    K_R = a1 / (K_m * b0 * T_e**2 * D2**2 * D3)
    T_D = D2 * T_e * (1.0 - D2 * D3 * T_e / a1)
    if T_D < 0:
        # D2 D3 T_e / a1 = a2 / (a1^2 D4) > 1
        raise UsageError(
            f"T_D = {T_D:.4g} s < 0: the design needs a negative derivative time; increase D4 "
            f"above a2/a1^2 = {a2 / a1**2:.3g} (it is {D4:g})"
        )
    if not (K_R > 0 and T_e > 0):  # cannot happen with a positive plant; kept as a guard
        raise UsageError(f"non-positive gain K_R = {K_R:.4g}, T_1 = {T_e:.4g}; change D2 or D3")
    return K_R, T_e, T_D


def d4_by_eq16(plant: PlantModel, K_R: float, T_e: float, D2: float, D3: float) -> float:
    """Eq. 16: D4 = a2 / (K_R K_m b0 D2^3 D3^2 T_e^3)."""
    return plant.a2 / (K_R * plant.K_m * plant.b0 * D2**3 * D3**2 * T_e**3)


def closed_loop_polynomial(plant: PlantModel, K_R: float, T_1: float, T_D: float) -> np.ndarray:
    """Eq. 14: coefficients of the characteristic polynomial, ascending powers, c0 = 1."""
    k = K_R * plant.K_m * plant.b0
    return np.array([1.0, T_1, T_1 * (1.0 + k * T_D) / k, T_1 * plant.a1 / k, T_1 * plant.a2 / k])


def damping_optimum_polynomial(T_e: float, D2: float, D3: float, D4: float) -> np.ndarray:
    """Eq. 13: coefficients, ascending powers of s."""
    return np.array([1.0, T_e, D2 * T_e**2, D2**2 * D3 * T_e**3, D2**3 * D3**2 * D4 * T_e**4])


def characteristic_ratios(coeffs: Sequence[float]) -> tuple[float, float, float, float]:
    """(T_e, D2, D3, D4) of a 4th-order polynomial, ascending: D_i = c_i c_(i-2) / c_(i-1)^2."""
    c = np.asarray(coeffs, dtype=float) / coeffs[0]
    return (
        float(c[1]),
        float(c[2] * c[0] / c[1] ** 2),
        float(c[3] * c[1] / c[2] ** 2),
        float(c[4] * c[2] / c[3] ** 2),
    )


def damping_optimum_pid(
    n: float, den: Sequence[float], D2: float, D3: float, D4: float
) -> tuple[float, float, float, float]:
    """A parallel PID ``Kp + Ki/s + Kd s`` by the damping optimum for ``n / den(s)``.

    ``den`` has degree 3 (descending powers, as numpy), so the loop is 4th order. The
    characteristic polynomial ``P(s) + n (Kd s^2 + Kp s + Ki)`` with ``P = s den(s)`` is
    divided by ``n Ki`` and matched with Eq. 13 term by term::

        T_e = p4 / (p3 D2 D3 D4)        Ki = p3 / (n D2^2 D3 T_e^3)
        Kd = (D2 T_e^2 n Ki - p2) / n   Kp = (T_e n Ki - p1) / n

    For the paper's plant (``n = K_m b0``, ``den = s (a2 s^2 + a1 s + 1)``, a double pole
    at 0 in ``P``) this gives Eq. 15 with ``Kp = K_R``, ``Ki = K_R/T_1``, ``Kd = K_R T_D``.

    Returns
    -------
    (Kp, Ki, Kd, T_e)
    """
    _check_ratios(D2, D3, D4)
    d = np.asarray(den, dtype=float)
    if d.shape != (4,):
        raise UsageError("den must have degree 3 (four coefficients, descending powers)")
    p4, p3, p2, p1 = d  # P(s) = s den(s) = p4 s^4 + p3 s^3 + p2 s^2 + p1 s
    T_e = p4 / (p3 * D2 * D3 * D4)
    Ki = p3 / (n * D2**2 * D3 * T_e**3)
    Kd = (D2 * T_e**2 * n * Ki - p2) / n
    Kp = (T_e * n * Ki - p1) / n
    return float(Kp), float(Ki), float(Kd), float(T_e)


def mass_fitting_gains(
    project: Project, gains: tuple[float, float, float], D2: float = 0.37
) -> float:
    """Moving mass [kg] whose Eq. 15 gains best fit ``gains`` (least squares, relative)."""
    from scipy.optimize import minimize_scalar

    pl = project.plant

    def cost(m: float) -> float:
        plant = plant_model(pl.A, project.pressure.K_p, pl.k_f, project.pressure.T_p, m, pl.K_m)
        g = damping_optimum_gains(plant, D2, 0.5, 0.5)
        return float(sum((gi / pi - 1.0) ** 2 for gi, pi in zip(g, gains, strict=True)))

    res = minimize_scalar(cost, bounds=(0.1, 50.0), method="bounded", options={"xatol": 1e-6})
    return float(res.x)


# ------------------------------------------------------------------------ step metrics


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step (definitions in the module docstring).

    overshoot : float, %       beyond the final value, relative to the step size
    t_100 : float | None, s    first time the final value is reached (None: never)
    rise_time : float | None, s   10 % -> 90 % of the step
    settling_time : float | None, s   end of the last excursion outside +/-2 % of the step
    """

    overshoot: float
    t_100: float | None
    rise_time: float | None
    settling_time: float | None

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def units() -> dict[str, str]:
        return {"overshoot": "%", "t_100": "s", "rise_time": "s", "settling_time": "s"}


_OVERSHOOT_FLOOR = 1e-6  # fraction of the step: below it, "no overshoot" (numerical noise)


def _first_crossing(t: np.ndarray, z: np.ndarray, level: float) -> float | None:
    """First time z(t) >= level, linearly interpolated; None if never."""
    idx = np.nonzero(z >= level)[0]
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    z0, z1 = z[i - 1], z[i]
    return float(t[i - 1] + (level - z0) / (z1 - z0) * (t[i] - t[i - 1]))


def step_metrics(
    t: np.ndarray, y: np.ndarray, y0: float, y_final: float, band: float = 0.02
) -> StepMetrics:
    """Overshoot, t_100, 10-90 % rise time and settling time of one step (time from t[0]).

    ``y0`` is the value before the step and ``y_final`` the target; the step size is
    ``h = y_final - y0`` (must be non-zero). ``band`` is the settling band, a fraction of
    ``|h|``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    h = y_final - y0
    if h == 0 or not math.isfinite(h):
        raise UsageError("step_metrics needs a non-zero finite step (y_final != y0)")
    z = (y - y0) / h  # 0 -> 1, whatever the direction of the step
    tt = t - t[0]
    peak = float(np.max(z)) - 1.0
    overshoot = peak * 100.0 if peak > _OVERSHOOT_FLOOR else 0.0
    t10 = _first_crossing(tt, z, 0.1)
    t90 = _first_crossing(tt, z, 0.9)
    rise = None if t10 is None or t90 is None else t90 - t10
    t100 = _first_crossing(tt, z, 1.0) if peak > _OVERSHOOT_FLOOR else None
    outside = np.nonzero(np.abs(z - 1.0) > band)[0]
    if outside.size == 0:
        settle: float | None = 0.0
    elif outside[-1] == z.size - 1:
        settle = None  # still outside at the end of the record
    else:
        i = int(outside[-1])
        e0, e1 = abs(z[i] - 1.0), abs(z[i + 1] - 1.0)
        frac = (e0 - band) / (e0 - e1) if e0 != e1 else 1.0
        settle = float(tt[i] + frac * (tt[i + 1] - tt[i]))
    return StepMetrics(overshoot=overshoot, t_100=t100, rise_time=rise, settling_time=settle)


# ---------------------------------------------------------------------- discrete time


@dataclass(frozen=True)
class DiscreteIPD:
    """The discrete I-PD law at the sampling time T (module docstring), in float64.

    K_R : float, V/V    proportional gain on the measurement
    c_i : float, V/V    integral increment per sample per volt of error, K_R T / T_1
    a_d : float, 1      derivative filter pole, T_f / (T_f + T)
    c_d : float, V/V    derivative gain, K_R T_D / (T_f + T)
    T : float, s        sampling time
    N : float, 1        derivative filter ratio, T_f = T_D / N
    T_f : float, s      derivative filter time constant
    """

    K_R: float
    c_i: float
    a_d: float
    c_d: float
    T: float
    N: float
    T_f: float

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def units() -> dict[str, str]:
        return {"K_R": "V/V", "c_i": "V/V", "a_d": "1", "c_d": "V/V", "T": "s", "N": "1",
                "T_f": "s"}  # fmt: skip


def discrete_ipd(
    K_R: float, T_1: float, T_D: float, T: float, N: float = DERIVATIVE_FILTER_N
) -> DiscreteIPD:
    """The coefficients of the discrete law (module docstring) at the sampling time T [s]."""
    for name, v in (("K_R", K_R), ("T_1", T_1), ("T", T), ("N", N)):
        if not (math.isfinite(v) and v > 0):
            raise UsageError(f"{name} = {v!r} must be positive for the discrete controller")
    if not (math.isfinite(T_D) and T_D >= 0):
        raise UsageError(f"T_D = {T_D!r} must be zero or positive")
    T_f = T_D / N
    return DiscreteIPD(
        K_R=K_R,
        c_i=K_R * T / T_1,
        a_d=T_f / (T_f + T),
        c_d=K_R * T_D / (T_f + T),
        T=T,
        N=N,
        T_f=T_f,
    )


def sampled_loop(
    plant: PlantModel, law: DiscreteIPD, dead_time: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The sampled closed loop r -> y: (num, den) in descending powers of z.

    With the plant ``Bg/Ag`` (ZOH of ``K_m G_p(s) e^{-theta s}``,
    :func:`epid.margins.zoh_plant`; ``dead_time`` theta [s], 0 for none) and the law of the
    module docstring::

        den = Ag (z-1)(z-a_d) + Bg [c_i z (z-a_d) + K_R (z-1)(z-a_d) + c_d (z-1)^2]
        num = Bg c_i z (z-a_d)

    ``den`` is the open loop's denominator plus its numerator
    (:func:`epid.margins.sampled_open_loop`).
    """
    from epid.margins import sampled_open_loop, zoh_plant

    Bg, _ = zoh_plant(plant, law.T, dead_time)
    l_num, l_den = sampled_open_loop(plant, law, dead_time)
    den = np.polyadd(l_den, l_num)
    num = np.polymul(Bg, law.c_i * np.polymul([1.0, 0.0], [1.0, -law.a_d]))
    return num, den


# ----------------------------------------------------------------------------- result


@dataclass(frozen=True)
class Tuning:
    """The result of :func:`tune` (SI). ``poles`` are complex [1/s]; ``z_poles`` unitless.

    ``z_poles``, ``stable`` and ``sampled`` are the sampled loop without the dead time;
    ``sampled_dead_time`` its step with ``dead_time`` [s] (None if unstable) and
    ``margins`` the continuous and the sampled loop's (with it).
    """

    K_R: float
    T_1: float
    T_D: float
    T_e: float
    D2: float
    D3: float
    D4: float
    D4_eq16: float
    D4_eq16_paper: float | None
    plant: PlantModel
    loaded: bool
    poles: tuple[complex, ...]
    predicted: StepMetrics
    law: DiscreteIPD
    z_poles: tuple[complex, ...]
    sampled: StepMetrics | None
    paper_gains: tuple[float, float, float] | None
    dead_time: float = 0.0
    sampled_dead_time: StepMetrics | None = None
    margins: LoopMargins | None = None

    @property
    def stable(self) -> bool:
        """All poles of the sampled loop inside the unit circle."""
        return max(abs(p) for p in self.z_poles) < 1.0

    def to_dict(self) -> dict:
        return {
            "K_R": self.K_R,
            "T_1": self.T_1,
            "T_D": self.T_D,
            "T_e": self.T_e,
            "D2": self.D2,
            "D3": self.D3,
            "D4": self.D4,
            "b0": self.plant.b0,
            "a1": self.plant.a1,
            "a2": self.plant.a2,
            "poles": [[p.real, p.imag] for p in self.poles],
            "predicted": {
                **self.predicted.to_dict(),
                "definitions": (
                    "unit step of the linear loop of Eq. 12, x/x_ref; overshoot beyond the "
                    "final value in % of the step; t_100 first time at 100 %; rise_time 10 % "
                    "-> 90 % first crossings, interpolated; settling_time end of the last "
                    "excursion outside +/-2 % of the step, interpolated"
                ),
                "D4_eq16": self.D4_eq16,
                "D4_eq16_paper": self.D4_eq16_paper,
                "prefilter": "G_f(s) = 1/(1 + T_1 s + T_1 T_D s^2) (the paper's s is a typo)",
                "moving_mass": self.plant.m,
            },
            "discrete": {
                **self.law.to_dict(),
                "law": (
                    "e=r-y; I+=c_i*e; D=a_d*D-c_d*(y-y_prev); u=I-K_R*y+D "
                    "(y=K_m*x, r=K_m*x_ref, volts)"
                ),
                "z_poles": [[p.real, p.imag] for p in self.z_poles],
                "max_abs_z_pole": max(abs(p) for p in self.z_poles),
                "stable": self.stable,
                "sampled_step": None if self.sampled is None else self.sampled.to_dict(),
                "dead_time": self.dead_time,
                "sampled_step_dead_time": (
                    None if self.sampled_dead_time is None else self.sampled_dead_time.to_dict()
                ),
            },
            "margins": None if self.margins is None else self.margins.to_dict(),
        }

    @staticmethod
    def units() -> dict[str, str]:
        u = {
            "K_R": "V/V", "T_1": "s", "T_D": "s", "T_e": "s", "D2": "1", "D3": "1", "D4": "1",
            "b0": "m/(V*s)", "a1": "s", "a2": "s^2", "poles": "1/s",
        }  # fmt: skip
        u.update({f"predicted.{k}": v for k, v in StepMetrics.units().items()})
        u.update({"predicted.D4_eq16": "1", "predicted.D4_eq16_paper": "1"})
        u["predicted.moving_mass"] = "kg"
        u.update({f"discrete.{k}": v for k, v in DiscreteIPD.units().items()})
        u.update({"discrete.z_poles": "1", "discrete.max_abs_z_pole": "1"})
        u.update({f"discrete.sampled_step.{k}": v for k, v in StepMetrics.units().items()})
        u["discrete.dead_time"] = "s"
        u.update(
            {f"discrete.sampled_step_dead_time.{k}": v for k, v in StepMetrics.units().items()}
        )
        u.update({f"margins.{k}": v for k, v in LoopMargins.units().items()})
        return u


def _continuous_step(plant: PlantModel, K_R: float, T_1: float, T_D: float, t_end: float):
    from scipy.signal import lti, step

    c = closed_loop_polynomial(plant, K_R, T_1, T_D)  # x/x_ref = 1 / A(s)
    sys = lti([1.0], c[::-1])
    t = np.linspace(0.0, t_end, 20001)
    t, y = step(sys, T=t)
    return t, y


def _closed_loop_delta(
    plant: PlantModel, law: DiscreteIPD, dead_time: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sampled loop r -> y in the delta form: (F, g, c), ``z[k+1] - z[k] = F z[k] + g r``,
    ``y[k] = c z[k]``.

    The open loop of :func:`epid.margins.sampled_open_loop_states` (the plant's ZOH states
    with the dead time, then the law's integral, derivative and previous y) closed: ``F =
    F_L - B_L C_L``; the reference enters the integral (``I += c_i (r - y)``) and, through
    ``u``, the plant. Its poles are ``z = 1 + eig(F)`` (:func:`sampled_poles`).
    """
    from epid.margins import sampled_open_loop_states

    F_L, B_L, C_L = sampled_open_loop_states(plant, law, dead_time)
    F = F_L - B_L @ C_L
    nx = F.shape[0] - 3
    g = np.zeros(F.shape[0])
    g[nx] = law.c_i
    g[:nx] = B_L[:nx, 0] * law.c_i
    out = np.zeros(F.shape[0])
    out[:nx] = C_L[0, :nx] / (law.c_i + law.K_R + law.c_d)
    return F, g, out


def _closed_loop_states(
    plant: PlantModel, law: DiscreteIPD, dead_time: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sampled loop r -> y in state space: (Phi, g, c), ``z[k+1] = Phi z[k] + g r``,
    ``y[k] = c z[k]``; ``Phi = I + F`` of :func:`_closed_loop_delta`.

    The same loop as :func:`sampled_loop`, but well conditioned when T is small against T_e
    (the polynomial's roots crowd z = 1 there, and its step came out as NaN or noise).
    """
    F, g, c = _closed_loop_delta(plant, law, dead_time)
    return F + np.eye(F.shape[0]), g, c


def sampled_poles(plant: PlantModel, law: DiscreteIPD, dead_time: float = 0.0) -> np.ndarray:
    """The sampled loop's poles z, largest |z| first: ``1 + lambda``, lambda the eigenvalues
    of its delta-form matrix (:func:`_closed_loop_delta`).

    Not the roots of :func:`sampled_loop`'s denominator: when T is short against the
    plant's time constants they crowd z = 1, and rooting the polynomial moves them by
    ~eps^(1/n) (a slow design at T = 1 ms: the largest |z| came out as 1.0002, unstable,
    for a loop whose slowest pole is 1 - 1.3e-6). Here lambda carries an absolute error of
    ~1e-16 ||F||, and forming 1 + lambda rounds |z| by at most 1e-16: a pole inside stays
    inside unless it is within that of the circle.
    """
    from epid.margins import delta_poles

    F, _, _ = _closed_loop_delta(plant, law, dead_time)
    z = 1.0 + delta_poles(F)
    return z[np.argsort(-np.abs(z), kind="stable")]


def _sampled_step(plant: PlantModel, law: DiscreteIPD, n: int, dead_time: float = 0.0):
    """The sampled loop's unit step over ``n`` samples of T: (t [s], y [1]).

    At every sample, or, when ``n`` exceeds :data:`STEP_POINTS` (a slow design sampled
    fast: 15 T_e / T samples), at every k-th sample with k = ceil(n / STEP_POINTS), exactly:
    with the loop in state space (:func:`_closed_loop_states`) and the step r = 1,
    z[j + k] = Phi^k z[j] + (I + Phi + ... + Phi^(k-1)) g, from the power of [[Phi, g],
    [0, 1]]. So the time and memory stay bounded (dlsim took minutes and gigabytes for 1e7
    samples).
    """
    Phi, g, c = _closed_loop_states(plant, law, dead_time)
    m = Phi.shape[0]
    k = max(1, -(-n // STEP_POINTS))
    M = np.zeros((m + 1, m + 1))
    M[:m, :m], M[:m, m], M[m, m] = Phi, g, 1.0
    Mk = np.linalg.matrix_power(M, k)
    Pk, gk = Mk[:m, :m], Mk[:m, m]
    count = (n - 1) // k + 1
    y = np.empty(count)
    z = np.zeros(m)
    for j in range(count):
        y[j] = c @ z
        z = Pk @ z + gk
    return np.arange(count) * (k * law.T), y


def linear_responses(tuning: Tuning, t_end: float | None = None):
    """Unit steps, (t, y) each: the continuous loop, the sampled loop, and the sampled loop
    with the dead time (which may diverge: see ``tuning.margins.sampled.stable``)."""
    t_end = t_end if t_end is not None else 15.0 * tuning.T_e
    tc, yc = _continuous_step(tuning.plant, tuning.K_R, tuning.T_1, tuning.T_D, t_end)
    n = int(round(t_end / tuning.law.T)) + 1
    td, yd = _sampled_step(tuning.plant, tuning.law, n)
    tt, yt = _sampled_step(tuning.plant, tuning.law, n, tuning.dead_time)
    return (tc, yc), (td, yd), (tt, yt)


def tune(
    project: Project,
    loaded: bool = False,
    load_mass: float | None = None,
    D2: float = 0.37,
    D3: float = 0.5,
    D4: float = 0.5,
    N: float = DERIVATIVE_FILTER_N,
    dead_time: float | None = None,
) -> Tuning:
    """The damping-optimum I-PD for the project's drive, its checks, its sampled loop and
    the margins of both loops.

    Parameters
    ----------
    project : Project
        Plant (A, k_f, K_m, T, masses) and pressure lag (T_p, K_p).
    loaded : bool
        Use m = m_p + m_L (else m = m_p).
    load_mass : float | None, kg
        Replaces m_L; implies ``loaded``.
    D2, D3, D4 : float
        Characteristic ratios of Eq. 13 (paper: 0.37, 0.5, 0.5).
    N : float
        Derivative filter ratio of the discrete law.
    dead_time : float | None, s
        The valve's dead time in the sampled loop; None: the project's ``[pressure] theta``.

    Returns
    -------
    Tuning

    Warns
    -----
    EpidWarning
        If T > T_e / 10, or the sampled loop is not stable without or with the dead time.
    """
    if load_mass is not None:
        loaded = True
    plant = plant_from_project(project, loaded, load_mass)
    K_R, T_1, T_D = damping_optimum_gains(plant, D2, D3, D4)
    T_e = T_1
    d4 = d4_by_eq16(plant, K_R, T_e, D2, D3)
    default_mass = load_mass is None or load_mass == project.plant.m_L
    paper = PAPER_GAINS[loaded] if (D2, D3, D4) == (0.37, 0.5, 0.5) and default_mass else None
    d4_paper = d4_by_eq16(plant, paper[0], paper[1], D2, D3) if paper else None
    poly = closed_loop_polynomial(plant, K_R, T_1, T_D)
    poles = tuple(complex(p) for p in sorted(np.roots(poly[::-1]), key=lambda p: -p.real))

    T = project.plant.T
    if T > T_e / MIN_TE_OVER_T:
        warnings.warn(
            f"sampling time T = {T:g} s is large for T_e = {T_e:.3g} s (T_e/T = {T_e / T:.1f} "
            f"< {MIN_TE_OVER_T:g}): the sampled loop departs from the design; reduce T or "
            "slow the design (smaller D ratios give a larger T_e)",
            EpidWarning,
            stacklevel=2,
        )
    law = discrete_ipd(K_R, T_1, T_D, T, N)
    z_poles = tuple(complex(p) for p in sampled_poles(plant, law))
    t_end = 15.0 * T_e
    tc, yc = _continuous_step(plant, K_R, T_1, T_D, t_end)
    predicted = step_metrics(tc, yc, 0.0, 1.0)
    result_sampled: StepMetrics | None = None
    if max(abs(p) for p in z_poles) < 1.0:
        td, yd = _sampled_step(plant, law, int(round(t_end / T)) + 1)
        result_sampled = step_metrics(td, yd, 0.0, 1.0)
    else:
        warnings.warn(
            f"the sampled loop at T = {T:g} s is unstable (largest |z| = "
            f"{max(abs(p) for p in z_poles):.4f}); reduce T or the derivative filter N",
            EpidWarning,
            stacklevel=2,
        )
    theta = project.pressure.theta if dead_time is None else float(dead_time)
    if not (math.isfinite(theta) and theta >= 0):
        raise UsageError(f"dead time {theta!r} s must be zero or positive")
    from epid.margins import loop_margins

    lm = loop_margins(plant, K_R, T_1, T_D, law, theta)
    sampled_theta: StepMetrics | None = None
    if lm.sampled.stable:
        td, yd = _sampled_step(plant, law, int(round(t_end / T)) + 1, theta)
        sampled_theta = step_metrics(td, yd, 0.0, 1.0)
    elif result_sampled is not None:
        pm, gains = lm.sampled.phase_margin, lm.sampled.stable_gain_range
        fix = (
            f"; it would be stable with K_R scaled by {gains[0]:.2g} ... {gains[1]:.2g} "
            "(K_R grows with D3 D4^2: a smaller D4 or D3 lowers it)"
            if gains is not None and gains[1] < 1.0
            else ""
        )
        warnings.warn(
            f"with the valve's dead time theta = {1e3 * theta:.3g} ms the sampled loop is "
            "unstable as a linear loop"
            + ("" if pm is None else f" (phase margin {math.degrees(pm):.2g} deg)")
            + ": expect hunting near the set point"
            + fix,
            EpidWarning,
            stacklevel=2,
        )
    return Tuning(
        K_R=K_R,
        T_1=T_1,
        T_D=T_D,
        T_e=T_e,
        D2=D2,
        D3=D3,
        D4=D4,
        D4_eq16=d4,
        D4_eq16_paper=d4_paper,
        plant=plant,
        loaded=loaded,
        poles=poles,
        predicted=predicted,
        law=law,
        z_poles=z_poles,
        sampled=result_sampled,
        paper_gains=paper,
        dead_time=theta,
        sampled_dead_time=sampled_theta,
        margins=lm,
    )
