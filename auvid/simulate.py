"""The closed loop of Figure 9 simulated, fast and exactly, for any law: linear
(:mod:`auvid.sampling`), or at its limits.

With fin limits the loop is not linear. A continuous law: :func:`simulate_saturated`
switches between two linear regimes (fin free, fin at its limit) at the samples. A discrete
law: :func:`simulate_clamped` switches, at the law's ticks, between the linear regimes its
clamps make (the command at its bound, which the output clamp and the fin limit set; each
clamped state, an integrator, at its bound; a PID's integrator held by its anti-windup),
each simulated exactly as a linear loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from auvid.control.law import Law, LawMatrices
from auvid.control.loop import Actuator, close_regime, discrete_plants
from auvid.control.pid import PID
from auvid.loopbatch import LoopBatch, SampledLoop
from auvid.models import StateSpaceMatrices
from auvid.sampling import (
    closed_loop,
    loop_of,
    loop_state,
    loop_states,
    sampled_batch,
    ticks_per_sample,
)

__all__ = ["Regimes", "run_regimes", "simulate_saturated", "simulate_clamped", "simulate"]

# A clamped flight that switches regime more often than this per tick chatters: unusable.
MAX_SWITCHES_PER_TICK = 0.5
DIVERGED = 1e6  # rad: a flight beyond this has left any model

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


class Regimes:
    """The linear regimes of a discrete law's loop around one plant, each built once.

    Each regime's outputs at the ticks are [theta, q, fin, asked, watched...]
    (:func:`~auvid.control.loop.close_regime`), and with a servo of finite bandwidth the
    servo's own fin last."""

    def __init__(
        self,
        plant: StateSpaceMatrices,
        law: Law,
        h: float,
        trim: float,
        actuator: Actuator | None = None,
    ) -> None:
        self.law, self.trim = law, trim
        self.m = law.matrices(h)
        assert self.m.period_s is not None
        self.dp = discrete_plants(
            plant.A, plant.B, plant.C, self.m.period_s, law.delay_samples, actuator
        )
        self.clamps = law.state_clamps
        self.watch = [(self.m.A[i], self.m.B[i]) for i in self.clamps]
        self.bound = law.command_bound
        servo = actuator is not None and actuator.bandwidth_hz is not None
        self.servo = plant.A.shape[0] if servo else None  # the servo's state, after the plant's
        self._built: dict[tuple[int, tuple[int, ...]], SampledLoop] = {}

    def loop(self, cmd: int, held: tuple[int, ...]) -> SampledLoop:
        """The regime with the command at ``cmd`` times its bound (0: free) and each clamped
        state at ``held[i]`` times its bound (0: free)."""
        key = (cmd, held)
        if key not in self._built:
            fixed: dict[int, float | None] = {
                i: s * b for (i, b), s in zip(self.clamps.items(), held, strict=True) if s
            }
            if cmd and self.law.holds_when_saturated:
                fixed.setdefault(0, None)  # a PID's integrator waits for the fin
            mr, a0, u0 = self.law.clamped(self.m.period_s, fixed)
            command = None if not cmd else cmd * float(self.bound or 0.0)
            Ad, Bd, C, D = close_regime(
                self.dp, mr, a0, u0, command, self.law.fin_per_command_rad, self.trim, self.watch
            )
            if self.servo is not None:
                row = np.zeros((1, C.shape[1]))
                row[0, self.servo] = 1.0
                C, D = np.vstack([C, row]), np.vstack([D, np.zeros((1, D.shape[1]))])
            with np.errstate(all="ignore"):  # a trial model past any number: never stable
                finite = bool(np.all(np.isfinite(Ad)))
                rho = np.array([np.max(np.abs(np.linalg.eigvals(Ad))) if finite else np.inf])
            self._built[key] = SampledLoop.of(LoopBatch(Ad[None], Bd[None], C[None], D[None], rho))
        return self._built[key]


def _switch(
    Y: Array,
    cmd: int,
    held: tuple[int, ...],
    bound: float | None,
    clamps: list[float],
    entered: bool = True,
) -> tuple[int, int, tuple[int, ...]]:
    """The first tick j of outputs ``Y`` (rows theta, q, fin, asked, watched...) where the
    regime must change, and the regime from there (``len(Y[0])`` when none): a free command
    or state enters its clamp from tick 0 on, a clamped one leaves from tick 1 on when
    ``Y`` starts at the tick the regime was ``entered`` (that tick is the clamp's), from
    tick 0 on when it goes on from an earlier run."""
    T = Y.shape[1]
    # each test: (signal, its bound, its clamp now); hit where the regime must change
    tests = [] if bound is None else [(Y[3], bound, cmd)]
    tests += [(Y[4 + k], b, s) for k, (s, b) in enumerate(zip(held, clamps, strict=True))]
    hits = []
    for sig, b, s in tests:
        hit = np.abs(sig) > b if not s else s * sig <= b
        if s and entered:
            hit[:1] = False
        hits.append(hit)
    firsts = [int(np.argmax(h)) if h.any() else T for h in hits]
    first = min(firsts, default=T)
    if first == T:
        return T, cmd, held
    new = []
    for (sig, b, s), f in zip(tests, firsts, strict=True):
        if f != first:
            new.append(s)
            continue
        v = float(sig[first])
        new.append(0 if abs(v) <= b else (1 if v > 0 else -1))
    if bound is None:
        return first, cmd, tuple(new)
    return first, new[0], tuple(new[1:])


def run_regimes(
    reg: Regimes,
    r: Array,
    z0: Array,
    first_bad: Callable[[Array, Array], int | None],
    max_switches: float,
    window: int | None = None,
    rows: int | None = None,
) -> tuple[Array, int, str, Array]:
    """The loop of ``reg`` driven by ``r`` (one theta_r a tick) from the whole loop's state
    ``z0``, regime by regime: each is a linear loop, run until the first tick where a clamp
    is entered or left, where the next regime starts from the state there, exactly. The
    command is clamped at its bound the tick it asks beyond it, and released the first tick
    after that it asks within it; a clamped state (an integrator) is held at its bound from
    the tick its update would pass it until the tick its update would move it back inside.

    Returns the outputs at the ticks (the regimes' rows, NaN where not flown), the tick it
    stopped at, why, and the loop's state there: "done", "bad" (``first_bad`` of a regime's
    outputs and the state they start from found a tick, the first not recorded) or
    "chatter" (more than ``max_switches`` switches). ``window``: the ticks of each regime's
    first run, doubled while it holds (None: all of them for the first regime, 64 after a
    switch). ``rows``: the outputs kept, the first ones (None: all)."""
    T = r.size
    drive_all = np.column_stack([r, np.ones(T)])
    clamps = list(reg.clamps.values())
    cmd, held = 0, tuple(0 for _ in clamps)
    p = reg.loop(cmd, held).batch.p if rows is None else rows
    out = np.full((p, T), np.nan)
    z = np.array(z0, dtype=float)
    k, switches, entered = 0, 0, True
    after = 64 if window is None else max(1, window)  # a switched regime's first run
    window = T if window is None else after
    while k < T:
        loop = reg.loop(cmd, held)
        end = min(T, k + window)
        drive = drive_all[k:end]
        with np.errstate(all="ignore"):
            Y, S = loop.run(drive, z)
        j, new_cmd, new_held = _switch(Y, cmd, held, reg.bound, clamps, entered)
        bad = first_bad(Y[:, :j], z)  # only the ticks this regime flies are the loop's
        if bad is not None:
            out[:, k : k + bad] = Y[:p, :bad]
            return out, k + bad, "bad", loop.state_at(drive, S, bad) if bad else z
        out[:, k : k + j] = Y[:p, :j]
        if j == Y.shape[1]:  # no change within the window: on, and look further next time
            z = loop.state_at(drive, S, end - k)
            k, window, entered = end, window * 2, False
            continue
        z = loop.state_at(drive, S, j) if j else z
        k += j
        cmd, held, entered = new_cmd, new_held, True
        switches += 1
        if switches > max_switches:
            return out, k, "chatter", z
        window = after
    return out, T, "done", z


def _unusable(Y: Array, z: Array) -> int | None:
    """The first tick a fit's flight has diverged or gone non-finite at (None: none)."""
    if np.all(np.isfinite(Y[:3])) and not np.abs(Y[:2]).max(initial=0.0) > DIVERGED:
        return None  # the usual answer, found without a tick-by-tick pass
    bad = ~np.all(np.isfinite(Y[:3]), axis=0) | np.any(np.abs(Y[:2]) > DIVERGED, axis=0)
    return int(np.argmax(bad)) if bad.any() else None


def simulate_clamped(
    plant: StateSpaceMatrices,
    law: Law,
    u: Array,
    x0: Array,
    h: float,
    trim: float = 0.0,
) -> Array | None:
    """A discrete law's loop through its clamps; outputs [theta, q, delta] at the log's
    samples (3 x N), or None when it diverges or chatters.

    At the law's ticks (N per log sample, theta_r held), regime by regime
    (:func:`run_regimes`). ``x0``: the whole loop's state
    (:func:`~auvid.sampling.loop_state`)."""
    reg = Regimes(plant, law, h, trim)
    N = ticks_per_sample(law, h)
    r = np.repeat(np.asarray(u, dtype=float), N)
    T = r.size
    out, _, status, _ = run_regimes(reg, r, x0, _unusable, MAX_SWITCHES_PER_TICK * T + 8, rows=3)
    return out[:, ::N] if status == "done" else None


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
    if law.closed_loop and law.discrete and law.saturable:
        return simulate_clamped(plant, law, u, x0, h, trim)
    if law.closed_loop and law.fin_limit_rad is not None:
        if y is None or np.max(np.abs(y[2])) > law.fin_limit_rad:
            return simulate_saturated(plant, law, u, x0, h, trim)
    return y
