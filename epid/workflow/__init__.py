"""Each identification step from a log file to a result: the I/O edge the CLI and the chain share.

A ``*_file`` function reads a log with :func:`epid.logs.read_log`, checks what only the
file can tell (units, which columns), calls the numerical core and returns a typed
:class:`~epid.workflow.run.Run` (the result, the log read, what the rendering needs
beside the result, what was read from the project). ``*_updates`` turns a result into
the project values that ``--save`` writes, and ``plot_*`` draws its figure. ``epid
fit-step`` and friends and ``epid demo`` / ``epid run`` call exactly these, so a log gives
the same numbers both ways.

One module a command: :mod:`.step` (fit-step), :mod:`.calibrate`, :mod:`.hysteresis`,
:mod:`.friction` (breakaway and friction); :mod:`.run` holds what they share (the
:class:`Run`, the reading with the project's column map, :func:`apply_updates`).
"""

from epid.workflow.calibrate import calibrate_file, calibrate_updates
from epid.workflow.friction import (
    AREA_RANGE,
    ForceInfo,
    breakaway_file,
    breakaway_force,
    breakaway_updates,
    friction_file,
    friction_updates,
    plot_breakaway,
)
from epid.workflow.hysteresis import SweepInfo, hysteresis_file, hysteresis_updates
from epid.workflow.run import MEASURED_MAX, Columns, Run, Units, apply_updates, is_paper_project
from epid.workflow.step import (
    PRESSURE_UNIT_FACTOR,
    StepInfo,
    draw_fit_step,
    fit_step_file,
    plot_fit_step,
    step_source,
    step_updates,
    unit_factor_of,
    validate_step_file,
)

__all__ = [
    "AREA_RANGE", "MEASURED_MAX", "PRESSURE_UNIT_FACTOR",
    "Columns", "ForceInfo", "Run", "StepInfo", "SweepInfo",
    "Units", "apply_updates", "breakaway_file", "breakaway_force",
    "breakaway_updates", "calibrate_file", "calibrate_updates", "draw_fit_step",
    "fit_step_file", "friction_file", "friction_updates", "hysteresis_file",
    "hysteresis_updates", "is_paper_project", "plot_breakaway", "plot_fit_step",
    "step_source", "step_updates", "unit_factor_of", "validate_step_file",
]  # fmt: skip
