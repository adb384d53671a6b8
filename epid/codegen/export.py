"""Write the C folder of ``epid export-c``: Python decides, the templates only receive text.

The law (an entry of :mod:`epid.laws.registry`) names its C templates and the function that
fills them (the I-PD laws: :mod:`epid.laws.paper.c_values`; the adaptive law:
:mod:`epid.laws.adaptive.c_values`); this module adds what every law's files share (the prefix,
the sample time, the ADC and DAC ranges), the C plant, the harnesses and the README.

Every number that reaches C is formatted by :mod:`epid.codegen.literals` so that it
round-trips exactly, and every name is checked there (the prefix must be a C identifier).

Files written (``NAME`` = the prefix)::

    NAME_ctrl.h, NAME_ctrl.c     the controller for the target (float32, C99)
    NAME_plant.h, NAME_plant.c   the simulator's drive model (double), host only
    sil_main.c                   closed loop of the two on the host, CSV on stdout
    b2b_main.c, b2b_input.txt    back-to-back harness and its recorded sensor sequence
    startup_mps2.s, mps2_an386.ld  start-up and memory map of qemu's mps2-an386 (PIL)
    Makefile, README.md
"""

from __future__ import annotations

import datetime as _dt
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from epid import __version__
from epid.codegen.literals import (
    Const,
    CTemplate,
    _src,
    c_double,
    c_float,
    comment,
    validate_prefix,
)
from epid.errors import DataError, UsageError
from epid.laws.registry import DEFAULT_LAW, VALVES_BOTH, Law, LawParams
from epid.params import Project
from epid.units import fmt, show

if TYPE_CHECKING:
    from epid.codegen.verdict import Verdict
    from epid.sim.plant import SimConfig
    from epid.sim.reach import Reach
    from epid.sim.results import Trajectory


def plant_constants(project: Project, loaded: bool, config: SimConfig) -> list[Const]:
    """The C plant's constants: the numbers :class:`epid.sim.plant.Drive` computes, as
    doubles (derived ones computed here exactly as ``Drive`` does)."""
    from epid.sim.plant import ADC_MAX, DAC_MAX, U_MAX, Drive

    d = Drive(project, loaded, config)
    case = "loaded" if loaded else "unloaded"
    curve = d.curve
    h, m = d.h, d.m
    T = d.T
    fs = 1.0 / T
    f0 = min(config.chatter_hz, 0.3 * fs)
    sim = "epid.sim.plant.SimConfig"

    def pv(key: str) -> str:
        return _src(project, "valve", key)

    def fr(key: str) -> str:
        return _src(project, f"friction.{case}", key)

    rows: list[tuple[str, float, str, str]] = [
        ("A", d.A, "piston area [m^2]", _src(project, "plant", "A")),
        ("L", d.L, "stroke [m]", _src(project, "plant", "stroke")),
        ("P0", d.p0, "ambient pressure [Pa]", _src(project, "plant", "p_0")),
        ("PS", d.ps, "supply pressure [Pa]", _src(project, "plant", "p_s")),
        ("P_LO", -0.95 * d.p0, "lowest relative chamber pressure -0.95 p_0 [Pa]", "Drive"),
        ("F_S_P", d.F_s_p, "breakaway force towards +x [N]", f"+: {fr('F_s')}, {fr('F_s_asym')}"),
        ("F_S_N", d.F_s_n, "breakaway force towards -x [N]", f"-: {fr('F_s')}, {fr('F_s_asym')}"),
        ("F_C_P", d.F_c_p, "Coulomb force towards +x [N]", f"+: {fr('F_c')}, {fr('F_c_asym')}"),
        ("F_C_N", d.F_c_n, "Coulomb force towards -x [N]", f"-: {fr('F_c')}, {fr('F_c_asym')}"),
        ("DF_P", d.dF_p, "F_s - F_c towards +x [N]", "derived"),
        ("DF_N", d.dF_n, "F_s - F_c towards -x [N]", "derived"),
        ("V_S", d.v_s, "Stribeck speed [m/s]", fr("v_s")),
        ("DELTA", d.delta, "Stribeck exponent [1]", fr("delta")),
        ("H", h, "integration step h [s]", f"{sim}.dt"),
        ("H_M", h / m, f"h / m [s/kg], m = {m!r} kg", "m_p (+ m_L when loaded)"),
        ("DAMP", 1.0 / (1.0 + h * d.k_f / m), "1 / (1 + h k_f / m)", _src(project, "plant", "k_f")),
        ("F_EXT", d.F_ext, "external force [N]", "none"),
        ("V_DEAD", config.V_dead, "dead volume of each chamber [m^3]", f"{sim}.V_dead"),
        ("ALPHA", d.alpha, "exp(-h / T_p) [1]", _src(project, "pressure", "T_p")),
        ("HW", 0.5 * curve.width, "half loop width [V]", _src(project, "valve", "width")),
        ("U_DZ", curve.u_dz, "dead-zone end [V]", _src(project, "valve", "u_dz")),
        ("KNEE_LO", curve.knee_lo, "lower corner half-width [V]", pv("knee_lo")),
        ("KNEE_HI", curve.knee_hi, "upper corner half-width [V]", pv("knee_hi")),
        ("SLOPE", curve.slope, "valve slope [Pa/V]", _src(project, "valve", "slope")),
        ("P_SAT", curve.p_sat, "saturation pressure [Pa]", _src(project, "valve", "p_sat")),
        ("U_KNEE", curve.u_knee, "u_dz + p_sat / slope [V]", "derived"),
        ("K_DA", d.K_DA, "DAC gain [V/count]", _src(project, "plant", "K_DA")),
        ("U_MAX", U_MAX, "valve input range [V]", "epid.sim.plant.U_MAX"),
        ("K_AD", d.K_AD, "ADC gain [count/V]", _src(project, "plant", "K_AD")),
        ("K_M", d.K_m, "position measuring gain [V/m]", _src(project, "plant", "K_m")),
        ("POT_NOISE", config.pot_noise, "potentiometer noise [V rms]", f"{sim}.pot_noise"),
        ("UP_NOISE", config.up_noise, "transducer noise [V rms]", f"{sim}.up_noise"),
        ("TR_GAIN", d.gain, "transducer gain [Pa/V]", _src(project, "transducer", "gain")),
        ("TR_OFFSET", d.offset, "transducer offset [Pa]", _src(project, "transducer", "offset")),
        ("TWO_PI", 2.0 * math.pi, "2 pi (Box-Muller)", "math.pi"),
        ("T_SAMPLE", T, "sample period T [s]", _src(project, "plant", "T")),
    ]  # fmt: skip
    names = ("BQ_B0", "BQ_B1", "BQ_B2", "BQ_A1", "BQ_A2")
    for name, c in zip(names, d._bq, strict=True):
        rows.append((name, c, f"chatter band-pass at {f0!r} Hz, Q {config.chatter_q!r}", sim))
    rows.append(("BQ_SCALE", d._bq_scale, "chatter rms / band-pass rms gain [Pa]", sim))
    out = [Const("double", n, c_double(v), f"{doc} = {v!r}", src) for n, v, doc, src in rows]
    out += [
        Const("int", "N_SUB", str(d.n_sub), "integration steps per sample T/h", "Drive"),
        Const("int", "DAC_MAX", str(DAC_MAX), "DAC full scale [count]", "12 bit"),
        Const("int", "ADC_MAX", str(ADC_MAX), "ADC full scale [count]", "12 bit"),
    ]
    return out


# -------------------------------------------------------------------------- rendering


@dataclass(frozen=True)
class SilSpec:
    """The closed-loop experiment that ``sil_main.c`` runs (piecewise-constant reference)."""

    n_samples: int
    x0: float
    noise: bool
    seed: int
    ref_start: tuple[int, ...]  # sample index where each reference level starts
    ref_m: tuple[float, ...]  # the levels [m] (float32 on the C side)


@dataclass(frozen=True)
class Export:
    """Everything that goes into the folder: file name -> text, and what made it.

    ``constants``: the controller's float32 constants by name (SI, as in the C); ``params``:
    the law's parameters the C was filled from. :func:`export_c` also sets ``experiment``
    (the closed loop of ``sil_main.c`` and ``b2b_input.txt``), ``readme`` (the README
    again with a verdict: ``readme(verdict=..., require_all=...)``) and ``reach`` (what
    this rig can reach, :class:`epid.sim.reach.Reach`; None when not predicted).
    """

    prefix: str
    loaded: bool
    files: dict[str, str]
    constants: dict[str, float] = field(default_factory=dict)
    params: LawParams | None = None
    experiment: ClosedLoopExperiment | None = None
    readme: Callable[..., str] | None = None
    reach: Reach | None = None


def template(name: str) -> CTemplate:
    """Template ``name`` of epid/codegen/templates, or a path under epid/ (a law's templates,
    :attr:`epid.laws.registry.Law.templates`)."""
    root = resources.files("epid")
    where = root if "/" in name else root.joinpath("codegen", "templates")
    text = where.joinpath(name).read_text("utf-8")
    return CTemplate(text)


def fill(name: str, values: dict[str, Any]) -> str:
    """Fill template ``name``; a missing value is a bug (KeyError), not an empty string."""
    return template(name).substitute(values)


def b2b_text(ops: list[tuple]) -> str:
    """The back-to-back input: ``("I", adc)`` and ``("S", adc, ref_float32)`` lines."""
    lines = []
    for op in ops:
        if op[0] == "I":
            lines.append(f"I {int(op[1])}")
        else:
            bits = int(np.float32(op[2]).view(np.uint32))
            lines.append(f"S {int(op[1])} {bits:08x}")
    return "\n".join(lines) + "\n"


def render(
    project: Project,
    loaded: bool,
    prefix: str,
    *,
    params: LawParams,
    config: SimConfig,
    sil: SilSpec,
    b2b_ops: list[tuple],
    command: str = "epid export-c",
    project_name: str = "the paper's values",
    date: str | None = None,
    readme: str = "",
    plant: Project | None = None,
    law: Law | None = None,
) -> Export:
    """Fill every template; returns the file texts (nothing is written).

    ``plant``: the drive the C plant models (default ``project``, the controller's).
    ``law``: the registry entry of ``params`` (default: looked up by ``params.law``).
    """
    prefix = validate_prefix(prefix)
    case = "loaded" if loaded else "unloaded"
    common = {
        "prefix": prefix,
        "guard": prefix.upper(),
        "version": __version__,
        "command": comment(command),
        "date": date or _dt.date.today().isoformat(),
        "project": comment(project_name),
        "case": case,
    }
    law = _entry(law, params)
    k = params.float32_constants()
    ctrl = dict(
        common,
        T=c_float(params.T),
        T_ms=f"{params.T * 1e3:g}",
        stroke_mm=f"{params.stroke * 1e3:g}",
        adc_max=str(int(params.adc_max)),
        adc_stroke=str(int(k["adc_stroke"])),
        dac_max=str(int(params.dac_max)),
        **law.call("values", project, loaded, params),
    )
    header, source = law.templates
    from epid.sim.plant import Drive

    drive_project = project if plant is None else plant
    drive = Drive(drive_project, loaded, config)
    plant_values = dict(
        common,
        n_buf=str(drive.n_delay + 1),
        constants="\n".join(c.render() for c in plant_constants(drive_project, loaded, config)),
    )
    silv = dict(
        common,
        n_samples=str(int(sil.n_samples)),
        x0=c_double(sil.x0),
        noise="1" if sil.noise else "0",
        seed=str(int(sil.seed)),
        n_ref=str(len(sil.ref_m)),
        ref_start=", ".join(str(int(i)) for i in sil.ref_start),
        ref_m=", ".join(c_float(r) for r in sil.ref_m),
    )
    files = {
        f"{prefix}_ctrl.h": fill(header, ctrl),
        f"{prefix}_ctrl.c": fill(source, ctrl),
        f"{prefix}_plant.h": fill("plant.h", plant_values),
        f"{prefix}_plant.c": fill("plant.c", plant_values),
        "sil_main.c": fill("sil_main.c", silv),
        "b2b_main.c": fill("b2b_main.c", common),
        "b2b_input.txt": b2b_text(b2b_ops),
        "startup_mps2.s": fill("startup_mps2.s", common),
        "mps2_an386.ld": fill("mps2_an386.ld", common),
        "Makefile": fill("Makefile", common),
    }
    if readme:
        files["README.md"] = readme
    consts = {n: float(v) for n, v in k.items() if isinstance(v, int | float | np.floating)}
    return Export(prefix, loaded, files, constants=consts, params=params)


def write(export: Export, out: Path, force: bool = False) -> list[Path]:
    """Write the files into ``out`` (created); refuses a non-empty folder without force."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out} exists and is not a folder")
    if out.exists() and any(out.iterdir()) and not force:
        raise UsageError(f"{out} exists and is not empty; pass --force to overwrite its files")
    from epid.paths import check_kind, write_file

    for name in export.files:  # before any file: no device, FIFO or socket among the names
        check_kind(out / name, "a file of the export", follow=False)
    out.mkdir(parents=True, exist_ok=True)
    from epid.codegen.record import CHECKS_FILE

    (out / CHECKS_FILE).unlink(missing_ok=True)  # an earlier export's verdict is not theirs
    paths = []
    for name, text in export.files.items():
        # a temporary file, then a rename: a symlink of that name is replaced, never
        # followed out of the folder; a full disk leaves the old file, never a half one
        paths.append(write_file(out / name, text, "the export"))
    return paths


# --------------------------------------------------------------------- the experiment


@dataclass(frozen=True)
class Experiment:
    """The closed-loop square wave both the SIL and the back-to-back use (the ``square``
    experiment of :mod:`epid.sim.closedloop`: 150 <-> 350 mm, period 8 s, 16 s). On a
    stroke shorter than 400 mm the amplitude is scaled by stroke / 500 mm, as the accuracy
    check scales its moves (issue 23: a 10 mm stroke put the 100 mm wave outside it)."""

    amplitude: float = 0.1
    period: float = 8.0
    duration: float = 16.0
    seed: int = 0
    noise: bool = True

    def reference(self, project: Project) -> np.ndarray:
        """x_ref per sample, as ``epid.sim.closedloop.square`` builds it."""
        from epid.sim.closedloop import square_reference

        pl = project.plant
        center = 0.5 * pl.stroke
        amplitude = self.amplitude * (1.0 if pl.stroke >= 0.4 else pl.stroke / 0.5)
        n = int(round(self.duration / pl.T))
        t = np.arange(n) * pl.T
        ref = square_reference(t - pl.T, center, amplitude, self.period)
        ref[0] = center - amplitude
        return ref

    def config(self) -> SimConfig:
        from epid.sim.plant import SimConfig

        return SimConfig(seed=self.seed, noise=self.noise)


class ClosedLoopExperiment(Protocol):
    """What :func:`export_c` runs in closed loop (:class:`Experiment`, the accuracy check's
    experiment): x_ref [m] per sample, the simulator settings, the noise seed and switch."""

    seed: int
    noise: bool

    def reference(self, project: Project) -> np.ndarray: ...

    def config(self) -> SimConfig: ...


def sil_spec(exp: ClosedLoopExperiment, ref: np.ndarray) -> SilSpec:
    """The piecewise-constant reference of ``ref`` as (start sample, level) pairs."""
    starts = [0] + [int(i) for i in np.nonzero(np.diff(ref) != 0)[0] + 1]
    return SilSpec(
        n_samples=len(ref),
        x0=float(ref[0]),
        noise=exp.noise,
        seed=exp.seed,
        ref_start=tuple(starts),
        ref_m=tuple(float(ref[i]) for i in starts),
    )


def sensor_ops(project: Project, trajectory: Trajectory) -> list[tuple]:
    """The back-to-back sequence of a closed-loop run: init with the first ADC count, then
    one step per sample with the measured count and the reference."""
    pl = project.plant
    adc = np.rint(np.asarray(trajectory.x) * (pl.K_m * pl.K_AD)).astype(int)
    ref = np.asarray(trajectory.x_ref, dtype=float)
    ops: list[tuple] = [("I", int(adc[0]))]
    ops += [("S", int(a), float(r)) for a, r in zip(adc.tolist(), ref.tolist(), strict=True)]
    return ops


def b2b_ops(project: Project, trajectory: Trajectory | None, params: LawParams,
            law: Law | None = None) -> list[tuple]:  # fmt: skip
    """The back-to-back input: the closed-loop sequence (:func:`sensor_ops`; none when
    ``trajectory`` is None), then the law's own sequences (its registry entry's
    ``sequences``: for the improved law a settle and a preload-learning sequence, for the
    adaptive law jumps through every phase), so every phase is compared even when the
    closed loop does not visit it. ``law``: the registry entry of ``params`` (default:
    looked up by ``params.law``)."""
    ops = [] if trajectory is None else sensor_ops(project, trajectory)
    return ops + (_entry(law, params).call("sequences", params) or [])


def _entry(law: Law | None, params: LawParams) -> Law:
    """``law``, or the entry of ``params.law`` when the caller has none."""
    if law is not None:
        return law
    from epid.laws.registry import law_of

    return law_of(params)


# --------------------------------------------------------------------------- the export


def dac_range(params: LawParams) -> tuple[int, int]:
    """The DAC counts of u_lo and u_hi as the controller computes them (float32)."""
    k = params.float32_constants()
    half = np.float32(0.5)
    lo, hi = (int(math.floor(float(k[u] * k["inv_K_DA"] + half))) for u in ("u_lo", "u_hi"))
    return min(lo, params.dac_max), min(hi, params.dac_max)


def _readme(
    project: Project,
    loaded: bool,
    prefix: str,
    params: LawParams,
    common: dict[str, str],
    verdict: Verdict | None = None,
    require_all: bool = False,
    law: Law | None = None,
) -> str:
    """The folder's README; ``verdict`` (of ``--check``) None says it was not checked."""
    from epid.codegen.record import banner, checks_section

    law = _entry(law, params)
    k = params.float32_constants()
    rows = law.call("readme", project, loaded, params)
    numbers = "\n".join(f"| {a} | {b} | {c.replace('|', '/')} |" for a, b, c in rows)
    dac_lo, dac_hi = dac_range(params)
    if law.valves == VALVES_BOTH:
        valves = (
            "Both may be non-zero at once: the law drives the two valves together around "
            "a bias pressure, and vents both (0 V) at rest in position."
        )
    else:
        valves = "At most one of them is non-zero; the other valve is vented (0 V)."
    values = dict(
        common,
        law_title=law.title,
        valves=valves,
        reference=law.controller.partition(":")[0].replace(".", "/") + ".py",
        state_bytes=str(law.state_size(params)),
        ref_example=c_float(0.5 * params.stroke)[:-1],
        T_us=str(int(round(params.T * 1e6))),
        T_shown=show(params.T, "s", "T"),
        K_DA=show(params.K_DA, "V/count"),
        dac_lo=str(dac_lo),
        dac_hi=str(dac_hi),
        dac_max=str(int(params.dac_max)),
        u_lo=fmt(params.u_lo),
        u_hi=fmt(params.u_hi),
        stroke_mm=f"{params.stroke * 1e3:g}",
        adc_max=str(int(params.adc_max)),
        adc_stroke=str(int(k["adc_stroke"])),
        numbers=numbers,
        check_banner=banner(verdict, common["command"], require_all),
        checks_section=checks_section(verdict, common["command"], common["date"], require_all),
        n_stuck=str(int(params.n_stuck)),
        stuck_ms=f"{int(params.n_stuck) * params.T * 1e3:g}",
        stuck=_stuck_text(project, loaded, params),
    )
    return fill("README.md", values)


def _stuck_text(project: Project, loaded: bool, params: LawParams) -> str:
    """The generated README's paragraph on the stuck-sensor window N_STUCK."""
    from epid.laws.common import STUCK_N_MAX, STUCK_N_MIN, STUCK_SAFETY

    fr, pr = project.friction(loaded), project.pressure
    count = 1.0 / (params.K_m * params.K_AD)
    n, t_1, F_k = int(params.n_stuck), float(params.t_stuck), float(params.F_stuck)
    if not (t_1 > 0 and math.isfinite(t_1) and F_k > 0):
        return f"`N_STUCK` = {n} samples (given, not derived from the drive)."
    return (
        f"`N_STUCK` = ceil({STUCK_SAFETY:g} t_1 / T) = {n} samples (limited to {STUCK_N_MIN} .. "
        f"{STUCK_N_MAX}), {STUCK_SAFETY:g} times the time t_1 = theta + T_p ln(F_k / (F_k - "
        f"F_s)) + sqrt(2 m c / (F_k - F_c)) = {show(t_1, 's')} that the identified drive "
        f"needs to move one count c = {show(count, 'm')} once it is driven beyond "
        f"breakaway: the valve's dead time theta = {show(pr.theta, 's', 'theta')}, the "
        f"pressure lag T_p = {show(pr.T_p, 's', 'T_p')} from vented chambers to the "
        f"breakaway force F_s = {show(fr.F_s, 'N')}, then the move of m = "
        f"{show(project.moving_mass(loaded), 'kg')} under F_k - F_c (F_c = "
        f"{show(fr.F_c, 'N')}), F_k = {show(F_k, 'N')} the force of the watched command, "
        f"halfway from breakaway to full drive. Watched: {params.stuck_watch}; a command "
        "just above breakaway (the piston sticking before it slips) is not."
    )


def check_float32(params: LawParams) -> None:
    """Refuse a controller whose values the float32 C cannot hold (issue 14).

    Every float field of ``params`` and the reciprocals the C multiplies by (1/K_AD,
    1/K_DA) must be zero or within float32's normal range (1.18e-38 .. 3.40e38), and every
    constant the law's ``float32_constants`` writes must come out finite and not
    subnormal: K_AD = 1e300 would export INV_K_AD = 0.0f, a controller that cannot see.

    Raises
    ------
    DataError
        Naming the value, the float32 limit and the project key it comes from.
    """
    import dataclasses

    tiny = float(np.finfo(np.float32).tiny)
    big = float(np.finfo(np.float32).max)
    values = {
        f.name: getattr(params, f.name)
        for f in dataclasses.fields(params)
        if isinstance(getattr(params, f.name), float)
    }
    values["1/K_AD"] = 1.0 / params.K_AD
    values["1/K_DA"] = 1.0 / params.K_DA
    with np.errstate(all="ignore"):
        consts = params.float32_constants()
    values.update({f"C constant {k}": float(v) for k, v in consts.items()
                   if isinstance(v, np.floating)})  # fmt: skip
    for name, v in values.items():
        if not math.isfinite(v) or abs(v) > big:
            raise DataError(
                f"{name} = {v!r} overflows float32 (largest {big:.4g}); the C cannot hold it: "
                "check the project's value (epid params)"
            )
        if v != 0.0 and abs(v) < tiny:
            raise DataError(
                f"{name} = {v!r} underflows float32 (smallest normal {tiny:.4g}): the C would "
                "compute with 0; check the project's value (epid params)"
            )


def export_c(
    project: Project,
    loaded: bool = False,
    prefix: str = "epid",
    *,
    experiment: ClosedLoopExperiment | None = None,
    command: str = "epid export-c",
    project_name: str = "the paper's values",
    date: str | None = None,
    plant: Project | None = None,
    plant_config: SimConfig | None = None,
    python_run: bool = True,
    law: str | Law = DEFAULT_LAW,
    **overrides: Any,
) -> tuple[Export, Trajectory | None]:
    """Render the whole folder for one case; also returns the Python closed-loop run
    (:class:`epid.sim.closedloop.Trajectory`) whose sensor sequence is ``b2b_input.txt``.

    The controller is law ``law`` (a name of :data:`epid.laws.registry.LAWS` or its entry,
    default the adaptive law; the entry is handed on, never looked up again) from
    ``project`` (and ``overrides`` of its parameters). The drive that the C plant and the
    Python run simulate is ``plant`` with the simulator settings ``plant_config``
    (a :class:`~epid.sim.plant.SimConfig`: its valve delay, noise and seed also reach
    ``sil_main.c``); by default the same ``project`` with ``experiment.config()``. Passing a
    rig's truth as ``plant`` runs an identified controller on the true drive
    (:mod:`epid.rigloop`). ``experiment``: anything with ``reference(project)`` (x_ref per
    sample, piecewise constant), ``config()``, ``seed`` and ``noise``, like
    :class:`Experiment`. ``python_run=False`` skips the Python closed loop: the returned
    run is None and ``b2b_input.txt`` holds only the law's own sequences.
    """
    from epid.laws.registry import get
    from epid.sim.closedloop import run_loop

    prefix = validate_prefix(prefix)
    entry = law if isinstance(law, Law) else get(law)
    exp = experiment or Experiment()
    params = entry.make_params(project, loaded, **overrides)
    entry.call("validate", params)
    check_float32(params)
    drive = project if plant is None else plant
    ref = exp.reference(drive)
    config = exp.config() if plant_config is None else plant_config
    traj = None
    if python_run:
        traj = run_loop(drive, loaded, ref, config, x0=float(ref[0]), tuned=project,
                        law=entry.name, params=params)  # fmt: skip
    sil = replace(sil_spec(exp, ref), noise=config.noise, seed=config.seed)
    ops = b2b_ops(project, traj, params, entry)
    ex = render(
        project,
        loaded,
        prefix,
        params=params,
        config=config,
        sil=sil,
        b2b_ops=ops,
        command=command,
        project_name=project_name,
        date=date,
        plant=drive,
        law=entry,
    )
    common = {
        "prefix": prefix,
        "guard": prefix.upper(),
        "version": __version__,
        "command": command,
        "date": date or _dt.date.today().isoformat(),
        "project": project_name,
        "case": "loaded" if loaded else "unloaded",
    }
    from epid.sim import reach  # what this rig can reach (issue 19), said in the README

    # the adaptive law's jumps end the combined law's moves too: the same prediction
    predicted = entry.name in ("adaptive", "combined")
    rch = reach.reach_or_none(project, loaded) if predicted else (None, "")
    common["reach"] = reach.readme_section(*rch, entry.name)
    readme = functools.partial(_readme, project, loaded, prefix, params, common, law=entry)
    ex.files["README.md"] = readme()
    return replace(ex, experiment=exp, readme=readme, reach=rch[0]), traj
