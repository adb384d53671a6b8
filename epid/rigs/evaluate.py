r"""Laws on a family of rigs: every rig through the chain and every law, and the figures.

:func:`evaluate` is the one call a test or ``bench/bench_rigs.py`` makes: for each seed the
rig (:func:`epid.rigs.family.rig`), its identification by the user's chain
(:func:`epid.rigs.identify.identify_rig`, cached), then each law and load on the rig's closed
loop (:mod:`epid.rigs.loop`, C by default) and the per-move records; a
:class:`FamilyResult` gives the :class:`~epid.rigs.stats.LawSummary` of any law and load. A
floor test on the CI rigs reads::

    from epid.rigs.evaluate import evaluate
    from epid.rigs.family import CI_SEEDS

    res = evaluate(CI_SEEDS, ["improved"])           # about 2 s a rig on this machine
    assert res.summary("improved", True).within_1mm >= 0.9

This module is not part of the identification cache's key (:data:`epid.rigs.identify.
CHAIN_SOURCES`): changing it, or a law, re-runs only the closed loops.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from epid.errors import EpidError, UsageError
from epid.rigs.family import Rig, rig
from epid.rigs.identify import Identified, identify_rig
from epid.rigs.loop import LawSpec
from epid.rigs.stats import (
    ErrorStats,
    LawSummary,
    MoveRecord,
    RigFailure,
    error_stats,
    identification_errors,
    summarise,
)

__all__ = ["FamilyResult", "RigOutcome", "evaluate"]


@dataclass(frozen=True)
class RigOutcome:
    """One rig through the chain and every law and load: its moves and failures."""

    rig: Rig
    identified: Identified
    records: tuple[MoveRecord, ...]
    failures: tuple[tuple[str, bool, RigFailure], ...]  # (law title, loaded, failure)
    seconds: float


@dataclass(frozen=True)
class FamilyResult:
    """Laws on a family of rigs: every move, every failure, and their summaries.

    ``laws`` are the titles (:attr:`epid.rigs.loop.LawSpec.title`), ``loads`` the load cases.
    """

    laws: tuple[str, ...]
    loads: tuple[bool, ...]
    outcomes: tuple[RigOutcome, ...]
    backend: str
    seconds: float

    @property
    def records(self) -> list[MoveRecord]:
        return [r for o in self.outcomes for r in o.records]

    def failures(self, law: str, loaded: bool) -> list[RigFailure]:
        """Identification failures (every law) and this law and load's closed-loop ones."""
        out = []
        for o in self.outcomes:
            i = o.identified
            if not i.ok:
                out.append(RigFailure(i.seed, i.failed_step, i.error))
            out += [f for lw, ld, f in o.failures if lw == law and ld == loaded]
        return out

    def summary(self, law: str, loaded: bool, n_worst: int = 5) -> LawSummary:
        """The :class:`~epid.rigs.stats.LawSummary` of one law (by title) and load."""
        text = {o.rig.seed: o.rig.describe() for o in self.outcomes}
        return summarise(law, loaded, self.records, self.failures(law, loaded), text, n_worst)

    def summaries(self) -> list[LawSummary]:
        return [self.summary(law, loaded) for law in self.laws for loaded in self.loads]

    def identification(self) -> list[ErrorStats]:
        """The identification's errors against the truths, over the identified rigs."""
        return error_stats({o.rig.seed: identification_errors(o.rig, o.identified.project)
                            for o in self.outcomes if o.identified.ok})  # fmt: skip

    def adaptations(self) -> list[tuple[int, str]]:
        """(seed, note) of every experiment adapted to its rig."""
        return [(o.rig.seed, n) for o in self.outcomes for n in o.identified.notes
                if n.startswith("adapted")]  # fmt: skip


def _one_rig(args: tuple) -> RigOutcome:
    seed, specs, loads, cache, backend = args
    from epid.rigs.loop import moves_of, run_c, run_python

    t0 = time.perf_counter()
    r = rig(seed)
    ident = identify_rig(r, cache)
    records: list[MoveRecord] = []
    failures: list[tuple[str, bool, RigFailure]] = []
    if ident.ok:
        for spec in specs:
            for loaded in loads:
                try:
                    if backend == "c":
                        traj = run_c(r, ident.project, spec, loaded)
                    else:
                        traj = run_python(r, ident.project, spec, loaded)
                    records += moves_of(r, spec.title, loaded, traj)
                except EpidError as exc:
                    step = f"closed loop ({spec.title}, {'loaded' if loaded else 'unloaded'})"
                    failures.append((spec.title, loaded, RigFailure(seed, step, str(exc))))
    return RigOutcome(r, ident, tuple(records), tuple(failures), time.perf_counter() - t0)


def _told(
    outcomes: Iterable[RigOutcome], progress: Callable[[RigOutcome], None] | None
) -> Iterator[RigOutcome]:
    for o in outcomes:
        if progress is not None:
            progress(o)
        yield o


def evaluate(
    seeds: Iterable[int],
    laws: Sequence[str | LawSpec] = ("paper",),
    loads: Sequence[bool] = (False, True),
    *,
    cache: Path | None = None,
    jobs: int = 1,
    backend: str = "c",
    progress: Callable[[RigOutcome], None] | None = None,
) -> FamilyResult:
    """Every law on every rig of ``seeds``, the chain included: the one call of a test.

    Parameters
    ----------
    seeds : iterable of int
        The rigs (:func:`epid.rigs.family.rig`); see the seed ranges there.
    laws : sequence of str or LawSpec
        Laws of :data:`epid.laws.registry.LAWS` by name, or with overrides (``LawSpec``).
    loads : sequence of bool
        The load cases (False unloaded, True loaded).
    cache : Path | None
        Folder of identified projects (:func:`identify_rig`); None identifies afresh.
    jobs : int
        Worker processes (one rig each at a time).
    backend : str
        "c" (the exported controller and the C plant, built with make and cc) or "python"
        (:func:`epid.sim.closedloop.run_loop`, bit-identical DACs).
    progress : callable or None
        Called with each rig's outcome as it finishes, in the order of ``seeds``.

    Returns
    -------
    FamilyResult
        ``.summary(law, loaded)`` gives the figures of :mod:`epid.rigs.stats`.
    """
    if backend not in ("c", "python"):
        raise UsageError(f"backend {backend!r}: choose c or python")
    specs = tuple(LawSpec.of(x) for x in laws)
    loads = tuple(loads)
    seeds = [int(s) for s in seeds]
    tasks = [(s, specs, loads, cache, backend) for s in seeds]
    t0 = time.perf_counter()
    if jobs > 1 and len(tasks) > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(min(jobs, len(tasks))) as pool:
            outcomes = tuple(_told(pool.imap(_one_rig, tasks, chunksize=1), progress))
    else:
        outcomes = tuple(_told((_one_rig(t) for t in tasks), progress))
    return FamilyResult(tuple(s.title for s in specs), loads, outcomes, backend,
                        time.perf_counter() - t0)  # fmt: skip
