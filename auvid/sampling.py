"""The closed loops sampled on a log's grid: a law (:mod:`auvid.control`) around many
candidate plants at once, as :class:`~auvid.loopbatch.LoopBatch` es.

A pitch model (outputs q, theta) under a law (the paper's PID, a digital autopilot, any
discrete state space) is one linear system from theta_r to [theta, q, delta]
(:mod:`auvid.control.loop` assembles it). The logged theta_r is held constant between samples
(zero-order hold), so the exact discretisation expm([[A, B], [0, 0]] h) of a continuous
loop, or a discrete law's loop at its ticks (every N-th tick a log sample, theta_r held over
the N ticks), gives the sampled response without approximation: x[k+1] = Ad x[k] + Bd u[k],
y = C x + D u. Unstable or non-finite loops are left out of a batch (a fit gives them an
infinite cost). Open-loop logs (no law): the logged delta drives the model and the outputs
are [theta, q].
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.control.law import Law
from auvid.control.loop import (
    ClosedLoop,
    close_discrete,
    continuous_loops,
    discrete_plants,
    discretise,
    lift,
    split_delay,
)
from auvid.loopbatch import LoopBatch, SampledLoop
from auvid.models import StateSpaceMatrices

__all__ = [
    "sampled_loop",
    "sampled_batch",
    "loop_batch",
    "loop_batch_of",
    "loop_of",
    "closed_loop",
    "rate_problem",
    "ticks_per_sample",
    "delay_in_samples",
    "law_states",
    "commands_in_flight",
    "loop_state",
    "loop_states",
    "trim_input",
    "simulate_linear",
]

Array = NDArray[np.float64]


def sampled_loop(sys: ClosedLoop, h: float, B_extra: Array | None = None) -> SampledLoop | None:
    """The :class:`SampledLoop` of a stable closed loop; None when it is unstable."""
    eig = np.linalg.eigvals(sys.A)
    if not np.all(eig.real < 0):
        return None
    B = sys.B if B_extra is None else np.hstack([sys.B, B_extra])
    return SampledLoop.of(
        sampled_batch(sys.A[None], B[None], sys.C[None], sys.D[None], eig[None], h)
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
    return sampled_batch(sys.A, B, sys.C, sys.D, eig, h), keep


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


def sampled_batch(A: Array, B: Array, C: Array, D: Array, eig: NDArray[Any], h: float) -> LoopBatch:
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
