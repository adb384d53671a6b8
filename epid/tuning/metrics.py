"""Step-response metrics of the tuned loops and of the simulator.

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
from dataclasses import asdict, dataclass

import numpy as np

from epid.errors import UsageError

__all__ = ["StepMetrics", "step_metrics"]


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

    Parameters
    ----------
    t : ndarray, s
        Sample times, increasing; the step is at ``t[0]``.
    y : ndarray
        The response at ``t``, in any unit (the same as ``y0`` and ``y_final``).
    y0 : float
        The value before the step.
    y_final : float
        The target value.
    band : float
        Settling band, a fraction of ``|h|`` (0.02: 2 %).

    Returns
    -------
    StepMetrics
        Overshoot [%], t_100, rise and settling times [s] from ``t[0]``, each None when not
        reached (definitions in the module docstring).

    Raises
    ------
    UsageError
        When the step size ``y_final - y0`` is zero or not finite.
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
