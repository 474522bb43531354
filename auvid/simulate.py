"""The closed loop of Figure 9, simulated fast and exactly.

A pitch model (outputs q, theta) under the flight controller

    delta = -(kp (theta - theta_r) + kd q + ki xi),   xi' = theta - theta_r

is one linear system from theta_r to [theta, q, delta]. The logged theta_r is held constant
between samples (zero-order hold), so the exact discretisation expm([[A, B], [0, 0]] h) gives
the sampled response without approximation. The recursion runs as one all-pole
``scipy.signal.lfilter`` pass in C, and the outputs are a short FIR (a matrix product) over
its result; the initial state enters as the filter's initial history. That is what makes a
cost evaluation on a 9000-sample log take tens of microseconds.

Open-loop logs (``closed_loop=False``): the logged delta drives the model and the outputs are
[theta, q]. With fin limits the loop is not linear; :func:`simulate_saturated` steps it with
the controller sampled at the log rate.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.models import StateSpaceMatrices

__all__ = [
    "Controller",
    "ClosedLoop",
    "closed_loop",
    "simulate_linear",
    "simulate_saturated",
    "simulate",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Controller:
    """The controller that flew: kp (rad/rad), kd (s), ki (1/s); fin limit in rad or None."""

    kp: float = 0.0
    kd: float = 0.0
    ki: float = 0.0
    closed_loop: bool = True
    fin_limit_rad: float | None = None


@dataclass(frozen=True)
class ClosedLoop:
    """z' = A z + B u, y = C z + D u with u = theta_r (closed loop) or delta (open loop).

    Outputs y are [theta, q, delta] closed loop and [theta, q] open loop; z is the plant state
    followed by the integrator state when ki != 0.
    """

    A: Array
    B: Array
    C: Array
    D: Array


def closed_loop(plant: StateSpaceMatrices, ctl: Controller) -> ClosedLoop:
    """Close the loop of Figure 9 around ``plant`` (outputs [q, theta])."""
    Ap, Bp = plant.A, plant.B
    cq, cth = plant.C[0:1], plant.C[1:2]
    if not ctl.closed_loop:
        return ClosedLoop(Ap, Bp, np.vstack([cth, cq]), np.zeros((2, 1)))
    k = -ctl.kp * cth - ctl.kd * cq  # delta = k x + kp theta_r - ki xi
    n = Ap.shape[0]
    if ctl.ki == 0.0:
        A = Ap + Bp @ k
        B = Bp * ctl.kp
        C = np.vstack([cth, cq, k])
        D = np.array([[0.0], [0.0], [ctl.kp]])
        return ClosedLoop(A, B, C, D)
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = Ap + Bp @ k
    A[:n, n:] = -ctl.ki * Bp
    A[n, :n] = cth
    B = np.vstack([Bp * ctl.kp, [[-1.0]]])
    C = np.zeros((3, n + 1))
    C[0, :n], C[1, :n], C[2, :n], C[2, n] = cth, cq, k, -ctl.ki
    D = np.array([[0.0], [0.0], [ctl.kp]])
    return ClosedLoop(A, B, C, D)


@functools.cache
def _lfilter() -> Callable[..., Any]:
    """scipy.signal.lfilter, imported once: scipy.signal costs ~0.5 s to import (kept off the
    paths that never simulate), and a function-level ``from scipy.signal import`` would pay
    scipy's lazy-module lookup, ~0.5 ms, on every cost evaluation."""
    from scipy.signal import lfilter

    return lfilter


def expm_small(M: Array) -> Array:
    """exp(M) for the small matrices of a sampled pitch loop: scaling and squaring with a
    degree-14 Taylor polynomial (Horner).

    With ||M / 2^s||_1 <= 1/2 the truncation error is below 0.5^15 / 15! ~ 2e-17, so the result
    matches scipy.linalg.expm to rounding; it avoids that function's per-call overhead, which
    dominates for a 4 x 4 matrix evaluated thousands of times in a fit.
    """
    norm = float(np.max(np.sum(np.abs(M), axis=0)))
    s = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    X = M / (2.0**s)
    eye = np.eye(M.shape[0])
    E = eye + X / 14.0
    for k in range(13, 0, -1):
        E = eye + (X @ E) / k
    for _ in range(s):
        E = E @ E
    return E


def _discretise(A: Array, B: Array, h: float) -> tuple[Array, Array]:
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = expm_small(M)
    return E[:n, :n], E[:n, n:]


def _poly_from_roots(roots: NDArray[np.complex128]) -> Array:
    """Monic polynomial with these roots (a conjugate-closed set), real coefficients."""
    c = [1.0 + 0j]
    for r in roots:
        c = [a - r * b for a, b in zip([*c, 0j], [0j, *c], strict=True)]
    return np.array([v.real for v in c])


def simulate_linear(
    sys: ClosedLoop, u: Array, x0: Array, h: float, free: Array | None = None
) -> Array | None:
    """Outputs (p x N) at the sample times for input ``u`` (N, held) from state ``x0``.

    With ``free`` (k x n states), also the free responses (zero input) from each of those
    initial states, in the same pass: the result is then (1 + k) x p x N. A fit uses them to
    estimate unmeasured initial states by least squares.

    Returns None when the system is unstable or the initial state cannot be represented (a
    numerically uncontrollable candidate): a fit gives such candidates an infinite cost.
    """
    eig = np.linalg.eigvals(sys.A)
    if not np.all(eig.real < 0):
        return None
    Ad, Bd = _discretise(sys.A, sys.B, h)
    n = Ad.shape[0]
    den = _poly_from_roots(np.exp(eig * h))  # the poles of Ad are exp(lambda h)
    # Controllability matrix [Bd, Ad Bd, ...] and Markov parameters of every output.
    ctrb = np.empty((n, n))
    v = Bd[:, 0]
    for k in range(n):
        ctrb[:, k] = v
        v = Ad @ v
    markov = np.hstack([sys.D, sys.C @ ctrb])  # p x (n + 1): h0 = D, hk = C Ad^(k-1) Bd
    num = np.zeros_like(markov)
    for m in range(n + 1):  # num = den * H, truncated at degree n in z^-1
        num[:, m] = markov[:, : m + 1] @ den[m::-1]
    # Initial states -> histories w[-1..-n] of the all-pole filter (the canonical form's
    # state): x = ctrb ctrb_canon^-1 xi, since both forms have the same transfer function.
    g = np.zeros(n)  # impulse response of 1/den
    g[0] = 1.0
    for k in range(1, n):
        g[k] = -den[1 : k + 1] @ g[k - 1 :: -1]
    ctrb_canon = np.zeros((n, n))
    for i in range(n):
        ctrb_canon[i, i:] = g[: n - i]
    X0 = x0[None, :] if free is None else np.vstack([x0, free])
    try:
        hist = np.linalg.solve(ctrb, X0.T).T @ ctrb_canon.T  # rows: w[-1], ..., w[-n]
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(hist)):
        return None
    # Transposed direct form II state of lfilter from the history (w[-l] = hist[l - 1]).
    zi = np.empty_like(hist)
    for i in range(n):
        zi[:, i] = -hist[:, : n - i] @ den[i + 1 :]
    if free is None:
        w = _lfilter()([1.0], den, u, zi=zi[0])[0]
        w_ext = np.concatenate([hist[0, ::-1], w])
        # y_j[k] = sum_m num_j[m] w[k - m]: a "valid" convolution per output.
        return np.array([np.convolve(w_ext, num[j], "valid") for j in range(num.shape[0])])
    lf = _lfilter()
    out = np.zeros((hist.shape[0], num.shape[0], u.size))
    w = lf([1.0], den, u, zi=zi[0])[0]
    w_ext = np.concatenate([hist[0, ::-1], w])
    for j in range(num.shape[0]):
        out[0, j] = np.convolve(w_ext, num[j], "valid")
    # Free responses decay as the slowest closed-loop pole; past 1e-17 of their start they are
    # zero to double precision. Stopping there matters: decaying further, they would turn
    # subnormal, and subnormal arithmetic is ~100 times slower on common CPUs.
    rho = float(np.max(np.exp(eig.real * h)))
    k = u.size if rho >= 1.0 else min(u.size, int(math.ceil(-39.0 / math.log(rho))) + n + 1)
    W = lf([1.0], den, np.zeros((hist.shape[0] - 1, k)), axis=-1, zi=zi[1:])[0]
    W_ext = np.concatenate([hist[1:, ::-1], W], axis=1)
    for r in range(W_ext.shape[0]):
        for j in range(num.shape[0]):
            out[r + 1, j, :k] = np.convolve(W_ext[r], num[j], "valid")
    return out


def simulate_saturated(
    plant: StateSpaceMatrices, ctl: Controller, u: Array, x0: Array, h: float
) -> Array | None:
    """Closed loop with fin saturation, controller sampled at the log rate (delta held).

    x0 is the plant state followed by the integrator state when ki != 0.
    """
    Ad, Bd = _discretise(plant.A, plant.B, h)
    cq, cth = plant.C[0], plant.C[1]
    lim = ctl.fin_limit_rad if ctl.fin_limit_rad is not None else np.inf
    n = Ad.shape[0]
    x = np.array(x0[:n], dtype=float)
    xi = float(x0[n]) if ctl.ki != 0.0 and len(x0) > n else 0.0
    out = np.empty((3, u.size))
    for k in range(u.size):
        th, q = float(cth @ x), float(cq @ x)
        e = th - u[k]
        d = -(ctl.kp * e + ctl.kd * q + ctl.ki * xi)
        d = min(max(d, -lim), lim)
        out[:, k] = th, q, d
        x = Ad @ x + Bd[:, 0] * d
        xi += e * h
        if not np.isfinite(x).all() or np.abs(x).max() > 1e6:
            return None
    return out


def simulate(
    plant: StateSpaceMatrices, ctl: Controller, u: Array, x0: Array, h: float
) -> Array | None:
    """Outputs [theta, q, delta] (closed loop) or [theta, q] (open loop), p x N, or None."""
    sys = closed_loop(plant, ctl)
    y = simulate_linear(sys, u, x0, h)
    if ctl.closed_loop and ctl.fin_limit_rad is not None:
        if y is None or np.max(np.abs(y[2])) > ctl.fin_limit_rad:
            return simulate_saturated(plant, ctl, u, x0, h)
    return y
