"""The back-to-back check and PIL: the C controller against the law's Python reference on
the same sensor sequence, on the host (gcc) and on qemu's Cortex-M4F.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from epid.codegen.toolchain import ToolError, guard, make, not_run, run
from epid.codegen.verdict import Check
from epid.laws.registry import VALVES_BOTH, Law, LawParams

B2B_MATCH = 0.999  # fraction of samples with identical DAC counts
B2B_MAX_DIFF = 1  # counts


def python_outputs(law: Law, params: LawParams, ops: list[tuple]) -> np.ndarray:
    """The reference controller of ``law`` (its registry entry) with ``params`` on a b2b
    sequence: rows (dac_a, dac_b, faults) per step."""
    c = law.make_controller(params)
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


def both_valves(law: Law) -> bool:
    """``law`` may drive both valves at once (:data:`epid.laws.registry.VALVES_BOTH`)."""
    return law.valves == VALVES_BOTH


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


def check_b2b(work: Path, law: Law, params: LawParams, ops: list[tuple],
              name: str = "back-to-back") -> Check:  # fmt: skip
    """The C controller in ``work`` (host gcc) against ``law``'s reference on ``ops``."""
    from epid.codegen.export import b2b_text

    if skipped := not_run(name, "make", "cc"):
        return skipped

    def go() -> Check:
        (work / "b2b_ops.txt").write_text(b2b_text(ops))
        make("b2b_host", work)
        c_out = parse_b2b(run(["./b2b_host", "b2b_ops.txt"], work))
        return _dac_verdict(name, c_out, law, params, ops)

    return guard(name, go)


def _dac_verdict(name: str, c_out: np.ndarray, law: Law, params: LawParams,
                 ops: list[tuple]) -> Check:  # fmt: skip
    """Back-to-back figures of the C outputs ``c_out`` against the reference on ``ops``;
    where the law's entry has a ``coverage``, also what the sequence covers (all of its
    required phases and events needed)."""
    from epid.codegen.export import dac_range

    dac_lo, dac_hi = dac_range(params)
    py_out = python_outputs(law, params, ops)
    v = compare_dacs(c_out, py_out)
    v.update(sequence_figures(py_out, dac_hi))
    v["in_range"] = outputs_in_range(c_out, dac_lo, dac_hi, both_valves(law))
    ok = (
        v["max_diff"] is not None
        and v["match"] >= B2B_MATCH
        and v["max_diff"] <= B2B_MAX_DIFF
        and v["in_range"]
    )
    units = {"match": "1", "max_diff": "count", "samples": "1"}
    of = f"{v['samples']}"
    modes = ""
    cov = law.call("coverage", params, ops)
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


def check_pil(work: Path, law: Law, params: LawParams, ops: list[tuple]) -> Check:
    """The back-to-back on qemu's Cortex-M4F (arm-none-eabi-gcc -Os)."""
    from epid.codegen.export import b2b_text

    name = "PIL"
    if skipped := not_run(name, "make", "arm-none-eabi-gcc", "qemu-system-arm"):
        return skipped

    def go() -> Check:
        (work / "b2b_input.txt").write_text(b2b_text(ops))
        make("pil.elf", work)
        out = make("pil", work)
        c = _dac_verdict(name, parse_b2b(out), law, params, ops)
        return Check(name, c.passed, c.figure + " on Cortex-M4F (qemu)", c.values, c.units)

    return guard(name, go)
