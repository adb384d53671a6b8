r"""Breakaway (static) friction from a ramp log: the paper's Figure 5 made repeatable.

One valve's command ramps slowly while the other is held and the piston rests. The
pressure difference grows until the applied force exceeds the static friction and the
piston breaks away. At that instant (the piston still at rest, Eq. 1 with ``a = 0``)

    F_s = A (p_A - p_B)            (valve A drives, direction +1)
    F_s = A (p_B - p_A)            (valve B drives, direction -1)

so ``F_s`` is reported as a positive force, with the direction beside it; the command of
the active valve at that instant is ``u_co``.

Motion onset
------------
The position is noisy (potentiometer noise) and quantised (12 bit: one count is
``1/(K_m K_AD)`` = 0.244 mm at 20 V/m), so the first sample over a threshold is late by an
unknown amount and easily fooled by one noisy count. Instead:

1. *Resting band*: in a window where the piston rests, ``x_rest`` is the median and the
   band half-width is ``h = 4 sigma_x + q`` (``sigma_x`` the residual standard deviation of a
   line through the window, ``q`` the quantisation step).
2. *Detection*: a sample outside the band counts only if the position then keeps going the
   same way: it reaches ``3 h`` from rest within ``confirm`` seconds without re-entering
   the band.
3. *Trace back*: a change-point fit of the position around the detection,

       x(t) = c                                   t <= t_0
       x(t) = c + b (t - t_0) + a (t - t_0)^2      t >  t_0

   by linear least squares in (c, b, a) for every ``t_0`` on a grid of a tenth of a sample,
   keeping the ``t_0`` of least squared error. Its standard deviation comes from the
   profile of the squared error (the ``t_0`` where it grows by one residual variance).

At ``t_0`` a straight line through ``A (p_A - p_B)`` over the last ``force_window`` seconds
of rest gives the force (the valve's chatter averages out); its uncertainty combines the
line's standard error with the force's slope times the onset's standard deviation::

    sigma_F = sqrt(se_F^2 + (dF/dt * sigma_t)^2),   sigma_u = du/dt * sigma_t

A log with ramps in both directions (or several ramps) gives one event per ramp: after an
event the search waits until the piston rests again, and a new event counts only when the
active valve's ramp started after the previous event.

Static-equivalent offset
------------------------
The command in the log leads the chamber pressure by the valve's lag (about ``rate * T_p``
on a ramp) and the force also depends on the pressure held in the other chamber. The
static equivalent ``u_static`` is the steady command whose pressure on the valve's rising
static curve equals ``F_s / A`` with the opposite chamber vented:
``Curve.inverse_rising(F_s / A)``. That is what a controller that vents the passive valve
and acts quasi-statically near rest needs (see ``epid breakaway --help``).

Bad input raises :class:`~epid.errors.DataError` (no motion, motion from the first sample,
piston at an end stop, both valves ramping at once, a stuck transducer); a ramp too fast
for the valve lag gives an :class:`~epid.errors.EpidWarning`.

Stuck transducer
----------------
A chamber's transducer that does not move while its valve's command ramps (stuck, not
powered, the wrong A/D channel) leaves the force to the other chamber alone: issue 23's
log with ``up_A`` frozen gave F_s = 0.17 N and only a warning about the direction of x.
So for each valve whose command and chamber pressure are both logged, the pressure's rise
from the lowest tenth of the command's range to its highest (medians) is compared with
the rise the valve's static curve gives over that range: under :data:`STUCK_SHARE` (a
quarter) of it is a :class:`~epid.errors.DataError` naming the column (the result would be
wrong whatever is saved). The check is made only when the curve says the command should
raise the pressure by :data:`STUCK_MIN_RISE` (50 kPa, 18 sigma of a single reading) or
more, and not without a curve (a force sensor's log). The share was chosen on
``data/ramp.csv`` (both chambers rise by 0.89 of the curve's 0.206 MPa; frozen: 0), and
validated on ``data/ramp_loaded.csv`` (0.90 and 0.89 of 0.293 MPa), on the first 25
validation rigs of :mod:`epid.sim.rigs` unloaded and loaded (0.82 to 0.92 of their own
curve's rise; 0.62 to 1.14 of the paper's default curve, as before ``epid hysteresis
--save``), on simulated ramps of other seeds and rates, on a frozen chamber B and on a
transducer that reads only its noise (both flagged). The rise falls short of the curve's
by the valve's play (half the loop width on the rising branch).
"""

from __future__ import annotations

from epid.identify.breakaway.find import find_breakaways
from epid.identify.breakaway.result import Breakaway, BreakawayEvent
from epid.identify.breakaway.settings import (
    CONFIRM,
    END_MARGIN,
    FORCE_WINDOW,
    LAG_WARN,
    RATE_WINDOW,
    REST_WINDOW,
    RISING_RATE,
    STUCK_MIN_RISE,
    STUCK_SHARE,
)  # fmt: skip

__all__ = [
    "find_breakaways",
    "Breakaway",
    "BreakawayEvent",
    "CONFIRM",
    "END_MARGIN",
    "FORCE_WINDOW",
    "LAG_WARN",
    "RATE_WINDOW",
    "REST_WINDOW",
    "RISING_RATE",
    "STUCK_MIN_RISE",
    "STUCK_SHARE",
]
