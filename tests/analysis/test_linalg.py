"""The numpy matrix exponential and Lyapunov solver against scipy's (the fit path avoids
importing scipy.linalg: 0.1-0.2 s on every run), and auvid's median against numpy's."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

from auvid.linalg import balance, expm, solve_lyapunov


def test_expm_agrees_with_scipy_over_every_pade_degree():
    """Random matrices of size 1 to 6 with norms from 1e-4 to 300 (every Pade degree and up
    to 7 squarings): relative 1e-10 of the largest entry (scipy's own accuracy is ~1e-13;
    squaring amplifies both)."""
    rng = np.random.default_rng(0)
    for _ in range(600):
        n = int(rng.integers(1, 7))
        A = rng.standard_normal((n, n)) * 10 ** rng.uniform(-4, 2)
        E, R = expm(A), scipy.linalg.expm(A)
        assert_allclose(E, R, rtol=0, atol=1e-10 * np.abs(R).max())


def test_lyapunov_and_balance():
    rng = np.random.default_rng(1)
    for _ in range(100):
        n = int(rng.integers(1, 7))
        A = rng.standard_normal((n, n)) - 3 * n * np.eye(n)  # stable
        Q = rng.standard_normal((n, n))
        Q = Q @ Q.T
        X = solve_lyapunov(A, Q)
        assert_allclose(A @ X + X @ A.T, Q, rtol=0, atol=1e-10 * np.abs(Q).max())
        assert_allclose(X, scipy.linalg.solve_continuous_lyapunov(A, Q), rtol=1e-9, atol=1e-12)
    # a companion matrix whose states span twelve decades is brought to similar scales
    A = np.array([[-1e-9, -5e-12], [1.0, 0.0]])
    d = balance(A)
    B = A * d[None, :] / d[:, None]
    assert abs(np.log10(abs(B[0, 1]) / abs(B[1, 0]))) < abs(np.log10(abs(A[0, 1]) / abs(A[1, 0])))


@pytest.mark.parametrize("n", [1, 2, 3, 8, 9001, 9000])
def test_median_is_numpys(n):
    """auvid's median (one partial sort, no numpy.ma) equals numpy's exactly, for odd and
    even counts, with ties and on sorted input."""
    from auvid.numeric import median

    rng = np.random.default_rng(n)
    for x in (rng.normal(size=n), np.round(rng.normal(size=n), 1), np.arange(float(n))):
        assert median(x) == float(np.median(x))
