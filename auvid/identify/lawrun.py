"""A law run on a log's own signals: the fin it commands from the logged theta_r, theta and
q, and whether the flight came near its clamps."""

from __future__ import annotations

from typing import Any

import numpy as np

from auvid.control.law import Law
from auvid.control.loop import lift
from auvid.logs import FlightLog
from auvid.loopbatch import LoopBatch
from auvid.numeric import median
from auvid.sampling import ticks_per_sample

__all__ = ["REACH", "law_commands", "delay_in_whole_samples", "reaches_limits"]

Array = np.ndarray


def law_commands(log: FlightLog, law: Law) -> Array:
    """The fin (rad) ``law`` commands from the logged theta_r, theta and q, sample by sample,
    from a zero state: a continuous law integrated by the trapezoidal rule (its states are
    integrators, the PID's), a discrete one run at its ticks, N to a log sample, with the
    logged signals held between samples. An integrator's unknown start is a constant
    offset, which :func:`law_check` fits.

    A delay of d = m N + f ticks puts the fin of sample j at the command of tick (j - m) N -
    f: the command returned for sample j is that of tick j N - f, so that the fin follows
    it m whole samples later (:func:`delay_in_whole_samples`)."""
    assert log.theta_r is not None
    h = 1.0 / log.rate_hz
    W = np.vstack([log.theta_r, log.theta, log.q])
    m = law.matrices(h)
    if not m.states:
        u = m.D[0] @ W
    elif m.period_s is None:
        BW = m.B @ W
        X = np.concatenate(
            [np.zeros((m.states, 1)), np.cumsum(0.5 * (BW[:, 1:] + BW[:, :-1]) * h, 1)], 1
        )
        u = (m.C @ X)[0] + m.D[0] @ W
    else:
        N = ticks_per_sample(law, h)
        f = int(round(law.delay_samples)) % N
        if f == 0:
            u = _discrete_run(law, m, W, h)[0]
        else:  # every tick, then the tick f before each sample (the first: tick 0)
            ticks = _discrete_run(law, m, np.repeat(W, N, axis=1), h / N, ticks=1)[0]
            u = ticks[np.maximum(np.arange(W.shape[1]) * N - f, 0)]
    return np.asarray(law.fin_per_command_rad * u, dtype=float)


def delay_in_whole_samples(law: Law, h: float) -> int:
    """The whole log samples of a law's delay (its ticks beyond them are in
    :func:`law_commands`)."""
    if not (law.closed_loop and law.discrete):
        return 0
    return int(round(law.delay_samples)) // ticks_per_sample(law, h)


def _discrete_run(law: Law, m: Any, W: Array, h: float, ticks: int | None = None) -> Array:
    """A discrete law run from rest on the logged inputs ``W`` (3 x N, held over the N
    ticks of a sample of period ``h``; ``ticks`` given: that many): its command, then its
    states, at the samples ((1 + n) x N)."""
    A, B = lift(m.A, m.B, ticks_per_sample(law, h) if ticks is None else ticks)
    n = m.states
    C = np.vstack([m.C, np.eye(n)])
    D = np.vstack([m.D, np.zeros((n, 3))])
    batch = LoopBatch(A[None], B[None], C[None], D[None], np.ones(1))
    return np.asarray(batch.run(W.T, np.zeros((1, n)))[0][0], dtype=float)


REACH = 0.9  # of a bound: the log flew that close to a clamp, so the fit simulates them


def reaches_limits(log: FlightLog, law: Law) -> bool:
    """Whether the logged flight came near ``law``'s clamps (within :data:`REACH` of the
    command's bound, from the logged fin; of a clamped state's, from the law run on the
    logged signals, its unknown start fitted to the logged command): then the fit simulates
    them for every candidate; else the loop is linear near the logged flight."""
    if not (law.closed_loop and law.discrete and law.saturable) or log.theta_r is None:
        return False
    sf = law.fin_per_command_rad
    bound = law.command_bound
    if bound is not None and np.max(np.abs(log.delta)) >= REACH * abs(sf) * bound:
        return True
    if not law.state_clamps:
        return False
    h = 1.0 / log.rate_hz
    m = law.matrices(h)
    run = _discrete_run(law, m, np.vstack([log.theta_r, log.theta, log.q]), h)
    offset = median(log.delta / sf - run[0])  # the command the zero start leaves out
    for i, b in law.state_clamps.items():
        gain = float(m.C[0, i])
        est = run[1 + i] + (offset / gain if gain else 0.0)
        if np.max(np.abs(est)) >= REACH * b:
            return True
    return False
