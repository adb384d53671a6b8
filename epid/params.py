"""The project file: every parameter of the drive, its unit, its plausible range and where it
came from.

The project file is TOML. Which file a command uses is :func:`epid.projectfile.find_project`'s
rule (``--project``, else ``$EPID_PROJECT``, else ``./epid.toml``, else the nearest
``epid.toml`` in a parent folder, else the paper's defaults). Keys are the paper's symbols and
values are in SI units. A file may hold only some keys; the others take the defaults below,
which are the paper's Table 1 and its identified values.

Sections (see the dataclasses for every key, unit, range and default)::

    [plant]               Table 1, plus the stroke
    [pressure]            T_p, K_p of the pressure lag K_p/(T_p s + 1), Eq. 8, and the
                          valve's dead time theta
    [transducer]          p = gain * u_p + offset, Eq. 9
    [valve]               the E/P valve's hysteretic static curve (Figure 2a)
    [friction.unloaded]   Stribeck friction, Eq. 2, and the offset u_co (Figure 5a)
    [friction.loaded]     the same with the load block on the slider (Figure 5b)
    [controller.unloaded] I-PD gains by the damping optimum, Eq. 15
    [controller.loaded]
    [target]              the microcontroller's budget for the controller (footprint and
                          instructions checks)
    [columns]             role = column name (or 0-based index) of the user's logs, and
    [columns.units]       role = unit of that column (V, mm, bar, ...)
    [sources]             "section.key" = "where the value came from", and
                          "section@command" = "outputs <- the project values it read"

Provenance (:meth:`Project.source`): a value with a ``[sources]`` entry shows that entry; a
value present in the file without one shows as ``set in <file>``; only values absent from the
file show as defaults (with the default's origin).

Ranges: every key has a plausible range (``lo``, ``hi`` in SI, both inclusive unless the
field says otherwise), chosen generously to admit every real rig of this kind (bores of 1 to
350 mm, strokes of 10 mm to 10 m, the laws' 12-bit converters, sampling from 0.1 ms to 1 s); a
value outside it is refused with the range, so a typo (1e308, 1e-300) cannot reach the
numerics or the C.

Decisions where the paper is silent or inconsistent (also in the README):

- ``m_L`` defaults to 3.8 kg, the block used in the experiments; Table 1 prints 3.98 kg.
- ``F_c`` (Coulomb), the Stribeck speed ``v_s`` and exponent ``delta`` are not printed in
  the paper; the defaults (0.7 F_s, 0.02 m/s, 2) are typical of small pneumatic cylinders.
  The F_c default is relative: while F_c is not set (no ``[sources]`` entry and equal to
  0.7 F_s), it follows F_s, so a ``--save`` of a new F_s also moves it to 0.7 times the new
  value instead of being refused because the old default exceeds it.
- Friction may differ by direction: ``F_s_asym`` and ``F_c_asym`` are half the difference
  between the +x and the -x values (F_s towards +x is ``F_s + F_s_asym``, towards -x
  ``F_s - F_s_asym``); 0 (symmetric) by default. ``F_s`` and ``F_c`` are the means of both
  directions, which is what every consumer that takes one value uses.
- The valve curve's shape (dead-zone end 0.95 V on the rising branch, knees, 0.2 V loop
  width, 0.50 MPa saturation) is read to agree with the paper's 1.1-3.2 V linear range, its
  0.22 MPa/V slope, and the unloaded breakaway pair 35 N <-> 1.85 V.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import math
from dataclasses import dataclass, field, fields
from typing import Any

from epid.errors import DataError
from epid.spans import ceil4, check_dac_span, check_sensor_span, floor4

PAPER = "paper, Table 1"
PAPER_ID = "paper, identified value"
EPID = "epid default (the paper is silent; see README)"


def _p(
    default: float,
    unit: str,
    doc: str,
    lo: float,
    hi: float,
    source: str = PAPER,
    *,
    open_lo: bool = False,
    open_hi: bool = False,
):
    """A parameter field: default in SI, its unit, a one-line meaning and its plausible range.

    ``lo`` .. ``hi`` (SI) is inclusive unless ``open_lo`` / ``open_hi``; see the module
    docstring for how the ranges were chosen.
    """
    meta = {"unit": unit, "doc": doc, "lo": lo, "hi": hi, "source": source,
            "open_lo": open_lo, "open_hi": open_hi}  # fmt: skip
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Plant:
    """Table 1 of the paper, in SI units, with each key's plausible range."""

    # bores of about 1 mm to 350 mm
    A: float = _p(1.767e-4, "m^2", "piston cross-section (15 mm bore)", 1e-6, 0.1)
    V: float = _p(8.835e-5, "m^3", "total cylinder volume (A * stroke)", 1e-8, 1.0)
    p_s: float = _p(5.2e5, "Pa", "supply pressure (relative)", 1e4, 5e6)
    # from a high mountain lab (30 kPa) to a pressurised room
    p_0: float = _p(1.0e5, "Pa", "ambient pressure (absolute)", 3e4, 2e5)
    m_p: float = _p(0.91, "kg", "piston and slider mass", 1e-3, 1e3)
    m_L: float = _p(
        3.8, "kg", "load mass", 0.0, 1e4,
        source="paper, text: the 3.8 kg block (Table 1 prints 3.98)",
    )  # fmt: skip
    k_f: float = _p(65.0, "N*s/m", "viscous friction coefficient", 1e-3, 1e5)
    K_v: float = _p(0.825e-7, "kg/(s*Pa*V)", "valve flow coefficient, Eq. 4", 1e-13, 1e-3)
    # the laws write a 12-bit DAC (DAC_MAX = 4095): its counts over 0.5 V up to 1 V a
    # count (5 counts to the valves' 5 V: coarse, but every check but accuracy passes,
    # issue 23); its 4095 counts must reach the valve's u_hi (check_dac_span, which names
    # what fits, e.g. for a 16-bit DAC's 1.526e-4). The range was 1e-8 (24 bit over 1 V):
    # 41 uV for the laws' 4095 counts, below any valve's command
    K_DA: float = _p(2.44e-3, "V/count", "D/A converter gain (12 bit)", 1.22e-4, 1.0)
    # the laws read a 12-bit ADC (adc_max = 4095): its 4095 counts over 100 V (a divider in
    # front) down to 0.1 V (issue 23: 1 count/V, 4 kV full scale, put 10 counts on the
    # paper's stroke and 1e8 count/V, 41 uV full scale, is below any converter's noise)
    K_AD: float = _p(204.8, "count/V", "A/D converter gain (12 bit)", 40.0, 4.1e4)
    # a potentiometer over 10 m (0.5 V/m) up to an LVDT of 10 V/mm (issue 23: the range
    # was 0.01 .. 1e5 V/m, beyond its own reasons: 0.01 V/m put the paper's 0.5 m stroke
    # on one ADC count, and the checks' fault phases were never reached)
    K_m: float = _p(20.0, "V/m", "position measuring system gain", 0.5, 1e4)
    # 10 kHz (a fast microcontroller loop; T_p is ~0.1 s) to 1 Hz
    T: float = _p(0.01, "s", "sampling time", 1e-4, 1.0)
    stroke: float = _p(0.5, "m", "cylinder stroke", 0.01, 10.0, source="paper, text")


@dataclass(frozen=True)
class Pressure:
    """The identified pressure lag K_p / (T_p s + 1), Eq. 8, and the valve's dead time.

    ``theta`` is the transport delay fit-step identifies (the paper neglects it); ``epid
    tune`` takes it into the sampled loop's margins. The default is the simulator's 10 ms.
    """

    T_p: float = _p(0.15, "s", "pressure time constant", 1e-3, 100.0, source=PAPER_ID)
    K_p: float = _p(
        0.22e6, "Pa/V", "forward gain dp/du on the linear part", 1e3, 1e8, source=PAPER_ID
    )
    theta: float = _p(
        0.01, "s", "valve dead time, command -> pressure (fit-step's theta)", 0.0, 2.0, EPID
    )


@dataclass(frozen=True)
class Transducer:
    """The pressure transducer line p = gain * u_p + offset, Eq. 9."""

    # 10 bar over 10 V (1e5 Pa/V) .. a 100 mV bridge over 1 MPa (1e7 Pa/V), generously
    gain: float = _p(0.248e6, "Pa/V", "slope of Eq. 9", 1e2, 1e9, source=PAPER_ID)
    offset: float = _p(-0.273e6, "Pa", "offset of Eq. 9", -1e7, 1e7, source=PAPER_ID)


@dataclass(frozen=True)
class Valve:
    """The E/P valve's static curve: a play operator of ``width`` then a saturated line.

    On the rising branch the outlet pressure is 0 below the dead zone, rises along
    ``slope * (u - u_dz)`` and levels off at ``p_sat``; both corners are rounded by a
    quadratic blend of half-width ``knee_lo`` / ``knee_hi``. The falling branch is the rising
    branch moved left by ``width``. ``u_lo`` .. ``u_hi`` is the usable command range that
    the controller limits its commands to (the paper's 1.1-3.2 V). Commands up to 24 V are
    admitted (0-5 V, 0-10 V and 24 V-range valves).
    """

    u_dz: float = _p(0.95, "V", "dead-zone end of the rising branch (line meets 0)",
                     -5.0, 24.0, EPID)  # fmt: skip
    u_lo: float = _p(1.1, "V", "usable range, lower end (controller limit)", 0.0, 24.0,
                     source="paper, text")  # fmt: skip
    u_hi: float = _p(3.2, "V", "usable range, upper end (controller limit)", 0.0, 24.0,
                     source="paper, text", open_lo=True)  # fmt: skip
    slope: float = _p(0.22e6, "Pa/V", "slope of the linear part", 1e3, 1e8, PAPER_ID)
    p_sat: float = _p(0.50e6, "Pa", "saturation pressure (below supply)", 1e3, 5e6, EPID)
    width: float = _p(0.2, "V", "hysteresis loop width (play operator)", 0.0, 5.0, EPID)
    knee_lo: float = _p(0.15, "V", "half-width of the rounded dead-zone corner", 0.0, 5.0, EPID)
    knee_hi: float = _p(0.05, "V", "half-width of the rounded saturation corner", 0.0, 5.0, EPID)


F_C_RATIO = 0.7  # the default F_c as a fraction of F_s (module docstring)
F_C_DEFAULT = "epid default: 0.7 F_s (the paper is silent; see README)"
SYMMETRIC = "epid default: the same both ways"


@dataclass(frozen=True)
class Friction:
    """Stribeck friction, Eq. 2, and the controller's friction offset u_co.

    ``F_s`` and ``F_c`` are the means of both directions; towards +x the forces are
    ``F_s + F_s_asym`` and ``F_c + F_c_asym``, towards -x ``F_s - F_s_asym`` and
    ``F_c - F_c_asym``.
    """

    F_s: float = _p(35.0, "N", "breakaway (static) friction force", 0.0, 1e5, PAPER_ID,
                    open_lo=True)  # fmt: skip
    # F_c > 0 (issue 23: a range end must load; check_section refuses F_c = 0)
    F_c: float = _p(24.5, "N", "Coulomb friction force", 0.0, 1e5, F_C_DEFAULT, open_lo=True)
    u_co: float = _p(1.85, "V", "offset command that starts the motion", 0.0, 24.0, PAPER_ID)
    v_s: float = _p(0.02, "m/s", "Stribeck speed", 1e-5, 10.0, EPID)
    delta: float = _p(2.0, "1", "Stribeck exponent", 0.1, 10.0, EPID)
    # the cross checks of check_section keep each direction's F_s, F_c positive, so
    # |asym| < F_s, F_c <= 1e5 N: the ends +/-1e5 N are excluded (issue 23: they could
    # never load)
    F_s_asym: float = _p(0.0, "N", "(F_s(+x) - F_s(-x)) / 2", -1e5, 1e5, source=SYMMETRIC,
                         open_lo=True, open_hi=True)  # fmt: skip
    F_c_asym: float = _p(0.0, "N", "(F_c(+x) - F_c(-x)) / 2", -1e5, 1e5, source=SYMMETRIC,
                         open_lo=True, open_hi=True)  # fmt: skip

    def breakaway(self, direction: int) -> float:
        """F_s [N] towards +x (direction +1) or -x (-1)."""
        return self.F_s + (self.F_s_asym if direction > 0 else -self.F_s_asym)

    def coulomb(self, direction: int) -> float:
        """F_c [N] towards +x (direction +1) or -x (-1)."""
        return self.F_c + (self.F_c_asym if direction > 0 else -self.F_c_asym)


LOADED_FRICTION = Friction(F_s=44.0, F_c=30.8, u_co=2.25)


@dataclass(frozen=True)
class Controller:
    """I-PD gains by the damping optimum (Eq. 15) and the characteristic ratios used."""

    K_R: float = _p(10.45, "V/V", "proportional gain", 1e-6, 1e6, PAPER_ID)
    T_1: float = _p(0.138, "s", "integral time constant (= T_e)", 1e-4, 1e4, PAPER_ID)
    T_D: float = _p(0.043, "s", "derivative time constant", 0.0, 1e3, PAPER_ID)
    # the damping optimum uses ratios near 0.5 (0.37 aperiodic); any in 0.05 .. 0.95
    D2: float = _p(0.37, "1", "characteristic ratio D2", 0.05, 0.95, PAPER_ID)
    D3: float = _p(0.5, "1", "characteristic ratio D3", 0.05, 0.95, PAPER_ID)
    D4: float = _p(0.5, "1", "characteristic ratio D4", 0.05, 0.95, PAPER_ID)


LOADED_CONTROLLER = Controller(K_R=0.98, T_1=0.525, T_D=0.109)


@dataclass(frozen=True)
class Target:
    """The microcontroller the controller runs on, and what ``epid export-c --check`` judges.

    The defaults describe a small Cortex-M4F part (64 KiB flash, 16 KiB RAM) at a
    conservative clock of 48 MHz with one flash wait state (README, "Export the C"):

    - ``tolerance``: the accuracy check's band for overshoot and settled error (the paper's
      +/-1 mm);
    - ``clock_hz``, ``wait_states``, ``cpu_share_max``: the real-time check passes when the
      worst step's cycle bound takes at most ``cpu_share_max`` of the sample period T at
      ``clock_hz`` (:mod:`epid.codegen.checks.realtime`);
    - ``flash``, ``ram``: the part's memory; the footprint check passes when the controller
      takes at most a quarter of each (:data:`epid.codegen.check.MEMORY_SHARE`);
    - ``text_max``, ``state_max``, ``instructions_max``: optional budgets of your own, 0 for
      none (judged only where set).
    """

    tolerance: float = _p(1e-3, "m", "accuracy check: most overshoot and settled error", 1e-6,
                          0.05, "paper, Experimental results (+/-1 mm)")  # fmt: skip
    # 1 MHz (a slow low-power part) to 1 GHz (a Cortex-M7 at its fastest)
    clock_hz: float = _p(48e6, "Hz", "the target's CPU clock (real-time check)", 1e6, 1e9, EPID)
    wait_states: float = _p(1.0, "1", "flash wait states per instruction fetch (real-time "
                            "check)", 0.0, 15.0, EPID)  # fmt: skip
    cpu_share_max: float = _p(0.10, "1", "most share of the sample period the worst step may "
                              "take", 1e-3, 1.0, EPID)  # fmt: skip
    # 4 KiB to 16 MiB of flash, 1 KiB to 16 MiB of RAM
    flash: float = _p(65536.0, "byte", "the target's flash", 4096.0, 16 * 2**20, EPID)
    ram: float = _p(16384.0, "byte", "the target's RAM", 1024.0, 16 * 2**20, EPID)
    text_max: float = _p(
        0.0, "byte", "your own flash (text) budget for the controller, 0: none", 0.0,
        16 * 2**20, EPID,
    )  # fmt: skip
    state_max: float = _p(0.0, "byte", "your own RAM budget for its state, 0: none", 0.0,
                          2.0**20, EPID)  # fmt: skip
    # a step of 10 ms on a 1 GHz core is 10^7 instructions
    instructions_max: float = _p(
        0.0, "1", "your own budget of instructions in the worst step (Cortex-M4F), 0: none",
        0.0, 1e7, EPID,
    )  # fmt: skip


#: A section of the project: one of the dataclasses above.
Section = Plant | Pressure | Transducer | Valve | Friction | Controller | Target

# section name in the file -> (attribute of Project, dataclass, default instance)
SECTIONS: dict[str, tuple[str, type[Section], Section]] = {
    "plant": ("plant", Plant, Plant()),
    "pressure": ("pressure", Pressure, Pressure()),
    "transducer": ("transducer", Transducer, Transducer()),
    "valve": ("valve", Valve, Valve()),
    "friction.unloaded": ("friction_unloaded", Friction, Friction()),
    "friction.loaded": ("friction_loaded", Friction, LOADED_FRICTION),
    "controller.unloaded": ("controller_unloaded", Controller, Controller()),
    "controller.loaded": ("controller_loaded", Controller, LOADED_CONTROLLER),
    "target": ("target", Target, Target()),
}


def key_of(section: str, key: str) -> str:
    return f"{section}.{key}"


@dataclass(frozen=True)
class Project:
    """All parameters of one drive; ``sources`` maps ``"section.key"`` to its origin.

    ``in_file`` holds the ``"section.key"`` names present in the file it was read from
    (``file_name``); :meth:`source` labels them ``set in <file>`` when ``sources`` has no
    entry. ``base`` is the project as it was read (before :meth:`updated`): saving writes
    only what differs from it (:func:`epid.projectfile.save_project`). ``columns`` and
    ``column_units`` are the ``[columns]`` table (role -> column, role -> unit). ``sources``
    also holds the ``"section@command"`` records of :mod:`epid.provenance`.
    None of ``in_file``, ``file_name``, ``base`` take part in equality.
    """

    plant: Plant = field(default_factory=Plant)
    pressure: Pressure = field(default_factory=Pressure)
    transducer: Transducer = field(default_factory=Transducer)
    valve: Valve = field(default_factory=Valve)
    friction_unloaded: Friction = field(default_factory=Friction)
    friction_loaded: Friction = LOADED_FRICTION
    controller_unloaded: Controller = field(default_factory=Controller)
    controller_loaded: Controller = LOADED_CONTROLLER
    target: Target = field(default_factory=Target)
    sources: dict[str, str] = field(default_factory=dict)
    columns: dict[str, str | int] = field(default_factory=dict)
    column_units: dict[str, str] = field(default_factory=dict)
    in_file: frozenset[str] = field(default=frozenset(), compare=False, repr=False)
    file_name: str = field(default="", compare=False, repr=False)
    base: Project | None = field(default=None, compare=False, repr=False)

    def friction(self, loaded: bool) -> Friction:
        return self.friction_loaded if loaded else self.friction_unloaded

    def controller(self, loaded: bool) -> Controller:
        return self.controller_loaded if loaded else self.controller_unloaded

    def moving_mass(self, loaded: bool) -> float:
        """m = m_p (+ m_L when loaded), kg."""
        return self.plant.m_p + (self.plant.m_L if loaded else 0.0)

    def section(self, name: str) -> Section:
        return getattr(self, SECTIONS[name][0])

    def value(self, name: str) -> float:
        """The value of ``"section.key"``."""
        section, _, key = name.rpartition(".")
        return float(getattr(self.section(section), key))

    def source(self, section: str, key: str) -> str:
        """Where ``section.key`` came from: its ``[sources]`` entry, ``set in <file>`` when
        the file holds the key without one, else ``default: <origin of the default>``."""
        recorded = self.sources.get(key_of(section, key))
        if recorded:
            return recorded
        if key_of(section, key) in self.in_file:
            return f"set in {self.file_name or 'the project file'}"
        cls = SECTIONS[section][1]
        meta = {f.name: f.metadata for f in fields(cls)}[key]
        return "default: " + meta["source"]

    def is_default(self, section: str, key: str) -> bool:
        """True when ``section.key`` is neither in the file nor recorded by a command."""
        name = key_of(section, key)
        return name not in self.in_file and not self.sources.get(name)

    def updated(self, section: str, values: dict[str, float], source: str) -> Project:
        """A copy with ``values`` set in ``section`` and their source recorded.

        ``source`` is a short text such as ``"epid fit-step data/step.csv"``; the date is
        appended here. Values are checked like those read from a file; an error names
        ``source`` (the command and the log the value came from). A default that
        follows a value being set (F_c = 0.7 F_s while F_c is not set) moves with it,
        without a source of its own.
        """
        if section not in SECTIONS:
            raise DataError(f"unknown project section [{section}]")
        attr, cls, _ = SECTIONS[section]
        current = getattr(self, attr)
        for key, value in values.items():
            check_value(cls, section, key, value, source)
        followed = _following(section, current, values, self.sources)  # no source recorded
        new = dataclasses.replace(
            current, **{k: float(v) for k, v in {**followed, **values}.items()}
        )
        check_section(section, new, source)
        stamp = f"{source} ({_dt.date.today().isoformat()})"
        sources = dict(self.sources)
        sources.update({key_of(section, k): stamp for k in values})
        base = self.base if self.base is not None else self._as_base()
        out = dataclasses.replace(self, **{attr: new, "sources": sources, "base": base})
        if section in ("plant", "valve"):  # the cross-section checks (check_project)
            check_project(out, source)
        return out

    def with_sources(self, entries: dict[str, str]) -> Project:
        """A copy with extra ``[sources]`` entries (``"section@command"`` records)."""
        for k, v in entries.items():
            check_source(k, v, "the update")
        base = self.base if self.base is not None else self._as_base()
        return dataclasses.replace(self, sources={**self.sources, **entries}, base=base)

    def _as_base(self) -> Project:
        return dataclasses.replace(self, base=None)

    def rows(self) -> list[tuple[str, str, float, str, str, str]]:
        """(section, key, value SI, unit, meaning, source) for every parameter."""
        out = []
        for name, (attr, cls, _) in SECTIONS.items():
            obj = getattr(self, attr)
            for f in fields(cls):
                out.append(
                    (
                        name,
                        f.name,
                        getattr(obj, f.name),
                        f.metadata["unit"],
                        f.metadata["doc"],
                        self.source(name, f.name),
                    )
                )
        return out


def parameter_range(section: str, key: str) -> tuple[float, float, str]:
    """(lo, hi, text) of a key's plausible range, e.g. ``(1e-06, 0.1, "1e-06 .. 0.1 m^2")``;
    an end that is excluded reads ``0 (excl.)``."""
    meta = {f.name: f.metadata for f in fields(SECTIONS[section][1])}[key]
    lo, hi = meta["lo"], meta["hi"]
    left = f"{lo:g}" + (" (excl.)" if meta["open_lo"] else "")
    right = f"{hi:g}" + (" (excl.)" if meta["open_hi"] else "")
    unit = "" if meta["unit"] == "1" else f" {meta['unit']}"
    return lo, hi, f"{left} .. {right}{unit}"


# ------------------------------------------------------------------ relative defaults

# F_c (and F_c_asym) default to F_C_RATIO times F_s (F_s_asym) and follow it while not set
_FOLLOWS = {"F_c": "F_s", "F_c_asym": "F_s_asym"}


def _following(
    section: str, current: Any, values: dict[str, float], sources: dict[str, str]
) -> dict[str, float]:
    """The defaults that follow a value being set: F_c = 0.7 F_s while F_c is not set.

    A follower is "not set" when it has no ``[sources]`` entry and still equals the rule
    applied to the old value (a file written by epid holds every key; a number the user
    typed differs from the rule and is kept).
    """
    if not isinstance(current, Friction):
        return {}
    out: dict[str, float] = {}
    for follower, leader in _FOLLOWS.items():
        if leader not in values or follower in values or f"{section}.{follower}" in sources:
            continue
        old = getattr(current, follower)
        if math.isclose(old, F_C_RATIO * getattr(current, leader), rel_tol=1e-9, abs_tol=1e-12):
            out[follower] = F_C_RATIO * float(values[leader])
    return out


def with_followers(section: str, body: dict[str, Any], default: Any) -> dict[str, Any]:
    """A friction section read from a file: a follower absent from it follows its leader."""
    if not isinstance(default, Friction):
        return body
    out = dict(body)
    for follower, leader in _FOLLOWS.items():
        if follower not in body and leader in body and _is_number(body[leader]):
            out[follower] = F_C_RATIO * float(body[leader])
    return out


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def follows_default(obj: Any, key: str) -> bool:
    """True when ``key`` of the section ``obj`` is a relative default that holds its rule
    (F_c = 0.7 F_s): a save need not write it, the file's F_s gives it back."""
    leader = _FOLLOWS.get(key)
    if leader is None or not isinstance(obj, Friction):
        return False
    return math.isclose(
        getattr(obj, key), F_C_RATIO * getattr(obj, leader), rel_tol=1e-9, abs_tol=1e-12
    )


# ---------------------------------------------------------------------------- checks


def check_value(cls: type, section: str, key: str, value: Any, where: str) -> None:
    specs = {f.name: f.metadata for f in fields(cls)}
    if key not in specs:
        known = ", ".join(specs)
        raise DataError(f"{where}: unknown key '{key}' in [{section}]; known keys: {known}")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DataError(
            f"{where}: [{section}] {key} must be a number in {specs[key]['unit']}, "
            f"got {type(value).__name__} {value!r}"
        )
    try:
        v = float(value)
    except OverflowError:  # a TOML integer beyond float
        v = math.inf
    m = specs[key]
    lo, hi = m["lo"], m["hi"]
    bad = (
        not math.isfinite(v)
        or v < lo
        or v > hi
        or (m["open_lo"] and v == lo)
        or (m["open_hi"] and v == hi)
    )
    if bad:
        shown = value if type(value) in (int, float) else v  # a numpy scalar: its number
        span = f"{lo:g} .. {hi:g} {m['unit']}"
        if m["open_lo"] and lo == 0:
            span = f"above 0 and at most {hi:g} {m['unit']}"
        raise DataError(
            f"{where}: [{section}] {key} = {shown!r} is outside the plausible range {span} "
            f"({m['doc']}); check its unit (SI) and digits"
        )


def _fixes(section: str, way: str, limits: dict[str, float], fallback: str = "K_m or K_AD") -> str:
    """``"lower K_m to at most 1.997 V/m or ..."``: each key's limit (the others kept) that
    lies in the key's own range, rounded to 4 digits the safe way."""
    out = []
    for key, x in limits.items():
        lo, hi, _ = parameter_range(section, key)
        x = floor4(x) if way == "lower" else ceil4(x)
        if lo <= x <= hi:
            unit = {f.name: f.metadata["unit"] for f in fields(Plant)}[key]
            out.append(f"{key} to at {'most' if way == 'lower' else 'least'} {x:g} {unit}")
    return f"{way} " + " or ".join(out) if out else f"{way} {fallback}"


def check_project(project: Project, where: str) -> None:
    """Checks that involve keys of more than one section: :func:`epid.spans.
    check_dac_span`."""
    check_dac_span(project.plant, project.valve, where, functools.partial(_fixes, "plant"))


def check_section(section: str, obj: Any, where: str) -> None:
    """Checks that involve more than one key of a section."""
    if isinstance(obj, Plant):
        check_sensor_span(obj, section, where, functools.partial(_fixes, section))
    if isinstance(obj, Friction):
        for d, name in ((1, "+x"), (-1, "-x")):
            way = "" if obj.F_s_asym == 0 and obj.F_c_asym == 0 else f" towards {name}"
            F_s, F_c = obj.breakaway(d), obj.coulomb(d)
            if not (F_c > 0 and F_s > 0):
                raise DataError(
                    f"{where}: [{section}] the asymmetry leaves F_s = {F_s:.6g} N, F_c = "
                    f"{F_c:.6g} N{way}; F_s_asym and F_c_asym must be smaller than F_s and F_c"
                )
            if F_c > F_s:
                raise DataError(
                    f"{where}: [{section}] F_c = {F_c:.6g} N exceeds F_s = {F_s:.6g} N{way}; "
                    "the Coulomb force cannot exceed the breakaway force; set both keys "
                    "(an identified F_c comes from 'epid breakaway' or 'epid friction')"
                )
    if isinstance(obj, Valve) and not obj.u_lo < obj.u_hi:
        raise DataError(
            f"{where}: [{section}] u_lo = {obj.u_lo} V must be below u_hi = {obj.u_hi} V"
        )


def check_source(k: str, v: Any, where: str) -> None:
    sec, at, cmd = k.partition("@")
    if at:
        if sec not in SECTIONS or not cmd:
            raise DataError(f"{where}: [sources] names an unknown record '{k}'")
    else:
        sec, _, key = k.rpartition(".")
        if sec not in SECTIONS or key not in {f.name for f in fields(SECTIONS[sec][1])}:
            raise DataError(f"{where}: [sources] names an unknown parameter '{k}'")
    if not isinstance(v, str):
        raise DataError(f"{where}: [sources] '{k}' must be a text")
