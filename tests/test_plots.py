"""The figures, through matplotlib's objects (no pixels): labels and units, what each marks,
and a layout with every text inside the figure and legends clear of the data.

Issue 13, point 5: the square wave's error panel, the breakaway zoom and saved offset, the
step fit's labels, units and residual, the valve curve's saved command limits.
"""

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epid import workflow as wf
from epid.params import Project
from epid.plots.closedloop import ERROR_BAND, draw_square, error_limit
from epid.plots.friction import draw_breakaway, draw_friction
from epid.plots.identify import draw_calibration, draw_hysteresis
from epid.plots.step import StepAxes, draw_step_fit, startup_end
from epid.sim.experiments import run_experiment
from epid.units import fmt, show
from tests.figures import layout_problems, legend_covers_data

DATA = Path(__file__).resolve().parent.parent / "data"
P = Project()


@pytest.fixture(scope="module", params=["paper", "improved"])
def square(request):
    return run_experiment("square", P, loaded=False, law=request.param)


def _legend_labels(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


# ---------------------------------------------------------------------------- square


def test_square_wave_has_an_error_panel_with_the_band_and_the_counts(square):
    fig = draw_square(square)
    ax_x, ax_e, ax_u = fig.axes
    assert ax_x.get_ylabel() == "x [mm]" and ax_u.get_ylabel() == "command [V]"
    assert ax_e.get_ylabel() == "x - x_ref [mm]" and ax_u.get_xlabel() == "t [s]"
    # the error panel sits between the position and the commands, on the same time axis
    assert ax_x.get_position().y0 > ax_e.get_position().y0 > ax_u.get_position().y0
    assert ax_e.get_shared_x_axes().joined(ax_e, ax_x)
    labels = _legend_labels(ax_e)
    assert "+/-1 mm (the paper)" in labels and "+/-1 count (0.2441 mm)" in labels
    # the band spans exactly +/-1 mm; the count lines at +/-1/(K_m K_AD) = 0.244 mm
    band = next(p for p in ax_e.patches)
    ys = band.get_path().transformed(band.get_patch_transform()).vertices[:, 1]
    assert_allclose([ys.min(), ys.max()], [-1.0, 1.0])
    levels = sorted(ln.get_ydata()[0] for ln in ax_e.get_lines() if ln.get_linestyle() == "--")
    assert_allclose(levels, [-1e3 / (20 * 204.8), 1e3 / (20 * 204.8)])
    # the scale shows the settled error (improved: under 1 mm; paper: the limit cycle)
    lo, hi = ax_e.get_ylim()
    sse = 1e3 * square.result.max_steady_state_error
    assert hi == -lo and hi >= max(2.5, 1.3 * sse - 1e-9) and hi < 20.0
    # the error trace is x - x_ref in mm
    c = square.columns
    err = next(ln for ln in ax_e.get_lines() if ln.get_label().startswith("x - x_ref"))
    e = 1e3 * (np.asarray(c["x [m]"]) - np.asarray(c["r [m]"]))
    inside = np.abs(e) < hi
    assert_allclose(err.get_ydata()[inside], e[inside])


def test_square_wave_legends_are_off_the_traces(square):
    fig = draw_square(square)
    assert [legend_covers_data(ax) for ax in fig.axes] == [0, 0, 0]
    assert layout_problems(fig) == []


def test_square_wave_commands_are_readable_valve_a_up_b_down_and_means_per_100_ms(square):
    """Issue 22: the command panel was a solid block of valve switching (the paper's law
    switches a valve every few 10 ms samples): valve A is drawn up, valve B down, each as
    its held steps (thin) and its mean per 100 ms (bold, 10 samples a window)."""
    fig = draw_square(square)
    ax_u = fig.axes[2]
    assert ax_u.get_ylabel() == "command [V]" and ax_u.get_xlabel() == "t [s]"
    c = square.columns
    t = np.asarray(c["t [s]"], float)
    u_A, u_B = (np.asarray(c[k], float) for k in ("u_A [V]", "u_B [V]"))
    line = {ln.get_label(): ln for ln in ax_u.get_lines()}
    assert set(_legend_labels(ax_u)) == {
        "u_A (valve A, up), held", "u_A mean per 100 ms",
        "u_B (valve B, down), held", "u_B mean per 100 ms",
    }  # fmt: skip
    assert line["u_A (valve A, up), held"].get_drawstyle() == "steps-post"
    assert_allclose(line["u_A (valve A, up), held"].get_ydata(), u_A)
    assert_allclose(line["u_B (valve B, down), held"].get_ydata(), -u_B)
    # the means by hand: 16 s of 10 ms samples, 160 windows of 10 samples (+ the end point)
    for name, u, sign in (("u_A", u_A, 1.0), ("u_B", u_B, -1.0)):
        mean = line[f"{name} mean per 100 ms"]
        assert mean.get_drawstyle() == "steps-post" and mean.get_linewidth() > 1.0
        n = (t.size // 10) * 10
        expect = u[:n].reshape(-1, 10).mean(axis=1)
        assert_allclose(sign * np.asarray(mean.get_ydata())[: expect.size], expect, atol=1e-12)
        assert_allclose(np.asarray(mean.get_xdata())[:3], t[0] + np.array([0.0, 0.1, 0.2]))
    # the tick labels are the commands' own values, up and down
    fig.canvas.draw()
    ticks = {round(y, 6): tl.get_text() for y, tl in zip(ax_u.get_yticks(),
             ax_u.get_yticklabels(), strict=True)}  # fmt: skip
    assert ticks[2.0] == ticks[-2.0] == "2" and ticks[0.0] == "0"
    lo, hi = ax_u.get_ylim()
    assert lo < -u_B.max() and u_A.max() < hi
    assert layout_problems(fig) == [] and legend_covers_data(ax_u) == 0


def test_window_means_by_hand():
    from epid.plots.closedloop import window_means

    t = np.arange(0.0, 0.35, 0.05)  # 7 samples: windows [0, 0.1) [0.1, 0.2) ... of 2, 2, 2, 1
    u = np.array([0.0, 2.0, 3.0, 3.0, 1.0, 0.0, 4.0])
    tw, uw = window_means(t, u, 0.1)
    assert_allclose(tw, [0.0, 0.1, 0.2, 0.3, 0.4])
    assert_allclose(uw, [1.0, 3.0, 0.5, 4.0, 4.0])


def test_error_limit_by_hand():
    # two steps of 100 samples at T = 0.01 s; the last 0.5 s of each: |e| at most 2 mm
    t = np.arange(200) * 0.01
    r = np.r_[np.zeros(100), np.ones(100)]
    x = r.copy()
    x[60:100] = 0.002
    x[150:200] = 1.0 - 0.001
    assert_allclose(error_limit(t, x, r), max(2.5e-3, 1.3 * 0.001))  # the first interval
    x[190] = 1.004  # is not a step (no change before it): only the second counts
    assert_allclose(error_limit(t, x, r), 1.3 * 0.004)
    assert ERROR_BAND == 1e-3


# ------------------------------------------------------------------------- breakaway


@pytest.mark.parametrize("log, offset", [("ramp.csv", "static"), ("ramp_loaded.csv", "logged")])
def test_breakaway_zooms_on_each_onset_and_marks_the_saved_offset(log, offset, tmp_path):
    run = wf.breakaway_file(DATA / log, P)
    loaded = log == "ramp_loaded.csv"
    saved = wf.breakaway_updates(run, loaded, offset)[
        "friction.loaded" if loaded else "friction.unloaded"
    ]["u_co"]
    key = "u_static" if offset == "static" else "u_co"
    d = run.data
    fig = draw_breakaway(run.result, d.t, d["u_A"], d["u_B"], d["p_A"], d["p_B"], d["x"],
                         (saved, key))  # fmt: skip
    events = run.result.events
    ax_u, ax_p, ax_x, *zooms = fig.axes
    assert ax_u.get_ylabel() == "command [V]" and ax_p.get_ylabel() == "pressure [MPa]"
    assert ax_x.get_ylabel() == "x [mm]" and ax_x.get_xlabel() == "t [s]"
    # a zoom (and its command axis) per onset: the onset at 0, a few mm, not 60
    assert len(zooms) == 2 * len(events) == 4
    for e, ax, axc in zip(events, zooms[0::2], zooms[1::2], strict=True):
        assert ax.get_xlabel() == "t - t_break [s]"
        assert ax.get_ylabel() in ("x - x_rest [mm]", "x_rest - x [mm]")
        assert axc.get_ylabel() == ("u_A [V]" if e.direction > 0 else "u_B [V]")
        lo, hi = ax.get_ylim()
        assert hi - lo < 6.0 and lo < 0 < hi  # mm: the 60 mm move is off this scale
        xl = ax.get_xlim()
        assert xl[0] < 0 < xl[1] and xl[1] - xl[0] < 1.0  # s around the onset
        assert f"F_s = {show(e.F_s, 'N')}" in ax.get_title()  # 4 digits, as the table
        # the saved offset (not only the logged u_co) on the command axis
        flat = [ln for ln in axc.get_lines() if ln.get_label() == "saved offset"]
        assert len(flat) == 1 and abs(flat[0].get_ydata()[0] - saved) < 1e-12
        dot = next(ln for ln in axc.get_lines() if ln.get_label() == "logged u_co")
        assert_allclose(dot.get_ydata(), [e.u_co])
        assert axc.get_ylim()[0] <= saved <= axc.get_ylim()[1]
    label = next(s for s in _legend_labels(ax_u) if s.startswith("saved offset"))
    assert label.startswith(f"saved offset {show(saved, 'V')} ({key}")
    assert layout_problems(fig) == []
    assert [legend_covers_data(a) for a in (ax_u, ax_p, ax_x)] == [0, 0, 0]
    out = wf.plot_breakaway(run, tmp_path / "b.png", offset)
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize("log, F_s", [("ramp.csv", 35.0), ("ramp_loaded.csv", 44.0)])
def test_breakaway_shows_the_force_against_each_F_s_at_its_onset(log, F_s):
    """Issue 22: the force F = A (p_A - p_B) [N], not the pressures, with each detected
    F_s marked at its t_break (F_s: the simulator's truth, data/README.md)."""
    run = wf.breakaway_file(DATA / log, P)
    d = run.data
    F, what = wf.breakaway_force(run)
    assert what == "A (p_A - p_B)"
    assert_allclose(F, P.plant.A * (np.asarray(d["p_A"]) - np.asarray(d["p_B"])))
    fig = draw_breakaway(run.result, d.t, d["u_A"], d["u_B"], d["p_A"], d["p_B"], d["x"],
                         None, (F, what))  # fmt: skip
    ax_f = fig.axes[1]
    assert ax_f.get_ylabel() == "F [N]"
    events = run.result.events
    force = next(ln for ln in ax_f.get_lines() if ln.get_label() == "F = A (p_A - p_B)")
    assert_allclose(force.get_ydata(), F)
    # the F_s marks: at t_break, signed like the force (+ towards +x), +/- 1 sigma
    dots = next(c for c in ax_f.containers if c.get_label().startswith("F_s at the onset"))
    tb, Fs = (np.asarray(a, float) for a in dots.lines[0].get_data())
    assert_allclose(tb, [e.t_break for e in events])
    assert_allclose(Fs, [e.direction * e.F_s for e in events])
    assert sorted(e.direction for e in events) == [-1, 1]
    texts = [t.get_text() for t in ax_f.texts]
    assert texts == [f"F_s = {show(e.F_s, 'N')}" for e in events]
    assert_allclose([e.F_s for e in events], [F_s, F_s], atol=1.0)
    # the onsets dashed on the force too, every curve and mark inside the axes
    dashed = [float(ln.get_xdata()[0]) for ln in ax_f.get_lines() if ln.get_linestyle() == "--"]
    assert_allclose(dashed, [e.t_break for e in events])
    lo, hi = ax_f.get_ylim()
    assert lo < min(np.nanmin(F), *Fs) and max(np.nanmax(F), *Fs) < hi
    assert layout_problems(fig) == [] and legend_covers_data(ax_f) == 0


# --------------------------------------------------------------------------- fit-step


@pytest.fixture(scope="module")
def step_run():
    return wf.fit_step_file(DATA / "step.csv", P)


def _step_figure(run, axes=None):
    from epid.identify.step import step_model

    res, d = run.result, run.data
    yhat = step_model(d.t, d["u"], res.T_p, res.K_p, res.dead_time, res.initial_level,
                      run.info.width, z0=res.z_initial)  # fmt: skip
    axes = axes or StepAxes("p", "MPa", 1e-6, "kPa", 1e-3, "u_A", "V")
    return draw_step_fit(res, d.t, d["u"], d["p"], yhat, axes), yhat


def test_step_fit_labels_and_units(step_run, tmp_path):
    fig, yhat = _step_figure(step_run)
    ax, axk, axr, axu = fig.axes  # the command's twin axis is added last
    assert ax.get_ylabel() == "p [MPa]"
    assert axu.get_ylabel() == "command u_A [V]"  # was "u_A [V] [V]"
    assert axr.get_ylabel() == "residual [kPa]"  # was "residual", no unit
    assert axk.get_ylabel() == "K_p\n[MPa/V]"
    title = fig._suptitle.get_text()
    # fit-step on the shipped log (simulator truth 0.15 s, 0.22 MPa/V, 10 ms)
    assert "K_p = 0.22 MPa/V" in title and "theta = 9.831 ms" in title and "T_p = 0.1501 s" in title
    # one gain per step, in MPa/V, the reversal marked
    texts = [t.get_text() for t in axk.texts]
    res = step_run.result
    assert len(texts) == len(res.steps) == 7
    for s, txt in zip(res.steps, texts, strict=True):
        assert txt.startswith(fmt(s.K_p * 1e-6)) and txt.endswith(" rev.") == s.step.reversal
    assert layout_problems(fig) == []  # no clipped label, nothing on top of another
    assert legend_covers_data(ax) == 0
    # through the workflow: the header "u_A [V]" gives the name u_A, once
    out = wf.plot_fit_step(step_run, tmp_path / "s.png")
    assert out.stat().st_size > 10_000


def test_step_fit_residual_is_the_fit_not_the_start_up(step_run):
    fig, yhat = _step_figure(step_run)
    axr = fig.axes[2]
    d = step_run.data
    r_kpa = (d["p"] - yhat) * 1e-3
    i_end = startup_end(d.t, d["p"] - yhat, step_run.result.steps[0].step.t, 0.15)
    # the shipped log starts while the pressure still rises. fit-step models that as a free
    # initial state of the lag (issue 11, point 9): its own model leaves no start-up ...
    from epid.identify.step import predict

    y_fit = predict(step_run.result, d.t, d["u"])
    assert startup_end(d.t, d["p"] - y_fit, step_run.result.steps[0].step.t, 0.15) == 0
    # ... while against a model at rest from the first sample, 0.3-0.6 s are not at rest
    assert 0.25 < d.t[i_end] - d.t[0] < 0.6
    lo, hi = axr.get_ylim()
    rest = np.abs(r_kpa[i_end:]).max()
    assert_allclose(hi, 1.15 * rest) and lo == -hi
    assert np.abs(r_kpa[:i_end]).max() > 3 * hi  # the start-up's -55 kPa is off the scale
    note = next(t.get_text() for t in axr.texts)
    assert note.strip().startswith("start-up: -56.8 kPa")


def _late_log(tmp_path, name, at_rest=True):
    """A staircase log whose time starts at t = 100 s (a logger's own clock): 1.5 -> 2.5
    -> 2.0 V at 101 and 103 s, the lag 0.15 s / 0.22 MPa/V / 10 ms; not at rest: the
    pressure starts at 0 and rises towards the 1.5 V level (as data/step.csv does)."""
    from epid.identify.step import step_model

    t = np.round(100.0 + np.arange(500) * 0.01, 9)
    u = np.where(t < 101.0, 1.5, np.where(t < 103.0, 2.5, 2.0))
    p = step_model(t, u, 0.15, 0.22e6, 0.01, 0.08e6)
    if not at_rest:
        p -= 0.08e6 * np.exp(-(t - t[0]) / 0.15)  # from 0 Pa: a vented chamber
    p += np.random.default_rng(5).normal(0, 2e3, t.size)
    rows = zip(t, u, p, strict=True)
    lines = ["t [s],u_A [V],p [Pa]"] + [f"{a:.2f},{b:g},{c:.1f}" for a, b, c in rows]
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_step_fit_time_axis_is_the_logs_own(tmp_path):
    # issue 11, point 10: the time axis was re-zeroed at the first sample; a log that
    # starts at t = 100 s is drawn at 100 .. 105 s, its steps at 101 and 103 s
    run = wf.fit_step_file(_late_log(tmp_path, "late.csv"), P)
    fig = wf.draw_fit_step(run)
    ax, axk, axr, axu = fig.axes
    data = ax.get_lines()[0].get_xdata()
    assert_allclose([data.min(), data.max()], [100.0, 104.99])
    assert_allclose(ax.get_xlim(), [100.0 - 0.05 * 4.99, 104.99 + 0.05 * 4.99])  # 5 % margins
    assert axr.get_xlim() == ax.get_xlim() and axr.get_xlabel() == "t [s]"
    marks = sorted({ln.get_xdata()[0] for ln in ax.get_lines()[2:]})
    assert_allclose(marks, [101.0, 103.0])
    # a start not at rest against a model at rest: the start-up band starts at the log's
    # first sample (100 s), not at 0 (which stretched the axis to -5 .. 105 s)
    run = wf.fit_step_file(_late_log(tmp_path, "runup.csv", at_rest=False), P)
    fig, _ = _step_figure(run)
    ax = fig.axes[0]
    band = ax.patches[0].get_path().transformed(ax.patches[0].get_patch_transform())
    assert_allclose(band.vertices[:, 0].min(), 100.0)
    assert 100.3 < band.vertices[:, 0].max() < 100.8  # the rise, some 2-5 T_p
    assert_allclose(ax.get_xlim(), [100.0 - 0.05 * 4.99, 104.99 + 0.05 * 4.99])


def test_startup_detector_leaves_a_log_at_rest_alone():
    # a log at rest from its first sample (white noise residual) has no start-up
    rng = np.random.default_rng(3)
    t = np.arange(1600) * 0.01
    assert startup_end(t, rng.normal(0, 3e3, t.size), 2.0, 0.15) == 0
    # an exponential start-up of 50 kPa, T_p = 0.15 s, on that noise: it ends where
    # 50 kPa e^(-t/0.15) falls below 4 sigma of the noise smoothed over 8 samples,
    # 4 x 3/sqrt(8) = 4.2 kPa, at t = 0.15 ln(50/4.2) = 0.37 s (the noise moves it a little)
    r = rng.normal(0, 3e3, t.size) - 5e4 * np.exp(-t / 0.15)
    assert 0.25 < t[startup_end(t, r, 2.0, 0.15)] < 0.5


def test_step_fit_many_steps_upright_and_raw_units():
    # a raw first-order log with 30 steps: gains upright, the axes in the raw unit
    from epid.identify.step import fit_step, step_model

    t = np.arange(30 * 100) * 0.01
    u = np.repeat(np.tile([1.0, 2.0], 15), 100)
    y = step_model(t, u, 0.2, 3.0, 0.0, 0.5, 0.0) + np.random.default_rng(0).normal(0, 0.01, t.size)
    res = fit_step(t, u, y, dead_time=False)
    yhat = step_model(t, u, res.T_p, res.K_p, res.dead_time, res.initial_level, 0.0)
    fig = draw_step_fit(res, t, u, y, yhat, StepAxes("T_oven", "raw", 1.0, "raw", 1.0, "u", "V"))
    ax, axk, axr, axu = fig.axes
    assert ax.get_ylabel() == "T_oven [raw]" and axr.get_ylabel() == "residual [raw]"
    assert all(t.get_rotation() == 90 for t in axk.texts) and len(axk.texts) == 29
    assert layout_problems(fig) == []


# -------------------------------------------------------------------------- valve curve


def test_valve_curve_shades_the_saved_command_limits():
    hy = wf.hysteresis_file(DATA / "sweep.csv", P).result
    saved = wf.hysteresis_updates(wf.Run(DATA / "sweep.csv", hy, None, {}))["valve"]
    fig = draw_hysteresis(hy)
    ax, axr = fig.axes
    span = ax.patches[0]
    xs = span.get_path().transformed(span.get_patch_transform()).vertices[:, 0]
    assert_allclose([xs.min(), xs.max()], [saved["u_lo"], saved["u_hi"]])
    # (the rising branch's own range differs: 1.13-3.17 V on the shipped sweep)
    assert abs(hy.rising.u_lo - saved["u_lo"]) > 0.01
    label = next(s for s in _legend_labels(ax) if s.startswith("command limits"))
    assert label == f"command limits u_lo-u_hi {fmt(saved['u_lo'])}-{fmt(saved['u_hi'])} V (saved)"
    assert ax.get_ylabel() == "p [MPa]" and axr.get_ylabel() == "residual [kPa]"
    assert axr.get_xlabel() == "u [V]"
    assert layout_problems(fig) == [] and legend_covers_data(ax) == 0


def test_calibration_and_friction_figures_keep_their_layout():
    cal = wf.calibrate_file(DATA / "calibration.csv", P).result
    fig = draw_calibration(cal)
    assert [a.get_ylabel() for a in fig.axes] == ["p_ref [MPa]", "residual [% FS]"]
    assert layout_problems(fig) == []
    fr = wf.friction_file(DATA / "friction.csv", P).result
    fig = draw_friction(fr)
    assert fig.axes[1].get_xlabel() == "v [mm/s]" and fig.axes[0].get_ylabel() == "F_f [N]"
    assert layout_problems(fig) == []


def test_friction_has_a_residual_panel_of_each_segment():
    """Issue 22: below the fit, each segment's mean minus the fitted curve [N], on the same
    velocity axis, +/- the standard error of that mean (F_std / sqrt(n))."""
    fr = wf.friction_file(DATA / "friction.csv", P).result
    fig = draw_friction(fr)
    ax, axr = fig.axes
    assert axr.get_ylabel() == "residual [N]" and axr.get_xlabel() == "v [mm/s]"
    assert axr.get_shared_x_axes().joined(ax, axr)
    assert ax.get_position().y0 > axr.get_position().y0
    v = np.array([s.v for s in fr.segments])
    r = np.array([s.F_f for s in fr.segments]) - fr.curve(v)
    pts = next(c for c in axr.containers if c.get_label().startswith("segment mean - fit"))
    x, y = (np.asarray(a, float) for a in pts.lines[0].get_data())
    assert_allclose(x, 1e3 * v) and assert_allclose(y, r)
    rms = float(np.sqrt(np.mean(r * r)))
    assert pts.get_label().endswith(f"(rms {fmt(rms, 3)} N)")  # as epid friction
    # the shipped log is the simulator's Stribeck curve: residuals well under 1 N
    assert rms < 0.1
    lo, hi = axr.get_ylim()
    assert lo < y.min() and y.max() < hi and hi < 1.0  # the scale is the residuals', not F_f's
    assert layout_problems(fig) == [] and legend_covers_data(ax) == 0


# ------------------------------------------------------------------------------ tune


def _curves_inside(ax):
    lo, hi = ax.get_ylim()
    for line in ax.get_lines():
        y = np.asarray(line.get_ydata(), float)
        if y.size > 10:  # the curves (markers and 0 dB / -180 deg lines aside)
            assert lo <= y.min() and y.max() <= hi, (line.get_label(), lo, hi)


def _texts(ax):
    return [t.get_text() for t in ax.texts]


def test_tune_bode_draws_an_unstable_loop_inside_the_axes_and_says_so():
    """The paper's unloaded design with the valve's 10 ms dead time: the sampled loop's
    phase runs to about -540 deg at Nyquist (it ran off the axes below -300 deg before);
    its phase margin is negative (tests/test_margins.py: -7.67 deg)."""
    import math

    from epid.plots.tune import draw_tuning
    from epid.tuning import tune

    with pytest.warns(Warning, match="unstable"):
        t = tune(P, False)
    m = t.margins
    assert not m.sampled.stable and m.continuous.stable
    fig = draw_tuning(t)
    _, ax_mag, ax_ph = fig.axes[:3]
    assert ax_mag.get_ylabel() == "|L| [dB]" and ax_ph.get_ylabel() == "phase of L [deg]"
    assert ax_ph.get_xlabel() == "frequency [rad/s]" and ax_ph.get_xscale() == "log"
    for ax in (ax_mag, ax_ph):
        _curves_inside(ax)
    assert ax_ph.get_ylim()[0] < -500.0  # the sampled phase at Nyquist, whole
    pm = math.degrees(m.sampled.phase_margin)
    assert f"PM {fmt(pm)} deg" in _texts(ax_ph) and "unstable" in _texts(ax_ph)
    labels = _legend_labels(ax_mag)
    assert labels[1].startswith(f"sampled, dead time 10 ms: unstable, PM {fmt(pm)} deg")
    assert "stable with the gain x 0.1 ... 0.78" in labels[1]
    # the continuous loop's every margin, where it is read
    c = m.continuous
    assert f"GM {fmt(c.gain_margin_db)} dB" in _texts(ax_mag)
    assert f"lower GM {fmt(c.lower_gain_margin_db)} dB" in _texts(ax_mag)
    assert f"PM {fmt(math.degrees(c.phase_margin))} deg" in _texts(ax_ph)
    assert "DM 16.62 ms" in _texts(ax_ph)  # 0.5933 rad / 35.70 rad/s (the tune table)
    assert layout_problems(fig) == []
    assert legend_covers_data(ax_mag) == 0 and legend_covers_data(ax_ph) == 0


def _markers(ax, marker):
    return [ln for ln in ax.get_lines() if ln.get_marker() == marker]


def test_tune_bode_marks_each_margin_at_its_frequency_for_both_loops():
    """Loaded: both loops stable. GM bars at the phase crossovers (x on the phase curve),
    the PM at the gain crossover (o on 0 dB), the DM with it."""
    import math

    from epid.plots.tune import draw_tuning
    from epid.tuning import tune

    t = tune(P, True)
    fig = draw_tuning(t)
    _, ax_mag, ax_ph = fig.axes[:3]
    for ax in (ax_mag, ax_ph):
        _curves_inside(ax)
    crossovers = sorted(float(ln.get_xdata()[0]) for ln in _markers(ax_mag, "o"))
    m = t.margins
    assert_allclose(crossovers, sorted([m.continuous.crossover_frequency,
                                        m.sampled.crossover_frequency]))  # fmt: skip
    assert all(float(ln.get_ydata()[0]) == 0.0 for ln in _markers(ax_mag, "o"))
    phase_x = sorted(float(ln.get_xdata()[0]) for ln in _markers(ax_ph, "x"))
    assert_allclose(phase_x, sorted([m.continuous.gain_margin_frequency,
                                     m.sampled.gain_margin_frequency]))  # fmt: skip
    # the phase there is -180 deg (mod 360): where the gain margin is read
    for ln in _markers(ax_ph, "x"):
        assert abs((float(ln.get_ydata()[0]) + 180.0 + 180.0) % 360.0 - 180.0) < 1.0
    for loop in (m.continuous, m.sampled):
        assert f"GM {fmt(loop.gain_margin_db)} dB" in _texts(ax_mag)
        assert f"PM {fmt(math.degrees(loop.phase_margin))} deg" in _texts(ax_ph)
        assert f"DM {fmt(1e3 * loop.delay_margin)} ms" in _texts(ax_ph)
    assert "unstable" not in _texts(ax_ph)
    assert layout_problems(fig) == []
