"""The result of a breakaway search: each event and the events of a log (frozen, SI)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from epid.identify.runaway import Asymmetry, Runaway, asymmetry, combine

__all__ = ["BreakawayEvent", "Breakaway"]


@dataclass(frozen=True)
class BreakawayEvent:
    """One breakaway (all SI).

    t_break : float, s        motion onset (change-point fit)
    direction : int           +1 valve A drives (towards +x), -1 valve B drives
    F_s : float, N            breakaway force, direction * A (p_A - p_B) at t_break
    u_co : float or None, V   the active valve's logged command at t_break (None: no commands)
    u_static : float or None, V  static-equivalent command (rising branch, other chamber vented)
    rate : float or None, V/s  the active command's ramp rate before the onset
    lag : float, V            rate * T_p, how far the logged command leads the pressure
    sigma_t : float, s        standard deviation of t_break
    sigma_F : float, N        standard uncertainty of F_s
    sigma_u : float or None, V  standard uncertainty of u_co (rate * sigma_t)
    F_noise : float, N        standard deviation of A (p_A - p_B) about its line at rest
    x_rest : float, m         resting position before the breakaway
    band : float, m           half-width of the resting band used for the detection
    index : int               first sample after t_break
    runaway : Runaway or None  F_c from the slide after the onset (None: not estimated)
    """

    t_break: float
    direction: int
    F_s: float
    u_co: float | None
    u_static: float | None
    rate: float | None
    lag: float
    sigma_t: float
    sigma_F: float
    sigma_u: float | None
    F_noise: float
    x_rest: float
    band: float
    index: int
    runaway: Runaway | None = None

    def to_dict(self) -> dict:
        return {
            "F_s": self.F_s,
            "u_co": self.u_co,
            "u_static": self.u_static,
            "t_break": self.t_break,
            "direction": self.direction,
            "rate": self.rate,
            "lag": self.lag,
            "x_rest": self.x_rest,
            "band": self.band,
            "uncertainties": {
                "F_s": self.sigma_F,
                "u_co": self.sigma_u,
                "t_break": self.sigma_t,
                "F_noise": self.F_noise,
            },
            "runaway": None if self.runaway is None else self.runaway.to_dict(),
        }

    @staticmethod
    def units() -> dict[str, str]:
        return {
            "F_s": "N",
            "u_co": "V",
            "u_static": "V",
            "t_break": "s",
            "direction": "1",
            "rate": "V/s",
            "lag": "V",
            "x_rest": "m",
            "band": "m",
            "uncertainties.F_s": "N",
            "uncertainties.u_co": "V",
            "uncertainties.t_break": "s",
            "uncertainties.F_noise": "N",
            **{f"runaway.{k}": v for k, v in Runaway.units().items()},
        }


@dataclass(frozen=True)
class Breakaway:
    """Result of :func:`find_breakaways`: the events in time order (at least one).

    ``F_s``, ``u_co``, ``u_static``, ``t_break`` and ``direction`` are those of the first
    event; :meth:`mean` averages F_s and the offsets over all events (both directions).
    """

    events: tuple[BreakawayEvent, ...]
    noise_x: float  # m, position noise (standard deviation) in the first resting window

    @property
    def first(self) -> BreakawayEvent:
        return self.events[0]

    @property
    def F_s(self) -> float:
        return self.first.F_s

    @property
    def u_co(self) -> float:
        return self.first.u_co

    @property
    def t_break(self) -> float:
        return self.first.t_break

    @property
    def direction(self) -> int:
        return self.first.direction

    def mean(self, key: str) -> float | None:
        """Mean of ``key`` ("F_s", "u_co" or "u_static") over the events (None if missing)."""
        vals = [getattr(e, key) for e in self.events]
        if any(v is None for v in vals):
            return None
        return float(np.mean(vals))

    def directions(self) -> list[int]:
        """The directions with an event: +1, -1 or both, in that order."""
        return [d for d in (1, -1) if any(e.direction == d for e in self.events)]

    def breakaway_force(self, direction: int) -> float | None:
        """Mean F_s of one direction's events [N] (None without one)."""
        vals = [e.F_s for e in self.events if e.direction == direction]
        return float(np.mean(vals)) if vals else None

    def coulomb(self, direction: int) -> Runaway | None:
        """F_c of one direction from its run-aways (None if none gave one)."""
        runs = [e.runaway for e in self.events if e.direction == direction and e.runaway]
        return combine(runs)

    @property
    def F_c(self) -> float | None:
        """F_c [N]: the mean of both directions' (or the one direction's), None if none."""
        vals = [r.F_c for r in (self.coulomb(1), self.coulomb(-1)) if r is not None]
        return float(np.mean(vals)) if vals else None

    def asymmetry(self) -> Asymmetry | None:
        """(F_c(+x) - F_c(-x)) / 2 with its interval (None without both directions)."""
        return asymmetry(self.coulomb(1), self.coulomb(-1))

    def breakaway_asymmetry(self) -> Asymmetry | None:
        """(F_s(+x) - F_s(-x)) / 2 with its 95 % interval from the events' sigma_F."""
        by = {d: [e for e in self.events if e.direction == d] for d in (1, -1)}
        if not by[1] or not by[-1]:
            return None
        mean = {d: float(np.mean([e.F_s for e in ev])) for d, ev in by.items()}
        se = {d: math.sqrt(sum(e.sigma_F**2 for e in ev)) / len(ev) for d, ev in by.items()}
        asym = 0.5 * (mean[1] - mean[-1])
        half = 1.96 * 0.5 * math.hypot(se[1], se[-1])
        return Asymmetry(F_c=0.5 * (mean[1] + mean[-1]), asym=asym, ci=(asym - half, asym + half))

    def to_dict(self) -> dict:
        coulomb = {}
        for key, d in (("pos", 1), ("neg", -1)):
            r = self.coulomb(d)
            coulomb[key] = None if r is None else r.to_dict()
        asym = self.asymmetry()
        coulomb["asymmetry"] = None if asym is None else asym.to_dict()
        brk = self.breakaway_asymmetry()
        return {
            "F_s": self.F_s,
            "u_co": self.u_co,
            "u_static": self.first.u_static,
            "t_break": self.t_break,
            "direction": self.direction,
            "F_c": self.F_c,
            "F_s_by_direction": {"pos": self.breakaway_force(1), "neg": self.breakaway_force(-1)},
            "F_s_asymmetry": None if brk is None else brk.to_dict(),
            "mean": {k: self.mean(k) for k in ("F_s", "u_co", "u_static")},
            "coulomb": coulomb,
            "noise_x": self.noise_x,
            "events": [e.to_dict() for e in self.events],
        }

    @staticmethod
    def units() -> dict[str, str]:
        u = {
            "F_s": "N",
            "u_co": "V",
            "u_static": "V",
            "t_break": "s",
            "direction": "1",
            "mean.F_s": "N",
            "mean.u_co": "V",
            "mean.u_static": "V",
            "F_c": "N",
            "F_s_by_direction.pos": "N",
            "F_s_by_direction.neg": "N",
            "noise_x": "m",
        }
        u.update({f"F_s_asymmetry.{k}": v for k, v in Asymmetry.units().items()})
        for key in ("pos", "neg"):
            u.update({f"coulomb.{key}.{k}": v for k, v in Runaway.units().items()})
        u.update({f"coulomb.asymmetry.{k}": v for k, v in Asymmetry.units().items()})
        u.update({f"events.{k}": v for k, v in BreakawayEvent.units().items()})
        return u
