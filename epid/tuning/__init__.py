"""Tuning of the I-PD position controller by the damping optimum (paper, Eq. 10-16).

One concern a module:

- :mod:`epid.tuning.design`: the plant of Eq. 11 and the damping optimum, Eq. 13-16;
- :mod:`epid.tuning.sampled`: the discrete law at T, the sampled loop, its poles and step;
- :mod:`epid.tuning.metrics`: step-response metrics (the tuner's and the simulator's);
- :mod:`epid.tuning.loops`: the open loops (the ZOH plant with the dead time, L(s), L(z));
- :mod:`epid.tuning.margins`: the stability margins, continuous and sampled;
- :mod:`epid.tuning.tuner`: :func:`tune`, one design and its checks;
- :mod:`epid.tuning.robust`: the fastest damping optimum that keeps its margins with the
  dead time (:func:`robust_ratios`);
- :mod:`epid.tuning.designs`: the paper's, the robust and a chosen design side by side,
  and the one exported (:func:`tune_designs`, :func:`default_design`).

The names below are re-exported so ``from epid.tuning import tune`` keeps working.
"""

from __future__ import annotations

from epid.tuning.design import (
    PAPER_GAINS,
    PAPER_RATIOS,
    PlantModel,
    characteristic_ratios,
    closed_loop_polynomial,
    d4_by_eq16,
    damping_optimum_gains,
    damping_optimum_pid,
    damping_optimum_polynomial,
    mass_fitting_gains,
    plant_from_project,
    plant_model,
)
from epid.tuning.designs import DESIGNS, Designs, default_design, tune_designs
from epid.tuning.metrics import StepMetrics, step_metrics
from epid.tuning.robust import Requirements, RobustSearch, robust_ratios
from epid.tuning.sampled import (
    DERIVATIVE_FILTER_N,
    STEP_POINTS,
    DiscreteIPD,
    discrete_ipd,
    sampled_loop,
    sampled_poles,
)
from epid.tuning.tuner import MIN_TE_OVER_T, Tuning, linear_responses, tune

__all__ = [
    "DESIGNS",
    "Designs",
    "Requirements",
    "RobustSearch",
    "default_design",
    "robust_ratios",
    "tune_designs",
    "DERIVATIVE_FILTER_N",
    "MIN_TE_OVER_T",
    "PAPER_GAINS",
    "PAPER_RATIOS",
    "STEP_POINTS",
    "DiscreteIPD",
    "PlantModel",
    "StepMetrics",
    "Tuning",
    "characteristic_ratios",
    "closed_loop_polynomial",
    "d4_by_eq16",
    "damping_optimum_gains",
    "damping_optimum_pid",
    "damping_optimum_polynomial",
    "discrete_ipd",
    "linear_responses",
    "mass_fitting_gains",
    "plant_from_project",
    "plant_model",
    "sampled_loop",
    "sampled_poles",
    "step_metrics",
    "tune",
]
