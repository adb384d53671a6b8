"""Variable projection: the one least-squares solver behind every step fit.

The model of a data set is ``y ~ c + sum_j b_j X_j(T, theta)``: linear in the level ``c``
(or ``c`` fixed) and the coefficients ``b`` (the gain, the gain times the play width, a
free level), nonlinear only in the time constant T and the dead time theta. For fixed
(T, theta) the linear part is solved exactly (weighted normal equations, centred), so
only (T, theta) are searched:

1. :meth:`Solver.grid`: the profile residual on a grid of log T and theta;
2. :meth:`Solver.polish`: Levenberg-Marquardt on (T, theta) inside their bounds, each
   step re-solving the linear part; the Jacobian rows of the last point (with respect to
   c, b, T, theta) are returned for the covariance.

A data set is the samples themselves, or block means of them (weighted by their
length); :class:`DataSet` hides which. No scipy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["DataSet", "Solution", "Solver", "dot"]


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """The dot product of two vectors, without BLAS.

    OpenBLAS splits a dot product of more than 10,000 elements between threads; on a
    machine whose other cores are busy, waking them costs milliseconds per call (measured:
    a 13,000-element ``a @ b`` 2 us median, 1.3 ms mean). einsum runs in this thread.

    Parameters
    ----------
    a, b : numpy.ndarray
        1-D arrays of the same length.

    Returns
    -------
    float
        ``sum(a * b)``.
    """
    return float(np.einsum("i,i->", a, b))


class DataSet:
    """Data ``y`` with weights ``w`` (None: 1) and the model's columns ``X(T, theta)``,
    shape (p, m); ``X_many(Ts, theta)`` (optional) gives shape (p, len(Ts), m)."""

    def __init__(
        self,
        y: np.ndarray,
        w: np.ndarray | None,
        X: Callable[[float, float], np.ndarray],
        X_many: Callable[[np.ndarray, float], np.ndarray] | None = None,
    ):
        self.y, self.w, self.X, self.X_many = y, w, X, X_many
        if w is None:
            self.sw, self.sy, self.syy, self.wy = float(y.size), float(y.sum()), dot(y, y), y
        else:
            wy = w * y
            self.sw, self.sy, self.syy, self.wy = float(w.sum()), float(wy.sum()), dot(wy, y), wy


@dataclass(frozen=True, eq=False)
class Solution:
    """The optimum on one data set.

    Attributes
    ----------
    T, theta : float, s
        Time constant and dead time.
    c : float
        The level (the fixed one when not fitted).
    b : ndarray
        The linear coefficients, in the order of the columns.
    rss : float
        Weighted residual sum of squares.
    r : ndarray
        Residual ``y - c - b X`` on the data set.
    J : ndarray
        Jacobian rows d yhat / d(params), shape (q, m), in the order of ``names``.
    w : ndarray or None
        The data set's weights.
    names : tuple of str
        Parameter names of ``J``'s rows: ``"c"`` (when fitted), the linear names,
        ``"T"`` and ``"theta"`` (when not fixed).
    """

    T: float
    theta: float
    c: float
    b: np.ndarray
    rss: float
    r: np.ndarray
    J: np.ndarray
    w: np.ndarray | None
    names: tuple[str, ...]


class Solver:
    """Least squares over (T, theta) in ``[T_lo, T_hi] x [0, theta_max]``.

    ``linear`` names the columns' coefficients; ``c`` is the level when it is fixed
    (None: fitted); ``fix_theta`` fixes theta at 0.
    """

    def __init__(
        self,
        T_bounds: tuple[float, float],
        theta_max: float,
        fix_theta: bool,
        linear: tuple[str, ...],
        c: float | None = None,
    ):
        self.T_lo, self.T_hi = T_bounds
        self.theta_max = theta_max
        self.fix_theta = fix_theta
        self.linear = linear
        self.c_fixed = c

    # ------------------------------------------------------------------ the linear part
    def solve(self, d: DataSet, X: np.ndarray) -> tuple[float, np.ndarray, float]:
        """(c, b, rss) of the weighted linear least squares for the columns ``X``."""
        p = X.shape[0]
        Xw = X if d.w is None else X * d.w
        A = np.einsum("im,jm->ij", Xw, X) if p > 1 else np.array([[dot(Xw[0], X[0])]])
        g = np.einsum("im,m->i", X, d.wy) if p > 1 else np.array([dot(X[0], d.wy)])
        if self.c_fixed is None:
            sx = Xw.sum(axis=1)
            my = d.sy / d.sw
            A = A - np.outer(sx, sx) / d.sw
            g = g - sx * my
            cyy = d.syy - d.sy * my
        else:
            c0 = self.c_fixed
            sx = Xw.sum(axis=1)
            g = g - c0 * sx
            cyy = d.syy - 2 * c0 * d.sy + c0 * c0 * d.sw
        diag = np.abs(np.diag(A))
        if not np.all(diag > 1e-12 * max(float(diag.max(initial=0.0)), 1e-300)):
            b = np.zeros(p)
            ok = diag > 1e-12 * max(float(diag.max(initial=0.0)), 1e-300)
            if ok.any():
                b[ok] = np.linalg.lstsq(A[np.ix_(ok, ok)], g[ok], rcond=None)[0]
        else:
            try:
                b = np.linalg.solve(A, g)
            except np.linalg.LinAlgError:
                b = np.linalg.lstsq(A, g, rcond=None)[0]
        rss = max(cyy - float(b @ g), 0.0)
        if self.c_fixed is None:
            c = my - float(b @ sx) / d.sw
        else:
            c = self.c_fixed
        return c, b, rss

    def rss(self, d: DataSet, T: float, theta: float) -> float:
        return self.solve(d, d.X(T, theta))[2]

    # ---------------------------------------------------------------------- the grid
    def grid_points(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        decades = math.log10(self.T_hi / self.T_lo)
        Ts = np.geomspace(self.T_lo, self.T_hi, max(18, int(math.ceil(4 * decades)) + 1))
        if self.fix_theta:
            ths = np.array([0.0])
        else:
            lo = min(max(h, self.theta_max / 100.0), self.theta_max)
            k = max(6, int(math.ceil(3 * math.log10(max(self.theta_max / lo, 1.0)))) + 1)
            ths = np.concatenate([[0.0], np.geomspace(lo, self.theta_max, k)])
        return Ts, ths

    def grid(self, d: DataSet, h: float) -> tuple[float, float]:
        """(1) the (T, theta) of the smallest profile residual on the grid."""
        Ts, ths = self.grid_points(h)
        best = (math.inf, float(Ts[0]), 0.0)
        for th in ths.tolist():
            if d.X_many is not None:
                r = self._rss_many(d, d.X_many(Ts, th))
                k = int(np.argmin(r))
                if r[k] < best[0]:
                    best = (float(r[k]), float(Ts[k]), th)
                continue
            for T in Ts.tolist():
                r = self.rss(d, T, th)
                if r < best[0]:
                    best = (r, T, th)
        return best[1], best[2]

    def _rss_many(self, d: DataSet, X: np.ndarray) -> np.ndarray:
        """The profile residual for every T at once; X has shape (p, nT, m)."""
        w = np.ones(X.shape[2]) if d.w is None else d.w
        A = np.einsum("itm,jtm,m->tij", X, X, w)
        g = np.einsum("itm,m->ti", X, d.wy)
        sx = np.einsum("itm,m->ti", X, w)
        if self.c_fixed is None:
            my = d.sy / d.sw
            A = A - sx[:, :, None] * sx[:, None, :] / d.sw
            g = g - sx * my
            cyy = d.syy - d.sy * my
        else:
            c0 = self.c_fixed
            g = g - c0 * sx
            cyy = d.syy - 2 * c0 * d.sy + c0 * c0 * d.sw
        A = A + np.eye(A.shape[1]) * (1e-12 * np.abs(A).max(axis=(1, 2), keepdims=True) + 1e-300)
        with np.errstate(all="ignore"):
            b = np.linalg.solve(A, g[:, :, None])[:, :, 0]
            r = cyy - np.einsum("ti,ti->t", b, g)
        return np.where(np.isfinite(r), np.maximum(r, 0.0), np.inf)

    # ------------------------------------------------------------------ the polish
    def polish(
        self, d: DataSet, T: float, theta: float, iters: int = 20, tol: float = 1e-7
    ) -> Solution:
        """(2) Levenberg-Marquardt on (T, theta) from the given start, inside the bounds.

        Stops when a step changes T and theta by less than ``tol`` (relative to T).
        """
        T = min(max(T, self.T_lo), self.T_hi)
        theta = 0.0 if self.fix_theta else min(max(theta, 0.0), self.theta_max)
        X = d.X(T, theta)
        c, b, rss = self.solve(d, X)
        lam = 1e-4
        for _ in range(iters):
            J, _ = self._jac(d, T, theta, b, X)
            r = d.y - c - b @ X
            Jw = J if d.w is None else J * d.w
            A = Jw @ J.T
            g = Jw @ r
            sc = np.sqrt(np.diag(A))
            sc[sc == 0] = 1.0
            A = A / np.outer(sc, sc)
            g = g / sc
            improved = False
            q = len(self.linear) + (self.c_fixed is None)
            free = np.ones(A.shape[0], dtype=bool)  # an active bound holds its parameter
            for _ in range(12):
                try:
                    step = np.zeros(A.shape[0])
                    Af = A[np.ix_(free, free)]
                    step[free] = np.linalg.solve(Af + lam * np.eye(Af.shape[0]), g[free])
                    step /= sc
                except np.linalg.LinAlgError:
                    break
                if (
                    not self.fix_theta
                    and free[q + 1]
                    and (
                        (theta <= 0.0 and step[q + 1] < 0)
                        or (theta >= self.theta_max and step[q + 1] > 0)
                    )
                ):
                    free[q + 1] = False  # theta on its bound, pushed out: step without it
                    continue
                if free[q] and (
                    (T <= self.T_lo and step[q] < 0) or (T >= self.T_hi and step[q] > 0)
                ):
                    free[q] = False
                    continue
                Tn = min(max(T + step[q], T / 3, self.T_lo), 3 * T, self.T_hi)
                thn = 0.0 if self.fix_theta else min(max(theta + step[q + 1], 0.0), self.theta_max)
                Xn = d.X(Tn, thn)
                cn, bn, rn = self.solve(d, Xn)
                if rn <= rss:
                    improved = True
                    lam = max(lam / 10.0, 1e-12)
                    break
                lam *= 10.0
            if not improved:
                break
            rel = abs(Tn - T) / T + abs(thn - theta) / T
            T, theta, c, b, rss, X = Tn, thn, cn, bn, rn, Xn
            if rel < tol:
                break
        J, names = self._jac(d, T, theta, b, X)
        return Solution(T, theta, c, b, rss, d.y - c - b @ X, J, d.w, names)

    def _jac(self, d: DataSet, T: float, th: float, b: np.ndarray, X: np.ndarray):
        """Rows d yhat / d(c, b, T, theta) (finite differences in T and theta)."""
        rows = []
        names: list[str] = []
        if self.c_fixed is None:
            rows.append(np.ones(X.shape[1]))
            names.append("c")
        rows.extend(X)
        names.extend(self.linear)
        yx = b @ X
        dT = 1e-5 * T
        rows.append((b @ d.X(T + dT, th) - yx) / dT)
        names.append("T")
        if not self.fix_theta:
            dth = 1e-4 * T
            if th + dth <= self.theta_max:
                rows.append((b @ d.X(T, th + dth) - yx) / dth)
            else:
                rows.append((yx - b @ d.X(T, th - dth)) / dth)
            names.append("theta")
        return np.array(rows), tuple(names)
