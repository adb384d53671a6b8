r"""Statistics of a law over a family of rigs (issue 10, part 2): pure, no files.

Input: one :class:`MoveRecord` per move (a reference step of the rig's closed loop, with the
metrics of :func:`epid.sim.closedloop.step_results`). Output: a :class:`LawSummary` per law
and load. Definitions (SI; the report prints mm and s):

- **within 1 mm**: overshoot <= 1 mm and |settled error| <= 1 mm (the settled error is the
  largest |x - x_ref| over the hold's last 0.5 s, so a limit cycle is not averaged away);
- **within one count**: |settled error| <= one ADC count, 1/(K_m K_AD) = 0.244 mm;
- **the piston's** within 1 mm and within one count: the same two, of the piston's true
  position instead of the controller's reading. The reading is the ADC count with the
  sensor's noise (0.2 count rms on the rig family), so its largest |error| over 0.5 s can
  exceed one count while the piston rests within a count of the target. Both are reported;
  the reading's is what a user sees on the rig, the piston's what the law achieved;
- **median, p95 settled error**: of |settled error| over all moves;
- **median 2 % settling time**: of all moves, and of the 200 mm moves alone (Figure 8's
  150 <-> 350 mm; a move counts as 200 mm when its nominal size is within 0.5 mm of it). A
  move that never stays inside +/-2 % of its size counts as infinitely slow, so a median is
  None ("not settled") when more than half the moves never settle. Below about 12 mm the
  2 % band is narrower than one ADC count: small moves settle in this sense only when the
  count lands on the target;
- **quiet**: the fraction of holds with both valves vented over the whole last 0.5 s;
- **worst rigs**: the rigs with the smallest fraction of moves within 1 mm (ties: the larger
  worst error, max(overshoot, |settled error|), first);
- **failures**: rigs whose identification failed; their moves are not in the figures (the
  summary says how many rigs the figures cover).

The identification's own accuracy (:func:`identification_errors`, :func:`error_stats`):
each identified quantity against the rig's truth, relative for T_p, K_p, slope, p_sat and
F_s, in V for u_dz, width and u_co (against the static equivalent of the true F_s), in s
for theta (against the valve's transport delay).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "COUNT", "ERROR_HEADER", "IDENT_QUANTITIES", "MM", "ROW_HEADER", "ErrorStats", "LawSummary",
    "MoveRecord", "RigFailure", "WorstRig", "error_stats", "identification_errors", "summarise",
]  # fmt: skip

COUNT = 1.0 / (20.0 * 204.8)  # m, one ADC count of the paper's position chain (0.244 mm)
MM = 1e-3
SIZE_200 = 0.2  # m, Figure 8's move
SIZE_TOL = 0.5e-3  # m


@dataclass(frozen=True)
class MoveRecord:
    """One move of one rig under one law and load (SI).

    seed : int                    the rig
    law : str                     the law's title
    loaded : bool
    x_ref : float, m              the target
    size : float, m               the nominal move, |x_ref - previous target|
    overshoot : float, m          beyond the target, in the move's direction
    settled_error : float, m      signed largest-magnitude x - x_ref over the last 0.5 s
    settling_time : float | None, s  2 % settling time (None: not settled)
    quiet : float, 1              fraction of the last 0.5 s with both valves vented
    true_overshoot : float | None, m       the overshoot of the piston's true position
    true_settled_error : float | None, m   the settled error of the piston's true position
                                           (None: the run had no true position)
    """

    seed: int
    law: str
    loaded: bool
    x_ref: float
    size: float
    overshoot: float
    settled_error: float
    settling_time: float | None
    quiet: float
    true_overshoot: float | None = None
    true_settled_error: float | None = None

    @classmethod
    def from_step(
        cls,
        seed: int,
        law: str,
        loaded: bool,
        step,
        size: float,
        true_step=None,  # noqa: ANN001
    ) -> MoveRecord:
        """From an :class:`epid.sim.closedloop.StepResult` of the reading, and optionally
        ``true_step``, the same move's StepResult of the piston's true position."""
        t_os = None if true_step is None else true_step.overshoot
        t_err = None if true_step is None else true_step.steady_state_error
        return cls(seed, law, loaded, step.x_ref, size, step.overshoot, step.steady_state_error,
                   step.settling_time, step.quiet, t_os, t_err)  # fmt: skip

    @property
    def within_1mm(self) -> bool:
        return self.overshoot <= MM and abs(self.settled_error) <= MM

    @property
    def within_count(self) -> bool:
        return abs(self.settled_error) <= COUNT

    @property
    def true_within_1mm(self) -> bool | None:
        if self.true_overshoot is None or self.true_settled_error is None:
            return None
        return self.true_overshoot <= MM and abs(self.true_settled_error) <= MM

    @property
    def true_within_count(self) -> bool | None:
        if self.true_settled_error is None:
            return None
        return abs(self.true_settled_error) <= COUNT

    @property
    def quiet_hold(self) -> bool:
        return self.quiet >= 1.0

    @property
    def worst_error(self) -> float:
        return max(self.overshoot, abs(self.settled_error))

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def units() -> dict[str, str]:
        u = {k: "m" for k in ("x_ref", "size", "overshoot", "settled_error", "true_overshoot",
                              "true_settled_error")}  # fmt: skip
        u.update(seed="1", settling_time="s", quiet="1")
        return u


@dataclass(frozen=True)
class WorstRig:
    """A rig among the worst: ``within_1mm`` its fraction of moves within 1 mm, ``worst``
    its largest max(overshoot, |settled error|) [m], ``text`` its one-line description."""

    seed: int
    within_1mm: float
    moves: int
    worst: float
    text: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RigFailure:
    """A rig whose identification (or closed loop) failed: the step and its message."""

    seed: int
    step: str
    message: str

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class LawSummary:
    """The figures of one law and load over the rigs (fractions 0..1, SI)."""

    law: str
    loaded: bool
    rigs: int
    moves: int
    within_1mm: float
    within_count: float
    settled_median: float
    settled_p95: float
    settling_median: float | None
    settling_median_200: float | None
    settled_2pct: float
    quiet: float
    worst: tuple[WorstRig, ...]
    failures: tuple[RigFailure, ...]
    #: the piston's true position's shares (None: a record without it)
    true_within_1mm: float | None = None
    true_within_count: float | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["worst"] = [w.to_dict() for w in self.worst]
        d["failures"] = [f.to_dict() for f in self.failures]
        return d

    @staticmethod
    def units() -> dict[str, str]:
        u = {k: "1" for k in ("rigs", "moves", "within_1mm", "within_count", "settled_2pct",
                              "quiet", "true_within_1mm", "true_within_count", "worst.seed",
                              "worst.within_1mm", "worst.moves", "failures.seed")}  # fmt: skip
        u.update({k: "m" for k in ("settled_median", "settled_p95", "worst.worst")})
        u.update(settling_median="s", settling_median_200="s")
        return u

    @property
    def load(self) -> str:
        return "loaded" if self.loaded else "unloaded"

    def row(self) -> str:
        """A Markdown table row (see :data:`ROW_HEADER`), engineering units."""

        def s(v: float | None) -> str:
            return "not settled" if v is None else f"{v:.2f}"

        def pct(v: float | None) -> str:
            return "-" if v is None else f"{100 * v:.1f}"

        return (
            f"| {self.law} | {self.load} | {self.rigs} | {self.moves} | "
            f"{100 * self.within_1mm:.1f} | {100 * self.within_count:.1f} | "
            f"{1e3 * self.settled_median:.2f} | {1e3 * self.settled_p95:.2f} | "
            f"{s(self.settling_median)} | {s(self.settling_median_200)} | "
            f"{100 * self.quiet:.1f} | {pct(self.true_within_1mm)} | "
            f"{pct(self.true_within_count)} |"
        )


ROW_HEADER = (
    "| law | load | rigs | moves | within 1 mm [%] | within 1 count [%] | median settled "
    "error [mm] | p95 settled error [mm] | median 2 % settling [s] | median 2 % settling, "
    "200 mm [s] | quiet holds [%] | piston within 1 mm [%] | piston within 1 count [%] |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def _share(flags: Sequence[bool | None]) -> float | None:
    """The fraction of True among ``flags``; None when any is None (no true position)."""
    if not flags or any(f is None for f in flags):
        return None
    return float(np.mean(flags))


def _median_time(times: Sequence[float | None]) -> float | None:
    if not times:
        return None
    v = float(np.median([math.inf if t is None else t for t in times]))
    return v if math.isfinite(v) else None


def summarise(
    law: str,
    loaded: bool,
    records: Iterable[MoveRecord],
    failures: Iterable[RigFailure] = (),
    describe: Mapping[int, str] | None = None,
    n_worst: int = 5,
) -> LawSummary:
    """The :class:`LawSummary` of the records of ``law`` and ``loaded`` (others ignored).

    Parameters
    ----------
    law : str
        The law's title (``MoveRecord.law``).
    loaded : bool
        The load case.
    records : iterable of MoveRecord
        The moves (of any law and load).
    failures : iterable of RigFailure
        The rigs this law and load could not run on (kept in the summary).
    describe : mapping int -> str, optional
        Rig seed -> its one-line description, for the worst rigs.
    n_worst : int
        How many worst rigs to keep.

    Returns
    -------
    LawSummary
        The figures of the module docstring (fractions 0..1, SI).
    """
    recs = [r for r in records if r.law == law and r.loaded == loaded]
    if not recs:
        raise ValueError(f"no moves for law {law!r}, {'loaded' if loaded else 'unloaded'}")
    err = np.abs([r.settled_error for r in recs])
    by_rig: dict[int, list[MoveRecord]] = {}
    for r in recs:
        by_rig.setdefault(r.seed, []).append(r)
    ranked = sorted(
        by_rig.items(),
        key=lambda kv: (np.mean([m.within_1mm for m in kv[1]]),
                        -max(m.worst_error for m in kv[1]), kv[0]),
    )  # fmt: skip
    text = describe or {}
    worst = tuple(
        WorstRig(seed, float(np.mean([m.within_1mm for m in ms])), len(ms),
                 max(m.worst_error for m in ms), text.get(seed, ""))
        for seed, ms in ranked[:n_worst]
    )  # fmt: skip
    return LawSummary(
        law=law,
        loaded=loaded,
        rigs=len(by_rig),
        moves=len(recs),
        within_1mm=float(np.mean([r.within_1mm for r in recs])),
        within_count=float(np.mean([r.within_count for r in recs])),
        settled_median=float(np.median(err)),
        settled_p95=float(np.percentile(err, 95)),
        settling_median=_median_time([r.settling_time for r in recs]),
        settling_median_200=_median_time(
            [r.settling_time for r in recs if abs(r.size - SIZE_200) <= SIZE_TOL]
        ),
        settled_2pct=float(np.mean([r.settling_time is not None for r in recs])),
        quiet=float(np.mean([r.quiet_hold for r in recs])),
        worst=worst,
        failures=tuple(failures),
        true_within_1mm=_share([r.true_within_1mm for r in recs]),
        true_within_count=_share([r.true_within_count for r in recs]),
    )


# ------------------------------------------------------------------ identification errors

#: identified quantity -> (unit of its error, "rel" for identified / truth - 1, else "abs")
IDENT_QUANTITIES: dict[str, tuple[str, str]] = {
    "T_p": ("1", "rel"), "K_p": ("1", "rel"), "theta": ("s", "abs"), "slope": ("1", "rel"),
    "u_dz": ("V", "abs"), "width": ("V", "abs"), "p_sat": ("1", "rel"),
    "F_s": ("1", "rel"), "F_s loaded": ("1", "rel"),
    "u_co": ("V", "abs"), "u_co loaded": ("V", "abs"),
}  # fmt: skip


def identification_errors(rig, project) -> dict[str, float]:  # noqa: ANN001
    """The identified ``project``'s errors against the truths of ``rig``
    (:data:`IDENT_QUANTITIES`: relative ones as identified / truth - 1, theta against the
    valve delay, u_co against the static equivalent of the true F_s).

    Parameters
    ----------
    rig : Rig
        The rig whose truths the identification should have found.
    project : Project
        The project identified from the rig's logs.

    Returns
    -------
    dict[str, float]
        Quantity of :data:`IDENT_QUANTITIES` -> its error: dimensionless for the relative
        ones (T_p, K_p, slope, p_sat, F_s), s for theta, V for u_dz, width and u_co.
    """
    t = rig.project()
    p = project
    ident = {
        "T_p": p.pressure.T_p, "K_p": p.pressure.K_p, "theta": p.pressure.theta,
        "slope": p.valve.slope, "u_dz": p.valve.u_dz, "width": p.valve.width,
        "p_sat": p.valve.p_sat, "F_s": p.friction(False).F_s, "F_s loaded": p.friction(True).F_s,
        "u_co": p.friction(False).u_co, "u_co loaded": p.friction(True).u_co,
    }  # fmt: skip
    truth = {
        "T_p": rig.T_p, "K_p": rig.K_p, "theta": rig.valve_delay, "slope": rig.K_p,
        "u_dz": rig.u_dz, "width": rig.width, "p_sat": rig.p_sat, "F_s": rig.F_s,
        "F_s loaded": rig.F_s_loaded, "u_co": t.friction(False).u_co,
        "u_co loaded": t.friction(True).u_co,
    }  # fmt: skip
    return {
        k: ident[k] / truth[k] - 1.0 if how == "rel" else ident[k] - truth[k]
        for k, (_, how) in IDENT_QUANTITIES.items()
    }


@dataclass(frozen=True)
class ErrorStats:
    """One identified quantity over the rigs: mean and standard deviation of its error, the
    largest |error| and the rig it was on (``unit``: "1" for a relative error)."""

    quantity: str
    unit: str
    mean: float
    sd: float
    max_abs: float
    seed: int
    rigs: int

    def to_dict(self) -> dict:
        return asdict(self)

    def row(self) -> str:
        """A Markdown row: relative errors in %, V in mV, s in ms."""
        scale, unit = {"1": (100.0, "%"), "V": (1e3, "mV"), "s": (1e3, "ms")}[self.unit]
        return (f"| {self.quantity} | {unit} | {scale * self.mean:+.2f} | {scale * self.sd:.2f} | "
                f"{scale * self.max_abs:.2f} | {self.seed} |")  # fmt: skip


ERROR_HEADER = (
    "| identified | unit | mean error | sd | largest \\|error\\| | on rig |\n"
    "|---|---|---|---|---|---|"
)


def error_stats(errors: Mapping[int, Mapping[str, float]]) -> list[ErrorStats]:
    """Per quantity of :data:`IDENT_QUANTITIES`, the statistics of ``errors`` (rig seed ->
    :func:`identification_errors`); empty without rigs.

    Parameters
    ----------
    errors : Mapping[int, Mapping[str, float]]
        Rig seed -> the errors of :func:`identification_errors` (every quantity present).

    Returns
    -------
    list[ErrorStats]
        One per quantity, in the order of :data:`IDENT_QUANTITIES`: mean, population standard
        deviation, largest absolute error and its rig's seed, in the quantity's unit.
    """
    if not errors:
        return []
    seeds = list(errors)
    out = []
    for k, (unit, _) in IDENT_QUANTITIES.items():
        v = np.array([errors[s][k] for s in seeds])
        j = int(np.argmax(np.abs(v)))
        out.append(ErrorStats(k, unit, float(v.mean()), float(v.std()), float(abs(v[j])),
                              seeds[j], len(seeds)))  # fmt: skip
    return out
