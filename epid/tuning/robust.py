"""The damping optimum robust to the dead time: the fastest design whose sampled loop keeps
its margins.

Why. The paper designs the I-PD by Eq. 15 for the continuous loop and leaves the dead time
out ("relatively large time constant of the process"). On its own project, with the valve's
10 ms dead time and the zero-order hold at T = 10 ms, that design's sampled loop is
unstable (phase margin -7.7 deg unloaded). The design exported by default is therefore the
damping optimum that keeps, in the SAMPLED loop (the discrete law at T, the ZOH, the
identified dead time ``[pressure] theta``, the derivative filter N, broken at the valve
command as :mod:`epid.tuning.margins` does):

- a phase margin of at least 45 deg (:data:`REQUIRED_PHASE_MARGIN`);
- a gain margin of at least 6 dB (:data:`REQUIRED_GAIN_MARGIN`): the valve gain K_p may
  double;
- the lower gain margin. The loop has two integrators (plant and I), so it can be
  conditionally stable: a loop gain that drops far enough destabilises it too. Where the
  loop has a lower gain margin, it must be at most -6 dB (:data:`REQUIRED_LOWER_GAIN_MARGIN`):
  the loop gain may halve, the mirror image of the upper 6 dB. An identified K_p is not
  known better than that either way (a supply pressure 20 % down lowers it by as much, and
  the valve curve's slope varies along it). Where it has none (the usual case here, stable
  down to zero gain), nothing more is asked.

The method: keep the damping-optimum shape, scale its less dominant ratios. The design
is Eq. 15 with ``D2 = 0.37`` (the paper's dominant ratio, chosen for an aperiodic
response) and ``D3 = D4 = d`` (the paper keeps both at the same value, 0.5), and the
search finds the largest ``d <= 0.5`` that meets the margins. Why this family:

- From Eq. 15, ``K_R = a1^3 D3 D4^2 / (K_m b0 a2^2)`` and ``D2 T_e = a2 / (a1 D3 D4)``:
  K_R and T_D depend on D3 and D4 alone, D2 then sets only T_1. The dead time limits the
  loop's bandwidth, which K_R and T_D set, so D3 and D4 are the ratios to lower; D2 keeps
  the shape of the dominant response (and, lowered instead, slows the design without
  widening the margins much: the integral is not what the dead time destabilises).
- One parameter, and the speed is monotone in it: ``T_e = a2 / (a1 D2 d^2)`` grows as d
  falls, so "the fastest design" is "the largest feasible d", found by bisection. The
  margins improve as d falls (K_R ~ d^3 lowers the crossover, the phase lost to the dead
  time falls with it): on the paper's project PM = 72, 54, 39, 26, 14, 3, -8 deg at
  d = 0.2, 0.25, ..., 0.5 unloaded.
- d = 0.5 is the paper's design: where it already meets the margins, it is exported as is.

What is given up, measured on the paper's project (D3 and D4 free on a 0.02 grid, same
margins): the fastest (D3, D4) pair at D2 = 0.37 is D3 = 0.40, D4 = 0.22 with T_e = 0.393 s
against this family's 0.441 s (11 % faster, 2 % settling 0.94 s against 1.05 s), at the
cost of a 2-D search. Freeing D2 too reaches T_e = 0.255 s at D2 = 0.60, with 8.6 %
overshoot instead of 0.3 %: no longer the aperiodic response the paper chose D2 for.

The search (:func:`robust_ratios`): d = 0.5 first; then down by factors of 0.8 to the
first d that meets the margins (at most to the floor :data:`D_MIN` 0.05, the project
file's for a ratio, and above ``a2/a1^2``, below which T_D < 0); then bisection between
it and the step above, in log d, to :data:`REL_TOL`. Stepping down from the top, not
bisecting the whole range, keeps the largest feasible d of the scan even where the margins
were not monotone in d (a feasible pocket narrower than one step, above it, would be
missed; none was seen). The plant's frequency response is computed once on one grid
(:func:`epid.tuning.loops.plant_response`), so a candidate costs ``C(z)`` on the grid and,
only when its phase margin is met, three eigenproblems (:func:`_misses`): 10-13 candidates
and about 20 ms of CPU a search (``bench/bench_tune.py``). A dead time of many samples
makes those eigenproblems large (200 states at 2 s and T = 10 ms: seconds).

Written on the paper's project; validated (``tests/test_tuning_robust.py``) on 8 of the
rig family's validation plants (``tests/rigs.py``, seeds 100-107, each with its own valve
delay of 2-22 ms, both loads): the design found meets the margins by the full margins of
:mod:`epid.tuning.margins`, and one 1 % faster misses them; and on the paper's project at
dead times of 0 to 40 ms, where the search's judge and the full margins agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from epid.errors import UsageError
from epid.tuning.design import PAPER_RATIOS, PlantModel, damping_optimum_gains
from epid.tuning.loops import law_response
from epid.tuning.margins import Margins
from epid.tuning.sampled import DERIVATIVE_FILTER_N, discrete_ipd
from epid.units import show

__all__ = [
    "D_MAX",
    "D_MIN",
    "REL_TOL",
    "REQUIRED_GAIN_MARGIN",
    "REQUIRED_LOWER_GAIN_MARGIN",
    "REQUIRED_PHASE_MARGIN",
    "Requirements",
    "RobustSearch",
    "robust_ratios",
]

#: Phase margin the sampled loop must keep [rad] (45 deg).
REQUIRED_PHASE_MARGIN = math.radians(45.0)
#: Gain margin it must keep: the loop gain may grow by this factor (6 dB).
REQUIRED_GAIN_MARGIN = 10.0 ** (6.0 / 20.0)
#: Where the loop has a lower gain margin, it must be at most this factor (-6 dB).
REQUIRED_LOWER_GAIN_MARGIN = 10.0 ** (-6.0 / 20.0)

#: The top of the search, the paper's D3 = D4 (its design).
D_MAX = PAPER_RATIOS[2]
#: The floor of the search: the smallest ratio the project file takes.
D_MIN = 0.05
#: The bisection stops when the feasible d and the infeasible d above it are this close
#: (relative): the design found is within 0.1 % in d (0.2 % in T_e) of the fastest.
REL_TOL = 1e-3
#: The step of the downward scan before the bisection.
_SCAN = 0.8


@dataclass(frozen=True)
class Requirements:
    """What the sampled loop must keep (module docstring; SI: rad, plain factors).

    phase_margin : float, rad
    gain_margin : float        factor the loop gain may grow by (> 1)
    lower_gain_margin : float  where there is one, the factor it may drop to (< 1)
    """

    phase_margin: float = REQUIRED_PHASE_MARGIN
    gain_margin: float = REQUIRED_GAIN_MARGIN
    lower_gain_margin: float = REQUIRED_LOWER_GAIN_MARGIN

    def violations(self, m: Margins) -> list[str]:
        """What ``m`` misses, one phrase each (empty: it meets them all)."""
        if not m.stable:
            return ["unstable"]
        out = []
        if m.phase_margin is None or m.phase_margin < self.phase_margin:
            pm = "none" if m.phase_margin is None else f"{math.degrees(m.phase_margin):.2f} deg"
            out.append(f"phase margin {pm} < {math.degrees(self.phase_margin):g} deg")
        if m.gain_margin is not None and m.gain_margin < self.gain_margin:
            out.append(f"gain margin {m.gain_margin_db:.2f} dB < {_db(self.gain_margin):g} dB")
        if m.lower_gain_margin is not None and m.lower_gain_margin > self.lower_gain_margin:
            out.append(
                f"lower gain margin {m.lower_gain_margin_db:.2f} dB > "
                f"{_db(self.lower_gain_margin):g} dB"
            )
        return out

    def met_by(self, m: Margins) -> bool:
        return not self.violations(m)

    def text(self) -> str:
        return (
            f"phase margin >= {math.degrees(self.phase_margin):g} deg, gain margin >= "
            f"{_db(self.gain_margin):g} dB, lower gain margin (if any) <= "
            f"{_db(self.lower_gain_margin):g} dB"
        )

    def to_dict(self) -> dict:
        return {
            "phase_margin": self.phase_margin,
            "gain_margin": self.gain_margin,
            "gain_margin_db": _db(self.gain_margin),
            "lower_gain_margin": self.lower_gain_margin,
            "lower_gain_margin_db": _db(self.lower_gain_margin),
        }

    @staticmethod
    def units() -> dict[str, str]:
        return {"phase_margin": "rad", "gain_margin": "1", "gain_margin_db": "dB",
                "lower_gain_margin": "1", "lower_gain_margin_db": "dB"}  # fmt: skip


def _db(factor: float) -> float:
    return round(20.0 * math.log10(factor), 9)


@dataclass(frozen=True)
class RobustSearch:
    """The result of :func:`robust_ratios` (SI).

    found : bool                  a design meets the requirements
    ratios : tuple | None         (D2, D3, D4) of the design found
    scale : float | None          its d = D3 = D4
    faster : float | None         the smallest d above it that missed them (None: d = D_MAX)
    faster_misses : tuple         what that design missed
    evaluations : int             candidates judged
    dead_time, T : float, s;  N : float   the sampled loop judged
    reason : str | None           why none was found (with what would help)
    """

    found: bool
    ratios: tuple[float, float, float] | None
    scale: float | None
    faster: float | None
    faster_misses: tuple[str, ...]
    evaluations: int
    dead_time: float
    T: float
    N: float
    requirements: Requirements
    reason: str | None = None

    def to_dict(self) -> dict:
        return {
            "found": self.found,
            "method": (
                "Eq. 15 with D2 = 0.37 and D3 = D4 = d; the largest d <= 0.5 whose sampled "
                "loop (ZOH at T, dead time, D filter N, broken at the valve command) meets "
                "the requirements, by a downward scan (x0.8) and bisection in log d"
            ),
            "ratios": None if self.ratios is None else list(self.ratios),
            "scale": self.scale,
            "faster": self.faster,
            "faster_misses": list(self.faster_misses),
            "evaluations": self.evaluations,
            "dead_time": self.dead_time,
            "T": self.T,
            "N": self.N,
            "requirements": self.requirements.to_dict(),
            "reason": self.reason,
        }

    @staticmethod
    def units() -> dict[str, str]:
        u = {"ratios": "1", "scale": "1", "faster": "1", "dead_time": "s", "T": "s", "N": "1"}
        u.update({f"requirements.{k}": v for k, v in Requirements.units().items()})
        return u


def _search_grid(plant: PlantModel, T: float, D2: float, d_min: float) -> np.ndarray:
    """One frequency grid for every candidate [rad/s]: from the slowest candidate's 1/T_e
    and the plant's poles, a decade factor of 1e4 below, to the Nyquist frequency."""
    from epid.tuning.margins import _grid

    slowest_T_e = plant.a2 / (plant.a1 * D2 * d_min * d_min)
    poles = np.roots([plant.a2, plant.a1, 1.0])
    return _grid(np.concatenate([[1.0 / slowest_T_e], poles]), T)


def robust_ratios(
    plant: PlantModel,
    T: float,
    dead_time: float,
    N: float = DERIVATIVE_FILTER_N,
    requirements: Requirements | None = None,
    D2: float = PAPER_RATIOS[0],
) -> RobustSearch:
    """The fastest damping optimum ``(D2, d, d)`` whose sampled loop meets ``requirements``.

    Parameters
    ----------
    plant : PlantModel
        b0 [m/(V*s)], a1 [s], a2 [s^2], K_m [V/m] (Eq. 11).
    T : float, s
        Sampling time.
    dead_time : float, s
        The valve's dead time in the sampled loop.
    N : float
        Derivative filter ratio of the discrete law.
    requirements : Requirements | None
        The margins to keep (module docstring); None: the defaults.
    D2 : float
        The dominant ratio, kept (the paper's 0.37).

    Returns
    -------
    RobustSearch
        ``found`` False, with ``reason``, when no d in the range meets them.
    """
    if not (math.isfinite(dead_time) and dead_time >= 0):
        raise UsageError(f"dead time {dead_time!r} s must be zero or positive")
    requirements = requirements or Requirements()
    # T_D >= 0 needs D4 > a2/a1^2 (epid.tuning.design.damping_optimum_gains)
    d_min = max(D_MIN, plant.a2 / plant.a1**2 * (1.0 + 1e-9))
    grid = _search_grid(plant, T, D2, d_min)
    from epid.tuning.loops import plant_response

    G = plant_response(plant, T, dead_time, grid)
    seen: dict[float, list[str]] = {}

    def judge(d: float) -> list[str]:
        if d not in seen:
            try:
                K_R, T_1, T_D = damping_optimum_gains(plant, D2, d, d)
            except UsageError as e:
                seen[d] = [str(e)]
            else:
                law = discrete_ipd(K_R, T_1, T_D, T, N)
                seen[d] = _misses(plant, law, dead_time, grid, G, requirements)
        return seen[d]

    def result(lo: float | None, hi: float | None, reason: str | None = None) -> RobustSearch:
        return RobustSearch(
            found=lo is not None,
            ratios=None if lo is None else (D2, lo, lo),
            scale=lo,
            faster=hi,
            faster_misses=() if hi is None else tuple(seen[hi]),
            evaluations=len(seen),
            dead_time=float(dead_time),
            T=T,
            N=N,
            requirements=requirements,
            reason=reason,
        )

    if not judge(D_MAX):
        return result(D_MAX, None)
    hi, lo = D_MAX, max(d_min, D_MAX * _SCAN)
    while judge(lo):
        if lo <= d_min:
            return result(None, None, _no_design(plant, T, dead_time, D2, d_min, seen[lo]))
        hi, lo = lo, max(d_min, lo * _SCAN)
    while hi / lo - 1.0 > REL_TOL:
        mid = math.sqrt(lo * hi)
        if judge(mid):
            hi = mid
        else:
            lo = mid
    return result(lo, hi)


def _no_design(
    plant: PlantModel, T: float, dead_time: float, D2: float, d_min: float, misses: list[str]
) -> str:
    """One line: no design in the range, why, and what would help."""
    return (
        f"no damping optimum (D2 = {D2:g}, D3 = D4 from 0.5 down to {d_min:.3g}) keeps "
        f"the margins with the {show(dead_time, 's', 'theta')} dead time at T = {T:g} s (the "
        f"slowest misses: {'; '.join(misses)}); a shorter dead time (a faster valve, "
        "shorter hoses), a shorter T, or --D2/--D3/--D4 chosen by hand would help"
    )


def _misses(
    plant: PlantModel,
    law,  # noqa: ANN001 (a DiscreteIPD)
    dead_time: float,
    grid: np.ndarray,
    G: np.ndarray,
    req: Requirements,
) -> list[str]:
    """What the sampled loop of ``law`` misses of ``req``: :meth:`Requirements.violations`
    of its :func:`epid.tuning.margins.sampled_margins`, computed with less.

    ``G`` is the plant's response on ``grid``, so ``L = C G`` costs ``C(z)`` alone. The
    phase margin comes first, from the gain crossovers (refined on the exact response, as
    the margins are): most candidates miss it and need no eigenproblem. The stability
    changes only at the phase crossovers' factors ``1/|L|`` (:mod:`epid.tuning.margins`),
    so a loop stable at the gain factors 1, ``req.gain_margin``, ``req.lower_gain_margin``
    and between every two factors that lie within them keeps both gain margins: three
    eigenproblems, not one per factor (a 1 s dead time has a hundred; each costs an
    eigenproblem of the dead time's size).
    """
    from epid.tuning.loops import delta_poles, inside_unit_circle, sampled_open_loop_states
    from epid.tuning.margins import _crossings, sampled_response

    def L(x: float) -> complex:
        return complex(sampled_response(plant, law, dead_time, np.array([x]))[0])

    resp = law_response(law, grid) * G
    gain_x = _crossings(lambda x: math.log(abs(L(x))), grid, np.log(np.abs(resp)),
                        np.ones(grid.size, bool))  # fmt: skip
    pms = [(math.pi + a if a <= 0 else a - math.pi) for a in (np.angle(L(x)) for x in gain_x)]
    pm = min(pms, default=None)
    if pm is None or pm < req.phase_margin:
        shown = "none" if pm is None else f"{math.degrees(pm):.2f} deg"
        return [f"phase margin {shown} < {math.degrees(req.phase_margin):g} deg"]
    arg = np.angle(-resp)
    near = (np.abs(arg) < 0.5 * math.pi) & (np.abs(resp) > 0.5 / req.gain_margin)
    near &= np.abs(resp) < 2.0 / req.lower_gain_margin
    phase_x = _crossings(lambda x: float(np.angle(-L(x))), grid, arg, near)
    lo, hi = req.lower_gain_margin, req.gain_margin
    factors = sorted(f for f in (1.0 / abs(L(x)) for x in phase_x) if lo < f < hi)
    edges = [lo, *factors, hi]
    points = {1.0, lo, hi, *(math.sqrt(a * b) for a, b in zip(edges[:-1], edges[1:], strict=True))}
    F, B, C = sampled_open_loop_states(plant, law, dead_time)
    BC = B @ C
    out = []
    for k in sorted(points):
        if not np.all(inside_unit_circle(delta_poles(F - k * BC))):
            out.append("unstable" if k == 1.0 else (
                f"gain margin < {_db(hi):g} dB" if k > 1.0
                else f"lower gain margin > {_db(lo):g} dB"))  # fmt: skip
    return sorted(set(out))
