"""The L2 distance (40) between pitch models, computed exactly from state space.

||P||_L2 = sqrt((1/pi) int_0^inf |P(jw)|^2 dw) is the H2 norm for a stable P and is finite for
any strictly proper P without poles on the imaginary axis: the stable and anti-stable parts
are orthogonal in L2, so ||P||^2 = ||P_stable||^2 + ||P_antistable(-s)||^2, each from a
Lyapunov equation (controllability Gramian). No frequency sums.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from auvid.models import StateSpaceMatrices

__all__ = ["L2Distance", "l2_norm", "l2_distance", "l2_report"]

Array = NDArray[np.float64]


class _HasStateSpace(Protocol):
    def state_space(self) -> StateSpaceMatrices: ...


def _theta_channel(model: _HasStateSpace) -> tuple[Array, Array, Array]:
    """(A, B, c) of delta -> theta; theta is the last output of every auvid model."""
    ss = model.state_space()
    return ss.A, ss.B, ss.C[-1:, :]


def _h2_stable(A: Array, B: Array, C: Array) -> float:
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return float(max(np.trace(C @ P @ C.T), 0.0))


def _l2_squared(A: Array, B: Array, C: Array) -> float:
    n = A.shape[0]
    if n == 0:
        return 0.0
    eig = np.linalg.eigvals(A)
    scale = max(1.0, float(np.max(np.abs(eig))))
    if np.any(np.abs(eig.real) <= 1e-12 * scale):
        return float("inf")
    if np.all(eig.real < 0):
        return _h2_stable(A, B, C)
    # Order the Schur form stable-first, then decouple the blocks with a Sylvester equation.
    T, Z, k = scipy.linalg.schur(A, output="real", sort="lhp")
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X = scipy.linalg.solve_sylvester(T11, -T22, -T12)
    W_inv = np.block([[np.eye(k), -X], [np.zeros((n - k, k)), np.eye(n - k)]])
    W = np.block([[np.eye(k), X], [np.zeros((n - k, k)), np.eye(n - k)]])
    Bt = W_inv @ Z.T @ B
    Ct = C @ Z @ W
    total = 0.0
    if k > 0:
        total += _h2_stable(T11, Bt[:k], Ct[:, :k])
    total += _h2_stable(-T22, Bt[k:], Ct[:, k:])
    return total


def l2_norm(model: _HasStateSpace) -> float:
    """||G||_L2 of delta -> theta (40); inf when G has a pole on the imaginary axis."""
    A, B, C = _theta_channel(model)
    return float(np.sqrt(_l2_squared(A, B, C)))


def l2_distance(m1: _HasStateSpace, m2: _HasStateSpace) -> float:
    """Delta(G1, G2) = ||G1 - G2||_L2 (40), from the parallel connection of the two models."""
    A1, B1, C1 = _theta_channel(m1)
    A2, B2, C2 = _theta_channel(m2)
    A = scipy.linalg.block_diag(A1, A2)
    B = np.vstack([B1, B2])
    C = np.hstack([C1, -C2])
    return float(np.sqrt(_l2_squared(A, B, C)))


@dataclass(frozen=True)
class L2Distance:
    """||G0||, ||G3|| and Delta(G0, G3); inf is written as null in JSON."""

    G0: float
    G3: float
    delta: float

    def to_dict(self) -> dict[str, float | None]:
        return {k: (v if np.isfinite(v) else None) for k, v in vars(self).items()}


def l2_report(g0: _HasStateSpace, g3: _HasStateSpace) -> L2Distance:
    return L2Distance(G0=l2_norm(g0), G3=l2_norm(g3), delta=l2_distance(g0, g3))
