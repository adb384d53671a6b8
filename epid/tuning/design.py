"""The damping-optimum design of the I-PD position controller (paper, Eq. 10-16).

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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from epid.errors import UsageError
from epid.params import Project

__all__ = [
    "PAPER_GAINS",
    "PAPER_RATIOS",
    "PlantModel",
    "characteristic_ratios",
    "closed_loop_polynomial",
    "d4_by_eq16",
    "damping_optimum_gains",
    "damping_optimum_pid",
    "damping_optimum_polynomial",
    "mass_fitting_gains",
    "plant_from_project",
    "plant_model",
]

#: The paper's printed gains (Section "Controller design"): (K_R, T_1, T_D).
PAPER_GAINS = {False: (10.45, 0.138, 0.043), True: (0.98, 0.525, 0.109)}

#: The paper's characteristic ratios (D2, D3, D4): D2 = 0.37 for an aperiodic response,
#: the less dominant ratios at the damping optimum's 0.5 (Naslin, 1968).
PAPER_RATIOS = (0.37, 0.5, 0.5)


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
    """Eq. 10-11: b0, a1, a2 from the physical parameters (SI).

    Parameters
    ----------
    A : float, m^2
        Piston area.
    K_p : float, Pa/V
        Static gain of the pressure lag, command voltage to pressure difference.
    k_f : float, N*s/m
        Viscous friction coefficient.
    T_p : float, s
        Time constant of the pressure lag.
    m : float, kg
        Moving mass.
    K_m : float, V/m
        Position measuring gain.

    Returns
    -------
    PlantModel
        ``b0 = A K_p / k_f`` [m/(V*s)], ``a1 = m / k_f + T_p`` [s], ``a2 = m T_p / k_f``
        [s^2], with ``m`` and ``K_m``.

    Raises
    ------
    UsageError
        When a parameter is not a finite positive number.
    """
    for name, v in (("A", A), ("K_p", K_p), ("k_f", k_f), ("T_p", T_p), ("m", m), ("K_m", K_m)):
        if not (math.isfinite(v) and v > 0):
            raise UsageError(f"{name} = {v!r} must be a positive number for the plant of Eq. 10")
    return PlantModel(b0=A * K_p / k_f, a1=m / k_f + T_p, a2=m * T_p / k_f, m=m, K_m=K_m)


def plant_from_project(
    project: Project, loaded: bool, load_mass: float | None = None
) -> PlantModel:
    """The plant of Eq. 11 for the project; ``load_mass`` [kg] replaces m_L (implies loaded).

    Parameters
    ----------
    project : Project
        Plant (A, k_f, K_m, m_p, m_L) and pressure lag (K_p, T_p).
    loaded : bool
        Use m = m_p + m_L (else m = m_p); ignored when ``load_mass`` is given.
    load_mass : float | None, kg
        Replaces m_L, so m = m_p + load_mass; None: the project's mass per ``loaded``.

    Returns
    -------
    PlantModel
        As :func:`plant_model`.

    Raises
    ------
    UsageError
        When ``load_mass`` is negative or not finite, or a plant parameter is not positive.
    """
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

    Parameters
    ----------
    plant : PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m] of Eq. 11.
    D2, D3, D4 : float
        Characteristic ratios of Eq. 13, each in (0, 1) (paper: 0.37, 0.5, 0.5).

    Returns
    -------
    (K_R, T_1, T_D) : tuple of float
        Gain [V/V], integral time [s] (= T_e) and derivative time [s].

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
    """Eq. 16: D4 = a2 / (K_R K_m b0 D2^3 D3^2 T_e^3).

    Parameters
    ----------
    plant : PlantModel
        b0 [m/(V*s)], a2 [s^2], K_m [V/m] of Eq. 11.
    K_R : float, V/V
        Controller gain.
    T_e : float, s
        Equivalent time constant (= T_1).
    D2, D3 : float
        Characteristic ratios used in the design.

    Returns
    -------
    float
        The ratio D4 the gains imply (dimensionless).
    """
    return plant.a2 / (K_R * plant.K_m * plant.b0 * D2**3 * D3**2 * T_e**3)


def closed_loop_polynomial(plant: PlantModel, K_R: float, T_1: float, T_D: float) -> np.ndarray:
    """Eq. 14: coefficients of the characteristic polynomial, ascending powers, c0 = 1.

    Parameters
    ----------
    plant : PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m] of Eq. 11.
    K_R : float, V/V
        Controller gain.
    T_1 : float, s
        Integral time.
    T_D : float, s
        Derivative time.

    Returns
    -------
    ndarray, shape (5,)
        ``c0 .. c4`` of ``A(s)``, ascending powers of s (units s^i).
    """
    k = K_R * plant.K_m * plant.b0
    return np.array([1.0, T_1, T_1 * (1.0 + k * T_D) / k, T_1 * plant.a1 / k, T_1 * plant.a2 / k])


def damping_optimum_polynomial(T_e: float, D2: float, D3: float, D4: float) -> np.ndarray:
    """Eq. 13: coefficients, ascending powers of s.

    Parameters
    ----------
    T_e : float, s
        Equivalent time constant.
    D2, D3, D4 : float
        Characteristic ratios.

    Returns
    -------
    ndarray, shape (5,)
        ``1, T_e, D2 T_e^2, D2^2 D3 T_e^3, D2^3 D3^2 D4 T_e^4`` (units s^i).
    """
    return np.array([1.0, T_e, D2 * T_e**2, D2**2 * D3 * T_e**3, D2**3 * D3**2 * D4 * T_e**4])


def characteristic_ratios(coeffs: Sequence[float]) -> tuple[float, float, float, float]:
    """(T_e, D2, D3, D4) of a 4th-order polynomial, ascending: D_i = c_i c_(i-2) / c_(i-1)^2.

    Parameters
    ----------
    coeffs : sequence of float
        Five coefficients ``c0 .. c4``, ascending powers of s; normalised by ``c0`` first.

    Returns
    -------
    (T_e, D2, D3, D4) : tuple of float
        Equivalent time constant [s] (``c1 / c0``) and the three characteristic ratios.
    """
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

    Parameters
    ----------
    n : float
        Numerator (gain) of the plant; for the paper's, ``K_m b0`` [1/s].
    den : sequence of float
        Four coefficients of the plant's denominator, descending powers of s.
    D2, D3, D4 : float
        Characteristic ratios of Eq. 13, each in (0, 1).

    Returns
    -------
    (Kp, Ki, Kd, T_e) : tuple of float
        The parallel gains (in the plant's units: for the paper's plant V/V, 1/s, s) and the
        equivalent time constant [s].

    Raises
    ------
    UsageError
        When a ratio is outside (0, 1), Eq. 13 is unstable, or ``den`` has not four
        coefficients.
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
    """Moving mass [kg] whose Eq. 15 gains best fit ``gains`` (least squares, relative).

    Parameters
    ----------
    project : Project
        Plant (A, k_f, K_m) and pressure lag (K_p, T_p); its masses are not used.
    gains : tuple of float
        (K_R, T_1, T_D) to fit: V/V, s, s (e.g. the paper's printed ones, :data:`PAPER_GAINS`).
    D2 : float
        Characteristic ratio D2 of the design (D3 = D4 = 0.5).

    Returns
    -------
    float, kg
        The mass in [0.1, 50] kg minimising the sum of squared relative gain errors.
    """
    from scipy.optimize import minimize_scalar

    pl = project.plant

    def cost(m: float) -> float:
        plant = plant_model(pl.A, project.pressure.K_p, pl.k_f, project.pressure.T_p, m, pl.K_m)
        g = damping_optimum_gains(plant, D2, 0.5, 0.5)
        return float(sum((gi / pi - 1.0) ** 2 for gi, pi in zip(g, gains, strict=True)))

    res = minimize_scalar(cost, bounds=(0.1, 50.0), method="bounded", options={"xatol": 1e-6})
    return float(res.x)
