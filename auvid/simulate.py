"""The closed loop of Figure 9, simulated fast and exactly, for any law.

A pitch model (outputs q, theta) under a law (:mod:`auvid.control`: the paper's PID, a
digital autopilot, any discrete state space) is one linear system from theta_r to [theta, q,
delta] (:mod:`auvid.control.loop` assembles it). The logged theta_r is held constant between
samples (zero-order hold), so the exact discretisation expm([[A, B], [0, 0]] h) of a
continuous loop, or a discrete law's loop at its ticks (every N-th tick a log sample), gives
the sampled response without approximation: x[k+1] = Ad x[k] + Bd u[k], y = C x + D u.

The recursion is computed in chunks of L samples with matrix products, never as a polynomial
filter (whose coefficients lose eight digits when four poles sit near z = 1, as a PID loop's do
at 50 Hz): within a chunk the outputs are a Toeplitz product of the Markov parameters with the
chunk's inputs plus C Ad^l times the state at the chunk's start (one product per output of
[chunk state | chunk inputs] with [C Ad^l ; Toeplitz]), and those states follow from a
recursion over the chunks, by a prefix scan over doubling spans. Everything is powers of a
stable Ad and products of them: accurate to rounding, and a few dozen numpy calls for any log
length (a 9000-sample log takes about 0.1 ms).

A :class:`LoopBatch` holds many loops of one size driven by the same input, every array with
a leading axis of loops: the candidates a search evaluates together (a finite-difference
Jacobian's points) cost about as many numpy calls as one. :class:`SampledLoop` is a batch of
one, unbatched. A free response (no input) is fixed by its states at the chunk starts, powers
of Ad^L applied to its initial state; its inner products with another, or with a signal,
follow from those states without forming it (:meth:`LoopBatch.free_products`).

Open-loop logs (``closed_loop=False``): the logged delta drives the model and the outputs are
[theta, q]. With fin limits the loop is not linear; :func:`simulate_saturated` switches
between two linear regimes (fin free, fin at its limit) at the samples.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.control.law import Law, LawMatrices
from auvid.control.loop import (
    ClosedLoop,
    close_discrete,
    continuous_loops,
    discrete_plants,
    discretise,
    lift,
    split_delay,
)
from auvid.control.pid import PID
from auvid.models import StateSpaceMatrices

__all__ = [
    "closed_loop",
    "LoopBatch",
    "SampledLoop",
    "sampled_loop",
    "loop_of",
    "loop_batch",
    "loop_batch_of",
    "loop_states",
    "loop_state",
    "ticks_per_sample",
    "rate_problem",
    "delay_in_samples",
    "simulate_linear",
    "trim_input",
    "simulate_saturated",
    "simulate",
]

Array = NDArray[np.float64]
CHUNK = 16  # samples per chunk: few numpy calls, small Toeplitz blocks (measured best 16-32)
SCAN = 2048  # chunk states found by a prefix scan up to this many chunks (32,768 samples)


def _powers(M: Array, L: int) -> Array:
    """M^0 .. M^L of a batch of matrices M (B, n, n), shape (B, L + 1, n, n), by doubling:
    each step multiplies the powers found so far by the largest one (a handful of batched
    products instead of L)."""
    b, n = M.shape[0], M.shape[1]
    P = np.empty((b, L + 1, n, n))
    P[:, 0] = np.eye(n)
    P[:, 1] = M
    k = 1
    while k < L:
        m = min(k, L - k)
        np.matmul(P[:, 1 : m + 1], P[:, k : k + 1], out=P[:, k + 1 : k + m + 1])
        k += m
    return P


def _power_stack(M: Array, K: int) -> Array:
    """M^0 .. M^(K-1) of a batch of matrices M (B x n x n) stacked in rows, shape
    (B, K n, n), by doubling: each step multiplies the stack so far by the next power of M,
    one product a step."""
    b, n = M.shape[0], M.shape[1]
    V = np.empty((b, K * n, n))
    V[:, :n] = np.eye(n)
    k, Mk = 1, M
    while k < K:
        m = min(k, K - k)
        np.matmul(V[:, : m * n], Mk, out=V[:, k * n : (k + m) * n])
        k += m
        if k < K:
            Mk = Mk @ Mk
    return V


@functools.cache
def _lower_toeplitz_index(L: int, shift: int, cols: int | None = None) -> tuple[Any, Any]:
    """Index l - q - shift into a sequence, and where it is >= 0, for l < L, q < cols."""
    idx = np.subtract.outer(np.arange(L), np.arange(L if cols is None else cols)) - shift
    return np.maximum(idx, 0), idx >= 0


def _scan(M: Array, E: Array, x0: Array) -> Array:
    """States x[0..K] of x[k+1] = M x[k] + E[k] for a moderate K (batches: M B x n x n, E
    B x K x n, x0 B x n), by a prefix scan over doubling spans: after the step with span s,
    x[k] holds M^(k-j) x[j] summed over the last 2s values x[j] of the sequence x0, E[0], ...,
    so log2(K) batched products give every state (sums of the same products of powers of M
    as the recursion, in another order: accurate to rounding for a stable M)."""
    b, K, n = E.shape
    X = np.empty((b, K + 1, n))
    X[:, 0] = x0
    X[:, 1:] = E
    T = np.empty_like(X)  # the products, formed before the sums: old values only
    Mt = M.transpose(0, 2, 1)
    s = 1
    while s <= K:
        np.matmul(X[:, :-s], Mt, out=T[:, s:])
        np.add(X[:, s:], T[:, s:], out=X[:, s:])
        s *= 2
        if s <= K:
            Mt = Mt @ Mt
    return X


def _recursion(M: Array, E: Array, x0: Array) -> Array:
    """States x[0..K] of x[k+1] = M x[k] + E[k] (batches: M B x n x n, E B x K x n, x0
    B x n), shape (B, K + 1, n).

    Chunked as the outputs are: the states within a chunk are M^l times its first state plus
    a Toeplitz product of powers of M with its inputs; the first states of the chunks follow
    from the same recursion one level up, and at the top from a prefix scan."""
    b, K, n = E.shape
    if K <= SCAN:
        return _scan(M, E, x0)
    X = np.empty((b, K + 1, n))
    L = 16
    nc = -(-K // L)
    Ep = np.zeros((b, nc * L, n))
    Ep[:, :K] = E
    Ec = Ep.reshape(b, nc, L * n)
    P = _powers(M, L)
    # sum_q M^(L-1-q) E_q, each chunk's inputs carried to its end
    ends = Ec @ P[:, L - 1 :: -1].transpose(0, 1, 3, 2).reshape(b, L * n, n)
    S = _recursion(P[:, L], ends, x0)
    idx, valid = _lower_toeplitz_index(L, 1)
    T = np.where(valid[:, :, None, None], P[:, idx], 0.0)  # [b, l, q] -> M^(l-1-q)
    Xc = Ec @ T.transpose(0, 2, 4, 1, 3).reshape(b, L * n, L * n)
    Xc += S[:, :nc] @ P[:, :L].transpose(0, 3, 1, 2).reshape(b, n, L * n)
    X[:, :K] = Xc.reshape(b, nc * L, n)[:, :K]
    if nc * L == K:
        X[:, K] = S[:, nc]
    else:
        X[:, K] = (M @ X[:, K - 1, :, None])[..., 0] + E[:, K - 1]
    return X


class LoopBatch:
    """B sampled linear systems of one size, x[k+1] = Ad x[k] + Bd u[k], y[k] = C x[k] +
    D u[k] (Bd with one column per input; arrays with a leading axis of B), all driven by the
    same inputs and simulated together in chunks (see the module's doc): a finite-difference
    Jacobian's candidates cost about as many numpy calls as one. ``rho``: each one's slowest
    decay per sample."""

    def __init__(self, Ad: Array, Bd: Array, C: Array, D: Array, rho: Array) -> None:
        self.Ad, self.Bd, self.C, self.D = Ad, Bd, C, D
        self.size, self.n, self.p = Ad.shape[0], Ad.shape[1], C.shape[1]
        L = self.L = CHUNK
        self.P = _powers(Ad, L)
        CP = C[:, None] @ self.P[:, :L]  # C Ad^l, (B, L, p, n)
        self.CPm = np.ascontiguousarray(CP.transpose(0, 2, 3, 1))  # [b, j, n, l]
        self.rho = rho
        self._gm: dict[int, tuple[Array, Array]] = {}
        self._V = np.zeros((self.size, 0, self.n))

    def _chunk_powers(self, K: int) -> Array:
        """(Ad^L)^c for chunks c < K stacked in rows, (B, K n, n) (kept for the next call)."""
        if self._V.shape[1] < K * self.n:
            self._V = _power_stack(self.P[:, self.L], K)
        return self._V[:, : K * self.n]

    def _input(self, i: int) -> tuple[Array, Array]:
        """For input i: the chunk Toeplitz of its Markov parameters [b, j, q, l] and the
        vectors Ad^(L-1-q) b taking a chunk's inputs to its end state [b, q, :]."""
        if i not in self._gm:
            L, b = self.L, self.Bd[:, :, i]
            h = np.empty((self.size, L, self.p))
            h[:, 0] = self.D[:, :, i]
            h[:, 1:] = np.einsum("bjnl,bn->blj", self.CPm[..., : L - 1], b)  # C Ad^l b
            idx, valid = _lower_toeplitz_index(L, 0)
            G = np.where(valid[:, :, None], h[:, idx], 0.0)  # [b, l, q, j]
            R = (self.P[:, L - 1 :: -1] @ b[:, None, :, None])[..., 0]  # (B, L, n)
            self._gm[i] = (np.ascontiguousarray(G.transpose(0, 3, 2, 1)), R)
        return self._gm[i]

    def _outputs(self, S: Array, N: int) -> Array:
        """The free part S CPm[j] of every output, (B, p, nc L) with nc L >= N (chunk rows of
        L samples are an output's consecutive samples)."""
        nc = S.shape[-2]
        cpm = self.CPm if S.ndim == 3 else self.CPm[:, None]  # several states per loop
        Y = np.empty((*S.shape[:-2], self.p, nc * self.L))
        np.matmul(S[..., None, :, :], cpm, out=Y.reshape(*Y.shape[:-1], nc, self.L))
        return Y

    def run(self, u: Array, x0: Array, i: int = 0, padded: bool = False) -> tuple[Array, Array]:
        """Outputs (B x p x N) for input ``u`` from the states ``x0`` (B x n), and the states
        at the chunk starts (for :meth:`state_at`). ``u`` of shape (N,) drives input ``i``;
        of shape (N, m) it drives inputs 0 .. m-1 together. ``padded``: the outputs of whole
        chunks, B x p x (a multiple of L), a new contiguous array."""
        L = self.L
        cols = [(i, u)] if u.ndim == 1 else [(k, u[:, k]) for k in range(u.shape[1])]
        N = cols[0][1].size
        nc = -(-N // L)
        chunks = []
        ends = np.zeros((self.size, nc, self.n))
        for k, uk in cols:
            up = np.zeros(nc * L)
            up[:N] = uk
            U = up.reshape(nc, L)
            Gm, R = self._input(k)
            ends += U @ R
            chunks.append((U, Gm))
        S = _recursion(self.P[:, L], ends, x0)
        # every output in one product per channel, free and forced parts together:
        # [chunk state | chunk inputs ...] @ [C Ad^l ; Toeplitz of each input ...]
        n, b = self.n, self.size
        SU = np.empty((b, nc, n + L * len(chunks)))
        SU[:, :, :n] = S[:, :nc]
        W = np.empty((b, self.p, n + L * len(chunks), L))
        W[:, :, :n] = self.CPm
        for c, (U, Gm) in enumerate(chunks):
            SU[:, :, n + c * L : n + (c + 1) * L] = U
            W[:, :, n + c * L : n + (c + 1) * L] = Gm
        Y = np.empty((b, self.p, nc * L))
        np.matmul(SU[:, None], W, out=Y.reshape(b, self.p, nc, L))
        return (Y if padded else Y[:, :, :N]), S

    def free_starts(self, X0: Array, nc: int) -> Array:
        """The states at the first sample of chunks 0 .. nc-1 of the free responses from X0
        (B x K x n), (B, K, nc, n): powers of Ad^L applied to them, in one product."""
        b, K = X0.shape[:2]
        V = self._chunk_powers(nc)
        return (V @ X0.transpose(0, 2, 1)).reshape(b, nc, self.n, K).transpose(0, 3, 1, 2)

    def free_of(self, starts: Array, N: int) -> Array:
        """The free responses (B, K, p, N) from their chunk starts (:meth:`free_starts`)."""
        return self._outputs(starts, N)[..., :N]

    def free_products(self, starts: Array, N: int, G: Array) -> tuple[Array, Array, Array]:
        """Inner products over samples k < N of the free responses f_a (chunk starts
        ``starts``, B x K x nc x n, nc covering N) per output j, without forming them:
        <f_a, f_c> (B, p, K, K), sum f_a (B, p, K), and <G, f_a> (B, p, K) with G
        (B x p x nc L, zero from N on). A chunk's Gram matrix sum_l (C_j Ad^l)' C_j Ad^l
        between its start states; the last, partial chunk with its own."""
        L, b, p = self.L, self.size, self.p
        K, nc = starts.shape[1], starts.shape[2]
        full, rest = divmod(N, L)
        CP = self.CPm  # [b, j, n, l]
        X = starts[:, :, :full]
        XW = X[:, None] @ (CP @ CP.transpose(0, 1, 3, 2))[:, :, None]  # (B, p, K, full, n)
        RR = XW.reshape(b, p, K, -1) @ X.reshape(b, 1, K, -1).transpose(0, 1, 3, 2)
        sums = X.sum(axis=2)[:, None] @ CP.sum(axis=3)[:, :, :, None]  # (B, p, K, 1)
        if rest:
            part, x = CP[..., :rest], starts[:, None, :, full]  # x: (B, 1, K, n)
            xp = x @ part  # (B, p, K, rest): the partial chunk's samples
            RR += xp @ xp.transpose(0, 1, 3, 2)
            sums += xp.sum(axis=3, keepdims=True)
        # <G, f_a>: each chunk of G against C Ad^l, then against the chunk's start state
        Gc = G.reshape(b, p, -1, L)[:, :, :nc] @ CP.transpose(0, 1, 3, 2)  # (B, p, nc, n)
        inner = Gc.reshape(b, p, 1, -1) @ starts.reshape(b, 1, K, -1).transpose(0, 1, 3, 2)
        return RR, sums[..., 0], inner[:, :, 0]

    def state_at(self, u: Array, S: Array, j: int, i: int = 0) -> Array:
        """The states (B x n) at sample j of a :meth:`run` with input ``u`` (as given to it)
        and chunk states ``S``."""
        c, l = divmod(j, self.L)
        x = (self.P[:, l] @ S[:, c, :, None])[..., 0]
        if l:
            cols = [(i, u)] if u.ndim == 1 else [(k, u[:, k]) for k in range(u.shape[1])]
            for k, uk in cols:
                AB = (self.P[:, l - 1 :: -1] @ self.Bd[:, None, :, k, None])[..., 0]  # (B, l, n)
                x = x + np.einsum("bln,l->bn", AB, uk[c * self.L : j])
        return x

    def step_state(self) -> Array:
        """x_inf = (I - Ad)^-1 b of the second input (B x n): a unit step on it from rest
        gives x[k] = x_inf - Ad^k x_inf (a stable loop has no pole at z = 1)."""
        b = self.Bd[:, :, 1:2]
        return np.asarray(np.linalg.solve(np.eye(self.n) - self.Ad, b)[..., 0], dtype=float)

    def free_length(self, n_max: int) -> int:
        """Samples until every free response has decayed below 1e-17 of its start. Stopping
        there matters: decaying further it would turn subnormal, and subnormal arithmetic is
        ~100 times slower on common CPUs."""
        rho = float(np.max(self.rho)) if self.rho.size else 0.0
        if rho >= 1.0:
            return n_max
        if rho <= 0.0:
            return min(n_max, self.n + 1)
        return min(n_max, int(math.ceil(-39.0 / math.log(rho))) + self.n + 1)


class SampledLoop:
    """One sampled linear system x[k+1] = Ad x[k] + Bd u[k], y[k] = C x[k] + D u[k] (Bd with
    one column per input): a :class:`LoopBatch` of one, with its arrays unbatched. ``eig``
    are the continuous poles."""

    def __init__(
        self, sys: ClosedLoop, h: float, eig: NDArray[Any], B_extra: Array | None = None
    ) -> None:
        B = sys.B if B_extra is None else np.hstack([sys.B, B_extra])
        self.batch = _sampled_batch(sys.A[None], B[None], sys.C[None], sys.D[None], eig[None], h)

    @classmethod
    def of(cls, batch: LoopBatch) -> SampledLoop:
        """The loop of a batch of one."""
        assert batch.size == 1
        loop = cls.__new__(cls)
        loop.batch = batch
        return loop

    def run(self, u: Array, x0: Array, i: int = 0) -> tuple[Array, Array]:
        """Outputs (p x N) for input ``u`` from state ``x0``, and the states at the chunk
        starts (for :meth:`state_at`); ``u`` as :meth:`LoopBatch.run` takes it."""
        Y, S = self.batch.run(u, np.asarray(x0, dtype=float)[None], i)
        return Y[0], S[0]

    def state_at(self, u: Array, S: Array, j: int, i: int = 0) -> Array:
        """The state at sample j of a :meth:`run` with input ``u`` and chunk states ``S``."""
        return self.batch.state_at(u, S[None], j, i)[0]


def sampled_loop(sys: ClosedLoop, h: float, B_extra: Array | None = None) -> SampledLoop | None:
    """The :class:`SampledLoop` of a stable closed loop; None when it is unstable."""
    eig = np.linalg.eigvals(sys.A)
    if not np.all(eig.real < 0):
        return None
    return SampledLoop(sys, h, eig, B_extra)


def loop_batch(
    plants: list[StateSpaceMatrices], law: Law, h: float, trim: bool = False
) -> tuple[LoopBatch | None, list[int]]:
    """The sampled closed loops ``law`` makes around each of ``plants`` (of one order), as
    :func:`loop_of` makes them, batched: the stable ones together, and where each stands in
    ``plants`` (an unstable or non-finite loop is left out)."""
    Ap, Bp, Cp = (np.stack([getattr(p, m) for p in plants]) for m in "ABC")
    return loop_batch_of(Ap, Bp, Cp, law, h, trim)


def rate_problem(law: Law, h: float) -> str | None:
    """Why a discrete ``law`` cannot fly in a log of period ``h`` (its loop rate must be a
    whole multiple N of the log's, within 1e-6, so that log sample j is tick j N), or None."""
    if not (law.closed_loop and law.discrete) or law.rate_hz is None:
        return None
    ratio = law.rate_hz * h
    if ratio < 1 - 1e-6 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        return (
            f"the law's loop rate {law.rate_hz:g} Hz is not a whole multiple of the log's "
            f"rate {1 / h:g} Hz: auvid needs log sample j to be loop tick j N; condition the "
            "log at a rate that divides the loop rate ([conditioning] rate_hz), or give the "
            "law's rate_hz"
        )
    return None


def ticks_per_sample(law: Law, h: float) -> int:
    """How many ticks of a discrete ``law`` fall in one log sample of period ``h``."""
    if not (law.closed_loop and law.discrete):
        return 1
    return max(1, int(round(h / law.period_for(h))))


def delay_in_samples(law: Law, h: float) -> float:
    """The law's delay from command to fin in log samples (ticks / N)."""
    if not (law.closed_loop and law.discrete):
        return 0.0
    return float(law.delay_samples) / ticks_per_sample(law, h)


def loop_batch_of(
    Ap: Array, Bp: Array, Cp: Array, law: Law, h: float, trim: bool = False
) -> tuple[LoopBatch | None, list[int]]:
    """:func:`loop_batch` of plants given by their matrices stacked (outputs [q, theta], no
    direct feedthrough)."""
    if law.closed_loop and law.discrete:
        return _discrete_batch(Ap, Bp, Cp, law, h, trim)
    sys = continuous_loops(Ap, Bp, Cp, law)
    finite = np.flatnonzero(np.all(np.isfinite(sys.A), axis=(1, 2)))
    eig = np.linalg.eigvals(sys.A[finite])
    stable = np.all(eig.real < 0, axis=1)
    keep = [int(i) for i in finite[stable]]
    if not keep:
        return None, []
    if len(keep) < Ap.shape[0]:  # leave the others out (when all are kept, no copies)
        sys = ClosedLoop(sys.A[keep], sys.B[keep], sys.C[keep], sys.D[keep])
        Bp, eig = Bp[keep], eig[stable]
    B = sys.B
    if trim:  # the plant's fin input (trim_input); the law's states do not see it
        B = np.zeros((*sys.B.shape[:2], 2))
        B[:, :, :1] = sys.B
        B[:, : Bp.shape[1], 1:] = Bp
    return _sampled_batch(sys.A, B, sys.C, sys.D, eig, h), keep


def _discrete_batch(
    Ap: Array, Bp: Array, Cp: Array, law: Law, h: float, trim: bool
) -> tuple[LoopBatch | None, list[int]]:
    """The loops of a discrete law at its ticks, seen at the log's samples (every N-th tick,
    theta_r held over the N ticks between samples)."""
    m = law.matrices(h)
    assert m.period_s is not None
    dp = discrete_plants(Ap, Bp, Cp, m.period_s, law.delay_samples)
    Ad, Bd, C, D = close_discrete(dp, m, law.fin_per_command_rad, trim)
    Ad, Bd = lift(Ad, Bd, ticks_per_sample(law, h))
    finite = np.flatnonzero(np.all(np.isfinite(Ad), axis=(1, 2)))
    rho = np.max(np.abs(np.linalg.eigvals(Ad[finite])), axis=1)
    keep = [int(i) for i, r in zip(finite, rho, strict=True) if r < 1.0]
    if not keep:
        return None, []
    if len(keep) < Ap.shape[0]:
        Ad, Bd, C, D = Ad[keep], Bd[keep], C[keep], D[keep]
    return LoopBatch(Ad, Bd, C, D, rho[rho < 1.0]), keep


def _sampled_batch(
    A: Array, B: Array, C: Array, D: Array, eig: NDArray[Any], h: float
) -> LoopBatch:
    """The :class:`LoopBatch` of continuous loops z' = A z + B u, y = C z + D u (a leading
    axis of loops; D for the first input only, the others enter no output directly)
    sampled at h with the inputs held, ``eig`` their poles."""
    Ad, Bd = discretise(A, B, h)
    Dp = np.zeros((*C.shape[:2], B.shape[2]))
    Dp[:, :, : D.shape[2]] = D
    rho = np.max(np.exp(eig.real * h), axis=1) if eig.shape[1] else np.zeros(A.shape[0])
    return LoopBatch(Ad, Bd, C, Dp, rho)


def loop_of(
    plant: StateSpaceMatrices, law: Law, h: float, trim: bool = False
) -> SampledLoop | None:
    """The sampled closed loop ``law`` makes around ``plant`` (continuous as in Figure 9, or
    digital), with a trim input when asked; None when it is unstable."""
    batch, _ = loop_batch([plant], law, h, trim)
    return None if batch is None else SampledLoop.of(batch)


def closed_loop(plant: StateSpaceMatrices, law: Law) -> ClosedLoop:
    """The continuous loop of Figure 9 around ``plant`` (outputs [q, theta])."""
    return continuous_loops(plant.A, plant.B, plant.C, law)


def law_states(law: Law, h: float) -> int:
    """How many states the law itself has in a loop of log period ``h``."""
    return law.matrices(h).states if law.closed_loop else 0


def commands_in_flight(law: Law) -> int:
    """How many commands are on their way to the fin in a discrete loop (states of it)."""
    if not (law.closed_loop and law.discrete):
        return 0
    m, f = split_delay(law.delay_samples)
    return m + (1 if f > 0 else 0)


def loop_state(
    plant_x: Array, law: Law, h: float, law_x: Array | None = None, commands: Array | None = None
) -> Array:
    """The state of :func:`loop_of`'s loop from its parts: the plant's, then the law's, then
    (a discrete loop) the commands in flight, newest first; parts not given start at 0."""
    nb, nl = commands_in_flight(law), law_states(law, h)
    n = plant_x.size
    z = np.zeros(n + nl + nb)
    z[:n] = plant_x
    if law_x is not None and nl:
        z[n : n + nl] = law_x
    if commands is not None and nb:
        z[n + nl :] = commands
    return z


def loop_states(plant: StateSpaceMatrices, law: Law, h: float) -> int:
    """How many states the loop of :func:`loop_of` has."""
    return plant.A.shape[0] + commands_in_flight(law) + law_states(law, h)


def trim_input(plant: StateSpaceMatrices, law: Law) -> Array:
    """Where a constant fin offset (trim, rad) enters a continuous closed loop's state: the
    plant's fin input; the law's states do not see it. The logged delta is the law's
    command, without the offset."""
    return np.vstack([plant.B, np.zeros((law_states(law, 0.0), 1))])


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


def _law_while_saturated(
    law: Law, m: LawMatrices, x0: Array, W: Array, h: float
) -> tuple[Array, Array]:
    """A continuous law's states (nl x M) and commands (M) while the fin is held at a limit:
    the law goes on integrating its inputs ``W`` (3 x M: theta_r, theta, q at the samples),
    one Euler step a sample, unless it holds when saturated (anti-windup)."""
    M = W.shape[1]
    if not m.states or law.holds_when_saturated:
        X = np.repeat(x0[:, None], M, axis=1)
    elif not np.any(m.A):  # integrators: a running sum
        BW = m.B @ W
        X = x0[:, None] + h * np.concatenate([np.zeros((m.states, 1)), np.cumsum(BW[:, :-1], 1)], 1)
    else:
        X = np.empty((m.states, M))
        x = x0.copy()
        for k in range(M):
            X[:, k] = x
            x = x + h * (m.A @ x + m.B @ W[:, k])
    return X, law.fin_per_command_rad * (m.C @ X + m.D @ W)[0]


def simulate_saturated(
    plant: StateSpaceMatrices,
    law: Law,
    u: Array,
    x0: Array,
    h: float,
    trim: float = 0.0,
) -> Array | None:
    """Closed loop with fin saturation; outputs [theta, q, delta] (3 x N) or None.

    ``trim``: a constant fin offset (rad) the plant sees on top of the fin, which itself
    saturates (it stands for buoyancy and centre-of-gravity moments, not for the actuator).

    Two linear regimes, each simulated with the fast sampled filters: the closed loop while
    |delta| stays within the limit, and the plant under a constant +-limit fin (the law
    keeps integrating) while the law asks for more on that side; a demand that jumps past
    the other limit moves the fin there at once. A regime ends at the first sample past its
    condition, so switching times are rounded to the samples; the state carries over
    exactly. Cost: one pass over the rest of the log per switch. A law that holds when
    saturated (anti-windup) keeps its state while saturated.

    x0 is the plant state followed by the law's (a continuous law).
    """
    lim = law.fin_limit_rad if law.fin_limit_rad is not None else np.inf
    loop = loop_of(plant, law, h, bool(trim))
    if loop is None:
        return None
    # The plant alone under the fin (no stability required: the fin is held, not fed back).
    popen = closed_loop(plant, PID(closed_loop=False))
    ploop = SampledLoop(popen, h, np.linalg.eigvals(plant.A))
    m = law.matrices(None)
    n, N = plant.A.shape[0], u.size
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
        X, asked = _law_while_saturated(law, m, z[n:], np.vstack([u[k:], th, q]), h)
        # the stretch ends where the demand is no longer beyond this limit: within it, or
        # straight past the other one (the linear regime then starts there, at that limit)
        back = np.flatnonzero(asked[1:] * math.copysign(1.0, fin) <= lim) + 1
        j = int(back[0]) if back.size else N - k
        out[0, k : k + j], out[1, k : k + j], out[2, k : k + j] = th[:j], q[:j], fin
        if not np.all(np.isfinite(out[:2, k : k + j])) or np.abs(out[:2, k : k + j]).max() > 1e6:
            return None
        if not back.size:
            break
        xp = ploop.state_at(held, Sp, j)
        z = np.concatenate([xp, X[:, j]])
        k += j
    return out


def simulate(
    plant: StateSpaceMatrices,
    law: Law,
    u: Array,
    x0: Array,
    h: float,
    trim: float = 0.0,
) -> Array | None:
    """Outputs [theta, q, delta] (closed loop) or [theta, q] (open loop), p x N, or None.
    ``trim``: a constant fin offset the plant sees on top of the fin (rad). ``x0``: the
    plant's state and the law's, or the whole loop's state (:func:`loop_state`); a digital
    loop's commands in flight, when ``x0`` leaves them out, start at 0."""
    x0 = np.asarray(x0, dtype=float)
    n = plant.A.shape[0]
    if x0.size != loop_states(plant, law, h):
        x0 = loop_state(x0[:n], law, h, law_x=x0[n:] if x0.size > n else None)
    loop = loop_of(plant, law, h, bool(trim))
    y = None
    if loop is not None:
        drive = np.column_stack([u, np.full(u.size, trim)]) if trim else u
        y = loop.run(drive, x0)[0]
        y = y if np.all(np.isfinite(y)) else None
    if law.closed_loop and law.fin_limit_rad is not None:
        if y is None or np.max(np.abs(y[2])) > law.fin_limit_rad:
            return simulate_saturated(plant, law, u, x0, h, trim)
    return y
