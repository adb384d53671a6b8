"""The project file: every parameter of the drive, its unit and where it came from.

The project file is TOML (``./epid.toml`` by default, ``--project PATH`` everywhere). Keys
are the paper's symbols and values are in SI units. A file may hold only some keys; the
others take the defaults below, which are the paper's Table 1 and its identified values.

Sections (see the dataclasses for every key, unit and default)::

    [plant]               Table 1, plus the stroke
    [pressure]            T_p, K_p of the pressure lag K_p/(T_p s + 1), Eq. 8, and the
                          valve's dead time theta
    [transducer]          p = gain * u_p + offset, Eq. 9
    [valve]               the E/P valve's hysteretic static curve (Figure 2a)
    [friction.unloaded]   Stribeck friction, Eq. 2, and the offset u_co (Figure 5a)
    [friction.loaded]     the same with the load block on the slider (Figure 5b)
    [controller.unloaded] I-PD gains by the damping optimum, Eq. 15
    [controller.loaded]
    [target]              the microcontroller's budget for the controller (footprint check)
    [sources]             "section.key" = "where the value came from"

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
import math
import os
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from epid.errors import DataError

DEFAULT_PROJECT = Path("epid.toml")

PAPER = "paper, Table 1"
PAPER_ID = "paper, identified value"
EPID = "epid default (the paper is silent; see README)"


def _p(default: float, unit: str, doc: str, check: str = "positive", source: str = PAPER):
    """A parameter field: default in SI, its unit, a one-line meaning and a check."""
    return field(
        default=default, metadata={"unit": unit, "doc": doc, "check": check, "source": source}
    )


@dataclass(frozen=True)
class Plant:
    """Table 1 of the paper, in SI units."""

    A: float = _p(1.767e-4, "m^2", "piston cross-section (15 mm bore)")
    V: float = _p(8.835e-5, "m^3", "total cylinder volume (A * stroke)")
    p_s: float = _p(5.2e5, "Pa", "supply pressure (relative)")
    p_0: float = _p(1.0e5, "Pa", "ambient pressure (absolute)")
    m_p: float = _p(0.91, "kg", "piston and slider mass")
    m_L: float = _p(
        3.8, "kg", "load mass", source="paper, text: the 3.8 kg block (Table 1 prints 3.98)"
    )
    k_f: float = _p(65.0, "N*s/m", "viscous friction coefficient")
    K_v: float = _p(0.825e-7, "kg/(s*Pa*V)", "valve flow coefficient, Eq. 4")
    K_DA: float = _p(2.44e-3, "V/count", "D/A converter gain (12 bit)")
    K_AD: float = _p(204.8, "count/V", "A/D converter gain (12 bit)")
    K_m: float = _p(20.0, "V/m", "position measuring system gain")
    T: float = _p(0.01, "s", "sampling time")
    stroke: float = _p(0.5, "m", "cylinder stroke", source="paper, text")


@dataclass(frozen=True)
class Pressure:
    """The identified pressure lag K_p / (T_p s + 1), Eq. 8, and the valve's dead time.

    ``theta`` is the transport delay fit-step identifies (the paper neglects it); ``epid
    tune`` takes it into the sampled loop's margins. The default is the simulator's 10 ms.
    """

    T_p: float = _p(0.15, "s", "pressure time constant", source=PAPER_ID)
    K_p: float = _p(0.22e6, "Pa/V", "forward gain dp/du on the linear part", source=PAPER_ID)
    theta: float = _p(
        0.01, "s", "valve dead time, command -> pressure (fit-step's theta)", "nonneg", EPID
    )


@dataclass(frozen=True)
class Transducer:
    """The pressure transducer line p = gain * u_p + offset, Eq. 9."""

    gain: float = _p(0.248e6, "Pa/V", "slope of Eq. 9", source=PAPER_ID)
    offset: float = _p(-0.273e6, "Pa", "offset of Eq. 9", check="any", source=PAPER_ID)


@dataclass(frozen=True)
class Valve:
    """The E/P valve's static curve: a play operator of ``width`` then a saturated line.

    On the rising branch the outlet pressure is 0 below the dead zone, rises along
    ``slope * (u - u_dz)`` and levels off at ``p_sat``; both corners are rounded by a
    quadratic blend of half-width ``knee_lo`` / ``knee_hi``. The falling branch is the rising
    branch moved left by ``width``. ``u_lo`` .. ``u_hi`` is the usable command range that
    the controller limits its commands to (the paper's 1.1-3.2 V).
    """

    u_dz: float = _p(0.95, "V", "dead-zone end of the rising branch (line meets 0)", source=EPID)
    u_lo: float = _p(1.1, "V", "usable range, lower end (controller limit)", source="paper, text")
    u_hi: float = _p(3.2, "V", "usable range, upper end (controller limit)", source="paper, text")
    slope: float = _p(0.22e6, "Pa/V", "slope of the linear part", source=PAPER_ID)
    p_sat: float = _p(0.50e6, "Pa", "saturation pressure (below supply)", source=EPID)
    width: float = _p(0.2, "V", "hysteresis loop width (play operator)", "nonneg", source=EPID)
    knee_lo: float = _p(0.15, "V", "half-width of the rounded dead-zone corner", "nonneg", EPID)
    knee_hi: float = _p(0.05, "V", "half-width of the rounded saturation corner", "nonneg", EPID)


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

    F_s: float = _p(35.0, "N", "breakaway (static) friction force", source=PAPER_ID)
    F_c: float = _p(24.5, "N", "Coulomb friction force", source=F_C_DEFAULT)
    u_co: float = _p(1.85, "V", "offset command that starts the motion", source=PAPER_ID)
    v_s: float = _p(0.02, "m/s", "Stribeck speed", source=EPID)
    delta: float = _p(2.0, "1", "Stribeck exponent", source=EPID)
    F_s_asym: float = _p(0.0, "N", "(F_s(+x) - F_s(-x)) / 2", "any", source=SYMMETRIC)
    F_c_asym: float = _p(0.0, "N", "(F_c(+x) - F_c(-x)) / 2", "any", source=SYMMETRIC)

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

    K_R: float = _p(10.45, "V/V", "proportional gain", source=PAPER_ID)
    T_1: float = _p(0.138, "s", "integral time constant (= T_e)", source=PAPER_ID)
    T_D: float = _p(0.043, "s", "derivative time constant", "nonneg", source=PAPER_ID)
    D2: float = _p(0.37, "1", "characteristic ratio D2", "fraction", source=PAPER_ID)
    D3: float = _p(0.5, "1", "characteristic ratio D3", "fraction", source=PAPER_ID)
    D4: float = _p(0.5, "1", "characteristic ratio D4", "fraction", source=PAPER_ID)


LOADED_CONTROLLER = Controller(K_R=0.98, T_1=0.525, T_D=0.109)


@dataclass(frozen=True)
class Target:
    """The microcontroller's budget for the exported controller (``epid export-c --check``).

    0 means the law's default limit (:func:`epid.codegen.check.law_footprint`: 1536 B of
    text and 64 B of state for the paper's and the improved law).
    """

    text_max: float = _p(
        0.0, "byte", "most flash (text) for the controller, 0: the law's", "nonneg", EPID
    )
    state_max: float = _p(0.0, "byte", "most RAM for its state, 0: the law's", "nonneg", EPID)


# section name in the file -> (attribute of Project, dataclass, default instance)
SECTIONS: dict[str, tuple[str, type, Any]] = {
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


@dataclass(frozen=True)
class Project:
    """All parameters of one drive; ``sources`` maps ``"section.key"`` to its origin.

    Keys without an entry in ``sources`` are defaults; :meth:`source` says which.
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

    def friction(self, loaded: bool) -> Friction:
        return self.friction_loaded if loaded else self.friction_unloaded

    def controller(self, loaded: bool) -> Controller:
        return self.controller_loaded if loaded else self.controller_unloaded

    def moving_mass(self, loaded: bool) -> float:
        """m = m_p (+ m_L when loaded), kg."""
        return self.plant.m_p + (self.plant.m_L if loaded else 0.0)

    def section(self, name: str) -> Any:
        return getattr(self, SECTIONS[name][0])

    def source(self, section: str, key: str) -> str:
        """Where ``section.key`` came from: a recorded source or the default's origin."""
        recorded = self.sources.get(f"{section}.{key}")
        if recorded:
            return recorded
        cls = SECTIONS[section][1]
        meta = {f.name: f.metadata for f in fields(cls)}[key]
        return "default: " + meta["source"]

    def updated(self, section: str, values: dict[str, float], source: str) -> Project:
        """A copy with ``values`` set in ``section`` and their source recorded.

        ``source`` is a short text such as ``"epid fit-step data/step.csv"``; the date is
        appended here. Values are checked like those read from a file. A default that
        follows a value being set (F_c = 0.7 F_s while F_c is not set) moves with it,
        without a source of its own.
        """
        if section not in SECTIONS:
            raise DataError(f"unknown project section [{section}]")
        attr, cls, _ = SECTIONS[section]
        current = getattr(self, attr)
        for key, value in values.items():
            _check_value(cls, section, key, value, "the update")
        followed = _following(section, current, values, self.sources)  # no source recorded
        new = dataclasses.replace(
            current, **{k: float(v) for k, v in {**followed, **values}.items()}
        )
        _check_section(section, new, "the update")
        stamp = f"{source} ({_dt.date.today().isoformat()})"
        sources = dict(self.sources)
        sources.update({f"{section}.{k}": stamp for k in values})
        return dataclasses.replace(self, **{attr: new, "sources": sources})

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


def _with_defaults(section: str, body: dict[str, Any], default: Any) -> dict[str, Any]:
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


# ---------------------------------------------------------------------------- checks


def _check_value(cls: type, section: str, key: str, value: Any, where: str) -> None:
    specs = {f.name: f.metadata for f in fields(cls)}
    if key not in specs:
        known = ", ".join(specs)
        raise DataError(f"{where}: unknown key '{key}' in [{section}]; known keys: {known}")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DataError(
            f"{where}: [{section}] {key} must be a number in {specs[key]['unit']}, "
            f"got {type(value).__name__} {value!r}"
        )
    v = float(value)
    check = specs[key]["check"]
    bad = (
        not math.isfinite(v)
        or (check == "positive" and v <= 0)
        or (check == "nonneg" and v < 0)
        or (check == "fraction" and not 0 < v < 1)
    )
    if bad:
        need = {
            "positive": "a positive number",
            "nonneg": "zero or positive",
            "fraction": "between 0 and 1 (exclusive)",
            "any": "a finite number",
        }[check]
        raise DataError(
            f"{where}: [{section}] {key} = {value!r} is not physical; it must be {need}"
        )


def _check_section(section: str, obj: Any, where: str) -> None:
    """Checks that involve more than one key of a section."""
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


# ------------------------------------------------------------------------------ file I/O


def project_from_dict(data: dict[str, Any], where: str = "project") -> Project:
    """Build a :class:`Project` from the parsed TOML mapping, checking every key."""
    kwargs: dict[str, Any] = {}
    flat: dict[str, Any] = {}
    for top, body in data.items():
        if top == "sources":
            continue
        if top in ("friction", "controller") and isinstance(body, dict):
            for sub, inner in body.items():
                flat[f"{top}.{sub}"] = inner
        else:
            flat[top] = body
    for name, body in flat.items():
        if name not in SECTIONS:
            known = ", ".join(f"[{s}]" for s in SECTIONS)
            raise DataError(f"{where}: unknown section [{name}]; known sections: {known}")
        if not isinstance(body, dict):
            raise DataError(f"{where}: [{name}] must be a table of keys")
        attr, cls, default = SECTIONS[name]
        for key, value in body.items():
            _check_value(cls, name, key, value, where)
        body = _with_defaults(name, body, default)
        obj = dataclasses.replace(default, **{k: float(v) for k, v in body.items()})
        _check_section(name, obj, where)
        kwargs[attr] = obj
    sources = data.get("sources", {})
    if not isinstance(sources, dict):
        raise DataError(f'{where}: [sources] must be a table of "section.key" = "text"')
    for k, v in sources.items():
        sec, _, key = k.rpartition(".")
        if sec not in SECTIONS or key not in {f.name for f in fields(SECTIONS[sec][1])}:
            raise DataError(f"{where}: [sources] names an unknown parameter '{k}'")
        if not isinstance(v, str):
            raise DataError(f"{where}: [sources] '{k}' must be a text")
    return Project(**kwargs, sources=dict(sources))


def load_project(path: Path | None = None, *, allow_missing: bool = True) -> Project:
    """Read a project file; a missing default file means all defaults.

    Parameters
    ----------
    path
        The file, or None for ``./epid.toml``.
    allow_missing
        If False, a missing file that was named explicitly is an error.
    """
    explicit = path is not None
    path = Path(path) if explicit else DEFAULT_PROJECT
    if not path.exists():
        if explicit and not allow_missing:
            raise DataError(
                f"{path}: project file not found; create one with "
                f"'epid params --init --project {path}'"
            )
        return Project()
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise DataError(f"{path}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read the project file ({exc})") from None
    return project_from_dict(data, where=str(path))


def _toml_value(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(v)


def dumps_project(project: Project) -> str:
    """The complete project file as TOML text, one commented key per line."""
    lines = [
        "# epid project file: values in SI units, keys are the paper's symbols.",
        "# 'epid params' shows each value in engineering units with its source.",
    ]
    for name, (attr, cls, _) in SECTIONS.items():
        obj = getattr(project, attr)
        lines += ["", f"[{name}]"]
        for f in fields(cls):
            val = _toml_value(float(getattr(obj, f.name)))
            lines.append(f"{f.name} = {val:<24} # {f.metadata['unit']}: {f.metadata['doc']}")
    if project.sources:
        lines += ["", "[sources]"]
        for k in sorted(project.sources):
            lines.append(f"{_toml_value(k)} = {_toml_value(project.sources[k])}")
    return "\n".join(lines) + "\n"


def save_project(project: Project, path: Path | None = None) -> Path:
    """Write the whole project file atomically (temporary file, then rename)."""
    path = Path(path) if path is not None else DEFAULT_PROJECT
    text = dumps_project(project)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        raise DataError(f"{path}: cannot write the project file ({exc})") from None
    return path
