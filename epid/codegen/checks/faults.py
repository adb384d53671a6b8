"""The faults check: every fault scenario through the C (host gcc -O2 and -Ofast) against
the law's Python reference: outputs in range, the safe state and the flag expected.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from epid.codegen.checks.b2b import both_valves, outputs_in_range, parse_b2b, python_outputs
from epid.codegen.checks.scenarios import FAULT_STUCK
from epid.codegen.toolchain import guard, make, not_run, run
from epid.codegen.verdict import Check
from epid.laws.registry import Law, LawParams


def fault_scenarios(law: Law, params: LawParams) -> list[tuple[str, list[tuple], int, int]]:
    """(name, ops, index of the step to look at, flag expected there (0 = none)).

    Every common scenario starts with a bumpless init at mid-stroke (the whole stroke reads
    inside the ADC: :func:`epid.spans.check_sensor_span`) and ten good steps; the ADC's
    rail and beyond are the law's ``adc_max``. The law's entry adds the faults in each of
    its phases (its ``faults``)."""
    k = params.float32_constants()
    span = params.stroke
    adc_mid = int(round(0.5 * span * params.K_m * params.K_AD))
    ref = 0.5 * span + min(0.05, 0.1 * span)  # inside a short stroke too
    adc_max = int(params.adc_max)
    good = [("S", adc_mid, ref)] * 10
    start = [("I", adc_mid), *good]
    nan, inf = float("nan"), float("inf")
    stroke = params.stroke
    out = []
    for label, bad_ref in (
        ("ref NaN", nan),
        ("ref +inf", inf),
        ("ref -inf", -inf),
        ("ref below the stroke (-1 mm)", -1e-3),
        ("ref beyond the stroke (+1 mm)", stroke + 1e-3),
    ):
        ops = [*start, ("S", adc_mid, bad_ref), *good]
        out.append((label, ops, 10, 1))
        out.append((label + ", latched", ops, 20, 1))
    for label, adc, flag in (
        ("ADC stuck at 0", 0, 2),
        (f"ADC stuck at {adc_max}", adc_max, 2),
        ("ADC beyond the stroke", int(k["adc_stroke"]) + 1, 4),
        ("ADC above 12 bit", max(5000, adc_max + 1), 4),
    ):
        ops = [*start, *[("S", adc, ref)] * 10, *good]
        out.append((label, ops, 15, flag))
        out.append((label + ", latched after recovery", ops, 25, flag))
    ops = [("S", adc_mid, ref), ("I", adc_mid), *good]
    out.append(("step before init", ops, 0, 8))
    out.append(("init clears the faults", ops, 5, 0))
    ops = [*start, ("S", adc_mid, nan), ("I", adc_mid), *good]
    out.append(("re-init after a fault", ops, 15, 0))
    for label, r in (("ref at 0", 0.0), ("ref at the stroke end", stroke)):
        ops = [*start, *[("S", adc_mid, r)] * 10]
        out.append((label + " (allowed)", ops, 15, 0))
    out += stuck_scenarios(law, params, adc_mid)
    out += law.call("faults", params) or []
    return out


#: epid.controller.FAULT_ADC_STUCK (the laws share the fault bits)
_FAULT_STUCK = FAULT_STUCK
#: The time the stuck-sensor scenario gives the law to drive a valve up to the watched
#: level before its window (``n_stuck`` samples) starts [s].
STUCK_WIND_UP = 10.0
#: The window's samples count only while the law drives (the adaptive law's SUS): the
#: scenario waits this many windows, for a law that drives a tenth of the time or more
#: (the adaptive law: about a fifth at T = 1 s, 142 steps for n_stuck = 20; 0.37 at
#: T_p = 100 s, 5356 steps for n_stuck = 2000).
STUCK_DUTY = 10


def stuck_window(params: LawParams) -> int:
    """The most steps :func:`stuck_scenarios` waits for the fault: :data:`STUCK_WIND_UP`
    plus :data:`STUCK_DUTY` times the law's window ``n_stuck`` (a slow sampling, T = 1 s,
    or a slow drive, T_p = 100 s, has a window of 20 s and more: issue 23)."""
    return int(round(STUCK_WIND_UP / params.T)) + STUCK_DUTY * int(getattr(params, "n_stuck", 0))


def stuck_scenarios(law: Law, params: LawParams, adc: int) -> list[tuple]:
    """The stuck-sensor fault: the ADC frozen at the mid-range count ``adc`` after a
    bumpless init there while the reference moves 20 % of the stroke away. The law's
    reference controller finds the step of the fault (within :func:`stuck_window`); the
    flag expected there, 10 steps later (latched, the ADC moving again after 5) and none
    after a re-init. Where the law never drove a valve up to the watched level
    (``dac_stuck``, the I-PD laws' u_stuck; the adaptive laws' F_stuck, where their stuck
    counter ``n_st`` never counted) in the window (gains that hardly act, K_R = 1e-6 or
    T_1 = 1e4 s), no fault is due: the case is that no flag is raised. A law that
    drives and never sets it is one scenario that fails, by name."""
    name = "ADC frozen mid-range while the reference moves"
    c = law.make_controller(params)
    ref = float(np.float32(adc / (params.K_m * params.K_AD) + 0.2 * params.stroke))
    c.init(adc)
    ops: list[tuple] = [("I", adc)]
    most = counted = 0
    for _ in range(stuck_window(params)):
        ops.append(("S", adc, ref))
        a, b, flags = c.step(adc, ref)
        most = max(most, a, b)
        counted = max(counted, int(getattr(c, "n_st", 0)))
        if flags & _FAULT_STUCK:
            break
    else:
        watched = params.float32_constants().get("dac_stuck")
        # the adaptive laws watch a force (F_stuck): their counter n_st never counted a
        # sample (A = 0.1 m^2 with the retuned K_R = 0.0032: the combined law's MOVE
        # reached 3.9 kN of the 24.8 kN watched in the window, issue 23)
        idle = most < int(watched) if watched is not None else counted == 0
        if idle:
            return [(f"{name} (no drive at the watched level: no fault due)", ops,
                     len(ops) - 2, 0)]  # fmt: skip
        return [(f"{name}: no fault", ops, len(ops) - 2, -1)]
    i = len(ops) - 2  # the step of the fault
    after = [("S", adc, ref)] * 5 + [("S", adc + 3, ref)] * 5
    seq = [*ops, *after]
    again = [*ops, ("I", adc), *[("S", adc, ref)] * 5]
    return [
        (name, seq, i, _FAULT_STUCK),
        (f"{name}, latched", seq, i + 10, _FAULT_STUCK),
        ("re-init after a frozen ADC", again, i + 1, 0),
    ]


#: The faults check's second build: what a firmware built for speed may use (-Ofast is
#: -O3 -ffast-math, which assumes no NaN and no inf: a NaN test by comparison may vanish).
FAST_MATH = ["-std=c99", "-Ofast"]


def _fault_expected(here: np.ndarray, flag: int) -> bool:
    """The step a fault scenario looks at: as its ``flag`` says (-1: never built)."""
    if flag < 0:  # the scenario could not be built
        return False
    if flag == 0:  # a good sample: no flag
        return bool(here[2] == 0)
    # the flag is set and both valves are vented
    return bool((here[2] & flag) == flag and here[0] == 0 and here[1] == 0)


def check_faults(work: Path, law: Law, params: LawParams) -> Check:
    """Every fault scenario through the C (host gcc -O2): outputs in range, the expected
    flag and safe state, and every output as the Python reference's; then the same
    scenarios through the controller built with -Ofast (:data:`FAST_MATH`): outputs in
    range and the expected flag and safe state (its DAC counts may differ in the last
    rounding: -ffast-math reorders float operations; the figure says how many cases stay
    bit-identical)."""
    from epid.codegen.export import b2b_text

    name = "faults"
    if skipped := not_run(name, "make", "cc"):
        return skipped

    def go() -> Check:
        make("b2b_host", work)
        prefix = next(p.name[: -len("_ctrl.c")] for p in work.glob("*_ctrl.c"))
        run(["cc", *FAST_MATH, "-o", "b2b_fast", "b2b_main.c", f"{prefix}_ctrl.c"], work)
        from epid.codegen.export import dac_range

        n_lo, n_hi = dac_range(params)
        both = both_valves(law)
        bad, bad_fast, same_fast = [], [], 0
        scen = fault_scenarios(law, params)
        for label, ops, idx, flag in scen:
            (work / "fault_ops.txt").write_text(b2b_text(ops))
            c_out = parse_b2b(run(["./b2b_host", "fault_ops.txt"], work))
            py = python_outputs(law, params, ops)
            in_range = outputs_in_range(c_out, n_lo, n_hi, both)
            if not (in_range and _fault_expected(c_out[idx], flag) and np.array_equal(c_out, py)):
                bad.append(label)
            f_out = parse_b2b(run(["./b2b_fast", "fault_ops.txt"], work))
            same_fast += int(np.array_equal(f_out, py))
            if not (
                outputs_in_range(f_out, n_lo, n_hi, both) and _fault_expected(f_out[idx], flag)
            ):
                bad_fast.append(label)
        ok = not bad and not bad_fast
        phases = law.phases
        modes = f" (in every phase: {', '.join(phases)})" if len(phases) > 1 else ""
        valves = ", both valves at once allowed" if both else ", one valve at a time"
        fast = (
            f"; built with {' '.join(FAST_MATH[1:])} too ({same_fast} of {len(scen)} "
            "bit-identical to the reference)"
        )
        fig = (
            f"{len(scen)} cases{modes}, outputs in {n_lo}..{n_hi} or 0{valves}, safe state "
            "and flags as expected" + fast
        )
        if bad or bad_fast:
            wrong = [f"{len(bad)} of {len(scen)} cases wrong: " + "; ".join(bad)] if bad else []
            if bad_fast:
                wrong.append(f"{' '.join(FAST_MATH[1:])}: {len(bad_fast)} of {len(scen)} "
                             "cases wrong: " + "; ".join(bad_fast))  # fmt: skip
            fig = " | ".join(wrong)[:200]
        v = {"cases": len(scen), "failed": bad, "fast_math_failed": bad_fast,
             "fast_math_identical": same_fast}  # fmt: skip
        units = {"cases": "1", "fast_math_identical": "1"}
        return Check(name, ok, fig, v, units)

    return guard(name, go)
