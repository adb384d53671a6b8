"""The discrete I-PD law at the sampling time T and the sampled loop it closes.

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
the stability margins (:mod:`epid.tuning.margins`) of the continuous loop and of the sampled loop
with it. The sampled loop's poles (:func:`sampled_poles`) and margins are those of its
state space in the delta form (``z = 1 + lambda``), not the roots of its polynomial in z,
which crowd z = 1 when T is short against T_e. For the paper's unloaded design the dead
time matters: the sampled loop has 14 deg of phase margin without it and is unstable with
10 ms (-7.7 deg), while the loaded design keeps 33 deg.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from epid.errors import UsageError
from epid.tuning.design import PlantModel, closed_loop_polynomial

__all__ = [
    "DERIVATIVE_FILTER_N",
    "STEP_POINTS",
    "DiscreteIPD",
    "discrete_ipd",
    "sampled_loop",
    "sampled_poles",
]

#: Derivative filter: the D term is T_D s / (1 + T_D s / N). N = 20 rather than the usual
#: 10: at T = 0.01 s the sampled unloaded loop has a lightly damped pair near 40 rad/s whose
#: damping improves with N (largest |z| 0.957 at N = 10, 0.937 at N = 20; sampled-step
#: overshoot 1.3 % -> 0.4 %), while the noise gain K_R T_D / (T_f + T), bounded by
#: K_R T_D / T, grows only 17 %. The sampling, not N, limits the D bandwidth here.
DERIVATIVE_FILTER_N = 20.0

#: The most instants the predicted step of the sampled loop is computed at (every k-th
#: sample beyond; see _sampled_step).
STEP_POINTS = 20001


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
    """The coefficients of the discrete law (module docstring) at the sampling time T [s].

    Parameters
    ----------
    K_R : float, V/V
        Controller gain (> 0).
    T_1 : float, s
        Integral time (> 0).
    T_D : float, s
        Derivative time (>= 0; 0: no derivative).
    T : float, s
        Sampling time (> 0).
    N : float
        Derivative filter ratio, ``T_f = T_D / N`` (> 0).

    Returns
    -------
    DiscreteIPD
        ``c_i = K_R T / T_1``, ``a_d = T_f / (T_f + T)``, ``c_d = K_R T_D / (T_f + T)``,
        with K_R, T, N and T_f.

    Raises
    ------
    UsageError
        When K_R, T_1, T or N is not a positive number, or T_D is negative or not finite.
    """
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
    :func:`epid.tuning.margins.zoh_plant`; ``dead_time`` theta [s], 0 for none) and the law of the
    module docstring::

        den = Ag (z-1)(z-a_d) + Bg [c_i z (z-a_d) + K_R (z-1)(z-a_d) + c_d (z-1)^2]
        num = Bg c_i z (z-a_d)

    ``den`` is the open loop's denominator plus its numerator
    (:func:`epid.tuning.margins.sampled_open_loop`).

    Parameters
    ----------
    plant : PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m].
    law : DiscreteIPD
        The discrete law (its T [s] and coefficients).
    dead_time : float, s
        The valve's dead time theta (>= 0).

    Returns
    -------
    (num, den) : ndarray
        From the reference to the position signal, both in V (static gain 1 when stable).
    """
    from epid.tuning.loops import sampled_open_loop, zoh_plant

    Bg, _ = zoh_plant(plant, law.T, dead_time)
    l_num, l_den = sampled_open_loop(plant, law, dead_time)
    den = np.polyadd(l_den, l_num)
    num = np.polymul(Bg, law.c_i * np.polymul([1.0, 0.0], [1.0, -law.a_d]))
    return num, den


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

    The open loop of :func:`epid.tuning.margins.sampled_open_loop_states` (the plant's ZOH states
    with the dead time, then the law's integral, derivative and previous y) closed: ``F =
    F_L - B_L C_L``; the reference enters the integral (``I += c_i (r - y)``) and, through
    ``u``, the plant. Its poles are ``z = 1 + eig(F)`` (:func:`sampled_poles`).
    """
    from epid.tuning.loops import sampled_open_loop_states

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

    Parameters
    ----------
    plant : PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m].
    law : DiscreteIPD
        The discrete law (its T [s] and coefficients).
    dead_time : float, s
        The valve's dead time theta (>= 0).

    Returns
    -------
    ndarray of complex
        The closed loop's poles z (dimensionless), sorted by decreasing ``|z|``.
    """
    from epid.tuning.loops import delta_poles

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
