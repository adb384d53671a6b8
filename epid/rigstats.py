r"""Statistics of a law over a family of rigs (issue 10, part 2): pure, no files.

Input: one :class:`MoveRecord` per move (a reference step of the rig's closed loop, with the
metrics of :func:`epid.sim.closedloop.step_results`). Output: a :class:`LawSummary` per law
and load. Definitions (SI; the report prints mm and s):

- **within 1 mm**: overshoot <= 1 mm and |settled error| <= 1 mm (the settled error is the
  largest |x - x_ref| over the hold's last 0.5 s, so a limit cycle is not averaged away);
- **within one count**: |settled error| <= one ADC count, 1/(K_m K_AD) = 0.244 mm;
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
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["COUNT", "MM", "MoveRecord", "LawSummary", "RigFailure", "WorstRig", "summarise"]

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

    @classmethod
    def from_step(cls, seed: int, law: str, loaded: bool, step, size: float) -> MoveRecord:  # noqa: ANN001
        """From an :class:`epid.sim.closedloop.StepResult`."""
        return cls(seed, law, loaded, step.x_ref, size, step.overshoot, step.steady_state_error,
                   step.settling_time, step.quiet)  # fmt: skip

    @property
    def within_1mm(self) -> bool:
        return self.overshoot <= MM and abs(self.settled_error) <= MM

    @property
    def within_count(self) -> bool:
        return abs(self.settled_error) <= COUNT

    @property
    def quiet_hold(self) -> bool:
        return self.quiet >= 1.0

    @property
    def worst_error(self) -> float:
        return max(self.overshoot, abs(self.settled_error))

    def to_dict(self) -> dict:
        return asdict(self)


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

    def to_dict(self) -> dict:
        d = asdict(self)
        d["worst"] = [w.to_dict() for w in self.worst]
        d["failures"] = [f.to_dict() for f in self.failures]
        return d

    @staticmethod
    def units() -> dict[str, str]:
        u = {k: "1" for k in ("rigs", "moves", "within_1mm", "within_count", "settled_2pct",
                              "quiet", "worst.seed", "worst.within_1mm", "worst.moves",
                              "failures.seed")}  # fmt: skip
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

        return (
            f"| {self.law} | {self.load} | {self.rigs} | {self.moves} | "
            f"{100 * self.within_1mm:.1f} | {100 * self.within_count:.1f} | "
            f"{1e3 * self.settled_median:.2f} | {1e3 * self.settled_p95:.2f} | "
            f"{s(self.settling_median)} | {s(self.settling_median_200)} | "
            f"{100 * self.quiet:.1f} |"
        )


ROW_HEADER = (
    "| law | load | rigs | moves | within 1 mm [%] | within 1 count [%] | median settled "
    "error [mm] | p95 settled error [mm] | median 2 % settling [s] | median 2 % settling, "
    "200 mm [s] | quiet holds [%] |\n|---|---|---|---|---|---|---|---|---|---|---|"
)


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

    ``describe``: rig seed -> its one-line description, for the worst rigs.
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
    )
