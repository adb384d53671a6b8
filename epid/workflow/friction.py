"""``epid breakaway`` and ``epid friction``: the friction from a ramp log and from
constant-velocity moves, their saves and the breakaway figure."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from epid.errors import DataError, EpidWarning, UsageError
from epid.params import Project
from epid.provenance import records_reads
from epid.workflow.run import Columns, Run, Units, _read

if TYPE_CHECKING:
    import numpy as np

    from epid.identify.breakaway import Breakaway
    from epid.identify.runaway import Asymmetry
    from epid.logs import Log
    from epid.params import Friction

    #: A breakaway run: the events and their :class:`ForceInfo`.
    BreakawayRun = Run[Breakaway, "ForceInfo"]


__all__ = ["AREA_RANGE", "ForceInfo", "FrictionRun", "breakaway_file",
           "breakaway_force", "breakaway_updates", "friction_file", "friction_updates",
           "plot_breakaway"]  # fmt: skip


@dataclass(frozen=True)
class ForceInfo:
    """How a friction run took the driving force.

    area : float, m^2   the piston area used
    force : str         what the driving force was made of (breakaway: ``A (p_A - p_B)``,
                        ``+ F``; "" for friction)
    loaded : bool       the load case (breakaway)
    """

    area: float
    force: str = ""
    loaded: bool = False


#: A friction run: the Stribeck fit and its :class:`ForceInfo`.
FrictionRun = Run["StribeckFit", ForceInfo]


def _pressures(log: Path, columns: Columns) -> list[str]:
    """The optional pressure roles to read: ``--col p=N`` stands for chamber A."""
    if columns and "p" in columns:
        if "p_A" in columns:
            raise UsageError("--col p and --col p_A name the same chamber; give one of them")
        return ["p", "p_B"]
    return ["p_A", "p_B"]


def _chamber(data: Log, role: str) -> np.ndarray | None:
    if role == "p_A" and "p" in data:
        return data["p"]
    return data[role] if role in data else None


@records_reads
def breakaway_file(
    log: Path,
    project: Project,
    *,
    loaded: bool = False,
    columns: Columns = None,
    units: Units = None,
    area: float | None = None,
) -> BreakawayRun:
    """``epid breakaway``: F_s and u_co at each motion onset of a ramp log (Figure 5), and
    F_c from the run-away after it (:mod:`epid.identify.runaway`).

    The driving force is ``area (p_A - p_B) + F``: both chamber pressures (the paper's
    rig), one (the other vented), or a force sensor column ``F`` (+ towards +x), with or
    without pressures. The commands u_A, u_B are optional (without them there is no
    u_co).

    Parameters
    ----------
    log : Path
        The ramp log: position ``x`` and the chamber pressures and/or a force column ``F``
        (N), optionally the commands ``u_A``, ``u_B`` (V).
    project : Project
        Its column map, transducer line, plant (A, K_m, K_AD, stroke, k_f, masses), valve
        curve, T_p and the load case's friction (v_s, delta for the run-away).
    loaded : bool
        The load case (m = m_p + m_L) of the log.
    columns : Mapping[str, str | int] | None
        Role -> column (name or 0-based index), over the project's map; ``p`` stands for
        chamber A. None: the project's.
    units : Mapping[str, str] | None
        Role -> unit of its column, over the project's; None: the project's.
    area : float | None, m^2
        The piston area, within :data:`AREA_RANGE`; None: the project's ``[plant] A``.

    Returns
    -------
    Run
        The :class:`~epid.identify.breakaway.Breakaway` (F_s, F_c in N, u_co in V) with the
        log read; ``info``: the :class:`ForceInfo` (the area and what the force is made of).

    Raises
    ------
    UsageError
        ``area`` is outside :data:`AREA_RANGE` or not finite, or ``p`` and ``p_A`` are both
        mapped.
    DataError
        The log has neither a pressure nor a force column, or cannot be read.
    """
    from epid.identify.breakaway import find_breakaways
    from epid.identify.runaway import Slide
    from epid.valve import Curve

    _check_area(area)
    pl = project.plant
    opts = {"project": project, "columns": columns, "units": units,
            "transducer": project.transducer, "K_m": pl.K_m}  # fmt: skip
    flexible = ["u_A", "u_B", *_pressures(log, columns), "F"]
    try:  # the paper's ramp log; its error names every column it lacks
        data = _read(log, ["u_A", "u_B", "p_A", "p_B", "x"], ["F"], **opts)
    except DataError as full:
        # another log (a force sensor, one pressure, no commands): read what it has; if
        # that is not enough either, the paper's log's error says what to give
        try:
            data = _read(log, ["x"], flexible, **opts)
        except DataError:
            raise full from None
        if not {"p", "p_A", "p_B", "F"} & set(data.columns):
            raise full from None
    p_A, p_B = _chamber(data, "p_A"), _chamber(data, "p_B")
    F = data["F"] if "F" in data else None
    parts = [name for name, a in (("p_A", p_A), ("p_B", p_B)) if a is not None]
    single = bool(columns) and "p" in columns  # one pressure, named on purpose
    if len(parts) == 1 and F is None and not single and "u_A" in data and "u_B" in data:
        other = "p_B" if parts == ["p_A"] else "p_A"
        warnings.warn(
            f"{log}: only {parts[0]} found, so {other} is taken as vented (0); if the log "
            f"has it, name it with --col {other}=COLUMN",
            EpidWarning,
            stacklevel=2,
        )
    has_u = "u_A" in data and "u_B" in data
    A = area if area is not None else pl.A
    section = f"friction.{'loaded' if loaded else 'unloaded'}"
    fr = project.friction(loaded)
    slide = Slide.for_values(
        project.moving_mass(loaded), pl.k_f, fr.v_s, fr.delta,
        vs_known=_is_set(project, section, "v_s"), kf_known=_is_set(project, "plant", "k_f"),
    )  # fmt: skip
    res = find_breakaways(
        data.t, data["u_A"] if has_u else None, data["u_B"] if has_u else None, p_A, p_B,
        data["x"], A=A, F_ext=F, curve=Curve.from_valve(project.valve) if F is None else None,
        T_p=project.pressure.T_p, quantum=1.0 / (pl.K_AD * pl.K_m), stroke=pl.stroke,
        slide=slide, where=str(log), names=_chamber_names(data),
    )  # fmt: skip
    terms = [{2: "A (p_A - p_B)", 1: f"A {parts[0]}" if parts else ""}.get(len(parts), "")]
    force = " + ".join([x for x in terms if x] + ["F"] * (F is not None))
    return Run(Path(log), res, data, ForceInfo(A, force, loaded))


def _chamber_names(data: Log) -> dict[str, str]:
    """Role -> the log's column name for the breakaway's messages (p_A is read from the
    role p when there is one, as :func:`_chamber`)."""
    names = dict(data.columns)
    if "p" in names:
        names["p_A"] = names["p"]
    return names


AREA_RANGE = (1e-6, 0.1)  # m^2, the piston areas accepted (the CLI's --area range)


def _is_set(project: Project, section: str, key: str) -> bool:
    """Was ``section.key`` set: in the project file or recorded by a command (not a default)?"""
    return not project.is_default(section, key)


def _by_friction(project: Project, key: str) -> bool:
    """Was ``section.key`` identified by ``epid friction``?"""
    return project.sources.get(key, "").startswith("epid friction")


def _check_area(area: float | None) -> None:
    """The piston area of a call that did not come through the CLI's bounded --area."""
    lo, hi = AREA_RANGE
    if area is not None and not (math.isfinite(area) and lo <= area <= hi):
        raise UsageError(
            f"--area {area}: the piston area must be a finite number within {lo:g} .. {hi:g} "
            "m^2 (the paper's 15 mm bore: 1.767e-4)"
        )


def breakaway_updates(
    run: BreakawayRun, loaded: bool, offset: str = "static", project: Project | None = None
) -> dict[str, dict[str, float]]:
    """The friction section's F_s (per direction), u_co and F_c (from the run-away).

    Per direction: with both directions, ``F_s`` is their mean and ``F_s_asym`` half their
    difference when its 95 % interval excludes zero, else 0 (likewise F_c); with one, that
    direction's value is written so that the project's asymmetry is kept. u_co is the mean
    over the events (the static-equivalent offset, or the logged command). F_c is left out
    while ``epid friction`` measured it (its source says so) or the run-away gave none; an
    F_c above the direction's F_s within its interval is saved as F_s, beyond it left out
    with a warning.

    Parameters
    ----------
    run : Run
        A :func:`breakaway_file` run.
    loaded : bool
        The load case: the section written is ``friction.loaded`` or ``friction.unloaded``.
    offset : str
        ``"static"``: save the static-equivalent offset u_static; else the logged u_co (V).
    project : Project | None
        Its friction section (kept asymmetry of a one-direction log) and sources (an F_c
        measured by ``epid friction`` is kept); None: asymmetry 0, F_c always written.

    Returns
    -------
    dict[str, dict[str, float]]
        ``{section: {"F_s", "F_s_asym", "u_co", "F_c", "F_c_asym": ...}}`` (N, V), only the
        keys identified, as :func:`apply_updates` takes it.

    Raises
    ------
    DataError
        ``offset="static"`` and no event has a static-equivalent offset.
    """
    res = run.result
    section = "friction.loaded" if loaded else "friction.unloaded"
    fr = project.friction(loaded) if project is not None else None
    values: dict[str, float] = {}
    F_s = {d: res.breakaway_force(d) for d in res.directions()}
    values.update(_by_direction("F_s", F_s, fr, res.breakaway_asymmetry()))
    key = "u_static" if offset == "static" else "u_co"
    if any(e.u_co is not None for e in res.events):
        u_save = res.mean(key)
        if u_save is None:
            raise DataError(
                f"{run.log}: no static-equivalent offset (the breakaway pressure is outside "
                "the valve's curve); use --offset logged"
            )
        values["u_co"] = u_save
    measured = project is not None and _by_friction(project, f"{section}.F_c")
    if not measured:
        F_c = {}
        for d in F_s:
            r = res.coulomb(d)
            if r is None:
                continue
            if r.F_c <= F_s[d]:
                F_c[d] = r.F_c
            elif r.ci[0] <= F_s[d]:
                F_c[d] = F_s[d]
            else:
                warnings.warn(
                    f"{run.log}: the run-away gives F_c = {r.F_c:.4g} N above F_s = "
                    f"{F_s[d]:.4g} N towards {'+' if d > 0 else '-'}x, beyond its interval; "
                    "check the moving mass and k_f in the project; F_c not saved",
                    EpidWarning,
                    stacklevel=2,
                )
        if len(F_c) == len(F_s):
            values.update(_by_direction("F_c", F_c, fr, res.asymmetry()))
    return {section: values}


def _by_direction(
    key: str, by: dict[int, float], fr: Friction | None, asym: Asymmetry | None
) -> dict[str, float]:
    """``key`` and ``key_asym`` from per-direction values (``asym``: their Asymmetry)."""
    if len(by) == 2:
        half = 0.5 * (by[1] - by[-1]) if asym is not None and asym.significant else 0.0
        return {key: 0.5 * (by[1] + by[-1]), f"{key}_asym": half}
    ((d, val),) = by.items()
    asym = getattr(fr, f"{key}_asym") if fr is not None else 0.0
    return {key: val - d * asym}


def plot_breakaway(run: BreakawayRun, path: Path, offset: str = "static") -> Path:
    """The breakaway figure, with the offset that ``--save`` writes for ``offset`` marked.

    Parameters
    ----------
    run : Run
        A :func:`breakaway_file` run.
    path : Path
        The figure's file (format by suffix).
    offset : str
        ``"static"`` marks the mean u_static; else the mean logged u_co.

    Returns
    -------
    Path
        ``path``.
    """
    from epid.plots.friction import plot_breakaway as _plot

    d = run.data
    key = "u_static" if offset == "static" else "u_co"
    value = run.result.mean(key)
    what = "static equivalent u_static" if key == "u_static" else "the logged u_co"
    saved = None if value is None else (float(value), f"mean {what}; --save writes it")
    import numpy as np

    def col(role: str) -> np.ndarray:  # a column the log does not have: nothing drawn
        got = _chamber(d, role) if role.startswith("p_") else (d[role] if role in d else None)
        return np.full(len(d), np.nan) if got is None else got

    cols = [col(r) for r in ("u_A", "u_B", "p_A", "p_B")]
    _plot(run.result, d.t, *cols, d["x"], path, saved, breakaway_force(run))
    return Path(path)


def breakaway_force(run: BreakawayRun) -> tuple[np.ndarray, str]:
    """The force [N] that drives the slider, as :func:`breakaway_file` took it (a missing
    chamber vented, a force sensor added), and what it is made of.

    Parameters
    ----------
    run : Run
        A :func:`breakaway_file` run.

    Returns
    -------
    tuple[numpy.ndarray, str]
        The force per sample (N, + towards +x) and its text (``A (p_A - p_B) + F`` ...).
    """
    import numpy as np

    d = run.data
    F = np.zeros(len(d))
    for role, sign in (("p_A", 1.0), ("p_B", -1.0)):
        p = _chamber(d, role)
        if p is not None:
            F = F + sign * run.info.area * np.asarray(p, float)
    if "F" in d:
        F = F + np.asarray(d["F"], float)
    return F, run.info.force


# ----------------------------------------------------------------------------- friction


@records_reads
def friction_file(
    log: Path,
    project: Project,
    *,
    columns: Columns = None,
    units: Units = None,
    area: float | None = None,
    bias: bool = False,
) -> FrictionRun:
    """``epid friction``: the Stribeck curve of Eq. 2 from constant-velocity moves.

    Parameters
    ----------
    log : Path
        The log of constant-velocity moves: position ``x`` and force ``F`` (N), optionally
        the chamber pressures ``p_A``, ``p_B`` (or ``p`` for chamber A).
    project : Project
        Its column map, transducer line, ``[plant] K_m`` and piston area ``A``.
    columns : Mapping[str, str | int] | None
        Role -> column (name or 0-based index), over the project's map; None: the project's.
    units : Mapping[str, str] | None
        Role -> unit of its column, over the project's; None: the project's.
    area : float | None, m^2
        The piston area, within :data:`AREA_RANGE`; None: the project's ``[plant] A``.
    bias : bool
        Fit a force sensor's offset too (``--bias``).

    Returns
    -------
    Run
        The :class:`~epid.identify.friction.StribeckFit` (F_c, F_s in N, v_s in m/s, delta
        dimensionless, k_f in N s/m) with the log read;
        ``info``: the :class:`ForceInfo` (``area``, the piston area used).

    Raises
    ------
    UsageError
        ``area`` is outside :data:`AREA_RANGE` or not finite, or ``p`` and ``p_A`` are both
        mapped.
    DataError
        The log cannot be read, or the fitted F_c is negative (a force or pressure acting
        the other way).
    """
    from epid.identify.friction import friction_from_log

    _check_area(area)
    data = _read(
        log, ["x", "F"], _pressures(log, columns), project=project, columns=columns, units=units,
        transducer=project.transducer, K_m=project.plant.K_m,
    )  # fmt: skip
    p_A, p_B = _chamber(data, "p_A"), _chamber(data, "p_B")
    if p_A is None and p_B is None:
        warnings.warn(
            f"{log}: no chamber pressure columns; taking the friction as F alone",
            EpidWarning,
            stacklevel=2,
        )
        p_A = 0.0 * data["x"]
    elif p_A is None:
        p_A = 0.0 * p_B
    A = area if area is not None else project.plant.A
    fit = friction_from_log(data.t, data["x"], data["F"], p_A, p_B, A=A, bias=bias, where=str(log))
    for d, name in ((1, "+x"), (-1, "-x")):
        F_c = fit.side("F_c", d)
        if F_c < 0:
            way = f" towards {name}" if fit.by_direction else ""
            raise DataError(
                f"{log}: the friction points along the motion (F_c = {F_c:.3g} N{way}): the "
                "force or the pressure acts the other way; F must push towards +x and p_A "
                "towards +x (map a pressure that pushes towards -x to p_B)"
            )
    return Run(Path(log), fit, data, ForceInfo(A))


def friction_updates(
    run: FrictionRun, project: Project, loaded: bool
) -> dict[str, dict[str, float]]:
    """F_c, v_s, delta (and F_s) for the friction section, k_f for [plant].

    F_s is written only while the section's F_s was not measured by ``epid breakaway``:
    the breakaway test measures it directly, the Stribeck fit extrapolates it to v = 0.
    Fitted by direction, F_c_asym (and F_s_asym) are written too: the asymmetry when its
    95 % interval excludes zero, else 0. v_s is the mean of both directions'.

    Parameters
    ----------
    run : Run
        A :func:`friction_file` run.
    project : Project
        Its ``[sources]``: an F_s measured by ``epid breakaway`` is kept.
    loaded : bool
        The load case: the section written is ``friction.loaded`` or ``friction.unloaded``.

    Returns
    -------
    dict[str, dict[str, float]]
        ``{section: {"F_c", "v_s", "delta", ["F_s"], [asymmetries]}, "plant": {"k_f"}}``
        (forces N, v_s m/s, delta dimensionless, k_f N s/m), as :func:`apply_updates` takes it.

    Raises
    ------
    DataError
        The fit is not the full Stribeck model (too few speeds).
    """
    fit = run.result
    if fit.model != "stribeck":
        raise DataError(
            f"{run.log}: only {fit.model} could be fitted; --save needs all of F_c, F_s, v_s, "
            "delta and k_f (moves at more speeds)"
        )
    section = "friction.loaded" if loaded else "friction.unloaded"
    values = {"F_c": fit.F_c, "v_s": fit.v_s, "delta": fit.delta}
    keep_F_s = project.sources.get(f"{section}.F_s", "").startswith("epid breakaway")
    if not keep_F_s:
        values["F_s"] = fit.F_s
    if fit.by_direction:
        for key in ("F_c",) if keep_F_s else ("F_c", "F_s"):
            values[f"{key}_asym"] = fit.asym[key] if fit.significant(key) else 0.0
    return {section: values, "plant": {"k_f": fit.k_f}}
