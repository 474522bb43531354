"""Small dense linear algebra in numpy alone: the matrix exponential and the Lyapunov
equation for the few-state systems of a pitch axis.

scipy.linalg has both, but importing it costs 0.1-0.2 s (it pulls in much of numpy on the
way), which ``auvid fit`` would pay on every run for matrices of size 6 at most. These follow
the standard algorithms and are tested against scipy's.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["expm", "solve_lyapunov", "balance"]

Array = NDArray[np.float64]

# Pade coefficients b_k of degree m and the 1-norm bounds theta_m within which each is
# accurate to double precision: Higham (2005), "The scaling and squaring method for the
# matrix exponential revisited", Table 2.3 and (10.37); scipy's expm makes the same choice.
_PADE = {
    3: (120.0, 60.0, 12.0, 1.0),
    5: (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0),
    7: (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0),
    9: (
        17643225600.0,
        8821612800.0,
        2075673600.0,
        302702400.0,
        30270240.0,
        2162160.0,
        110880.0,
        3960.0,
        90.0,
        1.0,
    ),
}
_THETA = {
    3: 1.495585217958292e-2,
    5: 2.539398330063230e-1,
    7: 9.504178996162932e-1,
    9: 2.097847961257068,
}
_B13 = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)
_THETA13 = 5.371920351148152


def expm(A: Array) -> Array:
    """e^A by Higham's (2005) algorithm: the lowest Pade degree (3, 5, 7, 9) whose bound
    holds for the 1-norm of A, else Pade(13) on A scaled by 2^-s and squared s times.
    Accurate to rounding for the matrices here (checked against scipy.linalg.expm). A batch
    (leading axes) is computed together, at the degree and scaling its largest norm needs."""
    A = np.asarray(A, dtype=float)
    n = A.shape[-1]
    ident = np.eye(n)
    norm = float(np.abs(A).sum(axis=-2).max()) if A.size else 0.0
    for m, b in _PADE.items():
        if norm <= _THETA[m]:
            powers = [ident, A @ A]
            while len(powers) <= m // 2:
                powers.append(powers[-1] @ powers[1])
            U = A @ sum(b[2 * k + 1] * powers[k] for k in range(m // 2 + 1))
            V = sum(b[2 * k] * powers[k] for k in range(m // 2 + 1))
            return np.asarray(np.linalg.solve(V - U, V + U), dtype=float)
    s = max(0, math.ceil(math.log2(norm / _THETA13))) if norm > _THETA13 else 0
    A = A / 2.0**s
    b = _B13
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (
        A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2)
        + b[7] * A6
        + b[5] * A4
        + b[3] * A2
        + b[1] * ident
    )
    V = (
        A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2)
        + b[6] * A6
        + b[4] * A4
        + b[2] * A2
        + b[0] * ident
    )
    E = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        E = E @ E
    return np.asarray(E, dtype=float)


def solve_lyapunov(A: Array, Q: Array) -> Array:
    """X with A X + X A' = Q, by the Kronecker form (I (x) A + A (x) I) vec X = vec Q: for
    the n <= 10 states here a dense solve of n^2 unknowns is both exact and quick."""
    n = A.shape[0]
    ident = np.eye(n)
    K = np.kron(ident, A) + np.kron(A, ident)
    x = np.linalg.solve(K, np.asarray(Q, dtype=float).reshape(-1, order="F"))
    X = x.reshape(n, n, order="F")
    return np.asarray(0.5 * (X + X.T), dtype=float)


def balance(A: Array, iterations: int = 20) -> Array:
    """Diagonal scaling d (powers of 2) with D^-1 A D balanced: each state's row and column
    of off-diagonal entries of similar size (Parlett and Reinsch), which conditions the
    Gramian of a model whose states span decades."""
    n = A.shape[0]
    d = np.ones(n)
    M = np.array(A, dtype=float)
    for _ in range(iterations):
        done = True
        for i in range(n):
            c = float(np.abs(M[:, i]).sum() - abs(M[i, i]))
            r = float(np.abs(M[i, :]).sum() - abs(M[i, i]))
            if c == 0.0 or r == 0.0:
                continue
            f = 2.0 ** round(0.5 * math.log2(r / c))
            if f != 1.0 and (c * f + r / f) < 0.95 * (c + r):
                M[:, i] *= f
                M[i, :] /= f
                d[i] *= f
                done = False
        if done:
            break
    return d
