"""``epid export-c --check``: does the controller work on the drive, and does the C do what
the Python reference does?

Every check returns a :class:`Check` (its figure, pass/fail or "not run" when a tool is
missing); :func:`run_checks` runs them all in a temporary copy of the folder (the user's
folder gets no build products) and returns a :class:`Verdict`. In order:

==============  =============================================================================
accuracy        the exported C in closed loop with the C plant of the project (its dead
                time, sensor noise) on Figure 8 and eight moves of 3-200 mm: overshoot and
                settled error at most ``[target] tolerance``, valves quiet at rest
                (:mod:`epid.codegen.accuracy`)
linear loop     (laws with ``gains``) the sampled I-PD loop with the identified dead time is
                stable; its margins are the figure (:mod:`epid.codegen.linear`)
back-to-back    the C controller (host gcc) and the law's Python reference (its registry
                entry, :mod:`epid.laws.registry`) fed the same sensor sequence (a closed-loop
                run that saturates and switches valves): identical DAC counts on >= 99.9 %
                of the samples, never > 1 count apart. The law's own sequences follow the
                closed-loop one, and the input must cover what its entry's ``coverage``
                requires (improved: MOVE, HOLD, the creep preload, pulse and brake;
                adaptive: HOLD, PRE, SUS ended by the brake guard and by the knob, BRK,
                learning, a re-init after it)
SIL             the C closed loop (controller + C plant) against ``epid.sim.closedloop``:
                position within 0.5 mm RMS, the same settled position (tail mean) to one ADC
                count per step, overshoot / settling time / steady-state error within 5 %
                (with a floor of half a count, 0.12 mm, and one sample T for times)
PIL             the back-to-back on qemu's mps2-an386 Cortex-M4F (arm-none-eabi-gcc -Os)
strict          no warning under -std=c99 -Wall -Wextra -Wpedantic -Wconversion
                -Wdouble-promotion -Wshadow -Werror with gcc, clang, arm-none-eabi-gcc;
                cppcheck --enable=warning,style,performance clean; the SIL clean under
                -fsanitize=address,undefined,float-cast-overflow (and its output unchanged)
faults          NaN/inf and out-of-stroke references, ADC stuck at 0 or 4095, a frozen
                mid-range ADC while the reference moves, ADC beyond the stroke, step before
                init: outputs in range, both valves vented and the right flag latched until
                init; C and Python agree on every output; the law's own (its registry
                entry's ``faults``) in every phase of the law; and every case again with the
                controller built with -Ofast (flags and the safe state)
footprint       the controller object for the Cortex-M4F: flash (text + data) and RAM (state
                + data + bss) at most a quarter of ``[target] flash`` / ``ram``, or the
                project's ``text_max`` / ``state_max`` (:func:`footprint_limits`)
real-time       a bound on the cycles of the worst step on the Cortex-M4F as a share of T at
                ``[target] clock_hz``, at most ``cpu_share_max`` (:mod:`epid.codegen.realtime`)
==============  =============================================================================

The instruction counts of :mod:`epid.codegen.cycles` (host callgrind, qemu single-step) and
the laws' goals are a benchmark (``bench/bench_instructions.py``), not a check.

A :class:`Verdict` says what ran: :meth:`Verdict.summary` is the one line every output
shows (``8 passed, 2 not run (install: apt-get install clang cppcheck)``), the same in
``epid export-c --check``, ``epid demo`` / ``epid run`` and report.html (:func:`tally` for
the checks of several exports). A check not run (its tool missing, ``--no-pil``) is not a
failure, unless ``require_all`` (``--require-all``) asks for every check.

Tools run through :func:`epid.codegen.toolchain.run` with argument lists and timeouts
(never a shell).
"""

from __future__ import annotations

import os
import re
import subprocess
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from epid.codegen.toolchain import (  # noqa: F401 (the names the checks' callers import)
    ARM_ARCH,
    CPPCHECK,
    TIMEOUT,
    WARN,
    ToolError,
    have,
    make,
    not_run,
    run,
)
from epid.codegen.toolchain import guard as _guard
from epid.codegen.verdict import (  # noqa: F401
    TOOL_PACKAGES,
    Check,
    Tally,
    Verdict,
    install_hint,
    tally,
)

B2B_MATCH = 0.999  # fraction of samples with identical DAC counts
B2B_MAX_DIFF = 1  # counts
SIL_RMS = 0.5e-3  # m
SIL_REL = 0.05  # metrics


# ---------------------------------------------------------------------- references


def python_outputs(params: Any, ops: list[tuple]) -> np.ndarray:
    """The law's reference controller on a b2b sequence: rows (dac_a, dac_b, faults) per
    step (the law of ``params``, :func:`epid.laws.registry.law_of`)."""
    from epid.laws.registry import law_of

    c = law_of(params).make_controller(params)
    out = []
    for op in ops:
        if op[0] == "I":
            c.init(op[1])
        else:
            out.append(c.step(op[1], float(np.float32(op[2]))))
    return np.asarray(out, dtype=np.int64).reshape(-1, 3)


def parse_b2b(text: str) -> np.ndarray:
    lines = text.strip().splitlines()
    if not lines or not lines[-1].startswith("END"):
        raise ToolError("b2b output is incomplete (no END line)")
    rows = [tuple(int(v) for v in ln.split()) for ln in lines[:-1]]
    if len(rows) != int(lines[-1].split()[1]):
        raise ToolError("b2b output has a wrong number of lines")
    return np.asarray(rows, dtype=np.int64).reshape(-1, 3)


def compare_dacs(c_out: np.ndarray, py_out: np.ndarray) -> dict[str, Any]:
    if c_out.shape != py_out.shape:
        return {"samples": int(len(py_out)), "match": 0.0, "max_diff": None}
    d = np.abs(c_out[:, :2] - py_out[:, :2]).max(axis=1)
    return {
        "samples": int(len(py_out)),
        "match": float(np.mean(d == 0)),
        "max_diff": int(d.max()) if len(d) else 0,
        "fault_flags_equal": bool(np.all(c_out[:, 2] == py_out[:, 2])),
    }


def outputs_in_range(out: np.ndarray, dac_lo: int, dac_hi: int, both: bool = False) -> bool:
    """Every DAC count 0 or inside the usable range, and never both valves on (unless
    ``both``: a law that drives both valves at once, :data:`epid.laws.registry.VALVES_BOTH`)."""
    a, b = out[:, 0], out[:, 1]
    ok_a = (a == 0) | ((a >= dac_lo) & (a <= dac_hi))
    ok_b = (b == 0) | ((b >= dac_lo) & (b <= dac_hi))
    return bool(np.all(ok_a & ok_b & (both | (a == 0) | (b == 0))))


def _both(params: Any) -> bool:
    from epid.laws.registry import VALVES_BOTH, law_of

    return law_of(params).valves == VALVES_BOTH


@dataclass(frozen=True)
class Coverage:
    """What a back-to-back sequence covers of a law (its registry entry's ``coverage``).

    counts : dict     samples of each phase and counts of events (name -> int)
    required : tuple  the keys that must be non-zero for the check to pass
    text : str        the figure's part that tells it ("; HOLD 120, PRE 40, ...")
    extra : dict      further values for the check's JSON
    units : dict      the unit of each key of ``counts`` and ``extra``
    samples : str     a note after the sample count (" (431 preload learning)")
    """

    counts: dict[str, int]
    required: tuple[str, ...]
    text: str
    extra: dict[str, Any] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    samples: str = ""

    @property
    def missing(self) -> list[str]:
        """The required keys the sequence did not cover."""
        return [k for k in self.required if not self.counts.get(k)]


def sequence_figures(py_out: np.ndarray, dac_hi: int) -> dict[str, Any]:
    """How demanding the b2b sequence is: saturated samples and valve switches."""
    a, b = py_out[:, 0], py_out[:, 1]
    direction = np.where(a > 0, 1, np.where(b > 0, -1, 0))
    active = direction[direction != 0]
    return {
        "saturated": int(np.sum((a >= dac_hi) | (b >= dac_hi))),
        "valve_switches": int(np.sum(np.diff(active) != 0)),
    }


# -------------------------------------------------------------------------- checks


def check_b2b(work: Path, params: Any, ops: list[tuple], name: str = "back-to-back") -> Check:
    from epid.codegen.export import b2b_text

    if skipped := not_run(name, "make", "cc"):
        return skipped

    def go() -> Check:
        (work / "b2b_ops.txt").write_text(b2b_text(ops))
        make("b2b_host", work)
        c_out = parse_b2b(run(["./b2b_host", "b2b_ops.txt"], work))
        return _dac_verdict(name, c_out, params, ops)

    return _guard(name, go)


def _dac_verdict(name: str, c_out: np.ndarray, params: Any, ops: list[tuple]) -> Check:
    """Back-to-back figures of the C outputs ``c_out`` against the reference on ``ops``;
    where the law's entry has a ``coverage``, also what the sequence covers (all of its
    required phases and events needed)."""
    from epid.codegen.export import dac_range

    dac_lo, dac_hi = dac_range(params)
    py_out = python_outputs(params, ops)
    v = compare_dacs(c_out, py_out)
    v.update(sequence_figures(py_out, dac_hi))
    v["in_range"] = outputs_in_range(c_out, dac_lo, dac_hi, _both(params))
    ok = (
        v["max_diff"] is not None
        and v["match"] >= B2B_MATCH
        and v["max_diff"] <= B2B_MAX_DIFF
        and v["in_range"]
    )
    units = {"match": "1", "max_diff": "count", "samples": "1"}
    of = f"{v['samples']}"
    modes = ""
    from epid.laws.registry import law_of

    cov = law_of(params).call("coverage", params, ops)
    if cov is not None:
        v["modes"] = dict(cov.counts)
        v["modes_missing"] = cov.missing
        v.update(cov.extra)
        units.update({f"modes.{key}": u for key, u in cov.units.items() if key in cov.counts})
        units.update({key: u for key, u in cov.units.items() if key in cov.extra})
        ok = ok and not cov.missing
        of += cov.samples
        modes = cov.text
        if cov.missing:
            modes += "; not covered: " + ", ".join(cov.missing)
    fig = (
        f"{100 * v['match']:.2f} % identical of {of}, max diff {v['max_diff']} count "
        f"({v['saturated']} saturated, {v['valve_switches']} switches){modes}"
    )
    return Check(name, ok, fig, v, units)


def check_pil(work: Path, params: Any, ops: list[tuple]) -> Check:
    from epid.codegen.export import b2b_text

    name = "PIL"
    if skipped := not_run(name, "make", "arm-none-eabi-gcc", "qemu-system-arm"):
        return skipped

    def go() -> Check:
        (work / "b2b_input.txt").write_text(b2b_text(ops))
        make("pil.elf", work)
        out = make("pil", work)
        c = _dac_verdict(name, parse_b2b(out), params, ops)
        return Check(name, c.passed, c.figure + " on Cortex-M4F (qemu)", c.values, c.units)

    return _guard(name, go)


def read_sil_csv(text: str) -> dict[str, np.ndarray]:
    lines = text.strip().splitlines()
    header = lines[0].split(",")
    arr = np.asarray([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return {h: arr[:, i] for i, h in enumerate(header)}


def sil_trajectory(c: dict[str, np.ndarray], x_ref: np.ndarray, plant: Any,
                   what: str = "SIL") -> Any:  # fmt: skip
    """The C closed loop's columns (:func:`read_sil_csv`) as a
    :class:`~epid.sim.closedloop.Trajectory`: x the ADC count in m (``plant``'s K_m K_AD),
    x_true the C plant's position, ``x_ref`` the float64 reference; the other columns zero.
    ToolError when the run printed another number of samples than ``x_ref`` has."""
    from epid.sim.closedloop import Trajectory

    n = len(x_ref)
    if len(c["t"]) != n:
        raise ToolError(f"{what} printed {len(c['t'])} samples, expected {n}")
    count = 1.0 / (plant.K_m * plant.K_AD)
    z = np.zeros(n)
    return Trajectory(
        t=c["t"], x_ref=np.asarray(x_ref, float), x=c["adc"] * count, x_true=c["x"],
        dac_a=c["dac_A"], dac_b=c["dac_B"], u_a=z, u_b=z, u_c=z, up_a=z, up_b=z, faults=z,
    )  # fmt: skip


def _close(a: float | None, b: float | None, floor: float) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return abs(a - b) <= max(SIL_REL * max(abs(a), abs(b)), floor)


def check_sil(work: Path, project: Any, traj: Any) -> Check:
    from epid.sim.closedloop import step_results

    name = "SIL"
    if skipped := not_run(name, "make", "cc"):
        return skipped

    def go() -> Check:
        make("sil_host", work)
        c = read_sil_csv(run(["./sil_host"], work))
        pl = project.plant
        count = 1.0 / (pl.K_m * pl.K_AD)
        n = len(traj.t)
        c_tr = sil_trajectory(c, traj.x_ref, pl)
        rms = float(np.sqrt(np.mean((c["x"] - traj.x_true) ** 2)))
        s_c, s_p = step_results(c_tr), step_results(traj)
        tail = max(1, int(round(0.5 / pl.T)))
        changes = [int(i) for i in np.nonzero(np.diff(traj.x_ref) != 0)[0] + 1] + [n]
        settled = [
            abs(float(np.mean(c_tr.x[i1 - tail : i1]) - np.mean(traj.x[i1 - tail : i1]))) / count
            for i1 in changes[1:]  # the end of every step (the first interval is none)
        ]
        worst: dict[str, float] = {}
        ok_metrics = True
        for key, floor in (
            ("overshoot", 0.5 * count),
            ("settling_time", pl.T),
            ("steady_state_error", 0.5 * count),
        ):
            rel = 0.0
            for a, b in zip(s_c, s_p, strict=True):
                va, vb = getattr(a, key), getattr(b, key)
                ok_metrics &= _close(va, vb, floor)
                if va is not None and vb is not None and max(abs(va), abs(vb)) > 0:
                    rel = max(rel, abs(va - vb) / max(abs(va), abs(vb)))
            worst[f"{key}_rel_diff"] = rel
        identical = bool(
            np.array_equal(c["adc"], np.rint(traj.x / count))
            and np.array_equal(c["dac_A"], traj.dac_a)
            and np.array_equal(c["dac_B"], traj.dac_b)
        )
        v = {
            "rms_position_diff": rms,
            "max_settled_diff": max(settled),
            "steps": len(s_p),
            "identical_trajectory": identical,
            **worst,
        }
        ok = rms <= SIL_RMS and max(settled) <= 1.0 and ok_metrics
        fig = (
            f"RMS {rms * 1e3:.3g} mm, settled within {max(settled):.3g} count, metrics within "
            f"{100 * max(worst.values()):.2g} %" + (" (identical run)" if identical else "")
        )
        units = {"rms_position_diff": "m", "max_settled_diff": "count"}
        units.update({k: "1" for k in worst})
        return Check(name, ok, fig, v, units)

    return _guard(name, go)


def _c_files(work: Path) -> list[str]:
    return sorted(p.name for p in work.glob("*.c"))


def check_strict(work: Path) -> list[Check]:
    """One check per compiler, one for cppcheck, one for the sanitizers."""
    out = []
    files = _c_files(work)
    for cc, arch in (("gcc", []), ("clang", []), ("arm-none-eabi-gcc", ARM_ARCH)):
        name = f"strict {cc}"
        if skipped := not_run(name, cc):
            out.append(skipped)
            continue

        def go(cc: str = cc, arch: list[str] = arch, name: str = name) -> Check:
            for f in files:
                opt = "-Os" if arch else "-O2"
                run([cc, *WARN, *arch, opt, "-ffp-contract=off", "-c", f, "-o", os.devnull], work)
            return Check(name, True, f"{len(files)} files, no warning", {"files": len(files)})

        out.append(_guard(name, go))
    if skipped := not_run("cppcheck", "cppcheck"):
        out.append(skipped)
    else:

        def cpp() -> Check:
            try:
                run([*CPPCHECK, "--std=c99", *files], work)
            except ToolError as exc:  # the figure names the first finding, not the command
                found = [ln for ln in str(exc).splitlines() if re.match(r"\S+\.c:\d+:\d+: ", ln)]
                if not found:
                    raise
                return Check("cppcheck", False, found[0][:200], {"findings": found})
            return Check("cppcheck", True, "nothing reported", {})

        out.append(_guard("cppcheck", cpp))
    out.append(
        not_run("sanitizers", "make", "gcc") or _guard("sanitizers", lambda: _sanitizers(work))
    )
    return out


# AddressSanitizer could not reserve its shadow memory (terabytes of address space) when
# the program started: no verdict on the controller
_NO_SHADOW = re.compile(
    r"AddressSanitizer failed to allocate 0x[0-9a-f]+ .*errno: 12|ReserveShadowMemoryRange failed"
)


def _address_space_limit() -> str:
    """Why the sanitizers could not start, and what to do."""
    import resource

    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft == resource.RLIM_INFINITY:
        return "AddressSanitizer cannot reserve its shadow memory on this machine"
    return (
        f"AddressSanitizer cannot reserve its shadow memory under the address-space limit "
        f"of {soft >> 20} MB (ulimit -v); lift it to run this check"
    )


#: The sanitizers of the SIL build: gcc's ``undefined`` leaves out ``float-cast-overflow``
#: (a float converted to an integer type that cannot hold it), which is named here.
SANITIZE = "address,undefined,float-cast-overflow"


def _sanitizers(work: Path) -> Check:
    """The SIL (controller and plant) built with the sanitizers of :data:`SANITIZE`: clean
    (no report, exit 0) and printing what the plain build prints."""
    name = "sanitizers"
    prefix = next(p.name[: -len("_ctrl.c")] for p in work.glob("*_ctrl.c"))
    srcs = ["sil_main.c", f"{prefix}_ctrl.c", f"{prefix}_plant.c"]
    flags = [f"-fsanitize={SANITIZE}", "-fno-sanitize-recover=all", "-g", "-O1"]
    run(["gcc", *WARN, "-ffp-contract=off", *flags, "-o", "sil_san", *srcs, "-lm"], work)
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1", UBSAN_OPTIONS="halt_on_error=1")
    res = subprocess.run(
        ["./sil_san"], cwd=work, capture_output=True, text=True, timeout=TIMEOUT, env=env,
        stdin=subprocess.DEVNULL, check=False,
    )  # fmt: skip
    if res.returncode != 0 and _NO_SHADOW.search(res.stderr):
        return Check(name, None, "not run: " + _address_space_limit())
    clean = res.returncode == 0 and not res.stderr.strip()
    make("sil_host", work)
    same = run(["./sil_host"], work) == res.stdout
    fig = (
        f"SIL clean under {SANITIZE}"
        if clean
        else "sanitizer report: "
        + (res.stderr.strip().splitlines() or [f"exit {res.returncode}"])[0][:160]
    )
    return Check(name, clean and same, fig + ("" if same else "; output differs"), {})


def fault_scenarios(params: Any) -> list[tuple[str, list[tuple], int, int]]:
    """(name, ops, index of the step to look at, flag expected there (0 = none)).

    Every common scenario starts with a bumpless init at mid-stroke and ten good steps; the
    law's entry adds the faults in each of its phases (its ``faults``)."""
    k = params.float32_constants()
    adc_mid = int(round(0.5 * params.stroke * params.K_m * params.K_AD))
    ref = 0.5 * params.stroke + min(0.05, 0.1 * params.stroke)  # inside a short stroke too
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
        ("ADC stuck at 4095", 4095, 2),
        ("ADC beyond the stroke", int(k["adc_stroke"]) + 1, 4),
        ("ADC above 12 bit", 5000, 4),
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
    out += stuck_scenarios(params, adc_mid)
    from epid.laws.registry import law_of

    out += law_of(params).call("faults", params) or []
    return out


#: epid.controller.FAULT_ADC_STUCK (the laws share the fault bits)
_FAULT_STUCK = 16


def stuck_scenarios(params: Any, adc: int) -> list[tuple]:
    """The stuck-sensor fault: the ADC frozen at the mid-range count ``adc`` after a
    bumpless init there while the reference moves 20 % of the stroke away. The law's
    reference controller finds the step of the fault (within 10 s); the flag expected
    there, 10 steps later (latched, the ADC moving again after 5) and none after a
    re-init. A law that never sets it is one scenario that fails, by name."""
    from epid.laws.registry import law_of

    name = "ADC frozen mid-range while the reference moves"
    c = law_of(params).make_controller(params)
    ref = float(np.float32(adc / (params.K_m * params.K_AD) + 0.2 * params.stroke))
    c.init(adc)
    ops: list[tuple] = [("I", adc)]
    for _ in range(int(round(10.0 / params.T))):
        ops.append(("S", adc, ref))
        if c.step(adc, ref)[2] & _FAULT_STUCK:
            break
    else:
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


def faults_in_phase(ops: list[tuple], adc: int, ref: float, where: str) -> list[tuple]:
    """The fault scenarios of one phase of a law, after ``ops`` (an init and the steps that
    left the law in that phase, the piston held at ``adc``, reference ``ref`` [m]): a NaN
    reference and the ADC at 4095 at the next step (the flag expected there and 5 steps
    later, latched), and a re-init after a fault (no flag). The laws' ``faults`` use it."""
    i = len(ops) - 1  # the index of the next step (steps are ops minus the init)
    good = [("S", adc, ref)] * 5
    out = []
    for what, bad, flag in (
        ("ref NaN", ("S", adc, float("nan")), 1),  # epid.controller.FAULT_REF
        ("ADC at 4095", ("S", 4095, ref), 2),  # FAULT_ADC_RAIL
    ):
        seq = [*ops, bad, *good]
        out.append((f"{what} in {where}", seq, i, flag))
        out.append((f"{what} in {where}, latched", seq, i + 5, flag))
    seq = [*ops, ("S", adc, float("nan")), ("I", adc), *good]
    out.append((f"re-init after a fault in {where}", seq, i + 1, 0))
    return out


def faults_when(controller: Any, adc: int, ref: float, n: int, reached: Any,
                where: str) -> list[tuple]:  # fmt: skip
    """The fault scenarios of the phase where ``reached(controller)`` holds: a fresh
    ``controller`` is started at ``adc`` and stepped, the piston held, toward ``ref`` [m]
    for at most ``n`` steps until it is there, then :func:`faults_in_phase`. A phase never
    reached is one scenario that fails, named ``WHERE: not reached``."""
    controller.init(adc)
    ops: list[tuple] = [("I", adc)]
    for _ in range(n):
        ops.append(("S", adc, ref))
        controller.step(adc, ref)
        if reached(controller):
            return faults_in_phase(ops, adc, ref, where)
    return [(f"{where}: not reached", ops, len(ops) - 2, -1)]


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


def check_faults(work: Path, params: Any) -> Check:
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
        both = _both(params)
        bad, bad_fast, same_fast = [], [], 0
        scen = fault_scenarios(params)
        for label, ops, idx, flag in scen:
            (work / "fault_ops.txt").write_text(b2b_text(ops))
            c_out = parse_b2b(run(["./b2b_host", "fault_ops.txt"], work))
            py = python_outputs(params, ops)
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
        from epid.laws.registry import law_of

        phases = law_of(params).phases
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
        return Check(name, ok, fig, v, {"cases": "1", "fast_math_identical": "1"})

    return _guard(name, go)


def state_size(work: Path, prefix: str) -> int:
    """sizeof(NAME_ctrl_state) on the Cortex-M4F (the size of a probe object)."""
    probe = work / "state_probe.c"
    probe.write_text(f'#include "{prefix}_ctrl.h"\n{prefix}_ctrl_state state_probe;\n')
    run(["arm-none-eabi-gcc", *ARM_ARCH, "-std=c99", "-c", "state_probe.c", "-o", "probe.o"], work)
    out = run(["arm-none-eabi-nm", "-S", "probe.o"], work)
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[-1] == "state_probe":
            return int(parts[1], 16)
    raise ToolError("state_probe not found in arm-none-eabi-nm output")


def target_size(work: Path) -> dict[str, int]:
    """text/data/bss of the controller object for the Cortex-M4F (make target)."""
    out = make("target", work)
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 4 and parts[0].isdigit():
            return {"text": int(parts[0]), "data": int(parts[1]), "bss": int(parts[2])}
    raise ToolError("no size line in 'make target' output")


#: The share of the part's flash and RAM the controller may take: the rest is the
#: application's (start-up, HAL, communication, the firmware's own state).
MEMORY_SHARE = 0.25


@dataclass(frozen=True)
class FootprintLimits:
    """The most the controller may take on the target, in bytes: ``text`` (flash: code and
    constants) and ``state`` (RAM: the state struct and any static data); ``source`` says
    where each came from. ``flash`` / ``ram`` are the part's memory the shares are of
    (0 when unknown)."""

    text: int
    state: int
    text_source: str = "default"
    state_source: str = "default"
    flash: int = 0
    ram: int = 0


def law_footprint(law: str) -> tuple[int, int]:
    """The (text, state) goals of ``law`` in bytes (its registry entry's ``footprint``,
    :mod:`epid.laws.registry`): ``bench/bench_instructions.py`` reports against them; a
    user's check is judged on the target's memory (:func:`footprint_limits`)."""
    from epid.laws.registry import get

    return get(law).footprint


def footprint_limits(law: str = "", project: Any = None) -> FootprintLimits:
    """The footprint limits on ``project``'s target (``[target]``, defaults when None):
    :data:`MEMORY_SHARE` of its ``flash`` and ``ram``, or ``text_max`` / ``state_max``
    where set (non-zero) and smaller. ``law`` is not used: a law's goals are a benchmark
    (:func:`law_footprint`), not a verdict."""
    from epid.params import Target

    target = getattr(project, "target", None) or Target()
    flash, ram = int(target.flash), int(target.ram)
    text, state = int(MEMORY_SHARE * flash), int(MEMORY_SHARE * ram)
    share = f"{MEMORY_SHARE:.0%} of [target]"
    t_src, s_src = f"{share} flash = {flash} B", f"{share} ram = {ram} B"
    if 0 < target.text_max < text:
        text, t_src = int(target.text_max), "project [target] text_max"
    if 0 < target.state_max < state:
        state, s_src = int(target.state_max), "project [target] state_max"
    return FootprintLimits(text, state, t_src, s_src, flash, ram)


def footprint_figure(sizes: dict[str, int], limits: FootprintLimits) -> str:
    """``flash 4065 B (6.2 % of 65536 B, max 16384 B), RAM 80 B (0.49 % of 16384 B, max
    4096 B); text 4065, data 0, bss 0, state 80``."""

    def of(n: int, total: int, most: int) -> str:
        share = f"{100 * n / total:.2g} % of {total} B, " if total else ""
        return f"{n} B ({share}max {most} B)"

    flash, ram = sizes["text"] + sizes["data"], sizes["state"] + sizes["data"] + sizes["bss"]
    return (
        f"flash {of(flash, limits.flash, limits.text)}, RAM {of(ram, limits.ram, limits.state)}"
        f"; Cortex-M4F text {sizes['text']}, data {sizes['data']}, bss {sizes['bss']}, "
        f"state {sizes['state']}"
    )


def check_footprint(work: Path, prefix: str, limits: FootprintLimits | None = None) -> Check:
    """The controller on the Cortex-M4F against ``limits`` (default: the default target's,
    :func:`footprint_limits`): flash (text + data) and RAM (the state + data + bss), each
    printed beside its limit and as a share of the part's memory."""
    name = "footprint"
    limits = limits or footprint_limits()
    if skipped := not_run(name, "make", "arm-none-eabi-gcc"):
        return skipped

    def go() -> Check:
        sz = target_size(work)
        v: dict[str, Any] = {**sz, "state": state_size(work, prefix)}
        flash, ram = v["text"] + v["data"], v["state"] + v["data"] + v["bss"]
        ok = flash <= limits.text and ram <= limits.state
        units = {k: "byte" for k in (*v, "flash_used", "ram_used", "flash_max", "ram_max",
                                     "flash", "ram")}  # fmt: skip
        v.update(flash_used=flash, ram_used=ram, flash_max=limits.text, ram_max=limits.state,
                 flash=limits.flash, ram=limits.ram)  # fmt: skip
        return Check(name, ok, footprint_figure(v, limits), v, units)

    return _guard(name, go)


def check_instructions(
    work: Path,
    params: Any,
    ops: list[tuple],
    prefix: str,
    limit: Any = None,
    project: Any = None,
    loaded: bool = False,
) -> Check:
    """The instructions of every ``NAME_ctrl_step`` call on ``ops`` (host gcc -O2 under
    callgrind, :mod:`epid.codegen.cycles`), and with ``project`` on the ladder of moves of
    :func:`~epid.codegen.cycles.worst_path_ops` after them: the worst at most ``limit`` (an
    :class:`~epid.codegen.cycles.InstructionLimit`, default the project's or the law's,
    :func:`~epid.codegen.cycles.instruction_limit`), printed beside it
    with the median, the worst step's phase and its functions; the Cortex-M4F -Os count
    (qemu) beside it where arm-none-eabi-gcc and qemu-system-arm exist."""
    from epid.codegen import cycles

    name = "instructions"
    limit = limit or cycles.instruction_limit(getattr(params, "law", "paper"), project)
    if skipped := not_run(name, "gcc", "valgrind"):
        return skipped

    def go() -> Check:
        n_b2b = sum(op[0] == "S" for op in ops)
        seq = ops + (cycles.worst_path_ops(project, loaded, params) if project else [])
        (work / "cycles_main.c").write_text(cycles.driver_source(prefix, seq))
        n = sum(op[0] == "S" for op in seq)
        host = cycles.host_counts(work, prefix, n)
        phase = cycles.step_phases(params, seq)[host.worst_step]
        if host.worst_step >= n_b2b:
            phase += f"; ladder step {host.worst_step - n_b2b}"
        target, why = None, ""
        if lacking := [t for t in ("arm-none-eabi-gcc", "qemu-system-arm") if not have(t)]:
            why = f"{', '.join(lacking)} not installed"
        else:
            target = cycles.target_counts(work, prefix, n)
        v = {**host.to_dict(), "worst_phase": phase, "limit": limit.limit}
        units = {**host.units(), "limit": "instruction"}
        if target is not None:
            v["cortex_m4"] = target.to_dict()
            units.update({f"cortex_m4.{k}": u for k, u in target.units().items()})
        fig = cycles.instructions_figure(host, limit, phase, target, why)
        return Check(name, host.worst <= limit.limit, fig, v, units)

    return _guard(name, go)


# --------------------------------------------------------------------------- driver


def run_checks(files: dict[str, str], project: Any, traj: Any, params: Any, prefix: str,
               case: str, pil: bool = True, progress: Any = None) -> Verdict:  # fmt: skip
    """All checks on the rendered ``files`` (name -> text), in a temporary folder.

    ``pil`` False leaves PIL not run (``--no-pil``). ``progress``, if given, is called with
    each :class:`Check` as it finishes (and its seconds).
    """
    import time

    from epid.codegen.accuracy import check_accuracy
    from epid.codegen.export import b2b_ops
    from epid.codegen.linear import check_linear
    from epid.codegen.realtime import check_realtime
    from epid.laws.registry import law_of

    law = law_of(params)
    loaded = case.startswith("loaded")  # the case: "loaded" or "unloaded" (and -law)
    ops = b2b_ops(project, traj, params)
    checks: list[Check] = []

    def add(*made: Check, t0: float) -> None:
        dt = time.monotonic() - t0
        for c in made:
            checks.append(c)
            if progress is not None:
                progress(c, dt / len(made))

    with tempfile.TemporaryDirectory(prefix="epid-check-") as tmp:
        work = Path(tmp)
        for n, text in files.items():
            (work / n).write_text(text, encoding="utf-8")
        steps: list[Callable[[], Check | list[Check]]] = [
            lambda: check_accuracy(work, project, params, prefix, loaded),
        ]
        if law.gains:
            steps.append(lambda: check_linear(project, params, loaded))
        steps += [
            lambda: check_b2b(work, params, ops),
            lambda: check_sil(work, project, traj),
            (lambda: check_pil(work, params, ops)) if pil
            else (lambda: Check("PIL", None, "not run: --no-pil")),
            lambda: check_strict(work),
            lambda: check_faults(work, params),
            lambda: check_footprint(work, prefix, footprint_limits(law.name, project)),
            lambda: check_realtime(work, params, ops, prefix, project, loaded),
        ]  # fmt: skip
        for step in steps:
            t0 = time.monotonic()
            made = step()
            add(*(made if isinstance(made, list) else [made]), t0=t0)
    return Verdict(case, checks)
