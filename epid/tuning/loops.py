"""The open loops of one tuning: the ZOH plant with the dead time, L(s) and L(z).

The loop is broken at the valve command (:mod:`epid.tuning.margins` says why). These are
its parts: the zero-order-hold discretisation of ``K_m G_p(s) e^{-theta s}`` (as states,
in the delta form, and as a transfer function), the continuous loop ``C(s) K_m G_p(s)``
and the sampled loop ``C(z) G_theta(z)`` of the discrete law, with their frequency
responses; :mod:`epid.tuning.margins` computes the margins from them.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = [
    "continuous_loop",
    "delta_poles",
    "inside_unit_circle",
    "law_response",
    "plant_response",
    "sampled_open_loop",
    "sampled_open_loop_states",
    "sampled_response",
    "state_response",
    "zoh_delta_states",
    "zoh_plant",
    "zoh_states",
]


def _plant_ss(plant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: ANN001
    """State space of K_m G_p(s) = K_m b0 / (s (a2 s^2 + a1 s + 1)), u [V] -> y [V]."""
    a1, a2 = plant.a1, plant.a2
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0 / a2, -a1 / a2]])
    B = np.array([[0.0], [0.0], [plant.K_m * plant.b0 / a2]])
    C = np.array([[1.0, 0.0, 0.0]])
    return A, B, C


def _zoh_parts(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A h} - I, int_0^h e^{A s} ds B), without forming e^{A h} first.

    With ``Psi = int_0^h e^{A s} ds`` (the exponential of the augmented matrix
    ``[[A h, I h], [0, 0]]``), ``e^{A h} - I = A Psi``: a small entry of ``e^{A h} - I``
    (the plant's slow poles, a short h) keeps its digits instead of being what is left
    of 1 + tiny (see :func:`zoh_delta_states`).
    """
    from scipy.linalg import expm

    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:] = A * h, np.eye(n) * h
    Psi = expm(M)[:n, n:]
    return A @ Psi, Psi @ B


@functools.lru_cache(maxsize=16)
def _zoh_pieces(plant, T: float, dead_time: float):  # noqa: ANN001, ANN202
    """(Phi - I, Gamma0, Gamma1, d, C) of :func:`zoh_states` (3 plant states, d whole
    samples of the dead time).

    Cached (the plant is a frozen dataclass): one tuning asks for the same plant, T and
    dead time 20 times, and the robust search (:mod:`epid.tuning.robust`) for every
    candidate; three matrix exponentials each were 80 % of a tuning's time. The arrays
    are returned read-only, so no caller can change the cached values.
    """
    out = _zoh_pieces_uncached(plant, T, dead_time)
    for a in out[:3] + out[4:]:
        a.setflags(write=False)
    return out


def _zoh_pieces_uncached(plant, T: float, dead_time: float):  # noqa: ANN001, ANN202
    if not (math.isfinite(dead_time) and dead_time >= 0):
        raise ValueError(f"dead time {dead_time!r} s must be zero or positive")
    A, B, C = _plant_ss(plant)
    d = int(math.floor(dead_time / T + 1e-9))
    tau = max(0.0, dead_time - d * T)
    Phi_1, _ = _zoh_parts(A, B, T)
    P1_1, G0 = _zoh_parts(A, B, T - tau)
    _, Gt = _zoh_parts(A, B, tau)
    G1 = Gt + P1_1 @ Gt  # e^{A (T - tau)} Gt
    return Phi_1, G0, G1, d, C


def zoh_delta_states(
    plant,
    T: float,
    dead_time: float = 0.0,  # noqa: ANN001
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`zoh_states` in the delta form: (Ad - I, Bd, Cd), ``Ad - I`` computed directly.

    Why: at a sampling time short against the plant's time constants every pole of the
    sampled plant lies within ``T/tau`` of z = 1, and ``Ad`` itself holds only the digits
    of ``1 + T/tau`` that survive the rounding of 1. ``Ad - I`` (the plant's integrator an
    exact zero column, its slow poles ``~ -T/tau``) keeps them, so the poles z = 1 + lambda
    of a loop built on it come out to the absolute rounding of lambda (~1e-16 ||Ad - I||),
    not of 1.

    Parameters
    ----------
    plant : epid.tuning.PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m].
    T : float, s
        Sampling time.
    dead_time : float, s
        The valve's dead time theta (>= 0).

    Returns
    -------
    (F, Bd, Cd) : ndarray
        ``F = Ad - I`` and ``Bd`` over the 3 plant states and ``d + 1`` delay states
        (``d = floor(theta / T)``), ``Cd`` the position signal [V] per state; input the
        command [V].

    Raises
    ------
    ValueError
        When ``dead_time`` is negative or not finite.
    """
    Phi_1, G0, G1, d, C = _zoh_pieces(plant, T, dead_time)
    n = Phi_1.shape[0]
    m = d + 1  # delay states: u[k-1] ... u[k-d-1]
    F = -np.eye(n + m)
    Bd = np.zeros((n + m, 1))
    F[:n, :n] = Phi_1
    if d == 0:
        Bd[:n] = G0
    else:
        F[:n, n + d - 1 : n + d] = G0
    F[:n, n + d : n + d + 1] = G1
    Bd[n, 0] = 1.0
    for i in range(1, m):
        F[n + i, n + i - 1] = 1.0
    Cd = np.zeros((1, n + m))
    Cd[0, :n] = C
    return F, Bd, Cd


def zoh_states(
    plant,
    T: float,
    dead_time: float = 0.0,  # noqa: ANN001
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZOH discretisation of ``K_m G_p(s) e^{-theta s}`` in state space: (Ad, Bd, Cd).

    With ``theta = d T + tau`` (``0 <= tau < T``) the held command reaches the plant ``tau``
    into a period one sample late, so (the modified z-transform)::

        x[k+1] = Phi x[k] + Gamma0 u[k-d] + Gamma1 u[k-d-1]
        Phi = e^{A T},  Gamma0 = int_0^{T-tau} e^{A s} ds B,
        Gamma1 = e^{A (T-tau)} int_0^{tau} e^{A s} ds B

    realised with d + 1 delay states after the plant's three (position, speed,
    acceleration): ``z[k+1] = Ad z[k] + Bd u[k]``, the position signal ``Cd z[k]`` [V].
    Unlike its transfer function (:func:`zoh_plant`) it stays well conditioned when T is
    small against the plant's time constants; for poles and margins use its delta form
    (:func:`zoh_delta_states`).

    Parameters
    ----------
    plant : epid.tuning.PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m].
    T : float, s
        Sampling time.
    dead_time : float, s
        The valve's dead time theta (>= 0).

    Returns
    -------
    (Ad, Bd, Cd) : ndarray
        Shapes (n, n), (n, 1), (1, n) with n = 3 + d + 1; from the command [V] to the
        position signal [V].
    """
    F, Bd, Cd = zoh_delta_states(plant, T, dead_time)
    return F + np.eye(F.shape[0]), Bd, Cd


def zoh_plant(plant, T: float, dead_time: float = 0.0) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """ZOH discretisation of ``K_m G_p(s) e^{-theta s}``: (num, den), descending powers of z.

    The transfer function of :func:`zoh_states` (which says how the dead time enters).

    Parameters
    ----------
    plant : epid.tuning.PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m].
    T : float, s
        Sampling time.
    dead_time : float, s
        The valve's dead time theta (>= 0).

    Returns
    -------
    (num, den) : ndarray
        Monic ``den``; the gain from the command [V] to the position signal [V].
    """
    from scipy.signal import ss2tf

    Ad, Bd, Cd = zoh_states(plant, T, dead_time)
    num, den = ss2tf(Ad, Bd, Cd, np.zeros((1, 1)))
    num, den = num[0] / den[0], den / den[0]
    # ss2tf leaves rounding noise (~1e-15) where a coefficient is 0: drop it, then the
    # factors z common to both (delay states that the output does not see)
    num = np.trim_zeros(np.where(np.abs(num) < 1e-9 * np.abs(num).max(), 0.0, num), "f")
    while num.size > 1 and num[-1] == 0.0 and den[-1] == 0.0:
        num, den = num[:-1], den[:-1]
    return num, den


def continuous_loop(
    plant, K_R: float, T_1: float, T_D: float, N: float
) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001, E501
    """L(s) = C(s) K_m G_p(s) with the filtered derivative: (num, den), descending in s.

    ``C(s) = K_R (1 + 1/(T_1 s) + T_D s/(T_f s + 1))`` over one denominator::

        C(s) = K_R [T_1 (T_D + T_f) s^2 + (T_1 + T_f) s + 1] / (T_1 s (T_f s + 1))

    Parameters
    ----------
    plant : epid.tuning.PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m].
    K_R : float, V/V
        Controller gain.
    T_1 : float, s
        Integral time.
    T_D : float, s
        Derivative time.
    N : float
        Derivative filter ratio, ``T_f = T_D / N``.

    Returns
    -------
    (num, den) : ndarray
        The open loop broken at the valve command, descending powers of s (dimensionless
        loop gain).
    """
    T_f = T_D / N
    c_num = K_R * np.array([T_1 * (T_D + T_f), T_1 + T_f, 1.0])
    c_den = np.array([T_1 * T_f, T_1, 0.0])
    g_num = np.array([plant.K_m * plant.b0])
    g_den = np.array([plant.a2, plant.a1, 1.0, 0.0])
    return np.polymul(c_num, g_num), np.polymul(c_den, g_den)


def sampled_open_loop(plant, law, dead_time: float = 0.0) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """L(z) = C(z) G_theta(z) of the discrete law ``law`` (:class:`epid.tuning.DiscreteIPD`)::

        C(z) = [c_i z (z - a_d) + K_R (z - 1)(z - a_d) + c_d (z - 1)^2] / ((z - 1)(z - a_d))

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
    (num, den) : ndarray
        The open loop, descending powers of z (dimensionless loop gain). Ill conditioned
        when T is short: prefer :func:`sampled_open_loop_states`.
    """
    Bg, Ag = zoh_plant(plant, law.T, dead_time)
    zm1, zma, zz = np.array([1.0, -1.0]), np.array([1.0, -law.a_d]), np.array([1.0, 0.0])
    c_num = (
        law.c_i * np.polymul(zz, zma)
        + law.K_R * np.polymul(zm1, zma)
        + law.c_d * np.polymul(zm1, zm1)
    )
    return np.polymul(c_num, Bg), np.polymul(np.polymul(zm1, zma), Ag)


def sampled_open_loop_states(
    plant,
    law,
    dead_time: float = 0.0,  # noqa: ANN001
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """L(z) of :func:`sampled_open_loop` in the delta form: (F, B, C), ``F = A_L - I``.

    States: the plant's (:func:`zoh_delta_states`), then the law's integral ``I``, its
    filtered derivative ``D`` and the previous measurement ``y_prev``. From ``y = Cd x`` the
    law gives (r = 0) ``u = I + a_d D + c_d y_prev - (c_i + K_R + c_d) y`` with ``I += -c_i
    y``, ``D = a_d D - c_d (y - y_prev)``; the loop is broken at the plant input, so
    ``L = C ((z - 1) I - F)^-1 B`` is the plant input's path back to ``-u``, and the loop
    closed with its gain scaled by k has the poles ``z = 1 + eig(F - k B C)``. The law's
    integrator is an exact zero row and column of F, ``a_d - 1 = -T / (T_f + T)`` is
    computed as such.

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
    (F, B, C) : ndarray
        Shapes (n, n), (n, 1), (1, n), n = the plant's states with the delay ones + 3.
    """
    Fp, Bd, Cd = zoh_delta_states(plant, law.T, dead_time)
    nx = Fp.shape[0]
    c = Cd[0]
    i, d, yp = nx, nx + 1, nx + 2
    F = np.zeros((nx + 3, nx + 3))
    F[:nx, :nx] = Fp
    F[i, :nx] = -law.c_i * c
    F[d, :nx], F[d, d], F[d, yp] = -law.c_d * c, -law.T / (law.T_f + law.T), law.c_d
    F[yp, :nx], F[yp, yp] = c, -1.0
    B = np.zeros((nx + 3, 1))
    B[:nx] = Bd
    C = np.zeros((1, nx + 3))
    C[0, :nx] = (law.c_i + law.K_R + law.c_d) * c
    C[0, i], C[0, d], C[0, yp] = -1.0, -law.a_d, -law.c_d
    return F, B, C


def sampled_response(plant, law, dead_time: float, w: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """L at ``z = e^{j w T}`` of :func:`sampled_open_loop_states`, by its parts, with
    ``x = z - 1 = expm1(j w T)``::

        G(z) = Cd (x I - (Phi - I))^-1 (Gamma0 + Gamma1 / z) z^-d
        C(z) = c_i z / x + K_R + c_d x / (x + T / (T_f + T))

    The same as ``C ((z - 1) I - F)^-1 B`` (:func:`state_response`), but a 3-state solve
    whatever the dead time (d delay states cost 10 s at T = 0.1 ms and 10 ms).

    Parameters
    ----------
    plant : epid.tuning.PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m].
    law : epid.tuning.DiscreteIPD
        The discrete law: its sampling time T [s], K_R, c_i, c_d [V/V], a_d, T_f [s].
    dead_time : float, s
        The valve's dead time theta (>= 0).
    w : ndarray, rad/s
        Frequencies.

    Returns
    -------
    ndarray of complex
        ``L(e^{j w T})`` at each ``w`` (dimensionless).
    """
    return law_response(law, w) * plant_response(plant, law.T, dead_time, w)


def plant_response(plant, T: float, dead_time: float, w: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """``G(z)`` of :func:`sampled_response` at ``z = e^{j w T}``: the ZOH plant with the
    dead time, from the command [V] to the position signal [V]. It does not depend on the
    gains: the robust search (:mod:`epid.tuning.robust`) computes it once on its grid.

    Parameters
    ----------
    plant : epid.tuning.PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m].
    T : float, s
        Sampling time.
    dead_time : float, s
        The valve's dead time theta (>= 0).
    w : ndarray, rad/s
        Frequencies.

    Returns
    -------
    ndarray of complex, V/V
        ``G(e^{j w T})`` at each ``w``.
    """
    Phi_1, G0, G1, d, C = _zoh_pieces(plant, T, dead_time)
    w = np.atleast_1d(np.asarray(w, dtype=float))
    x = np.expm1(1j * w * T)
    z = 1.0 + x
    M = x[:, None, None] * np.eye(3) - Phi_1[None, :, :]
    rhs = G0[None, :, :] + G1[None, :, :] / z[:, None, None]
    return (C @ np.linalg.solve(M, rhs))[:, 0, 0] * np.exp(-1j * w * T * d)


def law_response(law, w: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """``C(z)`` of :func:`sampled_response` at ``z = e^{j w T}``: the discrete law's
    feedback path from ``y`` to ``-u`` (:class:`epid.tuning.DiscreteIPD` ``law``).

    Parameters
    ----------
    law : epid.tuning.DiscreteIPD
        The discrete law: its sampling time T [s], K_R, c_i, c_d [V/V], a_d, T_f [s].
    w : ndarray, rad/s
        Frequencies.

    Returns
    -------
    ndarray of complex, V/V
        ``C(e^{j w T})`` at each ``w``.
    """
    T = law.T
    w = np.atleast_1d(np.asarray(w, dtype=float))
    x = np.expm1(1j * w * T)
    z = 1.0 + x
    return law.c_i * z / x + law.K_R + law.c_d * x / (x + T / (law.T_f + T))


def inside_unit_circle(lam: np.ndarray) -> np.ndarray:
    """|1 + lambda| < 1 for poles z = 1 + lambda, as ``2 Re lambda + |lambda|^2 < 0``
    (no rounding of 1 + lambda).

    Parameters
    ----------
    lam : ndarray
        The eigenvalues lambda of a delta-form matrix (complex).

    Returns
    -------
    ndarray of bool
        True where the pole z = 1 + lambda lies strictly inside the unit circle.
    """
    lam = np.asarray(lam, dtype=complex)
    return 2.0 * lam.real + np.abs(lam) ** 2 < 0.0


def delta_poles(F: np.ndarray) -> np.ndarray:
    """The eigenvalues lambda of a delta-form matrix (the poles are z = 1 + lambda).

    Parameters
    ----------
    F : ndarray, shape (n, n)
        The delta-form matrix ``A - I``.

    Returns
    -------
    ndarray of complex, shape (n,)
        lambda, in the order :func:`numpy.linalg.eigvals` gives.
    """
    return np.linalg.eigvals(np.asarray(F, dtype=float))


def state_response(
    F: np.ndarray, B: np.ndarray, C: np.ndarray, w: np.ndarray, T: float
) -> np.ndarray:
    """``C ((z - 1) I - F)^-1 B`` at ``z = e^{j w T}``, with ``z - 1 = expm1(j w T)``.

    Parameters
    ----------
    F, B, C : ndarray
        A single-input, single-output system in the delta form, shapes (n, n), (n, 1),
        (1, n).
    w : ndarray, rad/s
        Frequencies.
    T : float, s
        Sampling time.

    Returns
    -------
    ndarray of complex
        The response at each ``w``.
    """
    w = np.atleast_1d(np.asarray(w, dtype=float))
    x = np.expm1(1j * w * T)
    n = F.shape[0]
    M = x[:, None, None] * np.eye(n) - F[None, :, :]
    rhs = np.broadcast_to(B.astype(complex), (w.size, n, 1))
    return (C @ np.linalg.solve(M, rhs))[:, 0, 0]
