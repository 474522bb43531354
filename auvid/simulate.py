"""The closed loop of Figure 9, simulated fast and exactly.

A pitch model (outputs q, theta) under the flight controller

    delta = -(kp (theta - theta_r) + kd q + ki xi),   xi' = theta - theta_r

is one linear system from theta_r to [theta, q, delta]. The logged theta_r is held constant
between samples (zero-order hold), so the exact discretisation expm([[A, B], [0, 0]] h) gives
the sampled response without approximation. The recursion runs as one all-pole
``scipy.signal.lfilter`` pass in C, and each output is a short FIR (a "valid" convolution)
over its result; the initial state enters as the filter's initial history. That is what makes
a cost evaluation on a 9000-sample log take a few hundred microseconds.

Open-loop logs (``closed_loop=False``): the logged delta drives the model and the outputs are
[theta, q]. With fin limits the loop is not linear; :func:`simulate_saturated` switches
between two linear regimes (fin free, fin at its limit) at the samples.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from auvid.controller import Controller
from auvid.models import StateSpaceMatrices

__all__ = [
    "ClosedLoop",
    "closed_loop",
    "SampledLoop",
    "sampled_loop",
    "simulate_linear",
    "trim_input",
    "simulate_saturated",
    "simulate",
]

Array = NDArray[np.float64]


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


def _discretise(A: Array, B: Array, h: float) -> tuple[Array, Array]:
    """Ad = e^(A h) and Bd = int_0^h e^(A s) ds B (zero-order hold), B with any columns."""
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


def _ctrb(Ad: Array, b: Array) -> Array:
    """Controllability matrix [b, Ad b, .., Ad^(n-1) b]."""
    n = Ad.shape[0]
    out = np.empty((n, n))
    for k in range(n):
        out[:, k] = b
        b = Ad @ b
    return out


def _poly_from_roots(roots: NDArray[np.complex128]) -> Array:
    """Monic polynomial with these roots (a conjugate-closed set), real coefficients."""
    c = [1.0 + 0j]
    for r in roots:
        c = [a - r * b for a, b in zip([*c, 0j], [0j, *c], strict=True)]
    return np.array([v.real for v in c])


@functools.cache
def _toeplitz_index(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index arrays into [den..., 0...] for the (n+1)x(n+1) upper-triangular Toeplitz matrix
    T[i, m] = den[m - i] and the n x n Hankel matrix H[l, i] = den[i + 1 + l] (0 past the end)."""
    i, m = np.indices((n + 1, n + 1))
    toe = np.where(m >= i, m - i, 2 * n + 1)
    l, k = np.indices((n, n))
    hank = np.where(l + k + 1 <= n, l + k + 1, 2 * n + 1)
    return toe, hank


class SampledLoop:
    """The sampled closed loop as an all-pole recursion plus one short FIR per output.

    With den(z) the characteristic polynomial of Ad and num_j = den * H_j truncated, every
    output is y_j = num_j(z) / den(z) u; ``w = u / den`` runs in ``lfilter`` and each y_j is a
    "valid" convolution of w with num_j. An initial state x0 becomes the history of w: in the
    canonical form x = ctrb T^-1 [w[-1] .. w[-n]] (T: Toeplitz of den), so one solve gives it.
    """

    def __init__(
        self, sys: ClosedLoop, h: float, eig: NDArray[Any], B_extra: Array | None = None
    ) -> None:
        Ad, Bd_all = _discretise(
            sys.A, sys.B if B_extra is None else np.hstack([sys.B, B_extra]), h
        )
        n = Ad.shape[0]
        den = _poly_from_roots(np.exp(eig * h))  # the poles of Ad are exp(lambda h)
        ctrb = _ctrb(Ad, Bd_all[:, 0])
        markov = np.hstack([sys.D, sys.C @ ctrb])  # h0 = D, hk = C Ad^(k-1) Bd
        toe, hank = _toeplitz_index(n)
        padded = np.concatenate([den, np.zeros(n + 1)])
        T = padded[toe]
        self.n, self.den, self.num = n, den, markov @ T  # num = den * H, degree n in z^-1
        self.hist_map = ctrb @ T[:n, :n]  # x0 = hist_map @ [w[-1] .. w[-n]]
        self.zi_map = -padded[1:][hank - 1]  # zi = hist @ zi_map (lfilter's TDF-II state)
        self.rho = float(np.max(np.exp(eig.real * h)))  # slowest decay per sample
        self.num_extra = None
        if B_extra is not None:  # a second input (no feedthrough): same den, its own FIRs
            extra = np.hstack([np.zeros((sys.C.shape[0], 1)), sys.C @ _ctrb(Ad, Bd_all[:, 1])])
            self.num_extra = extra @ T

    def step_extra(self, N: int) -> Array:
        """Outputs (p x N) for a unit step on the second input, from rest."""
        assert self.num_extra is not None
        w = _lfilter()([1.0], self.den, np.ones(N))
        w_ext = np.concatenate([np.zeros(self.n), w])
        return np.array([np.convolve(w_ext, b, "valid") for b in self.num_extra])

    def history(self, X0: Array) -> Array | None:
        """Rows of w-history for the initial states in the rows of X0; None if degenerate."""
        try:
            hist = np.linalg.solve(self.hist_map, X0.T).T
        except np.linalg.LinAlgError:
            return None
        return hist if np.all(np.isfinite(hist)) else None

    def run(self, u: Array, hist: Array) -> Array:
        """Outputs (p x len(u)) for input u from the state with w-history ``hist``."""
        return self.run_w(u, hist)[0]

    def run_w(self, u: Array, hist: Array) -> tuple[Array, Array]:
        """Outputs and w_ext = [w[-n] .. w[-1], w[0] .. w[N-1]], from which any state follows."""
        w = _lfilter()([1.0], self.den, u, zi=hist @ self.zi_map)[0]
        w_ext = np.concatenate([hist[::-1], w])
        return np.array([np.convolve(w_ext, b, "valid") for b in self.num]), w_ext

    def state_at(self, w_ext: Array, j: int) -> Array:
        """The state x at sample j of a run: x_j = hist_map [w[j-1] .. w[j-n]]."""
        return self.hist_map @ w_ext[j : j + self.n][::-1]

    def free_length(self, n_max: int) -> int:
        """Samples until a free response has decayed below 1e-17 of its start. Stopping there
        matters: decaying further it would turn subnormal, and subnormal arithmetic is ~100
        times slower on common CPUs."""
        if self.rho >= 1.0:
            return n_max
        return min(n_max, int(math.ceil(-39.0 / math.log(self.rho))) + self.n + 1)


def sampled_loop(sys: ClosedLoop, h: float, B_extra: Array | None = None) -> SampledLoop | None:
    """The :class:`SampledLoop` of a stable closed loop; None when it is unstable."""
    eig = np.linalg.eigvals(sys.A)
    if not np.all(eig.real < 0):
        return None
    return SampledLoop(sys, h, eig, B_extra)


def trim_input(plant: StateSpaceMatrices, ctl: Controller) -> Array:
    """Where a constant fin offset (trim, rad) enters the closed loop's state: the plant's fin
    input; the integrator, if any, does not see it. The logged delta is the controller's
    command, without the offset."""
    extra = 1 if (ctl.closed_loop and ctl.ki != 0.0) else 0
    return np.vstack([plant.B, np.zeros((extra, 1))])


def simulate_linear(sys: ClosedLoop, u: Array, x0: Array, h: float) -> Array | None:
    """Outputs (p x N) at the sample times for input ``u`` (N, held) from state ``x0``.

    Returns None when the system is unstable or the initial state cannot be represented (a
    numerically uncontrollable candidate): a fit gives such candidates an infinite cost.
    """
    loop = sampled_loop(sys, h)
    if loop is None:
        return None
    hist = loop.history(x0[None, :])
    return None if hist is None else loop.run(u, hist[0])


def simulate_saturated(
    plant: StateSpaceMatrices, ctl: Controller, u: Array, x0: Array, h: float
) -> Array | None:
    """Closed loop with fin saturation; outputs [theta, q, delta] (3 x N) or None.

    Two linear regimes, each simulated with the fast sampled filters: the closed loop while
    |delta| stays within the limit, and the plant under a constant +-limit fin (the integrator,
    if any, keeps integrating) while the controller asks for more. A regime ends at the first
    sample past its condition, so switching times are rounded to the samples; the state carries
    over exactly. Cost: one pass over the rest of the log per switch. With ``anti_windup`` the
    integrator holds while saturated.

    x0 is the plant state followed by the integrator state when ki != 0.
    """
    lim = ctl.fin_limit_rad if ctl.fin_limit_rad is not None else np.inf
    loop = sampled_loop(closed_loop(plant, ctl), h)
    if loop is None:
        return None
    # The plant alone under the fin (no stability required: the fin is held, not fed back).
    popen = closed_loop(plant, replace(ctl, closed_loop=False))
    ploop = SampledLoop(popen, h, np.linalg.eigvals(plant.A))
    n, N = plant.A.shape[0], u.size
    has_i = ctl.ki != 0.0
    out = np.empty((3, N))
    z = np.array(x0, dtype=float)
    k = 0
    while k < N:
        hist = loop.history(z[None, :])
        if hist is None:
            return None
        y, w_ext = loop.run_w(u[k:], hist[0])
        over = np.flatnonzero(np.abs(y[2]) > lim)
        j = int(over[0]) if over.size else N - k
        out[:, k : k + j] = y[:, :j]
        if not over.size:
            break
        z = loop.state_at(w_ext, j)
        k += j
        fin = math.copysign(lim, y[2, j])
        hp = ploop.history(z[None, :n])
        if hp is None:
            return None
        yp, wp_ext = ploop.run_w(np.full(N - k, fin), hp[0])
        th, q = yp[0], yp[1]
        e = th - u[k:]
        xi0 = z[n] if has_i else 0.0
        if ctl.anti_windup:  # conditional integration: the integrator waits for the fin
            xi = np.full(e.size, xi0)
        else:
            xi = xi0 + h * np.concatenate([[0.0], np.cumsum(e[:-1])])
        asked = -(ctl.kp * e + ctl.kd * q + ctl.ki * xi)
        back = np.flatnonzero(np.abs(asked[1:]) <= lim) + 1
        j = int(back[0]) if back.size else N - k
        out[0, k : k + j], out[1, k : k + j], out[2, k : k + j] = th[:j], q[:j], fin
        if not np.all(np.isfinite(out[:2, k : k + j])) or np.abs(out[:2, k : k + j]).max() > 1e6:
            return None
        if not back.size:
            break
        xp = ploop.state_at(wp_ext, j)
        z = np.concatenate([xp, [xi[j]]]) if has_i else xp
        k += j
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
