"""Standard errors of a step fit, and its fit %.

Standard errors come from the Jacobian J of the residual at the optimum. With white
residuals: ``cov = s^2 (J^T J)^-1``, ``s^2 = RSS / (n - p)``. E/P valve chatter is coloured
(band-limited, tens of Hz), which makes that formula wrong (too narrow or too wide,
depending on how the noise spectrum overlaps the model's sensitivities). So the residual's
autocorrelation is measured; if it is significant up to lag ``L0`` the covariance is the
batch-means sandwich ``(J^T J)^-1 (sum_b g_b g_b^T) (J^T J)^-1`` with ``g_b`` the score
``J^T r`` summed over contiguous blocks of ``L = 4 L0`` samples (consistent for noise whose
correlation dies out within a block). The 95 % intervals are ``estimate +- 1.96 stderr``
(normal approximation). They do not include model error (a plant that is not first
order, valve nonlinearity outside the linear range), which the fit % and the residual
plot show. Fit % is MATLAB ``compare``'s NRMSE fit: ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``.
"""

from __future__ import annotations

import math

import numpy as np

from epid.identify.step.varpro import Solution, dot

__all__ = ["covariance", "fit_stats", "Z95"]

Z95 = 1.959963984540054


def covariance(sol: Solution) -> tuple[np.ndarray, str]:
    """Parameter covariance (rows of ``sol.names``) and the method: "white" or
    "batch means (L samples)". A block mean of m samples weighs m.

    Parameters
    ----------
    sol : Solution
        The optimum (its Jacobian, residual and weights).

    Returns
    -------
    tuple[numpy.ndarray, str]
        The covariance matrix, in the products of the parameters' units (s^2 for T and
        theta), and the method: ``"white"`` for an uncorrelated residual, else batch
        means over 4 correlation lengths (at least 10 batches per parameter).
    """
    C, r, w = sol.J, sol.r, sol.w
    p = C.shape[0]
    n = r.size
    Cw = C if w is None else C * w
    A = Cw @ C.T
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(A)
    wr = r if w is None else w * r
    s2 = dot(wr, r) / max(n - p, 1)
    L0 = correlation_length(r)
    if L0 == 0:
        return s2 * inv, "white"
    L = 4 * L0
    nb = n // L
    if nb < 10 * p:
        L = max(1, n // (10 * p))
        nb = n // L
    S = C * wr
    G = S[:, : nb * L].reshape(p, nb, L).sum(2)
    if nb * L < n:
        G = np.concatenate([G, S[:, nb * L :].sum(1, keepdims=True)], axis=1)
    G = G.T
    cov = inv @ (G.T @ G) @ inv * n / max(n - p, 1)
    return cov, f"batch means ({L} samples)"


def stderrs(sol: Solution, cov: np.ndarray) -> dict[str, float]:
    return {nm: float(math.sqrt(max(cov[i, i], 0.0))) for i, nm in enumerate(sol.names)}


def correlation_length(r: np.ndarray) -> int:
    """The last lag at which the residual's autocorrelation is significant (0: white)."""
    n = r.size
    seg = r
    if n > 65536:
        a = (n - 65536) // 2
        seg = r[a : a + 65536]
    m = seg.size
    if m < 50:
        return 0
    v = seg - seg.mean()
    nfft = 1 << int(math.ceil(math.log2(2 * m)))
    f = np.fft.rfft(v, nfft)
    ac = np.fft.irfft(f * np.conj(f), nfft)[: m // 8]
    if ac[0] <= 0:
        return 0
    rho = ac / ac[0]
    thr = max(0.1, 5.0 / math.sqrt(m))
    sig = np.flatnonzero(np.abs(rho[1:]) > thr)
    return int(sig[-1] + 1) if sig.size else 0


def centred_norm(y: np.ndarray) -> float:
    """``||y - mean(y)||`` in chunks of 64 Ki samples (no array of y's length)."""
    c = float(y.mean())
    B = 65536
    buf = np.empty(min(y.size, B))
    acc = 0.0
    for a in range(0, y.size, B):
        d = buf[: min(y.size - a, B)]
        np.subtract(y[a : a + d.size], c, out=d)
        acc += dot(d, d)
    return math.sqrt(acc)


def fit_stats(y: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """(fit %, RMS) of the residual ``r = y - yhat``.

    Parameters
    ----------
    y : numpy.ndarray
        The data (output unit).
    r : numpy.ndarray
        The residual (output unit).

    Returns
    -------
    tuple[float, float]
        The NRMSE fit, 100 (1 - |r| / |y - mean(y)|) % (NaN for a constant ``y``), and the
        residual RMS (output unit).
    """
    rn = math.sqrt(dot(r, r))
    den = centred_norm(y)
    fp = float("nan") if den == 0.0 else 100.0 * (1.0 - rn / den)
    return fp, rn / math.sqrt(max(r.size, 1))
