"""The options of :func:`epid.identify.step.fit_step`, in one frozen dataclass."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FitStepOptions"]


@dataclass(frozen=True)
class FitStepOptions:
    """What a step fit may assume and estimate (every field has the default of a raw log).

    Attributes
    ----------
    dead_time : bool
        Estimate theta >= 0 (True) or fix it at 0.
    play_width : float, input unit
        Loop width of the play operator applied to the command when it is not estimated.
    estimate_play : bool
        Estimate the loop width from the reversal steps when the log has one (a valve).
    play_reference : float, input unit
        A width to compare the estimate with (the project's); a warning when they differ.
    T_hint : float, s
        A time constant known beforehand, only for the message when none is found.
    per_step : bool or None
        Fit each step on its own window; None: unless the input is PRBS-like.
    min_step : float, input unit
        Smallest command change counted as a step (default: automatic).
    names : dict
        ``{"u": ..., "y": ...}`` column names for messages, and ``"y_unit"``: the unit of
        ``y`` (SI, e.g. "Pa"; values in messages are shown in its engineering unit, MPa).
    warn_reversals : bool
        Warn when steps reverse and no play is applied (valve logs).
    u_before : float, input unit
        The command before the log: the log starts at a step from that level.
    y0 : float, output unit
        Fix the initial level (the output at rest) instead of estimating it.
    sensor_range : (float, float), output unit
        The sensor's range: an output at its limits is saturated.
    linear_range : (float, float), input unit
        The valve's linear range: steps to levels outside it are left out of the joint fit.
    plateaus : bool
        Also leave out levels where the settled output shows a plateau.
    """

    dead_time: bool = True
    play_width: float = 0.0
    estimate_play: bool = False
    play_reference: float | None = None
    T_hint: float | None = None
    per_step: bool | None = None
    min_step: float | None = None
    names: dict[str, str] | None = None
    warn_reversals: bool = True
    u_before: float | None = None
    y0: float | None = None
    sensor_range: tuple[float, float] | None = None
    linear_range: tuple[float, float] | None = None
    plateaus: bool = False

    def labels(self) -> dict[str, str]:
        """The names for messages: ``u`` and ``y`` defaulted ("command", "output")."""
        return {"u": "command", "y": "output", **(self.names or {})}
