"""Sampled linear systems simulated fast and exactly: many at once, in chunks.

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
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["CHUNK", "SCAN", "LoopBatch", "SampledLoop"]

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
    one column per input): a :class:`LoopBatch` of one, with its arrays unbatched."""

    batch: LoopBatch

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
