"""The results of a step fit: each step's own fit and the joint fit (frozen, with units)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from epid.identify.step.detection import Step
from epid.identify.step.residuals import Whiteness

__all__ = ["StepFit", "StepFitResult"]


@dataclass(frozen=True)
class StepFit:
    """The fit of one step's window: the apparent gain of that step.

    Attributes
    ----------
    step : Step
        The step.
    T_p : float, s
        Its own time constant.
    K_p : float
        Its apparent gain dy/du (output unit per input unit).
    dead_time : float, s
        Its own theta.
    initial_level : float
        The model's output just before the step (output unit).
    stderr : dict
        Standard errors of T_p, K_p, dead_time, initial_level.
    fit_percent : float, %
        NRMSE fit on the window.
    rms : float
        Residual RMS on the window (output unit).
    n : int
        Samples in the window.
    t_start : float, s
        Start of the window.
    note : str
        Why the step's own fit is special (a reversal, outside the linear range, ...).
    """

    step: Step
    T_p: float
    K_p: float
    dead_time: float
    initial_level: float
    stderr: dict[str, float]
    fit_percent: float
    rms: float
    n: int
    t_start: float
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            **self.step.to_dict(),
            "t_start": self.t_start,
            "T_p": self.T_p,
            "K_p": self.K_p,
            "dead_time": self.dead_time,
            "initial_level": self.initial_level,
            "stderr": dict(self.stderr),
            "fit_percent": self.fit_percent,
            "rms": self.rms,
            "n": self.n,
            "note": self.note,
        }


@dataclass(frozen=True)
class StepFitResult:
    """The joint fit over all steps in the linear range, and each step's own fit.

    Attributes
    ----------
    T_p : float, s
        Time constant.
    K_p : float
        Gain dy/dz (Pa/V for pressure logs), the play operator applied.
    dead_time : float, s
        theta.
    initial_level : float
        y0, output unit (fixed when ``initial_level_fixed``).
    stderr, ci95 : dict
        Per parameter (T_p, K_p, dead_time, initial_level, and play_width when estimated).
    fit_percent : float, %
        NRMSE fit (MATLAB ``compare``) on the samples fitted.
    rms : float
        Residual RMS, output unit.
    n : int
        Samples in the log.
    steps : tuple of StepFit
        Per-step fits (apparent gains); empty when they were not made (``per_step_note``).
    all_steps : tuple of Step
        Every step found, with its flags.
    play_width : float, input unit
        Loop width applied to the command in the joint fit.
    play_estimated : bool
        The width was estimated from the reversal steps (else given or 0).
    dead_time_fixed : bool
        theta was fixed at 0.
    stderr_method : str
        "white" or "batch means (L samples)".
    u_rest : float
        The command the plant rested at before the log (``u[0]``, or ``--u-before``).
    z_initial : float
        The play state at the first sample.
    sample_time : float, s
        Mean (uniform) or median sample interval.
    uniform : bool
        Uniform sampling.
    initial_offset : float
        The output at the first sample minus the rest level, when the log starts before
        the plant was at rest (a free initial state of the lag, decaying with T_p); 0 else.
    per_step_note : str
        Why the per-step fits were not made ("" when made).
    warnings : tuple of str
        What the user should look at (printed by the CLI).
    residuals : Whiteness or None
        The joint fit's residual autocorrelation and whiteness verdict (:mod:`.residuals`).
    """

    T_p: float
    K_p: float
    dead_time: float
    initial_level: float
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    fit_percent: float
    rms: float
    n: int
    steps: tuple[StepFit, ...]
    all_steps: tuple[Step, ...] = ()
    play_width: float = 0.0
    play_estimated: bool = False
    dead_time_fixed: bool = False
    initial_level_fixed: bool = False
    initial_offset: float = 0.0
    stderr_method: str = "white"
    u_rest: float = 0.0
    z_initial: float = 0.0
    sample_time: float = float("nan")
    uniform: bool = True
    per_step_note: str = ""
    warnings: tuple[str, ...] = field(default=())
    residuals: Whiteness | None = None

    @property
    def excluded(self) -> tuple[Step, ...]:
        """Steps left out of the joint fit (outside the linear range)."""
        return tuple(s for s in self.all_steps if s.outside)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (SI for pressure logs; the log's units for raw logs)."""
        return {
            "T_p": self.T_p,
            "K_p": self.K_p,
            "dead_time": self.dead_time,
            "initial_level": self.initial_level,
            "stderr": dict(self.stderr),
            "ci95": {k: list(v) for k, v in self.ci95.items()},
            "fit_percent": self.fit_percent,
            "rms": self.rms,
            "n": self.n,
            "play_width": self.play_width,
            "play_estimated": self.play_estimated,
            "dead_time_fixed": self.dead_time_fixed,
            "initial_level_fixed": self.initial_level_fixed,
            "initial_offset": self.initial_offset,
            "stderr_method": self.stderr_method,
            "u_rest": self.u_rest,
            "sample_time": self.sample_time,
            "uniform_sampling": self.uniform,
            "per_step_note": self.per_step_note,
            "excluded_steps": [s.to_dict() for s in self.excluded],
            "steps": [s.to_dict() for s in self.steps],
            "warnings": list(self.warnings),
            **({"residuals": self.residuals.to_dict()} if self.residuals else {}),
        }

    @staticmethod
    def units(y_unit: str = "Pa", u_unit: str = "V") -> dict[str, str]:
        """Unit of every numeric key of :meth:`to_dict` (nested keys as ``"a.b"``).

        ``steps.*`` and ``excluded_steps.*`` are the keys of each object of those lists.
        """
        k_unit = f"{y_unit}/{u_unit}"
        per = {"T_p": "s", "K_p": k_unit, "dead_time": "s", "initial_level": y_unit}
        out: dict[str, str] = dict(per)
        for k, v in {**per, "play_width": u_unit}.items():
            out[f"stderr.{k}"] = v
            out[f"ci95.{k}"] = v
        out.update(
            {"fit_percent": "%", "rms": y_unit, "n": "1", "play_width": u_unit,
             "u_rest": u_unit, "sample_time": "s", "initial_offset": y_unit}
        )  # fmt: skip
        step = {"t": "s", "t_end": "s", "u_before": u_unit, "u_after": u_unit,
                "size": u_unit, "du_effective": u_unit}  # fmt: skip
        for k, v in step.items():
            out[f"excluded_steps.{k}"] = v
            out[f"steps.{k}"] = v
        for k, v in per.items():
            out[f"steps.{k}"] = v
            out[f"steps.stderr.{k}"] = v
        out.update({"steps.t_start": "s", "steps.fit_percent": "%", "steps.rms": y_unit,
                    "steps.n": "1"})  # fmt: skip
        out.update(Whiteness.units("residuals."))
        return out
