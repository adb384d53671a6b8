"""The checks of a ramp log before and around its breakaways: what no search can use
(lengths, time, non-finite values, no force), a stuck transducer, both valves ramping at
once, a piston moving from the start or resting at an end stop, and no motion at all."""

from __future__ import annotations

import numpy as np

from epid.errors import DataError
from epid.identify.breakaway.onset import rest_test, rising_spans, samples_in
from epid.identify.breakaway.settings import (
    END_MARGIN,
    REST_WINDOW,
    STUCK_MIN_RISE,
    STUCK_SHARE,
)  # fmt: skip
from epid.valve import Curve

__all__ = [
    "check_log",
    "check_moves",
    "check_one_valve",
    "first_rest",
    "check_end_stop",
    "no_motion",
]


def check_log(t: np.ndarray, x: np.ndarray, given: dict[str, np.ndarray], where: str) -> int:
    """The samples of a resting window; a DataError for a log no search can use (no force,
    different lengths, too few samples, time not increasing, a value not finite).

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    x : numpy.ndarray, m
        Piston position.
    given : dict[str, numpy.ndarray]
        The logged columns by role (``u_A``, ``u_B`` [V], ``p_A``, ``p_B`` [Pa], ``F`` [N]),
        those not logged left out.
    where : str
        Names the data in messages (the file name).

    Returns
    -------
    int
        The samples in :data:`REST_WINDOW` (0.2 s) at the median sample time, at least 10.

    Raises
    ------
    DataError
        No pressure nor force column, columns of different lengths, fewer than three resting
        windows of samples, a time that does not increase, or a value that is not finite.
    """
    n = len(t)
    if not {"p_A", "p_B", "F"} & set(given):
        raise DataError(f"{where}: no force: give a chamber pressure or a force sensor column")
    if len(x) != n or any(len(a) != n for a in given.values()):
        raise DataError(f"{where}: the columns have different lengths")
    w_rest = samples_in(t, REST_WINDOW, 10) if n > 1 else 10
    if n < 3 * w_rest:
        raise DataError(
            f"{where}: only {n} samples; a ramp log needs the piston at rest, the ramp and "
            "the breakaway (at least a few seconds)"
        )
    dtk = np.diff(t)
    if np.any(dtk <= 0):
        k = int(np.argmax(dtk <= 0)) + 1
        raise DataError(f"{where}: time does not increase at row {k + 1} (t = {t[k]:g} s)")
    del dtk
    for name, a in {"t": t, **given, "x": x}.items():
        if not np.all(np.isfinite(a)):
            k = int(np.argmax(~np.isfinite(a)))
            raise DataError(f"{where}: column {name} is not a finite number at row {k + 1}")
    return w_rest


def check_moves(
    given: dict[str, np.ndarray], side: str, curve: Curve, where: str, names: dict[str, str]
) -> None:
    """A DataError if chamber ``side``'s pressure does not follow its valve's ramp (module
    docstring, "Stuck transducer").

    Nothing is checked when the command or the pressure of ``side`` is not logged, or when
    the valve curve's rise over the command's range is below :data:`STUCK_MIN_RISE` (50 kPa).

    Parameters
    ----------
    given : dict[str, numpy.ndarray]
        The logged columns by role (``u_A``, ``u_B`` [V], ``p_A``, ``p_B`` [Pa], ...).
    side : str
        ``"A"`` or ``"B"``.
    curve : Curve
        The valve's static curve (its rising branch gives the expected rise, Pa).
    where : str
        Names the data in messages (the file name).
    names : dict[str, str]
        Role -> the log's column name, for the message (a role missing: the role's name).

    Raises
    ------
    DataError
        The chamber's median pressure rises between the command's bottom and top tenths by
        less than :data:`STUCK_SHARE` (25 %) of what the curve gives.
    """
    u, p = given.get(f"u_{side}"), given.get(f"p_{side}")
    if u is None or p is None:
        return
    lo, hi = float(np.min(u)), float(np.max(u))
    expected = curve.rising(hi) - curve.rising(lo)
    if expected < STUCK_MIN_RISE:
        return
    span = hi - lo
    p_lo = float(np.median(p[u <= lo + 0.1 * span]))
    p_hi = float(np.median(p[u >= hi - 0.1 * span]))
    if p_hi - p_lo >= STUCK_SHARE * expected:
        return
    col_p = names.get(f"p_{side}", f"p_{side}")
    col_u = names.get(f"u_{side}", f"u_{side}")
    flat = "stays at" if np.ptp(p) == 0 else "barely moves from"
    raise DataError(
        f"{where}: the pressure of chamber {side} (column {col_p}) {flat} "
        f"{p_lo / 1e6:.4g} MPa while valve {side}'s command (column {col_u}) ramps from "
        f"{lo:.3g} to {hi:.3g} V: it rises by {(p_hi - p_lo) / 1e3:.3g} kPa, where the valve "
        f"curve gives {expected / 1e6:.3g} MPa. Chamber {side}'s transducer looks stuck or "
        "disconnected: check its supply, wiring and A/D channel, and that the column is the "
        f"right one (--col p_{side}=COLUMN)"
    )


def check_one_valve(t, u_A, u_B, w_rest: int, where: str) -> None:
    """A DataError when both valves' commands rise together (over a resting window).

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    u_A, u_B : numpy.ndarray | None, V
        The valves' commands; None (either): nothing to check.
    w_rest : int
        Samples in a resting window: both must rise together for at least this many samples.
    where : str
        Names the data in messages (the file name).

    Raises
    ------
    DataError
        Both commands rise faster than :data:`RISING_RATE` over ``w_rest`` samples or more.
    """
    if u_A is None or u_B is None:
        return
    both = rising_spans(t, u_A, w_rest) & rising_spans(t, u_B, w_rest)
    if np.count_nonzero(both) >= w_rest:
        k0 = int(np.argmax(both))
        raise DataError(
            f"{where}: both valves' commands rise together from t = {t[k0]:.3g} s; "
            "ramp one valve at a time with the other held (vented or constant)"
        )


def first_rest(t, x, w_rest: int, quantum: float, where: str) -> float:
    """The position noise in the first resting window; a DataError when the piston moves
    from the first sample.

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    x : numpy.ndarray, m
        Piston position.
    w_rest : int
        Samples in a resting window.
    quantum : float, m
        Position quantisation step (0 if unknown).
    where : str
        Names the data in messages (the file name).

    Returns
    -------
    float, m
        The residual standard deviation of x about its line over the first ``w_rest``
        samples.

    Raises
    ------
    DataError
        The piston is not at rest (:func:`rest_test`) over the first window.
    """
    at_rest, _, noise_x = rest_test(t[:w_rest], x[:w_rest], quantum)
    if not at_rest:
        dx = float(x[w_rest - 1] - x[0])
        raise DataError(
            f"{where}: the piston moves from the first sample (x changes by {dx * 1e3:.3g} mm "
            f"in the first {t[w_rest - 1] - t[0]:.2g} s); start the log with the piston at rest"
        )
    return noise_x


def check_end_stop(x_rest: float, stroke: float | None, t0: float, where: str) -> None:
    """A DataError when the piston rests at an end stop before a breakaway.

    Parameters
    ----------
    x_rest : float, m
        The resting position before the breakaway.
    stroke : float | None, m
        The stroke; None: no check.
    t0 : float, s
        The breakaway's time, for the message.
    where : str
        Names the data in messages (the file name).

    Raises
    ------
    DataError
        ``x_rest`` is within :data:`END_MARGIN` (1 mm) of 0 or of the stroke.
    """
    if stroke is not None and (x_rest < END_MARGIN or x_rest > stroke - END_MARGIN):
        end = "0" if x_rest < END_MARGIN else f"the stroke ({stroke * 1e3:.4g} mm)"
        raise DataError(
            f"{where}: the piston rests at the end stop x = {x_rest * 1e3:.4g} mm "
            f"(at {end}) before the breakaway at t = {t0:.3g} s; the stop takes part "
            "of the force, so start each ramp with the piston away from the ends"
        )


def no_motion(t, x, F, h: float, stroke: float | None, where: str) -> DataError:
    """The error of a log without a breakaway (at an end stop, or the largest force).

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    x : numpy.ndarray, m
        Piston position.
    F : numpy.ndarray, N
        The force that drives the slider (its largest magnitude, smoothed over 5 samples,
        goes into the message).
    h : float, m
        Half-width of the resting band.
    stroke : float | None, m
        The stroke, for the end-stop message; None: not checked.
    where : str
        Names the data in messages (the file name).

    Returns
    -------
    DataError
        The error to raise (not raised here).
    """
    # the largest force, smoothed over 5 samples so that one chatter peak does not count
    Fs = np.convolve(np.abs(F), np.ones(5) / 5.0, mode="same")
    k = int(np.argmax(Fs))
    if stroke is not None and (x[0] < END_MARGIN or x[0] > stroke - END_MARGIN):
        return DataError(
            f"{where}: no motion, and the piston rests at the end stop x = "
            f"{x[0] * 1e3:.4g} mm (the stop holds it); start the ramp with the piston "
            "away from the ends"
        )
    return DataError(
        f"{where}: no motion: the position stayed within its resting band "
        f"(+-{h * 1e3:.2g} mm); the largest force reached was {Fs[k]:.3g} N at "
        f"t = {t[k]:.3g} s; use a longer ramp (to a higher command)"
    )
