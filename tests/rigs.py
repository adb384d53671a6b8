"""A small seeded family of plausible rigs for the friction tests (issue 10's ranges).

Each rig is a complete :class:`~epid.params.Project` (the simulator's truth) and a valve
transport delay. Ranges: m_p 0.6-1.3 kg, m_L 2-6 kg (moving mass at most 7 kg), F_s
20-50 N unloaded (1.1-1.4 times that loaded), F_c/F_s 0.55-0.9, v_s 5-40 mm/s, k_f
30-120 N s/m, T_p 0.08-0.3 s, K_p 0.17-0.27 MPa/V, dead-zone end 0.7-1.2 V, p_sat
0.40-0.50 MPa, delay 0-25 ms, loop width 0-0.3 V. ``asym`` draws a per-direction
friction as well (F_s and F_c up to +-``asym`` of their value).

Seeds: 0-19 are the *tuning* rigs (the run-away constants of epid.identify.runaway were
chosen on them), 100-139 the *validation* rigs (the tests and bench/runaway_accuracy.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from epid.params import Friction, Project
from epid.sim.experiments import EXPERIMENTS, SimLog
from epid.sim.plant import SimConfig

TUNING = range(0, 20)
VALIDATION = range(100, 140)


def rig(seed: int, asym: float = 0.0) -> tuple[Project, float]:
    """(project, valve delay [s]) of rig ``seed``."""
    r = np.random.default_rng(1000 + seed)
    m_p = r.uniform(0.6, 1.3)
    m_L = min(r.uniform(2.0, 6.0), 7.0 - m_p)
    F_s = r.uniform(20.0, 50.0)
    ratio = r.uniform(0.55, 0.9)
    F_sL = F_s * r.uniform(1.1, 1.4)
    v_s = r.uniform(0.005, 0.04)
    k_f = r.uniform(30.0, 120.0)
    T_p = r.uniform(0.08, 0.3)
    K_p = r.uniform(0.17e6, 0.27e6)
    u_dz = r.uniform(0.7, 1.2)
    p_sat = r.uniform(0.40e6, 0.50e6)
    delay = float(r.integers(0, 26)) * 1e-3
    width = r.uniform(0.0, 0.3)
    a_s, a_c = r.uniform(-asym, asym, 2)

    def friction(F: float) -> Friction:
        F_c = ratio * F
        return Friction(F_s=F, F_c=F_c, v_s=v_s, F_s_asym=a_s * F, F_c_asym=a_c * F_c)

    P = Project()
    P = dataclasses.replace(
        P,
        plant=dataclasses.replace(P.plant, m_p=m_p, m_L=m_L, k_f=k_f),
        pressure=dataclasses.replace(P.pressure, T_p=T_p, K_p=K_p),
        valve=dataclasses.replace(P.valve, u_dz=u_dz, slope=K_p, p_sat=p_sat, width=width),
        friction_unloaded=friction(F_s),
        friction_loaded=friction(F_sL),
    )
    return P, delay


def simulate(name: str, project: Project, loaded: bool, seed: int, delay: float = 0.01,
             **options: float) -> SimLog:  # fmt: skip
    """Experiment ``name`` on ``project`` with noise seed ``seed`` and valve delay ``delay``."""
    config = SimConfig(seed=seed, valve_delay=delay)
    return EXPERIMENTS[name].run(project, loaded, config, **options)


def ramp_arrays(project: Project, log: SimLog) -> dict[str, np.ndarray]:
    """The ramp log's columns in SI (pressures through the project's transducer line)."""
    c = log.columns
    tr = project.transducer
    return {
        "t": c["t [s]"],
        "u_A": c["u_A [V]"],
        "u_B": c["u_B [V]"],
        "p_A": tr.gain * c["up_A [V]"] + tr.offset,
        "p_B": tr.gain * c["up_B [V]"] + tr.offset,
        "x": c["x [m]"],
    }
