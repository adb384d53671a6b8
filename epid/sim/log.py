"""The log a simulated experiment returns: :class:`SimLog` and the open-loop column names.

Import-light (no numpy at import time), so :mod:`epid.sim.registry` and the command line can
name it without starting the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeAlias

if TYPE_CHECKING:
    import numpy as np

    from epid.sim.results import SquareResult, Trajectory

__all__ = ["OPEN_LOOP_COLUMNS", "SimLog", "SummaryRow"]

OPEN_LOOP_COLUMNS = ("t [s]", "u_A [V]", "u_B [V]", "up_A [V]", "up_B [V]", "x [m]")

#: One row ``epid simulate`` prints: (label, value SI or a word, unit).
SummaryRow: TypeAlias = tuple[str, float | int | str, str]


@dataclass
class SimLog:
    """A simulated log: ``columns`` (header -> array, in file order), ``truth`` (the
    parameters behind it, SI) and ``summary`` (the rows that ``epid simulate`` prints).
    Closed-loop experiments also fill ``result`` (their metrics, SI; ``epid simulate
    --json`` puts :meth:`SquareResult.to_dict` at the top level) and ``trajectory`` (the run
    itself, for plots); None for the open-loop experiments.
    """

    name: str
    columns: dict[str, np.ndarray]
    #: a JSON payload (``epid simulate --json`` prints it as it is): each experiment's own
    #: keys, nested dicts of numbers and words
    truth: dict[str, Any] = field(default_factory=dict)
    summary: list[SummaryRow] = field(default_factory=list)
    result: SquareResult | None = None
    trajectory: Trajectory | None = None

    def __len__(self) -> int:
        return len(next(iter(self.columns.values())))
