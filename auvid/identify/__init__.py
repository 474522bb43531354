"""Identification by closed-loop simulation: second- and third-order pitch models from logs.

* :mod:`~auvid.identify.cost`: the cost J (32)/(33) of a candidate, simulated exactly;
* :mod:`~auvid.identify.search`: Levenberg-Marquardt in lockstep over many starts, and the
  paper's multi-start Nelder-Mead;
* :mod:`~auvid.identify.differences`: their finite-difference Jacobians;
* :mod:`~auvid.identify.starts`: starting estimates (equation error, an extra mode);
* :mod:`~auvid.identify.uncertainty`: standard errors of the coefficients;
* :mod:`~auvid.identify.result`: the fits, verdict, flags and hold-out validation;
* :mod:`~auvid.identify.estimate`: the identification that ties them together.
"""

from auvid.identify.cost import CostFunction, JointCost
from auvid.identify.estimate import (
    MIN_DURATION_S,
    MIN_LOG_S,
    fit_logs,
    fit_second_order,
    fit_third_order,
)
from auvid.identify.result import (
    CANCELLATION,
    REL_DELTA_SUFFICES,
    REL_DJ_NEGLIGIBLE,
    FitResult,
    Flag,
    HoldoutScore,
    ModelFit,
    Validation,
)

__all__ = [
    "CostFunction",
    "JointCost",
    "MIN_DURATION_S",
    "MIN_LOG_S",
    "fit_logs",
    "fit_second_order",
    "fit_third_order",
    "FitResult",
    "ModelFit",
    "Flag",
    "HoldoutScore",
    "Validation",
    "REL_DELTA_SUFFICES",
    "REL_DJ_NEGLIGIBLE",
    "CANCELLATION",
]
