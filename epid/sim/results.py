"""What a closed loop on the simulator gives: :class:`Trajectory`, :class:`StepResult` and
:class:`SquareResult` (the metrics of the Figure 8 square wave).

Import-light (numpy only for type checkers), so :mod:`epid.sim.log` can name them without
an import circle through :mod:`epid.sim.closedloop`, which computes them (its module
docstring defines the metrics) and re-exports them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

__all__ = ["STEP_UNITS", "SquareResult", "StepResult", "Trajectory"]


@dataclass(frozen=True)
class StepResult:
    """Metrics of one reference step (SI; definitions in the module docstring)."""

    t_start: float
    x_from: float
    x_ref: float
    overshoot: float
    rise_time: float | None
    settling_time: float | None
    steady_state_error: float
    steady_state_spread: float
    quiet: float

    def to_dict(self) -> dict[str, float | None]:
        return asdict(self)


STEP_UNITS = {
    "t_start": "s", "x_from": "m", "x_ref": "m", "overshoot": "m", "rise_time": "s",
    "settling_time": "s", "steady_state_error": "m", "steady_state_spread": "m", "quiet": "1",
}  # fmt: skip


@dataclass(frozen=True)
class Trajectory:
    """The closed-loop run, one row a sample (SI): t, x_ref, x (measured), x_true, dac_a,
    dac_b (counts), u_a, u_b (V), u_c (controller action, V), up_a, up_b (V), faults."""

    t: np.ndarray
    x_ref: np.ndarray
    x: np.ndarray
    x_true: np.ndarray
    dac_a: np.ndarray
    dac_b: np.ndarray
    u_a: np.ndarray
    u_b: np.ndarray
    u_c: np.ndarray
    up_a: np.ndarray
    up_b: np.ndarray
    faults: np.ndarray


@dataclass(frozen=True)
class SquareResult:
    """The metrics of a square-wave run (:func:`epid.sim.closedloop.square`), SI: the law
    run, every step's :class:`StepResult` and their maxima
    (:func:`epid.sim.closedloop.summary`; ``max_settling_time`` None when a step did not
    settle)."""

    law: str
    steps: tuple[StepResult, ...]
    max_overshoot: float
    max_steady_state_error: float
    max_steady_state_spread: float
    max_settling_time: float | None
    min_quiet: float

    def to_dict(self) -> dict[str, Any]:
        """As ``epid simulate square --json`` puts it at the top level (SI;
        ``step_units`` the steps' units).

        Returns
        -------
        dict
            ``law``, ``steps`` (each :meth:`StepResult.to_dict`), the maxima and
            ``step_units``.
        """
        return {
            "law": self.law,
            "steps": [s.to_dict() for s in self.steps],
            "max_overshoot": self.max_overshoot,
            "max_steady_state_error": self.max_steady_state_error,
            "max_steady_state_spread": self.max_steady_state_spread,
            "max_settling_time": self.max_settling_time,
            "min_quiet": self.min_quiet,
            "step_units": STEP_UNITS,
        }
