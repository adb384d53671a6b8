r"""A seeded family of plausible rigs: complete sets of truths for the simulator (issue 10).

One seed gives one rig, reproducibly: :func:`rig` draws every parameter from
``numpy.random.default_rng(seed)`` in a fixed order, and :func:`move_plan` draws the rig's
closed-loop moves from a second stream, ``default_rng([1, seed])``, so the moves do not shift
when a parameter is added. A :class:`Rig` gives the simulator's drive
(:meth:`Rig.project`, a :class:`~epid.params.Project`) and its settings
(:meth:`Rig.config`, a :class:`~epid.sim.plant.SimConfig`, which holds the valves'
transport delay), and describes itself in one line (:meth:`Rig.describe`).

The ranges (issue 10, part 1), all drawn uniformly and independently:

==================  =================  ==================================================
m_p                 0.6 - 1.3 kg       piston and slider
m_L                 2 - 6 kg           the load block
F_s                 20 - 50 N          breakaway force, unloaded
F_s loaded / F_s    1.1 - 1.4          the load presses the slider on its guide
F_c / F_s           0.55 - 0.9         the Stribeck drop, the same ratio for both loads
v_s                 5 - 40 mm/s        Stribeck speed (delta stays 2, the epid default)
k_f                 30 - 120 N s/m     viscous friction
T_p                 0.08 - 0.3 s       pressure lag of the valves
K_p                 0.17 - 0.27 MPa/V  valve gain
u_dz                0.7 - 1.2 V        rising dead-zone end (where the line meets 0 Pa)
p_sat               0.40 - 0.50 MPa    saturation pressure
delay               0 - 25 ms          valve transport delay, whole ms (the simulator's dt)
width               0 - 0.3 V          hysteresis loop width
==================  =================  ==================================================

Everything else is the paper's (Table 1: A, V, p_s, p_0, K_m, K_AD, K_DA, T; the 0.5 m
stroke; the transducer line of Eq. 9) or the simulator's default (dead volume, noise
levels, the valve curve's corner half-widths 0.15 V and 0.05 V).

How the valve is made consistent. The simulator has one valve model: the static curve of
:mod:`epid.valve` followed by the lag exp(-h/T_p); it reads ``[valve] slope`` and never
``[pressure] K_p``. The lag's gain K_p of Eq. 8 is therefore the curve's slope on its linear
part, as in the shipped data (``data/README.md``: K_p 0.22 MPa/V is the slope), so a rig
sets ``slope = K_p`` and ``[pressure] K_p = K_p``. Its usable range ``u_lo .. u_hi`` is the
rising branch's straight part, corners excluded (:attr:`epid.valve.Curve.linear_range`,
what ``epid hysteresis --save`` writes): u_lo = u_dz + knee_lo, u_hi = u_dz + p_sat/K_p -
knee_hi. The friction offset u_co is the static equivalent of F_s (the command whose
rising-branch pressure times A is F_s, the other valve vented: what ``epid breakaway
--save`` writes).

Plausibility. A rig whose valve cannot push MARGIN = 1.25 times its loaded breakaway force
within its usable range (A f(u_hi) < 1.25 F_s,loaded) is drawn again from the same
generator: nobody builds a drive that can barely move its load. About 6.5 % of the draws are
redrawn (:func:`rig` counts them in ``Rig.redraws``); every kept rig lies inside the ranges.

Seeds (keep them disjoint; say in the code which seeds chose a constant):

- DESIGN_SEEDS 0-199: the lead designs and tunes laws on these;
- VALIDATION_SEEDS 1000-1099: ``bench/bench_rigs.py`` reports on these;
- CI_SEEDS 5000-5009: the fast test floor (tests/test_rigs.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass

import numpy as np

from epid.params import Friction, Plant, Pressure, Project, Valve
from epid.sim.plant import SimConfig
from epid.valve import Curve

__all__ = [
    "CI_SEEDS",
    "DESIGN_SEEDS",
    "MARGIN",
    "RANGES",
    "VALIDATION_SEEDS",
    "Rig",
    "move_plan",
    "noise_seed",
    "rig",
]

DESIGN_SEEDS = range(0, 200)
VALIDATION_SEEDS = range(1000, 1100)
CI_SEEDS = range(5000, 5010)

#: key -> (low, high, unit) of the uniform draws, SI; drawn in this order
RANGES: dict[str, tuple[float, float, str]] = {
    "m_p": (0.6, 1.3, "kg"),
    "m_L": (2.0, 6.0, "kg"),
    "F_s": (20.0, 50.0, "N"),
    "loaded_ratio": (1.1, 1.4, "1"),
    "F_c_ratio": (0.55, 0.9, "1"),
    "v_s": (0.005, 0.040, "m/s"),
    "k_f": (30.0, 120.0, "N*s/m"),
    "T_p": (0.08, 0.3, "s"),
    "K_p": (0.17e6, 0.27e6, "Pa/V"),
    "u_dz": (0.7, 1.2, "V"),
    "p_sat": (0.40e6, 0.50e6, "Pa"),
    "valve_delay": (0.0, 0.025, "s"),
    "width": (0.0, 0.3, "V"),
}

#: the valve must reach MARGIN x the loaded breakaway force within its usable range
MARGIN = 1.25
_MAX_REDRAWS = 1000

#: the noise stream of each experiment of a rig (see :func:`noise_seed`)
EXPERIMENT_INDEX = {"sweep": 0, "step": 1, "ramp": 2, "ramp_loaded": 3, "loop": 4, "loop_loaded": 5}


def noise_seed(rig_seed: int, experiment: str) -> int:
    """The simulator's noise seed for one experiment of a rig (distinct for every pair).

    Parameters
    ----------
    rig_seed : int
        The rig's seed.
    experiment : str
        A key of :data:`EXPERIMENT_INDEX` (``"sweep"``, ``"step"``, ``"ramp"``,
        ``"ramp_loaded"``, ``"loop"``, ``"loop_loaded"``); a KeyError for any other.

    Returns
    -------
    int
        ``8 * rig_seed`` plus the experiment's index.
    """
    return 8 * int(rig_seed) + EXPERIMENT_INDEX[experiment]


@dataclass(frozen=True)
class Rig:
    """One rig's truths (SI units; the ranges are :data:`RANGES`).

    seed : int                 the rig's seed
    m_p, m_L : float, kg       piston and load masses
    F_s, F_s_loaded : float, N breakaway forces, unloaded and loaded
    F_c_ratio : float, 1       F_c / F_s for both loads
    v_s : float, m/s           Stribeck speed
    k_f : float, N*s/m         viscous friction
    T_p : float, s             pressure lag
    K_p : float, Pa/V          valve gain = static curve slope
    u_dz : float, V            rising dead-zone end
    p_sat : float, Pa          saturation pressure
    valve_delay : float, s     transport delay of the valves (whole ms)
    width : float, V           loop width
    redraws : int              draws rejected by the plausibility rule before this one
    """

    seed: int
    m_p: float
    m_L: float
    F_s: float
    F_s_loaded: float
    F_c_ratio: float
    v_s: float
    k_f: float
    T_p: float
    K_p: float
    u_dz: float
    p_sat: float
    valve_delay: float
    width: float
    redraws: int = 0

    # ------------------------------------------------------------------ the truths
    def valve(self) -> Valve:
        """The ``[valve]`` section: slope = K_p, the usable range = the linear range."""
        base = Valve()
        v = dataclasses.replace(
            base, u_dz=self.u_dz, slope=self.K_p, p_sat=self.p_sat, width=self.width
        )
        lo, hi = Curve.from_valve(v).linear_range
        return dataclasses.replace(v, u_lo=lo, u_hi=hi)

    def friction(self, loaded: bool) -> Friction:
        """Friction for one load; u_co is F_s's static equivalent on the rising branch (for
        a valve that cannot reach F_s, which :func:`rig` never draws: where it saturates)."""
        F_s = self.F_s_loaded if loaded else self.F_s
        curve = Curve.from_valve(self.valve())
        p = F_s / Plant().A
        u_co = curve.inverse_rising(p) if p < curve.p_sat else curve.u_knee + curve.knee_hi
        return Friction(F_s=F_s, F_c=self.F_c_ratio * F_s, u_co=u_co, v_s=self.v_s, delta=2.0)

    def project(self) -> Project:
        """The drive the simulator runs (controller sections: the epid defaults)."""
        plant = dataclasses.replace(Plant(), m_p=self.m_p, m_L=self.m_L, k_f=self.k_f)
        src = f"epid.rigs.family seed {self.seed}"
        keys = ["plant.m_p", "plant.m_L", "plant.k_f"]
        keys += [f"pressure.{k}" for k in ("T_p", "K_p", "theta")]
        keys += [f"valve.{k}" for k in ("u_dz", "slope", "p_sat", "width", "u_lo", "u_hi")]
        keys += [f"friction.{w}.{k}" for w in ("unloaded", "loaded")
                 for k in ("F_s", "F_c", "u_co", "v_s")]  # fmt: skip
        return Project(
            plant=plant,
            pressure=Pressure(T_p=self.T_p, K_p=self.K_p, theta=self.valve_delay),
            valve=self.valve(),
            friction_unloaded=self.friction(False),
            friction_loaded=self.friction(True),
            sources={k: src for k in keys},
        )

    def config(self, seed: int = 0, noise: bool = True) -> SimConfig:
        """The simulator's settings for this rig: its valve delay, noise ``seed``."""
        return SimConfig(valve_delay=self.valve_delay, seed=int(seed), noise=noise)

    # ------------------------------------------------------------------ reporting
    def describe(self) -> str:
        """The rig in one line, engineering units."""
        return (
            f"rig {self.seed}: m_p {self.m_p:.2f} kg, m_L {self.m_L:.2f} kg, "
            f"F_s {self.F_s:.1f}/{self.F_s_loaded:.1f} N, F_c/F_s {self.F_c_ratio:.2f}, "
            f"v_s {1e3 * self.v_s:.1f} mm/s, k_f {self.k_f:.0f} N s/m, T_p {self.T_p:.3f} s, "
            f"K_p {1e-6 * self.K_p:.3f} MPa/V, u_dz {self.u_dz:.2f} V, "
            f"p_sat {1e-6 * self.p_sat:.3f} MPa, delay {1e3 * self.valve_delay:.0f} ms, "
            f"width {self.width:.2f} V"
        )

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def units() -> dict[str, str]:
        u = {k: unit for k, (_, _, unit) in RANGES.items() if k not in ("loaded_ratio",)}
        u.update(seed="1", F_s_loaded="N", redraws="1")
        return u

    def push_margin(self) -> float:
        """A f(u_hi) / F_s,loaded: how many times its loaded breakaway force the valve can
        push within the usable range (at least :data:`MARGIN`)."""
        v = self.valve()
        return Plant().A * Curve.from_valve(v).rising(v.u_hi) / self.F_s_loaded


def _draw(rng: np.random.Generator) -> dict[str, float]:
    d = {k: float(rng.uniform(lo, hi)) for k, (lo, hi, _) in RANGES.items()}
    d["valve_delay"] = int(rng.integers(0, 26)) / 1000.0  # whole ms, 0..25
    return d


def rig(seed: int) -> Rig:
    """The rig of ``seed`` (see the module docstring for the ranges and the redraw rule).

    Parameters
    ----------
    seed : int
        The rig's seed (:data:`DESIGN_SEEDS`, :data:`VALIDATION_SEEDS`, :data:`CI_SEEDS`).

    Returns
    -------
    Rig
        The same rig for the same seed, on any machine (numpy's PCG64 stream).
    """
    rng = np.random.default_rng(int(seed))
    for redraws in range(_MAX_REDRAWS):
        d = _draw(rng)
        ratio = d.pop("loaded_ratio")
        r = Rig(seed=int(seed), F_s_loaded=d["F_s"] * ratio, redraws=redraws, **d)
        if r.push_margin() >= MARGIN:
            return r
    raise RuntimeError(f"rig {seed}: no plausible draw in {_MAX_REDRAWS}")  # pragma: no cover


def move_plan(
    seed: int, stroke: float = 0.5, n_random: int = 8, margin: float = 0.025
) -> tuple[float, ...]:
    """The rig's closed-loop targets [m], from 150 mm.

    First Figure 8's 150 -> 350 -> 150 mm, then ``n_random`` moves whose sizes are spread
    evenly on a log scale over 3-200 mm (one in each of ``n_random`` equal log strata, in
    random order) in a random direction, flipped when the target would leave
    ``margin .. stroke - margin``; targets are rounded to 0.1 mm.

    Parameters
    ----------
    seed : int
        The rig's seed (the moves use their own stream, ``default_rng([1, seed])``).
    stroke : float, m
        The cylinder's stroke.
    n_random : int
        Moves after Figure 8's two.
    margin : float, m
        Targets keep this far from both ends.

    Returns
    -------
    tuple of float, m
        The targets in order (the run starts at 150 mm).
    """
    rng = np.random.default_rng([1, int(seed)])
    lo, hi = np.log(3e-3), np.log(0.2)
    u = (np.arange(n_random) + rng.uniform(size=n_random)) / n_random
    sizes = np.exp(lo + u * (hi - lo))[rng.permutation(n_random)]
    signs = rng.choice([-1.0, 1.0], size=n_random)
    x = 0.15
    targets = [0.35, 0.15]
    for s, d in zip(sizes.tolist(), signs.tolist(), strict=True):
        t = x + d * s
        if not margin <= t <= stroke - margin:
            t = x - d * s
        t = round(t * 1e4) / 1e4
        if t == x:  # a 3 mm move cannot round away, but be safe
            t = x + 1e-4
        targets.append(t)
        x = t
    return tuple(targets)
