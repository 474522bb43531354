"""The closed loop of Figure 9, simulated fast and exactly, for any law.

A pitch model (outputs q, theta) under a law (:mod:`auvid.control`: the paper's PID, a
digital autopilot, any discrete state space) is one linear system from theta_r to [theta, q,
delta] (:mod:`auvid.control.loop` assembles it). The logged theta_r is held constant between
samples (zero-order hold), so the exact discretisation expm([[A, B], [0, 0]] h) of a
continuous loop, or a discrete law's loop at its ticks (every N-th tick a log sample), gives
the sampled response without approximation: x[k+1] = Ad x[k] + Bd u[k], y = C x + D u.

The sampled loops are simulated by :mod:`auvid.loopbatch` (in chunks of matrix products,
exact to rounding, many candidates at once).

Open-loop logs (``closed_loop=False``): the logged delta drives the model and the outputs are
[theta, q]. With fin limits the loop is not linear; :func:`simulate_saturated` switches
between two linear regimes (fin free, fin at its limit) at the samples.
"""

from __future__ import annotations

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
from auvid.loopbatch import LoopBatch, SampledLoop
from auvid.models import StateSpaceMatrices

__all__ = [
    "closed_loop",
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


def sampled_loop(sys: ClosedLoop, h: float, B_extra: Array | None = None) -> SampledLoop | None:
    """The :class:`SampledLoop` of a stable closed loop; None when it is unstable."""
    eig = np.linalg.eigvals(sys.A)
    if not np.all(eig.real < 0):
        return None
    B = sys.B if B_extra is None else np.hstack([sys.B, B_extra])
    return SampledLoop.of(
        _sampled_batch(sys.A[None], B[None], sys.C[None], sys.D[None], eig[None], h)
    )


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
    eig = np.linalg.eigvals(plant.A)[None]
    ploop = SampledLoop.of(
        _sampled_batch(popen.A[None], popen.B[None], popen.C[None], popen.D[None], eig, h)
    )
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
