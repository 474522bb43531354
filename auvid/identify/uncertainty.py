"""How far to trust the fitted coefficients: their covariance at the optimum."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from auvid.identify.cost import Cost
from auvid.identify.search import fd_jacobian

__all__ = [
    "jacobian_covariance",
    "JACOBIAN_METHOD",
    "BOOTSTRAP_METHOD",
    "BOOTSTRAP_SAMPLES",
    "block_length",
    "resample_blocks",
]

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


BOOTSTRAP_SAMPLES = 100
BOOTSTRAP_METHOD = (
    "moving-block bootstrap of the residuals ({B} refits, blocks of {block} samples): honest "
    "when the residuals are coloured"
)


def block_length(r: Array) -> int:
    """A block longer than the residuals' correlation: twice the lag where the slowest
    channel's autocorrelation first falls below 1/e, at least N^(1/3), at most N / 10."""
    n = r.shape[1]
    lo, hi = max(1, round(n ** (1 / 3))), max(1, n // 10)
    lag = 1
    for row in r:
        x = row - row.mean()
        f = np.fft.rfft(x, 2 * n)
        acf = np.fft.irfft(f * np.conj(f))[:n]
        if acf[0] <= 0:
            continue
        below = np.flatnonzero(acf / acf[0] < 1 / np.e)
        lag = max(lag, int(below[0]) if below.size else n)
    return int(min(max(2 * lag, lo), hi))


def resample_blocks(r: Array, block: int, rng: np.random.Generator) -> Array:
    """Residuals (channels x samples) rebuilt from random blocks of ``block`` samples, all
    channels from the same blocks (their cross-correlation is kept)."""
    n = r.shape[1]
    starts = rng.integers(0, n - block + 1, size=-(-n // block))
    idx = (starts[:, None] + np.arange(block)[None, :]).ravel()[:n]
    return r[:, idx]
