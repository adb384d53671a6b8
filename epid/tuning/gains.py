"""The controller's gains in the project: what they were tuned from, whether that is stale,
and the gains an export, a simulation or the chain runs (:func:`gains_for`).

``epid tune --save`` writes ``[controller.unloaded|loaded]`` with a ``[sources]`` record
(:mod:`epid.provenance`) of the plant and identified values it tuned from
(:func:`tune_inputs`). :func:`check_gains` compares that record with the project's values
now; :func:`gains_for` retunes stale or default gains in memory by ``epid tune``'s default
design, the robust damping optimum (:func:`epid.tuning.default_design`), and says why.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from epid.errors import DataError
from epid.params import Project
from epid.provenance import Change, changes_since, format_record, parse_record, same_value
from epid.units import show

if TYPE_CHECKING:
    from epid.tuning import Tuning

__all__ = ["GAINS", "RATIOS", "GainsCheck", "check_gains", "gains_for", "tune_inputs",
           "tuned_project"]  # fmt: skip

GAINS = ("K_R", "T_1", "T_D")
RATIOS = ("D2", "D3", "D4")


def tune_inputs(project: Project, loaded: bool) -> dict[str, float]:
    """The project values a tuning for ``loaded`` depends on (Eq. 11, 15 and the law at T).

    Parameters
    ----------
    project : Project
        The project the tuning reads.
    loaded : bool
        The loaded case (adds ``plant.m_L``; the ratios of ``controller.loaded``).

    Returns
    -------
    dict[str, float]
        ``{"section.key": value}`` in SI: A (m^2), k_f (N s/m), K_m (V/m), T (s), the masses
        (kg), T_p (s), K_p (Pa/V) and the ratios D2, D3, D4.
    """
    names = ["plant.A", "plant.k_f", "plant.K_m", "plant.T", "plant.m_p"]
    names += ["plant.m_L"] if loaded else []
    names += ["pressure.T_p", "pressure.K_p"]
    section = "controller.loaded" if loaded else "controller.unloaded"
    names += [f"{section}.{d}" for d in RATIOS]
    return {n: project.value(n) for n in names}


def tuned_project(
    project: Project, tuning: Tuning, source: str, *, load_mass: float | None = None
) -> Project:
    """``project`` with a tuning's gains (and ratios) in its controller section, the record
    of what they were tuned from, and, for ``--load-mass``, that mass as ``[plant] m_L``.

    Parameters
    ----------
    project : Project
        The project the tuning was made for.
    tuning : Tuning
        The gains (K_R, T_1, T_D in s) and ratios; its ``loaded`` picks the section.
    source : str
        The ``[sources]`` text of the values written.
    load_mass : float | None, kg
        ``--load-mass``: written as ``[plant] m_L`` first; None: m_L unchanged.

    Returns
    -------
    Project
        The project with the section, its ``"controller.*@tune"`` record and the mass.
    """
    if load_mass is not None:
        project = project.updated("plant", {"m_L": load_mass}, source=f"{source} --load-mass")
    section = "controller.loaded" if tuning.loaded else "controller.unloaded"
    values = {k: float(getattr(tuning, k)) for k in (*GAINS, *RATIOS)}
    project = project.updated(section, values, source=source)
    gains = {k: values[k] for k in GAINS}
    record = format_record(gains, tune_inputs(project, tuning.loaded))
    return project.with_sources({f"{section}@tune": record})


@dataclass(frozen=True)
class GainsCheck:
    """Whether a controller section's gains fit the current values.

    ``status``: ``"tuned"`` (a record that still matches), ``"paper"`` (the default gains on
    the paper's values), ``"stale"`` (a record whose inputs changed), ``"paper-stale"`` (the
    default gains, but the plant is another), ``"hand"`` (set in the file without a matching
    record: used as given).
    """

    section: str
    status: str
    changes: tuple[Change, ...] = ()

    @property
    def stale(self) -> bool:
        return self.status in ("stale", "paper-stale")

    def what(self) -> str:
        return "; ".join(c.text() for c in self.changes)


def check_gains(project: Project, loaded: bool) -> GainsCheck:
    """Compare ``[controller.*]`` with what it was tuned from (module docstring).

    Parameters
    ----------
    project : Project
        The project whose ``[controller.*]`` gains are checked.
    loaded : bool
        Check ``controller.loaded`` rather than ``controller.unloaded``.

    Returns
    -------
    GainsCheck
        The section, its status (``tuned``, ``paper``, ``stale``, ``paper-stale``, ``hand``)
        and the inputs that moved.
    """
    section = "controller.loaded" if loaded else "controller.unloaded"
    ctl = project.controller(loaded)
    parsed = parse_record(project.sources.get(f"{section}@tune", ""))
    if parsed is not None:
        outputs, inputs = parsed
        if all(k in outputs and same_value(getattr(ctl, k), outputs[k]) for k in GAINS):
            changes = changes_since(project, inputs)
            return GainsCheck(section, "stale" if changes else "tuned", changes)
        return GainsCheck(section, "hand")
    if any(not project.is_default(section, k) for k in GAINS):
        return GainsCheck(section, "hand")
    changes = changes_since(project, tune_inputs(Project(), loaded))
    return GainsCheck(section, "paper-stale" if changes else "paper", changes)


def gains_for(
    project: Project, loaded: bool, *, keep_gains: bool = False, command: str = "epid"
) -> tuple[Project, list[str], list[str]]:
    """The project with gains that fit it, and the lines to say so.

    Stale (or default-stale) gains are retuned in memory (nothing is saved) unless
    ``keep_gains``, which keeps them with a warning.

    Parameters
    ----------
    project : Project
        The project whose ``[controller.*]`` gains are checked (:func:`check_gains`).
    loaded : bool
        Check the loaded section (m = m_p + m_L) rather than the unloaded one.
    keep_gains : bool
        Keep the saved gains even when stale (``--keep-gains``): a warning, no retune.
    command : str
        The command named in a retuned gain's source (``"epid export-c"``).

    Returns
    -------
    tuple[Project, list[str], list[str]]
        ``(project, notes, warnings)``: the project as given, or with the section retuned
        by the default design (:func:`epid.tuning.default_design`; K_R in V/V, T_1 and T_D
        in s); the lines that say why; the warnings (only with ``keep_gains``).
    """
    chk = check_gains(project, loaded)
    which = f"[{chk.section}]"
    if chk.status == "hand":
        return project, [f"{which} gains set in the project file: used as given"], []
    if chk.status == "tuned" or (keep_gains and chk.status == "paper"):
        return project, [], []
    origin = "the paper's gains" if chk.status.startswith("paper") else "the saved gains"
    if keep_gains:
        warn = (
            f"--keep-gains: using {origin} of {which}, tuned for other values ({chk.what()}); "
            "they may not suit this drive"
        )
        return project, [], [warn]
    from epid.tuning import PAPER_RATIOS, default_design

    # the default gains (the paper's design) and stale ones: epid tune's default design
    t, design = default_design(project, loaded)
    if chk.status == "paper" and (t.D2, t.D3, t.D4) == PAPER_RATIOS:
        return project, [], []  # the paper's design is the robust one here: its own gains
    try:
        new = tuned_project(project, t, source=f"retuned by {command}, {design} design (not saved)")
    except DataError as exc:  # gains beyond their range: the drive's values are the cause
        where = getattr(project, "file_name", "") or "the project"
        what = (
            str(exc)
            .split(": ", 1)[-1]
            .split("; check its unit")[0]
            .replace(" is outside", ", outside")
        )
        raise DataError(
            f"{where}: the {design} design for this drive gives {what}; check the drive's "
            "values (m_p, T_p, K_p, k_f, T), or set the gains by hand and use --keep-gains"
        ) from None
    if chk.status == "paper":
        theta = show(project.pressure.theta, "s", "theta")
        why = f"the default gains, the paper's design, miss the margins with the {theta} dead time"
    else:
        why = f"{origin} were tuned for other values ({chk.what()})"
    note = (
        f"retuned {which}: {why}; now the {design} design, K_R = {t.K_R:.4g}, "
        f"T_1 = {t.T_1:.4g} s, T_D = {t.T_D:.4g} s "
        "(--keep-gains uses the saved ones; 'epid tune --save' stores these)"
    )
    return new, [note], []
