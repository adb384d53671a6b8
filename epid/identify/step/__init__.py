"""Fit the pressure lag K_p / (T_p s + 1) with a dead time to a step log (Eq. 8, Figures 1a, 7).

Pure core: arrays in, frozen result dataclasses out. No files, no printing, no scipy.

Model
-----
The logged command ``u`` is held between samples (zero-order hold) and delayed by the dead
time ``theta >= 0``. Optionally a play (backlash) operator of width ``w`` is applied first,
``z = play_w(u)`` (the E/P valve's hysteresis, :mod:`epid.valve`); with ``w = 0``,
``z = u``. The output is::

    y(t) = y0 + K * x(t),      T x'(t) + x(t) = z(t - theta) - z_rest      x(t_0) = 0

so ``y0`` is the initial output level (estimated, not taken from the first sample, unless
given) and ``K`` the incremental gain dy/dz (K_p in Pa/V for pressure logs; output units
per input unit for other logs). The plant is assumed to be at rest at the start of the
log, at the command ``z_rest`` (the first sample's, or the level given as ``u_before``
when the log starts at a step). ``x`` is computed exactly at the sample times, never by
differentiating data (:mod:`.response`).

Modules
-------
- :mod:`.response`: the exact responses (uniform ZOH recursion, event sums, block means);
- :mod:`.detection`: steps, reversals, levels outside the linear range, PRBS-like inputs,
  a saturated sensor, a start not at rest;
- :mod:`.varpro`: the one solver (variable projection over T and theta);
- :mod:`.uncertainty`: covariance (white or batch means) and fit %;
- :mod:`.residuals`: the residuals' autocorrelation and whiteness verdict (MATLAB
  ``resid``), and the fit % on a log not fitted (``compare``, ``fit-step --validate``);
- :mod:`.fit`: :func:`fit_step`, the front: the joint fit and each step's own fit, over
  :class:`.options.FitStepOptions`; its steps: :mod:`.inputs` (the input checks, the steps
  fitted), :mod:`.joint` (the design), :mod:`.solve` (the bounds and the search),
  :mod:`.estimates` (the estimates and their intervals) and :mod:`.judge` (bounds,
  significance, settling, drift, reversals);
- :mod:`.result`: :class:`StepFit`, :class:`StepFitResult`;
- :mod:`.order`: the median and the distinct values (numpy's, without importing numpy.ma).

Estimator
---------
Least squares on the samples. For fixed (T, theta) the model is linear in (y0, K, K w, the
free levels), solved by linear least squares (variable projection), so only T and theta
are searched: (1) a profile grid over log T (T_s/4 .. 5 times the longest hold) and theta
(0 .. half the data after the first step) on block means of the data (a few thousand
blocks), (2) Levenberg-Marquardt on those block means, then on finer block means (block
length <= T/20), (3) on all samples with the exact model, which also gives the Jacobian
(logs longer than 200,000 samples: on block means of T/100, whose model error is ~1e-5 of
the response's curvature; fit % and RMS always use every sample). Long uniform logs with
few command changes (at least 50,000 samples, at most 64 changes) are fitted on exact
block means of the response (:func:`.response.x_blocks`), no recursion over all samples.

What fit-step assumes (the decisions)
-------------------------------------
- **The valve's play.** In a staircase that reverses, the first step after a reversal
  moves the valve's internal state by ``|du| - w`` only. When the log has a reversal and
  ``estimate_play`` is set (a valve log), ``w`` is estimated from the data (``K w`` is a
  linear coefficient of the joint model), reported with its interval, and compared with
  the project's width. Without a reversal the play has no effect on a monotone staircase
  (the first step is taken as a full step: the command approached its first level from
  the direction of the first step), so the result does not depend on a width.
- **The linear range.** A step to a level outside the valve's linear range (the project's
  ``u_lo``/``u_hi`` when identified, or a plateau of the settled output) is flagged and its
  level is left out of the joint fit: its samples are not fitted and its level is free.
- Each step's own fit uses the raw command step: its ``K_p`` is the apparent gain of that
  step (reversal steps are flagged and carry ``du_effective``).
- Per-step fits use the data from half way through the previous level to the next step;
  the joint model of all other steps is subtracted and a free level fitted.
- Intervals: :mod:`.uncertainty`.
"""

from epid.identify.step.detection import Step, find_steps
from epid.identify.step.fit import MIN_SETTLE_TP, fit_step, predict
from epid.identify.step.options import FitStepOptions
from epid.identify.step.response import play, step_model
from epid.identify.step.result import StepFit, StepFitResult

__all__ = [
    "MIN_SETTLE_TP",
    "FitStepOptions",
    "Step",
    "StepFit",
    "StepFitResult",
    "find_steps",
    "fit_step",
    "play",
    "predict",
    "step_model",
]
