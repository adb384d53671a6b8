"""Instructions of the worst controller step, per law: the figures of the instructions check.

Run: python bench/bench_instructions.py [N_RIGS]

For each law (paper, improved, adaptive) and load, on the paper's drive and on the truths of
the first N_RIGS (default 3) validation rigs of epid.sim.rigs (seeds 1000..; the controller
built from the rig's true values, not identified): the check's sequence (the closed-loop
back-to-back run and the ladder of moves, epid.codegen.cycles.worst_path_ops), every
NAME_ctrl_step call counted on its own on the host (gcc -O2, callgrind) and on the
Cortex-M4F (-Os, qemu); the worst, the median, the worst step's phase and its functions.

The adaptive law has no ``--law adaptive`` export yet: its C is filled from its templates
(ctrl_adaptive.c/.h) as epid/codegen/adaptive.py gives their values, and its closed loop
runs its Python reference on the simulated drive.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from epid.codegen import check as chk
from epid.codegen.export import Experiment, b2b_ops, c_float, export_c, fill
from epid.params import Project


def adaptive_folder(project: Project, loaded: bool) -> tuple[dict[str, str], object, list]:
    """The adaptive law's files, params and closed-loop b2b ops (until export-c has it)."""
    from epid.codegen import adaptive as cad
    from epid.laws.adaptive import AdaptiveController, AdaptiveParams
    from epid.sim.plant import Drive

    exp = Experiment()
    ref = exp.reference(project)
    p = AdaptiveParams.from_project(project, loaded)
    c = AdaptiveController(p)
    drive = Drive(project, loaded=loaded, config=exp.config(), x0=float(ref[0]))
    ops: list[tuple] = []
    for k in range(len(ref)):
        adc = drive.measure()[0]
        if k == 0:
            c.init(adc)
            ops.append(("I", adc))
        a, b, _ = c.step(adc, float(ref[k]))
        ops.append(("S", adc, float(ref[k])))
        drive.advance(a, b)
    ex, _ = export_c(project, loaded, "epid", date="2000-01-01", python_run=False)
    common = dict(prefix="epid", guard="EPID", version="0", command="bench", date="-",
                  project="-", case="-")  # fmt: skip
    k = p.float32_constants()
    vals = dict(common, T=c_float(p.T), T_ms=f"{p.T * 1e3:g}", stroke_mm=f"{p.stroke * 1e3:g}",
                adc_max=str(p.adc_max), adc_stroke=str(k["adc_stroke"]), dac_max=str(p.dac_max),
                **cad.template_values(project, loaded, p))  # fmt: skip
    files = dict(ex.files)
    files["epid_ctrl.h"] = fill("ctrl_adaptive.h", vals)
    files["epid_ctrl.c"] = fill("ctrl_adaptive.c", vals)
    return files, p, ops


def measure(files: dict[str, str], params: object, ops: list, project: Project,
            loaded: bool) -> chk.Check:  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for n, text in files.items():
            (work / n).write_text(text)
        return chk.check_instructions(work, params, ops, "epid", project=project, loaded=loaded)


def row(label: str, c: chk.Check) -> None:
    v = c.values
    if "worst" not in v:
        print(f"{label:34s} {c.status}: {c.figure}")
        return
    m4 = v.get("cortex_m4", {})
    top = ", ".join(f"{n} {k}" for n, k in list(v["worst_functions"].items())[:5])
    m4_fig = f"{m4['worst']:5d} {m4['median']:6g}" if m4 else "    -      -"
    print(f"{label:34s} {v['worst']:5d} {v['median']:6g} {m4_fig}  step {v['worst_step']:5d} "
          f"({v['worst_phase']}); {top}")  # fmt: skip


def main(n_rigs: int = 3) -> None:
    from epid.sim.rigs import VALIDATION_SEEDS, rig

    drives = [("paper's drive", Project())]
    drives += [(f"rig {s}", rig(s).project()) for s in list(VALIDATION_SEEDS)[:n_rigs]]
    print(f"{'':34s} {'host gcc -O2':12s} {'M4 -Os qemu':12s}")
    print(f"{'law, load, drive':34s} {'worst':>5s} {'median':>6s} {'worst':>5s} {'median':>6s}")
    for law in ("paper", "improved", "adaptive"):
        for loaded in (False, True):
            for name, proj in drives:
                label = f"{law}, {'loaded' if loaded else 'unloaded'}, {name}"
                try:
                    if law == "adaptive":
                        files, params, ops = adaptive_folder(proj, loaded)
                    else:
                        ex, traj = export_c(proj, loaded, "epid", date="2000-01-01", law=law)
                        files, params = ex.files, ex.info["params"]
                        ops = b2b_ops(proj, traj, params)
                except Exception as exc:  # a drive the law refuses: say so, go on
                    print(f"{label:34s} not built: {str(exc)[:90]}")
                    continue
                row(label, measure(files, params, ops, proj, loaded))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
