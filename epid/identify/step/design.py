"""The joint model's columns (jumps at the command's change instants) and the data sets
the solver works on: the samples, their block means, or the exact block means of a
uniform log (:mod:`epid.identify.step.varpro`)."""

from __future__ import annotations

import numpy as np

from epid.identify.step import response as resp
from epid.identify.step.varpro import DataSet

__all__ = [
    "Design",
    "block_data",
    "mean_blocks",
    "predict_events",
    "BLOCK_MIN_N",
    "BLOCK_MAX_EVENTS",
]

BLOCK_MIN_N = 50_000  # uniform logs this long with few command changes: exact block means
BLOCK_MAX_EVENTS = 64


class Design:
    """The joint model's columns as jumps at the command's change instants."""

    def __init__(self, t, ev, jumps, names, h, uniform):
        self.t, self.ev, self.jumps, self.names = t, ev, jumps, names
        self.s = t[ev] if ev.size else t[:0]
        self.h, self.uniform = h, uniform
        self._full = None

    def full_signals(self) -> np.ndarray:
        """Each column's held input (jumps accumulated) at every sample, at rest before."""
        if self._full is None:
            n = self.t.size
            out = np.zeros((len(self.names), n))
            for j in range(len(self.names)):
                out[j] = np.repeat(
                    np.concatenate([[0.0], np.cumsum(self.jumps[j])]),
                    np.diff(np.concatenate([[0], self.ev, [n]])),
                )
            self._full = out
        return self._full

    def X_samples(self, T: float, th: float, keep=None) -> np.ndarray:
        if self.uniform:
            W = self.full_signals()
            X = np.array([resp.x_uniform(w, self.h, T, th) for w in W])
        else:
            X = np.array([resp.x_events(self.t, self.s + th, dv, T) for dv in self.jumps])
        return X if keep is None else X[:, keep]

    def X_at(self, tt: np.ndarray, T: float, th: float) -> np.ndarray:
        return np.array([resp.x_events(tt, self.s + th, dv, T) for dv in self.jumps])

    def X_blocks(self, a, m, T: float, th: float) -> np.ndarray:
        sig = self.ev + th / self.h
        if not len(self.jumps):
            return np.array([])
        X = np.empty((len(self.jumps), a.size))  # each row written in place: no copy
        for j, dv in enumerate(self.jumps):
            resp.x_blocks(a, m, sig, dv, self.h / T, out=X[j])
        return X

    def X_blocks_many(self, a, m, Ts, th: float) -> np.ndarray:
        sig = self.ev + th / self.h
        return np.array([resp.x_blocks_many(a, m, sig, dv, self.h / Ts) for dv in self.jumps])

    def combined(self, b: np.ndarray) -> np.ndarray:
        """The output's jump at each change instant (``sum_j b_j jumps_j``)."""
        return np.asarray(b) @ np.asarray(self.jumps)


def block_data(design: Design, y: np.ndarray, starts: np.ndarray, drop: np.ndarray | None):
    """The exact block means of a uniform log as a data set (module docstring).

    Parameters
    ----------
    design : Design
        The joint model's columns.
    y : numpy.ndarray
        The output at every sample (output unit).
    starts : numpy.ndarray of int
        First sample of each block, increasing (the last block runs to the end).
    drop : numpy.ndarray of bool | None
        Per sample, left out of the fit (levels outside the linear range); a block is left
        out when its first sample is. None: every block is kept.

    Returns
    -------
    tuple[DataSet, tuple[numpy.ndarray, numpy.ndarray]]
        The kept blocks' means weighted by their lengths, with the model's exact block means
        as columns; and the kept blocks' starts and lengths (samples, as floats).
    """
    n = y.size
    m = np.diff(np.append(starts, n)).astype(float)
    yb = np.add.reduceat(y, starts) / m
    a = starts.astype(float)
    keep = None if drop is None else ~drop[starts]
    a_k, m_k, y_k = (a, m, yb) if keep is None else (a[keep], m[keep], yb[keep])

    def X(T, th):
        Xf = design.X_blocks(a, m, T, th)
        return Xf if keep is None else Xf[:, keep]

    def X_many(Ts, th):
        Xf = design.X_blocks_many(a, m, Ts, th)
        return Xf if keep is None else Xf[:, :, keep]

    return DataSet(y_k, m_k, X, X_many), (a_k, m_k)


def mean_blocks(design, t, y, keep_idx, m):
    """Block means of ``m`` kept samples; the model at the blocks' mean times.

    Parameters
    ----------
    design : Design
        The joint model's columns.
    t : numpy.ndarray, s
        Sample times.
    y : numpy.ndarray
        The output (output unit).
    keep_idx : numpy.ndarray of int | None
        The samples fitted; None: all.
    m : int
        Samples per block; a shorter last block takes the rest.

    Returns
    -------
    DataSet
        The block means weighted by their lengths, with the model evaluated at the blocks'
        mean times (an approximation, for a coarse start of the search).
    """
    tk = t if keep_idx is None else t[keep_idx]
    yk = y if keep_idx is None else y[keep_idx]
    n = tk.size
    nb = n // m
    tt = tk[: nb * m].reshape(nb, m).mean(1)
    yy = yk[: nb * m].reshape(nb, m).mean(1)
    ww = np.full(nb, float(m))
    if nb * m < n:
        tt = np.append(tt, tk[nb * m :].mean())
        yy = np.append(yy, yk[nb * m :].mean())
        ww = np.append(ww, float(n - nb * m))
    return DataSet(yy, ww, lambda T, th: design.X_at(tt, T, th))


def predict_events(t, ev, J, h, uni, T, th, c) -> np.ndarray:
    """c + the response to the output jumps ``J`` at the samples ``ev``, every sample.

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    ev : numpy.ndarray of int
        The samples where the (held) input jumps.
    J : numpy.ndarray
        The output's jump at each of them (output unit; :meth:`Design.combined`).
    h : float, s
        The sample time (uniform) or the median interval.
    uni : bool
        The sampling is uniform (exact ZOH recursion); else event sums at ``t``.
    T : float, s
        The lag's time constant.
    th : float, s
        The dead time.
    c : float
        The initial level (output unit).

    Returns
    -------
    numpy.ndarray
        The model's output at every sample (output unit).
    """
    n = t.size
    if uni and ev.size <= BLOCK_MAX_EVENTS:
        out = np.full(n, c)
        resp.add_x(out, 0, ev + th / h, J, h / T, 1.0)
        return out
    if uni:
        w = np.repeat(
            np.concatenate([[0.0], np.cumsum(J)]), np.diff(np.concatenate([[0], ev, [n]]))
        )
        return c + resp.x_uniform(w, h, T, th)
    return c + resp.x_events(t, t[ev] + th, J, T)
