"""How far to trust the fitted coefficients: their covariance at the optimum."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from auvid.identify.cost import Cost
from auvid.identify.search import fd_jacobian

__all__ = ["jacobian_covariance", "JACOBIAN_METHOD"]

Array = NDArray[np.float64]
JACOBIAN_METHOD = "Jacobian of channel-normalised residuals at the optimum; assumes white residuals"


def jacobian_covariance(cost: Cost, order: int, p: Array, r: Array | None = None) -> Array | None:
    """Covariance of the coefficients from the Jacobian of the channel-normalised residuals
    at the optimum (its diagonal gives the standard errors); None when it is singular.

    Assumes white residuals; coloured residuals (unmodelled dynamics) make it optimistic.
    The third-order model's unmeasured initial state (and a fitted trim) is re-fitted at each
    perturbed point, so it counts as a nuisance parameter.
    """

    def res(x: Array) -> Array | None:
        return cost.residuals(order, x)

    r = res(p) if r is None else r
    if r is None:
        return None
    jac = fd_jacobian(res, p, r, 1e-6)
    if jac is None:
        return None
    sd = np.sqrt(np.mean(r**2, axis=1))
    sd = np.where(sd > 0, sd, 1.0)
    Jm = (jac / sd[None, :, None]).reshape(p.size, -1)
    with np.errstate(all="ignore"):
        try:
            cov = np.linalg.inv(Jm @ Jm.T)
        except np.linalg.LinAlgError:
            return None
    return np.asarray(cov, dtype=float) if np.all(np.isfinite(cov)) else None
