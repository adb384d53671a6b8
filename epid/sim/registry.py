"""The simulator's experiments, their options and the options' ranges: one explicit table.

Each :class:`Experiment` names the function that runs it (``"module:function"``, imported
only when the experiment runs) and declares its options as :class:`Param` rows: default,
SI unit, meaning and the accepted range. Nothing registers itself on import: adding an
experiment is one row here. ``epid simulate`` generates one sub-command per row, with one
option per :class:`Param` (the range is checked when the option is parsed), and
:func:`run_experiment` checks the same ranges for callers from Python.

This module imports neither numpy nor the simulator, so ``epid --help`` stays fast.

The ranges are generous for any real rig (a step test holds its levels 0.5-60 s, a breakaway
ramp runs at 0.01-1 V/s) and keep every run within minutes of simulated time per option; an
experiment whose options together would run longer (a sweep with a long hold and a tiny
increment) refuses in its own function (``MAX_SIMULATED``).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

from epid.errors import UsageError
from epid.laws.registry import DEFAULT_LAW
from epid.laws.registry import names as law_names

if TYPE_CHECKING:
    from epid.params import Project
    from epid.sim.log import SimLog

__all__ = ["EXPERIMENTS", "MAX_SIMULATED", "Experiment", "Param", "check_range", "run_experiment"]

MAX_SIMULATED = 4 * 3600.0  # s: the longest run an experiment accepts (about 20 s of wall time)


def check_range(
    name: str, value: float, lo: float | None, hi: float | None, unit: str = ""
) -> float:
    """``value`` as a float, or a UsageError that names ``name`` and the range.

    Non-finite values (nan, inf) are refused always; ``lo`` and ``hi`` are inclusive.

    Parameters
    ----------
    name : str
        The option's name, for the message.
    value : float
        The value given (anything ``float()`` takes).
    lo, hi : float | None
        The inclusive bounds, in the value's unit; None: unbounded on that side.
    unit : str
        The unit shown in the message (``"1"`` or empty: none).

    Returns
    -------
    float
        ``value`` as a float.

    Raises
    ------
    UsageError
        Not a number, not finite, or outside ``lo`` .. ``hi``.
    """
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"{name} {value!r}: not a number") from None
    if not math.isfinite(x) or (lo is not None and x < lo) or (hi is not None and x > hi):
        raise UsageError(f"{name} {x:g}: {describe_range(lo, hi, unit)}")
    return x


def describe_range(lo: float | None, hi: float | None, unit: str = "") -> str:
    """``"must be within 0.05 .. 600 s"``, ``"must be at least 0 N"``, ``"must be finite"``."""
    return f"must be {span(lo, hi, unit)}" if (lo, hi) != (None, None) else "must be finite"


def span(lo: float | None, hi: float | None, unit: str = "") -> str:
    """``"within 0.05 .. 600 s"``, ``"at least 0 N"``, ``"at most 5 V"``, ``"finite"``."""
    u = f" {unit}" if unit and unit != "1" else ""
    if lo is not None and hi is not None:
        return f"within {_num(lo)} .. {_num(hi)}{u}"
    if lo is not None:
        return f"at least {_num(lo)}{u}"
    if hi is not None:
        return f"at most {_num(hi)}{u}"
    return "finite"


def _num(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


# NamedTuple, not a dataclass: it is built when the CLI is imported, and a frozen dataclass
# costs 1-2 ms each there (``epid --help``), a NamedTuple a tenth of that.
class Param(NamedTuple):
    """One option of an experiment, in SI units (the CLI may show it scaled: ``cli_unit``).

    ``lo`` / ``hi``: the accepted range, inclusive. ``choices``: for a text option.
    ``cli_scale``: the CLI value times ``cli_scale`` is the SI value (mm -> m: 1e-3).
    """

    default: float | str
    unit: str
    help: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    integer: bool = False
    cli_scale: float = 1.0
    cli_unit: str = ""

    def check(self, name: str, value: float | str) -> float | int | str:
        """The value if it is allowed, else a UsageError naming ``name`` and the range."""
        if self.choices:
            if value not in self.choices:
                raise UsageError(f"{name} {value!r}: choose {' or '.join(self.choices)}")
            return value
        x = check_range(name, value, self.lo, self.hi, self.unit)
        if self.integer and x != int(x):
            raise UsageError(f"{name} {value!r}: must be a whole number")
        return int(x) if self.integer else x


class Experiment(NamedTuple):
    """A simulator experiment: the function that runs it, a one-line description, options.

    ``target`` is ``"module:function"``; the function is ``f(project, loaded, config,
    **options) -> SimLog``. ``closed_loop``: it runs the controller (``--plot`` applies).
    """

    name: str
    target: str
    help: str
    options: dict[str, Param]
    closed_loop: bool = False

    @property
    def run(self) -> Callable[..., SimLog]:
        module, _, func = self.target.partition(":")
        return getattr(importlib.import_module(module), func)


_EXP = "epid.sim.experiments"
_LOOP = "epid.sim.closedloop"

EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            "step",
            f"{_EXP}:step",
            "valve A stepped 1.2-3.1 V and back, piston locked (Figure 7)",
            {
                "hold": Param(2.0, "s", "time at each level", 0.05, 600.0),
                "u_lo": Param(
                    1.2, "V", "lowest level (the staircase is mapped onto u_lo .. u_hi)", 0.0, 5.0
                ),
                "u_hi": Param(3.1, "V", "highest level", 0.0, 5.0),
            },
        ),
        Experiment(
            "sweep",
            f"{_EXP}:sweep",
            "valve A 0->5->0 V in 0.01 V increments, piston locked (Figure 2a)",
            {
                "hold": Param(0.4, "s", "time at each increment", 0.01, 60.0),
                "increment": Param(0.01, "V", "command increment", 0.001, 1.0),
            },
        ),
        Experiment(
            "calibration",
            f"{_EXP}:calibration",
            "reference pressures against the transducer voltage (Figure 1b)",
            {"readings": Param(100, "1", "readings averaged per level", 1, 100_000, integer=True)},
        ),
        Experiment(
            "ramp",
            f"{_EXP}:ramp",
            "slow ramp on valve A, then on valve B, until breakaway and beyond (Figure 5)",
            {
                "rate": Param(0.05, "V/s", "ramp rate of the active valve", 0.005, 5.0),
                "u_start": Param(1.0, "V", "command where the ramp starts", 0.0, 5.0),
                "u_hold": Param(
                    -1.0,
                    "V",
                    "opposite valve's command (-1: 0 V unloaded, 1.11 V loaded)",
                    -1.0,
                    5.0,
                ),  # fmt: skip
                "travel": Param(0.02, "m", "travel after which the valve is vented", 0.001, 0.2),
            },
        ),
        Experiment(
            "friction",
            f"{_EXP}:friction",
            "constant-velocity moves by an external drive through a load cell, both directions",
            {"load_cell_noise": Param(0.2, "N", "load cell noise, rms", 0.0, 50.0)},
        ),
        Experiment(
            "square",
            f"{_LOOP}:square",
            "closed loop: square-wave position reference, a controller law (Figure 8)",
            {
                "amplitude": Param(
                    0.1,
                    "m",
                    "half the step (150 <-> 350 mm around mid-stroke)",
                    1e-4,
                    0.5,
                    cli_scale=1e-3,
                    cli_unit="mm",
                ),  # fmt: skip
                "period": Param(8.0, "s", "period of the square wave", 0.1, 600.0),
                "duration": Param(16.0, "s", "length of the run", 0.1, 3600.0),
                "law": Param(
                    DEFAULT_LAW,
                    "",
                    "the controller's law (epid.laws.registry)",
                    choices=law_names(),
                ),  # fmt: skip
            },
            closed_loop=True,
        ),
    )
}


def run_experiment(
    name: str,
    project: Project,
    *,
    loaded: bool = False,
    seed: int = 0,
    noise: bool = True,
    **options: Any,
) -> SimLog:
    """Run experiment ``name`` and return its log (see :mod:`epid.sim.experiments`).

    Parameters
    ----------
    name
        A key of :data:`EXPERIMENTS`.
    project
        The drive's parameters (SI).
    loaded, seed, noise
        The load mass m_L on; the noise seed; sensor noise on (quantisation stays).
    **options
        The experiment's options in SI units (its :class:`Param` rows); each is checked
        against its range.

    Returns
    -------
    SimLog
        The columns, the truth behind them and a summary.

    Raises
    ------
    UsageError
        An unknown experiment or option, or a value outside its range.
    """
    from epid.sim.plant import SimConfig

    if name not in EXPERIMENTS:
        raise UsageError(f"unknown experiment '{name}'; choose one of: {', '.join(EXPERIMENTS)}")
    exp = EXPERIMENTS[name]
    checked = {}
    for k, v in options.items():
        if k not in exp.options:
            known = ", ".join(exp.options) or "none"
            raise UsageError(f"experiment '{name}' has no option '{k}'; its options: {known}")
        checked[k] = exp.options[k].check(f"{name} {k}", v)
    config = SimConfig(seed=seed, noise=noise)
    log = exp.run(project, loaded, config, **checked)
    log.truth.setdefault("experiment", name)
    log.truth.setdefault("seed", seed)
    log.truth.setdefault("noise", noise)
    log.truth.setdefault("loaded", loaded)
    return log
