"""Order statistics of the step fit: the sorted distinct values and the median.

numpy's ``np.unique`` and ``np.median`` give the same numbers, but each imports numpy.ma
on its first call (about 10 ms of CPU at every ``epid fit-step``, issue 11's speed
target). These give numpy's results exactly (same algorithm: a sort and a comparison
of neighbours; a partition, and the mean of the two middle values for an even count;
NaN for a NaN among the values).
"""

from __future__ import annotations

import numpy as np

__all__ = ["distinct", "median"]


def distinct(a: np.ndarray) -> np.ndarray:
    """``np.unique(a)`` (flattened, sorted) for values without NaN.

    Parameters
    ----------
    a : numpy.ndarray
        The values (any shape; no NaN).

    Returns
    -------
    numpy.ndarray
        The distinct values, sorted ascending.
    """
    s = np.sort(np.ravel(np.asarray(a)))
    if s.size < 2:
        return s
    keep = np.empty(s.size, dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def median(a) -> float:
    """``float(np.median(a))`` of the flattened values: NaN if one is NaN or there are
    none.

    Parameters
    ----------
    a : array_like
        The values (any shape).

    Returns
    -------
    float
        The median (the mean of the middle two for an even count), or NaN.
    """
    v = np.ravel(np.asarray(a, dtype=float))
    n = v.size
    if n == 0:
        return float("nan")
    k = n // 2
    kth = [k, n - 1] if n % 2 else [k - 1, k, n - 1]  # n - 1: a NaN ends there
    part = np.partition(v, kth)
    if np.isnan(part[-1]):
        return float("nan")
    if n % 2:
        return float(part[k])
    return float(np.mean(part[k - 1 : k + 1]))
