"""The E/P valve's hysteretic static curve (Figure 2a): a play operator, then a saturated line.

One model serves the simulator (``epid.sim``) and the fit of ``epid hysteresis``, so a
sweep simulated with known parameters can be fitted back to the same numbers.

Model
-----
The play (backlash) operator of width ``w`` turns the command ``u`` [V] into its internal
state ``z`` [V]::

    z_k = min(max(z_{k-1}, u_k - w/2), u_k + w/2)

The outlet pressure [Pa, relative] is the rising branch ``f`` evaluated at ``z + w/2``::

    p = f(z + w/2)
    f(u) = 0                                          u <= u_dz - b_lo
         = S (u - u_dz + b_lo)^2 / (4 b_lo)           |u - u_dz| < b_lo      (rounded corner)
         = S (u - u_dz)                               linear part
         = p_sat - S (u_k + b_hi - u)^2 / (4 b_hi)    |u - u_k| < b_hi       (rounded corner)
         = p_sat                                      u >= u_k + b_hi

with the slope ``S`` [Pa/V], the saturation knee ``u_k = u_dz + p_sat / S`` and the corner
half-widths ``b_lo``, ``b_hi`` [V] (0 gives sharp corners). On a rising command ``z = u - w/2``
and ``p = f(u)``; on a falling one ``z = u + w/2`` and ``p = f(u + w)``: the falling branch is
the rising branch moved left by ``w``. The quadratic corners are C1: value and slope match
the straight pieces at both ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epid.params import Valve


@dataclass(frozen=True)
class Curve:
    """Parameters of the rising branch ``f`` and the loop width (all SI).

    u_dz : float, V      where the linear part meets zero pressure (rising branch)
    slope : float, Pa/V  slope of the linear part
    p_sat : float, Pa    saturation pressure
    width : float, V     loop width of the play operator
    knee_lo, knee_hi : float, V  half-widths of the rounded corners
    """

    u_dz: float
    slope: float
    p_sat: float
    width: float = 0.0
    knee_lo: float = 0.0
    knee_hi: float = 0.0

    @classmethod
    def from_valve(cls, v: Valve) -> Curve:
        return cls(v.u_dz, v.slope, v.p_sat, v.width, v.knee_lo, v.knee_hi)

    @property
    def u_knee(self) -> float:
        """Command [V] where the linear part meets p_sat on the rising branch."""
        return self.u_dz + self.p_sat / self.slope

    @property
    def linear_range(self) -> tuple[float, float]:
        """(u_lo, u_hi) [V] of the rising branch's straight part, corners excluded."""
        return self.u_dz + self.knee_lo, self.u_knee - self.knee_hi

    def rising(self, u: float) -> float:
        """f(u) [Pa] for one command (plain floats: the simulator's inner loop)."""
        s, b, c = self.slope, self.knee_lo, self.knee_hi
        d = u - self.u_dz
        if d <= -b:
            return 0.0
        if d < b:
            return s * (d + b) * (d + b) / (4.0 * b)
        e = self.u_knee - u
        if e >= c:
            return s * d
        if e > -c:
            return self.p_sat - s * (e + c) * (e + c) / (4.0 * c)
        return self.p_sat

    def rising_array(self, u: np.ndarray) -> np.ndarray:
        """f(u) [Pa], vectorised."""
        u = np.asarray(u, dtype=float)
        s, b, c = self.slope, self.knee_lo, self.knee_hi
        d = u - self.u_dz
        e = self.u_knee - u
        p = np.clip(s * d, 0.0, self.p_sat)
        if b > 0:
            m = np.abs(d) < b
            p[m] = s * (d[m] + b) ** 2 / (4.0 * b)
        if c > 0:
            m = np.abs(e) < c
            p[m] = self.p_sat - s * (e[m] + c) ** 2 / (4.0 * c)
        return p

    def inverse_rising(self, p: float) -> float:
        """The command [V] on the rising branch whose static pressure is ``p`` [Pa].

        ``p`` must lie strictly between 0 and p_sat; the corners are inverted exactly.
        """
        if not 0.0 < p < self.p_sat:
            raise ValueError(f"pressure {p} Pa is outside the valve's range (0, {self.p_sat})")
        s, b, c = self.slope, self.knee_lo, self.knee_hi
        if b > 0 and p < s * b:  # lower corner: p = s (d + b)^2 / (4 b)
            return self.u_dz - b + 2.0 * (b * p / s) ** 0.5
        if c > 0 and p > self.p_sat - s * c:  # upper corner
            return self.u_knee + c - 2.0 * (c * (self.p_sat - p) / s) ** 0.5
        return self.u_dz + p / s

    def play(self, u: np.ndarray, z0: float | None = None) -> np.ndarray:
        """The play operator's state z [V] for a command sequence (z0: initial state)."""
        u = np.asarray(u, dtype=float)
        h = 0.5 * self.width
        z = float(u[0] - h) if z0 is None else float(z0)
        out = np.empty_like(u)
        for i, ui in enumerate(u.tolist()):
            z = min(max(z, ui - h), ui + h)
            out[i] = z
        return out

    def static(self, u: np.ndarray, z0: float | None = None) -> np.ndarray:
        """Steady outlet pressure [Pa] along a (slow) command sequence, hysteresis included."""
        return self.rising_array(self.play(u, z0) + 0.5 * self.width)
