"""The closed loop of Figure 9 simulated, fast and exactly, for any law: linear
(:mod:`auvid.sampling`), or at its limits.

With fin limits the loop is not linear; :func:`simulate_saturated` switches between two
linear regimes (fin free, fin at its limit) at the samples.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from auvid.control.law import Law, LawMatrices
from auvid.control.pid import PID
from auvid.loopbatch import SampledLoop
from auvid.models import StateSpaceMatrices
from auvid.sampling import closed_loop, loop_of, loop_state, loop_states, sampled_batch

__all__ = ["simulate_saturated", "simulate"]

Array = NDArray[np.float64]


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
        sampled_batch(popen.A[None], popen.B[None], popen.C[None], popen.D[None], eig, h)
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
