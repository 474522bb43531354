"""How far to trust the fitted coefficients: standard errors at the optimum."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from auvid.identify.cost import Cost

__all__ = ["jacobian_covariance", "JACOBIAN_METHOD"]

Array = NDArray[np.float64]
JACOBIAN_METHOD = "Jacobian of channel-normalised residuals at the optimum; assumes white residuals"


def jacobian_covariance(cost: Cost, order: int, p: Array) -> Array | None:
    """Covariance of the coefficients from the Jacobian of the channel-normalised residuals
    at the optimum (its diagonal gives the standard errors).

    Assumes white residuals; coloured residuals (unmodelled dynamics) make them optimistic.
    The third-order model's unmeasured initial state (and a fitted trim) is re-fitted at each
    perturbed point, so it counts as a nuisance parameter.
    """
    y = cost.outputs(order, p)
    if y is None:
        return None
    sd = np.sqrt(np.mean((y - cost.measured) ** 2, axis=1))
    sd = np.where(sd > 0, sd, 1.0)
    cols = []
    for k in range(p.size):
        step = 1e-6 * max(1.0, abs(p[k]))
        hi, lo = p.copy(), p.copy()
        hi[k] += step
        lo[k] -= step
        yh, yl = cost.outputs(order, hi), cost.outputs(order, lo)
        if yh is None or yl is None:
            return None
        cols.append((((yh - yl) / (2 * step)) / sd[:, None]).ravel())
    Jm = np.column_stack(cols)
    try:
        cov = np.linalg.inv(Jm.T @ Jm)
    except np.linalg.LinAlgError:
        return None
    return np.asarray(cov, dtype=float)
