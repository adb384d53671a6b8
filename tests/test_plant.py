"""Physics of the sim plant (epid/sim/plant.py): each test pins one law of its docstring."""

import math

import numpy as np
from numpy.testing import assert_allclose

from epid.params import Project
from epid.sim.experiments import volt_to_dac
from epid.sim.plant import Drive, SimConfig
from epid.valve import Curve

P = Project()
QUIET = SimConfig(noise=False)


def test_steady_pressure_equals_static_curve():
    # After 10 T_p at a held command the chamber pressure is the valve's static curve
    # (rising branch from 0 V): f(u) of epid.valve, to 1e-4 of the value (exp(-10) ~ 4.5e-5).
    curve = Curve.from_valve(P.valve)
    for u in (0.5, 0.9, 1.5, 2.3, 3.25, 4.0):
        d = Drive(P, config=SimConfig(noise=False, clamp_x=0.25))
        dac = volt_to_dac(u, P.plant.K_DA)
        for _ in range(round(10 * P.pressure.T_p / P.plant.T) + 2):
            d.advance(dac, 0)
        expected = curve.rising(dac * P.plant.K_DA)
        assert abs(d.p_A - expected) <= 1e-4 * max(expected, 1e3)


def test_pressure_time_constant_is_T_p():
    # Step 0 -> 2.5 V on a clamped piston: the 63.2 % point lies T_p after the valve delay.
    # Sampled at dt = 1 ms (sample_time = dt), interpolated between samples.
    cfg = SimConfig(noise=False, clamp_x=0.25, sample_time=1e-3, valve_delay=0.0)
    d = Drive(P, config=cfg)
    dac = volt_to_dac(2.5, P.plant.K_DA)
    t, p = [0.0], [0.0]
    for _ in range(1500):
        d.advance(dac, 0)
        t.append(d.t)
        p.append(d.p_A)
    p = np.asarray(p)
    target = (1 - math.exp(-1)) * p[-1]
    t63 = np.interp(target, p, np.asarray(t))
    assert_allclose(t63, P.pressure.T_p, rtol=0.02)


def test_piston_below_breakaway_does_not_creep():
    # |A p_L| = 0.98 F_s held for 10 s: not one micrometre of motion (true stiction).
    fr = P.friction_unloaded
    p_target = 0.98 * fr.F_s / P.plant.A
    u = Curve.from_valve(P.valve).inverse_rising(p_target)
    d = Drive(P, config=SimConfig(noise=False), x0=0.25)
    dac = volt_to_dac(u, P.plant.K_DA)
    for _ in range(1000):
        d.advance(dac, 0)
    assert abs(P.plant.A * d.p_A) < fr.F_s
    assert abs(d.x - 0.25) < 1e-6
    assert d.v == 0.0


def test_breakaway_above_F_s_moves_towards_the_force():
    d = Drive(P, config=QUIET, x0=0.25)
    for _ in range(200):
        d.advance(volt_to_dac(2.4, P.plant.K_DA), 0)  # ~0.32 MPa * A = 57 N > 35 N
    assert d.x > 0.26


def test_end_stops_are_inelastic_and_create_no_energy():
    # Drive into the stop at +stroke with full pressure on A, then vent. The piston must stay
    # in [0, stroke], stop dead at the wall, and never gain kinetic energy beyond the work done
    # by the pressure force (checked per step: E_kin never exceeds the accumulated work).
    d = Drive(P, config=QUIET, x0=0.40)
    work, x_prev = 0.0, d.x
    hit = False
    for k in range(400):
        dac_a = volt_to_dac(3.0 if k < 200 else 0.0, P.plant.K_DA)
        F_before = P.plant.A * (d.p_A - d.p_B)
        d.advance(dac_a, 0)
        work += abs(F_before) * abs(d.x - x_prev) + 1e-9
        x_prev = d.x
        assert 0.0 <= d.x <= P.plant.stroke
        assert 0.5 * d.m * d.v**2 <= work
        if d.x == P.plant.stroke:
            hit = True
            assert d.v == 0.0
    assert hit
    assert d.x == P.plant.stroke  # venting A leaves it resting at the stop


def test_same_seed_same_result_and_different_seed_differs():
    def run(seed):
        d = Drive(P, config=SimConfig(seed=seed), x0=0.25)
        out = []
        for k in range(300):
            out.append(d.measure())
            d.advance(volt_to_dac(1.0 + 0.01 * k, P.plant.K_DA), 0)
        return out

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_sensors_quantise_as_the_rig():
    # One ADC count is 1 / (K_m K_AD) = 1 / 4096 m = 0.244 mm (Table 1); the transducer voltage
    # is a multiple of 1/K_AD V, and at p = 0 it reads -offset/gain = 0.273/0.248 = 1.1008 V.
    d = Drive(P, config=QUIET, x0=0.1)
    adc, up_a, _ = d.measure()
    assert adc == round(0.1 * 20 * 204.8)
    assert_allclose(d.adc_to_x(1), 0.244140625e-3)
    assert_allclose(up_a * 204.8, round(up_a * 204.8), atol=1e-9)
    assert abs(up_a - 0.273 / 0.248) <= 0.5 / 204.8 + 1e-12


def test_dac_clamps_to_the_valve_range():
    d = Drive(P, config=QUIET)
    assert d.dac_to_volt(-5) == 0.0
    assert d.dac_to_volt(10**6) == 5.0  # 4095 * 2.44 mV = 9.99 V is clipped to the valves' 5 V
    assert_allclose(d.dac_to_volt(1000), 2.44)


def test_chatter_is_band_limited_with_the_configured_rms():
    # With the piston locked at 0 V the transducer reads chatter + white noise: its RMS is
    # sqrt(chatter^2 + (gain*up_noise)^2 + quantisation^2) within 15 %, and its spectrum peaks
    # near chatter_hz (25 Hz at 100 Hz sampling).
    cfg = SimConfig(clamp_x=0.25, seed=3)
    d = Drive(P, config=cfg)
    ups = []
    for _ in range(8000):
        ups.append(d.measure()[1])
        d.advance(0, 0)
    p = (np.asarray(ups) * P.transducer.gain + P.transducer.offset)[100:]
    q = P.transducer.gain / P.plant.K_AD / math.sqrt(12)
    expected = math.sqrt(cfg.chatter**2 + (P.transducer.gain * cfg.up_noise) ** 2 + q**2)
    assert_allclose(np.std(p), expected, rtol=0.15)
    spec = np.abs(np.fft.rfft(p - p.mean())) ** 2
    f = np.fft.rfftfreq(len(p), d=P.plant.T)
    assert 15 < f[np.argmax(spec)] < 35
