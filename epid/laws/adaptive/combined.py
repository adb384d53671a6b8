r"""The combined law: the damping-optimum I-PD drives a long move, the adaptive law ends it.

The user's workflow is the paper's: identify, tune by the damping optimum (``epid tune
--save`` writes ``[controller.unloaded|loaded]`` K_R, T_1, T_D), export. The adaptive law
(:mod:`epid.laws.adaptive.law`) ignores those gains; this law runs them where they help
most, the long move, and keeps the adaptive law's jumps, brake guard and HOLD for the end,
where a linear law hunts in the stick-slip (README, "Known differences").

MOVE. From rest, a move longer than ``d_move`` starts with the I-PD of the paper's Figure 4
(:mod:`epid.tuning`, "discrete time": set point on the integral only, the derivative
filtered on the measurement, anti-windup by conditional integration) whose command u [V]
is a force demand through the linear model of Eq. 11, F = A K_p u (K_p: ``[pressure]
K_p``), made by the adaptive law's force allocation around its bias pressure (static set
pressures: the design's plant has the lag T_p in it). Its integral starts at the jump's
preload F_pre = F_s (1 - gap) - gap_abs toward the target (bumpless: P and D start at 0),
so the drive breaks away at once instead of winding up to F_s. |F| is limited to the
valves' full drive F_max, and u to F_max / (A K_p) (the anti-windup span). Each sample the
brake guard of the adaptive law's SUS predicts the stop of a brake issued now (safety
``mv_safety``); MOVE brakes (MBRK: deadbeat toward -F_b until at rest) where the
prediction reaches the target, where the piston has passed the target by ``mv_allow``,
or where the reference changed. A MOVE that brings the piston to rest after it moved
(2 counts) also ends. Then the adaptive law decides (HOLD or a jump from its learned
table); no second MOVE for the same reference.

Why a force demand: the valves' static curve, the bias pressure and the play are the
adaptive law's model already; the I-PD's volts become the pressure difference K_p u that
the paper's design assumes, without the one-valve-at-a-time switching of the paper's law.

Constants chosen on the rig family's DESIGN seeds 0-49 (the Python reference on each rig
identified from its own logs, `bench/proto_combined.py`, gains of the robust damping
optimum): ``mv_safety`` 1.5 (2.0: within a count 52.6 / 49.4 % against 56.2 / 52.0 %
unloaded / loaded, quiet holds 98.8 / 99.2 % against 99.2 / 99.8 %), ``mv_allow`` 0 (the
jumps' allowance of 0.5 mm let 42 of 500 unloaded moves overshoot by more than 1 mm);
``d_move`` 20 mm was set, not searched (five times the adaptive law's ``D_big``). The
VALIDATION seeds 1000-1099 judge them (README, "Controller laws"); none was chosen there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.errors import UsageError
from epid.laws.adaptive.params import AdaptiveParams

if TYPE_CHECKING:
    from epid.params import Project

f32 = np.float32

__all__ = ["CombinedParams", "move_gains"]


def move_gains(project: Project, loaded: bool) -> tuple[float, float, float]:
    """(K_R [V/V], T_1 [s], T_D [s]) the MOVE stage runs: the project's
    ``[controller.unloaded|loaded]`` (what ``epid tune --save`` writes, what the paper's law
    reads). The one place the combined law takes its gains from."""
    c = project.controller(loaded)
    return float(c.K_R), float(c.T_1), float(c.T_D)


@dataclass(frozen=True)
class CombinedParams(AdaptiveParams):
    """The adaptive law's parameters plus the I-PD of the MOVE stage (SI).

    K_R [V/V], T_1, T_D [s]: the damping-optimum gains (``[controller.*]``); N: the
    derivative filter ratio (:data:`epid.tuning.DERIVATIVE_FILTER_N`); K_p [Pa/V]: Eq. 11's
    pressure gain (``[pressure] K_p``); d_move [m]: moves longer than this start with MOVE;
    mv_safety: the brake guard's safety in MOVE; mv_allow [m]: MOVE brakes once the piston
    is this far beyond the target.
    """

    K_R: float = 10.45
    T_1: float = 0.138
    T_D: float = 0.043
    N: float = 20.0
    K_p: float = 2.0e5
    law: str = "combined"
    # chosen on DESIGN seeds 0-49, checked on 50-99 (module docstring)
    d_move: float = 20e-3
    mv_safety: float = 1.5
    mv_allow: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("K_R", "T_1", "N", "K_p", "d_move"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise UsageError(f"combined law: {name} = {v!r} must be positive")
        if not (math.isfinite(self.T_D) and self.T_D >= 0):
            raise UsageError(f"combined law: T_D = {self.T_D!r} must be zero or positive")

    @classmethod
    def from_project(cls, project: Project, loaded: bool, prior: Sequence[float] | None = None,
                     **overrides: Any) -> CombinedParams:  # fmt: skip
        """The adaptive law's parameters for ``project`` and the MOVE stage's gains
        (:func:`move_gains`) and K_p; ``overrides`` replace any field."""
        from epid.tuning import DERIVATIVE_FILTER_N

        K_R, T_1, T_D = move_gains(project, loaded)
        values: dict[str, Any] = dict(K_R=K_R, T_1=T_1, T_D=T_D, N=DERIVATIVE_FILTER_N,
                                      K_p=project.pressure.K_p)  # fmt: skip
        values.update(overrides)
        p = super().from_project(project, loaded, prior=prior, **values)
        assert isinstance(p, CombinedParams)
        return p

    def float32_constants(self) -> dict[str, Any]:
        """The adaptive law's constants and the MOVE stage's (``move`` marks them)."""
        from epid.tuning import discrete_ipd

        k = super().float32_constants()
        d = discrete_ipd(self.K_R, self.T_1, self.T_D, self.T, self.N)
        F_u = self.A * self.K_p
        k.update(
            move=1,
            K_R=f32(d.K_R),
            T_1=f32(self.T_1),  # the design's, for the record (the step uses c_i, a_d, c_d)
            T_D=f32(self.T_D),
            c_i=f32(d.c_i),
            a_d=f32(d.a_d),
            c_d=f32(d.c_d),
            inv_K_AD=f32(1.0 / self.K_AD),
            K_m=f32(self.K_m),
            F_u=f32(F_u),
            u_span=f32(self.F_max / F_u),
            u_pre=f32(self.F_pre / F_u),
            d_move=f32(self.d_move),
            mv_safety=f32(self.mv_safety),
            mv_allow=f32(self.mv_allow),
        )
        return k
