"""The closed loop on the simulator: the paper's Figure 8 square wave and per-step metrics.

Each sample T: ``adc, up_A, up_B = drive.measure()``, ``dac_a, dac_b, faults =
controller.step(adc, x_ref)``, ``drive.advance(dac_a, dac_b)`` (the DAC holds the counts for
one period; the valves add their own transport delay in the simulator). The controller is
the reference controller of a law of :mod:`epid.laws.registry`, chosen by name (the
adaptive law by default; ``law="paper"`` the paper's I-PD from the project's
``[controller.*]`` gains), so the loop runs exactly the law the C export runs.

Per-step metrics (a step is the interval between two reference changes), from the measured
position ``x = adc / (K_m K_AD)`` (what the rig sees, one count = 0.244 mm):

- overshoot [m]: ``max(0, max s (x - x_ref))`` over the step, ``s`` the step's direction;
- rise_time, settling_time [s]: :func:`epid.tuning.step_metrics` (10-90 %, +/-2 % of the
  step size, interpolated); None when not reached within the step;
- steady_state_error [m]: the largest-magnitude ``x - x_ref`` (signed) over the last ``tail``
  s of the step, so that a limit cycle is not averaged away;
- steady_state_spread [m]: max - min of ``x`` over the same tail (a limit cycle shows here);
- quiet [1]: fraction of the tail samples with both valves vented (1 = at rest, no hunting).

Findings on the default simulator (docs/closed_loop.md has the numbers and the reasoning):
the paper's law hunts in a stick-slip limit cycle of several mm around the set point,
unloaded and loaded. The cause is the simulator's friction drop from F_s to F_c
(35 -> 24.5 N, an epid default the paper does not print) together with the pressure lag T_p
and the 10 ms valve delay: after each breakaway the force excess cannot be taken back for
~50 ms, so the piston jumps several mm. With F_c = F_s and no valve delay the same law settles
within about +/-1 mm.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from epid.errors import UsageError
from epid.laws.registry import DEFAULT_LAW, LawParams
from epid.params import Project
from epid.sim.log import OPEN_LOOP_COLUMNS, SimLog
from epid.sim.plant import Drive, SimConfig
from epid.sim.results import STEP_UNITS, SquareResult, StepResult, Trajectory
from epid.tuning import step_metrics

__all__ = [
    "STEP_UNITS", "SquareResult", "StepResult", "Trajectory", "run_loop", "square",
    "square_reference", "square_wave", "step_results", "summary",
]  # fmt: skip


def square_reference(t: np.ndarray, center: float, amplitude: float, period: float) -> np.ndarray:
    """center + amplitude for the first half of each period, center - amplitude after."""
    phase = np.mod(t, period) < 0.5 * period
    return np.where(phase, center + amplitude, center - amplitude)


def square_wave(
    project: Project, amplitude: float = 0.1, period: float = 8.0, duration: float = 16.0
) -> tuple[np.ndarray, float]:
    """The reference of the paper's Figure 8 and where the piston starts.

    A square wave of ``amplitude`` [m] around mid-stroke and ``period`` [s], one value per
    sample T for ``duration`` [s]: the run starts at the lower level (``x0`` [m]) and steps
    up one sample later. ``square`` and :mod:`epid.sim.compare` run it.
    """
    pl = project.plant
    center = 0.5 * pl.stroke
    if amplitude >= center:
        raise UsageError(
            f"square: amplitude {amplitude * 1e3:g} mm leaves the stroke "
            f"({pl.stroke * 1e3:g} mm around its middle); choose less than {center * 1e3:g} mm"
        )
    n = int(round(duration / pl.T))
    t = np.arange(n) * pl.T
    # the run starts at the lower level and steps up at t = 0 + one sample
    ref = square_reference(t - pl.T, center, amplitude, period)
    ref[:1] = center - amplitude
    return ref, center - amplitude


def run_loop(
    project: Project,
    loaded: bool,
    ref: np.ndarray,
    config: SimConfig | None = None,
    x0: float | None = None,
    tuned: Project | None = None,
    law: str = DEFAULT_LAW,
    params: LawParams | None = None,
    **overrides: Any,
) -> Trajectory:
    """Run a law's reference controller against the simulated drive for ``len(ref)`` samples.

    Parameters
    ----------
    project : Project
        The drive (SI).
    loaded : bool
        With the load mass m_L.
    ref : array
        The reference x_ref [m], one per sample T.
    config : SimConfig, optional
        The simulator's settings (noise, seed, valve delay).
    x0 : float, optional
        The start position [m] (default ``ref[0]``).
    tuned : Project, optional
        The project the controller is built from (default ``project``, the drive's); a
        different one runs a controller made for other values than the drive's (robustness).
    law : str
        The law by name (:data:`epid.laws.registry.LAWS`; default the adaptive law).
    params : optional
        The law's parameters, already made (then ``tuned`` and ``overrides`` are unused).
    **overrides
        Fields of the law's parameters to replace.

    Returns
    -------
    Trajectory
        One row a sample; ``u_c`` is the I-PD's action [V] (0 for a law without one).
    """
    from epid.laws.registry import get

    pl = project.plant
    entry = get(law)
    if params is None:
        params = entry.make_params(tuned or project, loaded, **overrides)
    ctl = entry.make_controller(params)
    action = entry.action
    x0 = float(ref[0]) if x0 is None else x0
    drive = Drive(project, loaded=loaded, config=config or SimConfig(), x0=x0)
    n = len(ref)
    cols = {k: np.zeros(n) for k in ("t", "x", "x_true", "dac_a", "dac_b", "u_a", "u_b",
                                     "u_c", "up_a", "up_b", "faults")}  # fmt: skip
    scale = 1.0 / (pl.K_m * pl.K_AD)
    for k in range(n):
        adc, up_a, up_b = drive.measure()
        if k == 0:
            ctl.init(adc)
        a, b, f = ctl.step(adc, float(ref[k]))
        cols["t"][k] = drive.t
        cols["x"][k] = adc * scale
        cols["x_true"][k] = drive.x
        cols["dac_a"][k], cols["dac_b"][k] = a, b
        cols["u_a"][k], cols["u_b"][k] = drive.dac_to_volt(a), drive.dac_to_volt(b)
        cols["u_c"][k] = float(getattr(ctl, action)) if action else 0.0
        cols["up_a"][k], cols["up_b"][k] = up_a, up_b
        cols["faults"][k] = f
        drive.advance(a, b)
    return Trajectory(x_ref=np.asarray(ref, dtype=float), **cols)


def step_results(tr: Trajectory, tail: float = 0.5) -> list[StepResult]:
    """Metrics of every reference step in the run (the first interval is not a step)."""
    changes = np.nonzero(np.diff(tr.x_ref) != 0)[0] + 1
    bounds = list(changes) + [len(tr.t)]
    T = tr.t[1] - tr.t[0]
    n_tail = max(1, int(round(tail / T)))
    out = []
    for i0, i1 in zip(bounds[:-1], bounds[1:], strict=True):
        x = tr.x[i0:i1]
        r = float(tr.x_ref[i0])
        x_from = float(tr.x[i0 - 1])
        s = np.sign(r - x_from)
        m = step_metrics(tr.t[i0:i1], x, x_from, r)
        tail_x = x[-n_tail:]
        idle = (tr.dac_a[i1 - n_tail : i1] == 0) & (tr.dac_b[i1 - n_tail : i1] == 0)
        out.append(
            StepResult(
                t_start=float(tr.t[i0]),
                x_from=x_from,
                x_ref=r,
                overshoot=max(0.0, float(np.max(s * (x - r)))),
                rise_time=m.rise_time,
                settling_time=m.settling_time,
                steady_state_error=float((tail_x - r)[np.argmax(np.abs(tail_x - r))]),
                steady_state_spread=float(np.max(tail_x) - np.min(tail_x)),
                quiet=float(np.mean(idle)),
            )
        )
    return out


def summary(steps: list[StepResult]) -> dict[str, float | None]:
    """The maxima over the steps (SI)."""
    settle = [s.settling_time for s in steps]
    return {
        "max_overshoot": max(s.overshoot for s in steps),
        "max_steady_state_error": max(abs(s.steady_state_error) for s in steps),
        "max_steady_state_spread": max(s.steady_state_spread for s in steps),
        "max_settling_time": None if any(v is None for v in settle) else max(settle),
        "min_quiet": min(s.quiet for s in steps),
    }


def square(
    project: Project,
    loaded: bool,
    config: SimConfig,
    amplitude: float = 0.1,
    period: float = 8.0,
    duration: float = 16.0,
    law: str = DEFAULT_LAW,
) -> SimLog:
    ref, x0 = square_wave(project, amplitude, period, duration)
    from epid.laws.registry import make_params

    params = make_params(law, project, loaded)
    tr = run_loop(project, loaded, ref, config, x0=x0, law=law, params=params)
    steps = step_results(tr)
    summ = summary(steps)
    columns = {"t [s]": tr.t, "r [m]": tr.x_ref}
    columns.update(zip(OPEN_LOOP_COLUMNS[1:], (tr.u_a, tr.u_b, tr.up_a, tr.up_b, tr.x),
                       strict=True))  # fmt: skip
    result = SquareResult(law=law, steps=tuple(steps), **summ)
    truth = {
        "controller": params.to_dict(),
        "amplitude": amplitude,
        "period": period,
    }
    rows = [
        ("law", law, ""),
        ("steps", len(steps), ""),
        ("max overshoot", summ["max_overshoot"], "m"),
        ("max |steady-state error|", summ["max_steady_state_error"], "m"),
        ("max spread at rest (limit cycle)", summ["max_steady_state_spread"], "m"),
        (
            "max settling time (2 %)",
            "not settled" if summ["max_settling_time"] is None else summ["max_settling_time"],
            "s",
        ),
        ("least quiet fraction at rest", summ["min_quiet"], "1"),
    ]
    return SimLog("square", columns, truth, rows, result=result, trajectory=tr)
