"""The designs ``epid tune`` shows side by side, and the one it exports.

- ``paper``: Eq. 15 with the paper's ratios D2 = 0.37, D3 = D4 = 0.5 (its printed gains
  10.45 / 0.138 s / 0.043 s and 0.98 / 0.525 s / 0.109 s are the oracles). Designed for the
  continuous loop: on the paper's project its sampled loop with the 10 ms dead time is
  unstable unloaded.
- ``robust``: the fastest damping optimum whose sampled loop keeps 45 deg and 6 dB with the
  dead time (:mod:`epid.tuning.robust`, which says how it is found and why).
- ``ratios``: the ratios given by hand (``--D2/--D3/--D4``), when given.

The design exported (:func:`tune_designs`, :func:`default_design`): the one chosen by hand
if any (``ratios``, or ``paper`` for ``--paper``), else the robust one. When no robust
design exists (a dead time too long for the sampling time), the paper's is exported with
a warning that says so and what would help; the command still succeeds (exit 0): the
paper's design is the documented fallback, and the warning names the remedy.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

from epid.errors import EpidWarning, UsageError
from epid.params import Project
from epid.tuning.design import PAPER_RATIOS, plant_from_project
from epid.tuning.robust import Requirements, RobustSearch, robust_ratios
from epid.tuning.sampled import DERIVATIVE_FILTER_N
from epid.tuning.tuner import Tuning, tune

__all__ = ["DESIGNS", "Designs", "default_design", "tune_designs"]

#: The designs, in the order shown.
DESIGNS = ("paper", "robust", "ratios")

_WHAT = {
    "paper": "the paper's design (Eq. 15, D2 = 0.37, D3 = D4 = 0.5)",
    "robust": "the robust design (the fastest damping optimum with the margins)",
    "ratios": "the ratios chosen (--D2/--D3/--D4)",
}


@dataclass(frozen=True)
class Designs:
    """The paper's design, the robust one and the one chosen by hand, and which is exported.

    paper : Tuning
    robust : Tuning | None     None when no design meets the requirements
    ratios : Tuning | None     the ratios given by hand, if any
    exported : str             "paper", "robust" or "ratios"
    search : RobustSearch      how the robust design was found (or why none was)
    warning : str | None       the line said when the robust design was wanted and is none
    """

    paper: Tuning
    robust: Tuning | None
    ratios: Tuning | None
    exported: str
    search: RobustSearch
    warning: str | None = None

    @property
    def export(self) -> Tuning:
        """The exported design."""
        return getattr(self, self.exported)

    def items(self) -> list[tuple[str, Tuning]]:
        """(name, tuning) of each design there is, in :data:`DESIGNS` order."""
        return [(n, getattr(self, n)) for n in DESIGNS if getattr(self, n) is not None]

    def meets(self, name: str) -> list[str]:
        """What design ``name``'s sampled loop misses of the requirements (empty: none)."""
        return self.search.requirements.violations(getattr(self, name).margins.sampled)

    def describe(self, name: str | None = None) -> str:
        """What design ``name`` (default: the exported one) is, in words."""
        return _WHAT[name or self.exported]

    def to_dict(self) -> dict:
        """The exported design's keys at the top (as one tuning's), then ``exported``,
        ``designs`` (each design's, with ``meets_requirements`` and ``misses``) and
        ``robust_search``."""
        out = self.export.to_dict()
        out["exported"] = self.exported
        out["designs"] = {
            name: {**t.to_dict(), "meets_requirements": not self.meets(name),
                   "misses": self.meets(name)}
            for name, t in self.items()
        }  # fmt: skip
        out["robust_search"] = self.search.to_dict()
        out["warning"] = self.warning
        return out

    def units(self) -> dict[str, str]:
        u = Tuning.units()
        for name, _ in self.items():
            u.update({f"designs.{name}.{k}": v for k, v in Tuning.units().items()})
        u.update({f"robust_search.{k}": v for k, v in RobustSearch.units().items()})
        return u


def _quiet_tune(project: Project, loaded: bool, load_mass: float | None, ratios, N, dead_time):  # noqa: ANN001, ANN202
    """:func:`tune` and the warnings it gave (not shown: only the exported design's are)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", EpidWarning)
        t = tune(project, loaded, load_mass, *ratios, N=N, dead_time=dead_time)
    return t, [w for w in caught if issubclass(w.category, EpidWarning)]


def _search(
    project: Project, loaded: bool, load_mass: float | None, N: float, dead_time: float | None
) -> RobustSearch:
    plant = plant_from_project(project, loaded or load_mass is not None, load_mass)
    theta = project.pressure.theta if dead_time is None else float(dead_time)
    return robust_ratios(plant, project.plant.T, theta, N, Requirements())


def tune_designs(
    project: Project,
    loaded: bool = False,
    load_mass: float | None = None,
    *,
    paper: bool = False,
    D2: float | None = None,
    D3: float | None = None,
    D4: float | None = None,
    N: float = DERIVATIVE_FILTER_N,
    dead_time: float | None = None,
) -> Designs:
    """The paper's design, the robust one and (given D2, D3 or D4) the one chosen by hand.

    Parameters
    ----------
    project : Project
        The plant, the pressure lag and its dead time ``[pressure] theta``, T.
    loaded : bool; load_mass : float | None, kg
        As :func:`epid.tuning.tune`.
    paper : bool
        Export the paper's design (``--paper``).
    D2, D3, D4 : float | None
        Ratios chosen by hand; one given is enough (the others are the paper's); they are
        then exported. Not together with ``paper``.
    N : float
        Derivative filter ratio.
    dead_time : float | None, s
        None: ``[pressure] theta``.

    Returns
    -------
    Designs

    Warns
    -----
    EpidWarning
        The exported design's warnings (:func:`epid.tuning.tune`), and one line when no
        robust design exists and the paper's is exported instead.
    """
    chosen = None
    if any(d is not None for d in (D2, D3, D4)):
        if paper:
            raise UsageError("--paper and --D2/--D3/--D4 each choose the design: give one")
        chosen = tuple(p if d is None else d for d, p in zip((D2, D3, D4), PAPER_RATIOS,
                                                             strict=True))  # fmt: skip
    search = _search(project, loaded, load_mass, N, dead_time)
    runs = {"paper": _quiet_tune(project, loaded, load_mass, PAPER_RATIOS, N, dead_time)}
    if search.found:
        runs["robust"] = _quiet_tune(project, loaded, load_mass, search.ratios, N, dead_time)
    if chosen is not None:
        runs["ratios"] = _quiet_tune(project, loaded, load_mass, chosen, N, dead_time)
    warning = None
    if chosen is not None:
        exported = "ratios"
    elif paper:
        exported = "paper"
    elif search.found:
        exported = "robust"
    else:
        exported = "paper"
        warning = f"{search.reason}; exporting the paper's design"
    for w in runs[exported][1]:
        warnings.warn(w.message, EpidWarning, stacklevel=2)
    if warning is not None:
        warnings.warn(warning, EpidWarning, stacklevel=2)
    return Designs(
        paper=runs["paper"][0],
        robust=runs["robust"][0] if "robust" in runs else None,
        ratios=runs["ratios"][0] if "ratios" in runs else None,
        exported=exported,
        search=search,
        warning=warning,
    )


def default_design(
    project: Project, loaded: bool = False, N: float = DERIVATIVE_FILTER_N
) -> tuple[Tuning, str]:
    """The design exported by default, and its name: the robust one, or the paper's (with
    the warning of :func:`tune_designs`) when there is none. What ``export-c`` retunes stale
    or default gains with; one tuning, not three (the paper's is not computed here).

    Parameters
    ----------
    project : Project
        The plant, the pressure lag and its dead time ``[pressure] theta``, T.
    loaded : bool
        Use m = m_p + m_L (else m = m_p).
    N : float
        Derivative filter ratio of the discrete law.

    Returns
    -------
    (Tuning, str)
        The tuning and its name, ``"robust"`` or ``"paper"``.

    Warns
    -----
    EpidWarning
        When no robust design exists and the paper's is returned; also :func:`tune`'s own.
    """
    search = _search(project, loaded, None, N, None)
    if search.found:
        return tune(project, loaded, D2=search.ratios[0], D3=search.ratios[1],
                    D4=search.ratios[2], N=N), "robust"  # fmt: skip
    warnings.warn(f"{search.reason}; exporting the paper's design", EpidWarning, stacklevel=2)
    return tune(project, loaded, N=N), "paper"
