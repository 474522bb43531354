"""The closed loop of Figure 9, simulated fast and exactly.

A pitch model (outputs q, theta) under the flight controller

    delta = -(kp (theta - theta_r) + kd q + ki xi),   xi' = theta - theta_r

is one linear system from theta_r to [theta, q, delta]. The logged theta_r is held constant
between samples (zero-order hold), so the exact discretisation expm([[A, B], [0, 0]] h) gives
the sampled response without approximation: x[k+1] = Ad x[k] + Bd u[k], y = C x + D u.

The recursion is computed in chunks of L samples with matrix products, never as a polynomial
filter (whose coefficients lose eight digits when four poles sit near z = 1, as a PID loop's do
at 50 Hz): within a chunk the outputs are a Toeplitz product of the Markov parameters with the
chunk's inputs plus C Ad^l times the state at the chunk's start, and those states follow from
a recursion over the chunks, computed the same way one level up. Everything is powers of a
stable Ad and products of them: accurate to rounding, and a few dozen numpy calls for any log
length (a 9000-sample log takes about 0.2 ms).

Open-loop logs (``closed_loop=False``): the logged delta drives the model and the outputs are
[theta, q]. With fin limits the loop is not linear; :func:`simulate_saturated` switches
between two linear regimes (fin free, fin at its limit) at the samples.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.controller import Controller
from auvid.linalg import expm
from auvid.models import StateSpaceMatrices

__all__ = [
    "ClosedLoop",
    "closed_loop",
    "discretise",
    "SampledLoop",
    "sampled_loop",
    "digital_loop",
    "loop_of",
    "loop_states",
    "simulate_linear",
    "trim_input",
    "simulate_saturated",
    "simulate",
]

Array = NDArray[np.float64]
CHUNK = 16  # samples per chunk: few numpy calls, small Toeplitz blocks (measured best 16-32)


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


def discretise(A: Array, B: Array, h: float) -> tuple[Array, Array]:
    """Ad = e^(A h) and Bd = int_0^h e^(A s) ds B (zero-order hold), B with any columns."""
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = expm(M)
    return E[:n, :n], E[:n, n:]


def _powers(M: Array, L: int) -> Array:
    """M^0 .. M^L, shape (L + 1, n, n), by doubling: each step multiplies the powers found so
    far by the largest one (a handful of batched products instead of L)."""
    n = M.shape[0]
    P = np.empty((L + 1, n, n))
    P[0] = np.eye(n)
    P[1] = M
    k = 1
    while k < L:
        m = min(k, L - k)
        np.matmul(P[1 : m + 1], P[k], out=P[k + 1 : k + m + 1])
        k += m
    return P


def _orbit(M: Array, X0: Array, K: int) -> Array:
    """M^k X0 for k = 0 .. K-1 (X0: n x m), shape (K, n, m), by doubling: each step extends
    the orbit found so far by the next power of M, one product a step."""
    n = M.shape[0]
    out = np.empty((K, n, X0.shape[1]))
    out[0] = X0
    k, Mk = 1, M
    while k < K:
        m = min(k, K - k)
        np.matmul(Mk, out[:m], out=out[k : k + m])
        k += m
        if k < K:
            Mk = Mk @ Mk
    return out


@functools.cache
def _lower_toeplitz_index(L: int, shift: int, cols: int | None = None) -> tuple[Any, Any]:
    """Index l - q - shift into a sequence, and where it is >= 0, for l < L, q < cols."""
    idx = np.subtract.outer(np.arange(L), np.arange(L if cols is None else cols)) - shift
    return np.maximum(idx, 0), idx >= 0


def _block(M: Array, E: Array, x0: Array) -> Array:
    """States x[0..K] of x[k+1] = M x[k] + E[k] for a short K, directly:
    x[k] = M^k x0 + sum_{j<k} M^(k-1-j) E[j] (powers of M and one product)."""
    K, n = E.shape
    P = _powers(M, K)
    idx, valid = _lower_toeplitz_index(K + 1, 1, K)
    T = np.where(valid[:, :, None, None], P[idx], 0.0)  # [k, j] -> M^(k-1-j)
    return P @ x0 + (T.transpose(0, 2, 1, 3).reshape((K + 1) * n, K * n) @ E.ravel()).reshape(
        K + 1, n
    )


def _recursion(M: Array, E: Array, x0: Array) -> Array:
    """States x[0..K] of x[k+1] = M x[k] + E[k] (E: K x n), shape (K + 1, n).

    Chunked as the outputs are: the states within a chunk are M^l times its first state plus
    a Toeplitz product of powers of M with its inputs; the first states of the chunks follow
    from the same recursion one level up (a short loop at the top)."""
    K, n = E.shape
    if K <= 64:
        return _block(M, E, x0)
    X = np.empty((K + 1, n))
    L = 16
    nc = -(-K // L)
    Ep = np.zeros((nc * L, n))
    Ep[:K] = E
    Ec = Ep.reshape(nc, L * n)
    P = _powers(M, L)
    ends = Ec @ P[L - 1 :: -1][:L].transpose(0, 2, 1).reshape(L * n, n)  # sum M^(L-1-q) E_q
    S = _recursion(P[L], ends, x0)
    idx, valid = _lower_toeplitz_index(L, 1)
    T = np.where(valid[:, :, None, None], P[idx], 0.0)  # [l, q] -> M^(l-1-q)
    Xc = Ec @ T.transpose(1, 3, 0, 2).reshape(L * n, L * n)
    Xc += S[:nc] @ P[:L].transpose(2, 0, 1).reshape(n, L * n)
    X[:K] = Xc.reshape(nc * L, n)[:K]
    X[K] = S[nc] if nc * L == K else M @ X[K - 1] + E[K - 1]
    return X


class SampledLoop:
    """A sampled linear system x[k+1] = Ad x[k] + Bd u[k], y[k] = C x[k] + D u[k] (Bd with
    one column per input), simulated in chunks (see the module's doc). ``eig`` are the
    continuous poles; ``rho`` is the slowest decay per sample."""

    def __init__(
        self, sys: ClosedLoop, h: float, eig: NDArray[Any], B_extra: Array | None = None
    ) -> None:
        B = sys.B if B_extra is None else np.hstack([sys.B, B_extra])
        Ad, Bd = discretise(sys.A, B, h)
        D = np.hstack([sys.D, np.zeros((sys.C.shape[0], B.shape[1] - sys.D.shape[1]))])
        rho = float(np.max(np.exp(eig.real * h))) if eig.size else 0.0
        self._setup(Ad, Bd, sys.C, D, rho)

    @classmethod
    def discrete(cls, Ad: Array, Bd: Array, C: Array, D: Array, rho: float) -> SampledLoop:
        """A loop given in discrete time already (a digital controller's), ``rho`` the
        largest |eigenvalue| of Ad."""
        loop = cls.__new__(cls)
        loop._setup(Ad, Bd, C, D, rho)
        return loop

    def _setup(self, Ad: Array, Bd: Array, C: Array, D: Array, rho: float) -> None:
        self.Ad, self.Bd, self.C, self.D = Ad, Bd, C, D
        self.n, self.p = Ad.shape[0], C.shape[0]
        L = self.L = CHUNK
        self.P = _powers(self.Ad, L)
        CP = self.C @ self.P[:L]  # C Ad^l, (L, p, n)
        self.CPm = np.ascontiguousarray(CP.transpose(1, 2, 0))  # [j, n, l]
        self.rho = rho
        self._gm: dict[int, tuple[Array, Array]] = {}

    def _input(self, i: int) -> tuple[Array, Array]:
        """For input i: the chunk Toeplitz of its Markov parameters [q, (j, l)] and the
        vectors Ad^(L-1-q) b taking a chunk's inputs to its end state."""
        if i not in self._gm:
            L, b = self.L, self.Bd[:, i]
            h = np.empty((L, self.p))
            h[0] = self.D[:, i]
            h[1:] = (self.C @ self.P[: L - 1]) @ b
            idx, valid = _lower_toeplitz_index(L, 0)
            G = np.where(valid[:, :, None], h[idx], 0.0)  # [l, q, j]
            R = self.P[L - 1 :: -1][:L] @ b  # (L, n)
            self._gm[i] = (np.ascontiguousarray(G.transpose(2, 1, 0)), R)  # [j, q, l]
        return self._gm[i]

    def _outputs(self, S: Array, N: int) -> Array:
        """The free part S CPm[j] of every output, row by row (no transposed copies: chunk
        rows of L samples are an output's consecutive samples), (p, nc L) with nc L >= N."""
        nc, L = S.shape[0], self.L
        Y = np.empty((self.p, nc * L))
        for j in range(self.p):
            np.matmul(S, self.CPm[j], out=Y[j].reshape(nc, L))
        return Y

    def run(self, u: Array, x0: Array, i: int = 0) -> tuple[Array, Array]:
        """Outputs (p x N) for input ``u`` from state ``x0``, and the states at the chunk
        starts (for :meth:`state_at`). ``u`` of shape (N,) drives input ``i``; of shape
        (N, m) it drives inputs 0 .. m-1 together."""
        L = self.L
        cols = [(i, u)] if u.ndim == 1 else [(k, u[:, k]) for k in range(u.shape[1])]
        N = cols[0][1].size
        nc = -(-N // L)
        chunks = []
        ends = np.zeros((nc, self.n))
        for k, uk in cols:
            up = np.zeros(nc * L)
            up[:N] = uk
            U = up.reshape(nc, L)
            Gm, R = self._input(k)
            ends += U @ R
            chunks.append((U, Gm))
        S = _recursion(self.P[L], ends, x0)
        Y = self._outputs(S[:nc], N)
        for U, Gm in chunks:
            for j in range(self.p):
                Y[j].reshape(nc, L)[:] += U @ Gm[j]
        return Y[:, :N], S

    def free(self, X0: Array, N: int) -> Array:
        """Responses to the initial states in the rows of X0 with no input, (K, p, N): the
        chunk starts are powers of Ad^L applied to them, no recursion needed."""
        L = self.L
        nc = -(-N // L)
        starts = _orbit(self.P[L], X0.T, nc)  # (nc, n, K)
        out = np.empty((X0.shape[0], self.p, N))
        for k in range(X0.shape[0]):
            out[k] = self._outputs(starts[:, :, k], N)[:, :N]
        return out

    def state_at(self, u: Array, S: Array, j: int, i: int = 0) -> Array:
        """The state at sample j of a :meth:`run` with input ``u`` (as given to it) and chunk
        states ``S``."""
        c, l = divmod(j, self.L)
        x = self.P[l] @ S[c]
        if l:
            cols = [(i, u)] if u.ndim == 1 else [(k, u[:, k]) for k in range(u.shape[1])]
            for k, uk in cols:
                x = x + (self.P[l - 1 :: -1][:l] @ self.Bd[:, k]).T @ uk[c * self.L : j]
        return x

    def step_state(self) -> Array:
        """x_inf = (I - Ad)^-1 b of the second input: a unit step on it from rest gives
        x[k] = x_inf - Ad^k x_inf (a stable loop has no pole at z = 1)."""
        b = self.Bd[:, 1]
        return np.asarray(np.linalg.solve(np.eye(self.n) - self.Ad, b), dtype=float)

    def step_extra(self, N: int, free: Array | None = None) -> Array:
        """Outputs (p x N) for a unit step on the second input, from rest, in closed form: C
        x_inf minus the free response from x_inf (``free``: that response, when already
        computed, over :meth:`free_length` samples)."""
        x_inf = self.step_state()
        m = self.free_length(N)
        if free is None:
            free = self.free(x_inf[None, :], m)[0]
        y = np.empty((self.p, N))
        y[:] = (self.C @ x_inf)[:, None]
        y[:, :m] -= free[:, :m]
        return y

    def free_length(self, n_max: int) -> int:
        """Samples until a free response has decayed below 1e-17 of its start. Stopping there
        matters: decaying further it would turn subnormal, and subnormal arithmetic is ~100
        times slower on common CPUs."""
        if self.rho >= 1.0:
            return n_max
        if self.rho <= 0.0:
            return min(n_max, self.n + 1)
        return min(n_max, int(math.ceil(-39.0 / math.log(self.rho))) + self.n + 1)


def sampled_loop(sys: ClosedLoop, h: float, B_extra: Array | None = None) -> SampledLoop | None:
    """The :class:`SampledLoop` of a stable closed loop; None when it is unstable."""
    eig = np.linalg.eigvals(sys.A)
    if not np.all(eig.real < 0):
        return None
    return SampledLoop(sys, h, eig, B_extra)


def digital_loop(
    plant: StateSpaceMatrices, ctl: Controller, h: float, trim: bool
) -> SampledLoop | None:
    """The loop of a digital autopilot (``ctl.sampled``) at the samples: the plant under a fin
    held between samples, commanded u[k] = -(kp e[k] + kd q[k] + ki xi[k]) with
    xi[k+1] = xi[k] + h e[k], reaching the fin ``ctl.delay_samples`` samples later. State: the
    plant's, the integrator's (ki != 0), then the commands in flight, newest first. Inputs:
    theta_r, and with ``trim`` a constant fin offset the plant sees. Outputs [theta, q,
    delta] with delta the fin the plant was commanded at that sample. None when unstable."""
    Phi, Gam = discretise(plant.A, plant.B, h)
    n = plant.A.shape[0]
    cq, cth = plant.C[0:1], plant.C[1:2]
    k = -ctl.kp * cth - ctl.kd * cq  # u = k x + kp theta_r - ki xi
    ni = 1 if ctl.ki != 0.0 else 0
    d = ctl.delay_samples
    nz = n + ni + d
    Ad = np.zeros((nz, nz))
    Bd = np.zeros((nz, 2 if trim else 1))
    C = np.zeros((3, nz))
    D = np.zeros((3, Bd.shape[1]))
    # the command u[k] as a row over (state, theta_r)
    u_row = np.zeros(nz)
    u_row[:n] = k[0]
    if ni:
        u_row[n] = -ctl.ki
    u_in = ctl.kp
    if d == 0:  # the fin is the command
        fin_row, fin_in = u_row, u_in
    else:  # the fin is the oldest command in flight
        fin_row, fin_in = np.zeros(nz), 0.0
        fin_row[n + ni + d - 1] = 1.0
    Ad[:n] = Gam @ fin_row[None, :]
    Ad[:n, :n] += Phi
    Bd[:n, 0] = Gam[:, 0] * fin_in
    if trim:
        Bd[:n, 1] = Gam[:, 0]
    if ni:  # xi[k+1] = xi[k] + h (theta[k] - theta_r[k])
        Ad[n, :n] += h * cth[0]
        Ad[n, n] += 1.0
        Bd[n, 0] = -h
    if d:
        b = n + ni
        Ad[b] = u_row  # the newest command in flight
        Bd[b, 0] = u_in
        for j in range(1, d):
            Ad[b + j, b + j - 1] = 1.0
    C[0, :n], C[1, :n], C[2] = cth[0], cq[0], fin_row
    D[2, 0] = fin_in
    eig = np.linalg.eigvals(Ad)
    rho = float(np.max(np.abs(eig))) if eig.size else 0.0
    if not rho < 1.0:
        return None
    return SampledLoop.discrete(Ad, Bd, C, D, rho)


def loop_of(
    plant: StateSpaceMatrices, ctl: Controller, h: float, trim: bool = False
) -> SampledLoop | None:
    """The sampled closed loop the controller ``ctl`` makes around ``plant`` (continuous as
    in Figure 9, or digital), with a trim input when asked; None when it is unstable."""
    if ctl.closed_loop and ctl.sampled:
        return digital_loop(plant, ctl, h, trim)
    return sampled_loop(closed_loop(plant, ctl), h, trim_input(plant, ctl) if trim else None)


def loop_states(plant: StateSpaceMatrices, ctl: Controller) -> int:
    """How many states the loop of :func:`loop_of` has."""
    ni = 1 if (ctl.closed_loop and ctl.ki != 0.0) else 0
    d = ctl.delay_samples if (ctl.closed_loop and ctl.sampled) else 0
    return plant.A.shape[0] + ni + d


def trim_input(plant: StateSpaceMatrices, ctl: Controller) -> Array:
    """Where a constant fin offset (trim, rad) enters the closed loop's state: the plant's fin
    input; the integrator, if any, does not see it. The logged delta is the controller's
    command, without the offset."""
    extra = 1 if (ctl.closed_loop and ctl.ki != 0.0) else 0
    return np.vstack([plant.B, np.zeros((extra, 1))])


def simulate_linear(sys: ClosedLoop, u: Array, x0: Array, h: float) -> Array | None:
    """Outputs (p x N) at the sample times for input ``u`` (N, held) from state ``x0``.

    Returns None when the system is unstable (a fit gives such candidates an infinite cost)
    or its response overflows.
    """
    loop = sampled_loop(sys, h)
    if loop is None:
        return None
    y = loop.run(u, np.asarray(x0, dtype=float))[0]
    return y if np.all(np.isfinite(y)) else None


def simulate_saturated(
    plant: StateSpaceMatrices,
    ctl: Controller,
    u: Array,
    x0: Array,
    h: float,
    trim: float = 0.0,
) -> Array | None:
    """Closed loop with fin saturation; outputs [theta, q, delta] (3 x N) or None.

    ``trim``: a constant fin offset (rad) the plant sees on top of the fin, which itself
    saturates (it stands for buoyancy and centre-of-gravity moments, not for the actuator).

    Two linear regimes, each simulated with the fast sampled filters: the closed loop while
    |delta| stays within the limit, and the plant under a constant +-limit fin (the integrator,
    if any, keeps integrating) while the controller asks for more. A regime ends at the first
    sample past its condition, so switching times are rounded to the samples; the state carries
    over exactly. Cost: one pass over the rest of the log per switch. With ``anti_windup`` the
    integrator holds while saturated.

    x0 is the plant state followed by the integrator state when ki != 0.
    """
    lim = ctl.fin_limit_rad if ctl.fin_limit_rad is not None else np.inf
    loop = sampled_loop(closed_loop(plant, ctl), h, trim_input(plant, ctl) if trim else None)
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
        drive = u[k:] if not trim else np.column_stack([u[k:], np.full(N - k, trim)])
        y, S = loop.run(drive, z)
        over = np.flatnonzero(np.abs(y[2]) > lim)
        j = int(over[0]) if over.size else N - k
        out[:, k : k + j] = y[:, :j]
        if not over.size:
            break
        z = loop.state_at(drive, S, j)
        k += j
        fin = math.copysign(lim, y[2, j])
        held = np.full(N - k, fin + trim)
        with np.errstate(over="ignore", invalid="ignore"):
            yp, Sp = ploop.run(held, z[:n])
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
        xp = ploop.state_at(held, Sp, j)
        z = np.concatenate([xp, [xi[j]]]) if has_i else xp
        k += j
    return out


def simulate(
    plant: StateSpaceMatrices,
    ctl: Controller,
    u: Array,
    x0: Array,
    h: float,
    trim: float = 0.0,
) -> Array | None:
    """Outputs [theta, q, delta] (closed loop) or [theta, q] (open loop), p x N, or None.
    ``trim``: a constant fin offset the plant sees on top of the fin (rad). A digital loop's
    commands in flight, when ``x0`` leaves them out, start at 0."""
    x0 = np.asarray(x0, dtype=float)
    if ctl.closed_loop and ctl.sampled:
        z0 = np.zeros(loop_states(plant, ctl))
        z0[: x0.size] = x0
        x0 = z0
    loop = loop_of(plant, ctl, h, bool(trim))
    y = None
    if loop is not None:
        drive = np.column_stack([u, np.full(u.size, trim)]) if trim else u
        y = loop.run(drive, x0)[0]
        y = y if np.all(np.isfinite(y)) else None
    if ctl.closed_loop and ctl.fin_limit_rad is not None:
        if y is None or np.max(np.abs(y[2])) > ctl.fin_limit_rad:
            return simulate_saturated(plant, ctl, u, x0, h, trim)
    return y
