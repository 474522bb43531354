"""How far to trust the fitted coefficients: their covariance at the optimum."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from auvid.identify.cost import Cost
from auvid.identify.search import Differences, fd_jacobian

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


def jacobian_covariance(
    cost: Cost,
    order: int,
    p: Array,
    r: Array | None = None,
    diffs: Differences | None = None,
) -> Array | None:
    """Covariance of the coefficients from the Jacobian of the channel-normalised residuals
    at the optimum (its diagonal gives the standard errors); None when it is singular.
    ``diffs``: the residuals' forward differences at ``p`` if the search formed them there
    (else they are formed here, with steps of 1e-7 relative, as the search's). Where the fin
    can saturate, J is only piecewise smooth (switching times fall on samples): the
    differences are then always formed here, over steps of 1e-6, which stride more of those
    steps (still only a rough figure there).

    Assumes white residuals; coloured residuals (unmodelled dynamics) make it optimistic.
    The third-order model's unmeasured initial state (and a fitted trim) is re-fitted at each
    perturbed point, so it counts as a nuisance parameter.
    """

    def res(xs: list[Array], _: list[int]) -> list[Array | None]:
        return cost.residuals_many(order, xs)

    r = cost.residuals(order, p) if r is None else r
    if r is None:
        return None
    if diffs is None or cost.saturable:
        diffs = fd_jacobian(res, p, r, 1e-6 if cost.saturable else 1e-7)
    if diffs is None:
        return None
    # Jm' Jm of the channel-normalised Jacobian, from the differences' own products (the
    # last of which per channel is |r|^2, n times the channel's mean square)
    M = diffs.products()
    var = M[:, p.size, p.size] / r.shape[1]
    var = np.where(var > 0, var, 1.0)
    JtJ = np.einsum("c,ckl->kl", 1.0 / var, M[:, : p.size, : p.size])
    with np.errstate(all="ignore"):
        try:
            cov = np.linalg.inv(JtJ)
        except np.linalg.LinAlgError:
            return None
    return np.asarray(cov, dtype=float) if np.all(np.isfinite(cov)) else None


BOOTSTRAP_SAMPLES = 100
BOOTSTRAP_METHOD = (
    "moving-block bootstrap of the residuals ({B} refits, blocks of {block} samples, the "
    "Politis-White length): honest when the residuals are coloured"
)


def _politis_white(x: Array) -> float:
    """The optimal block length of a moving-block bootstrap of the series x: Politis and
    White (2004), with the correction of Patton, Politis and White (2009),
    b = (2 G^2 / D)^(1/3) N^(1/3). G and D come from the autocovariances under a flat-top lag
    window, twice as wide as the lag after which the autocorrelation stays insignificant
    (within 2 sqrt(log10 N / N) for K_N lags in a row)."""
    n = x.size
    x = x - x.mean()
    f = np.fft.rfft(x, 2 * n)
    acov = np.fft.irfft(f * np.conj(f))[:n] / n
    if acov[0] <= 0:
        return 1.0
    rho = acov / acov[0]
    kn = max(5, int(math.sqrt(math.log10(n))))
    crit = 2.0 * math.sqrt(math.log10(n) / n)
    m = n // 2
    for k in range(1, n - kn):
        if np.all(np.abs(rho[k : k + kn]) < crit):
            m = k
            break
    M = min(2 * m, n - 1)
    lags = np.abs(np.arange(-M, M + 1))
    t = lags / M if M > 0 else np.zeros(1)
    lam = np.where(t <= 0.5, 1.0, np.where(t <= 1.0, 2.0 * (1.0 - t), 0.0))
    R = acov[lags]
    G = float(np.sum(lam * lags * R))
    g0 = float(np.sum(lam * R))
    D = 4.0 / 3.0 * g0**2
    if D <= 0:
        return 1.0
    return float((2.0 * G**2 / D) ** (1.0 / 3.0) * n ** (1.0 / 3.0))


def block_length(r: Array) -> int:
    """The block length for residuals r (channels x samples): the longest of the channels'
    Politis-White lengths, at least 1 sample and at most N / 4. Blocks must span several
    correlation times: twice the 1/e lag (tried first) left the standard errors of AR(0.8)
    residuals 20 % low."""
    n = r.shape[1]
    best = max((_politis_white(row) for row in r), default=1.0)
    return int(min(max(round(best), 1), max(1, n // 4)))


def resample_blocks(r: Array, block: int, rng: np.random.Generator) -> Array:
    """Residuals (channels x samples) rebuilt from random blocks of ``block`` samples, all
    channels from the same blocks (their cross-correlation is kept)."""
    n = r.shape[1]
    starts = rng.integers(0, n - block + 1, size=-(-n // block))
    idx = (starts[:, None] + np.arange(block)[None, :]).ravel()[:n]
    return r[:, idx]
