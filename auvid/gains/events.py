"""The sampled loop flown event by event: the exact reference that :func:`~auvid.gains.
response.fly` is held to, and what it flies wherever the servo's rate limit acts.

The controller samples theta and q every h; its demand saturates at the fin limit (the
command), reaches the servo after the delay and is held. Between events the plant (and
servo) evolve under a constant input, so each stretch is one matrix exponential: the servo's
rate limit splits a stretch into a slew at the limit rate (the fin a ramp) and a first-order
approach, at the instant the approach's rate falls below the limit, which is known in closed
form. Nothing is integrated numerically.

:class:`Events` keeps the loop's state between periods, so that a flight can be flown a
period at a time here and many periods at once elsewhere, the state handed across as the
regimes' loop state (:meth:`Events.loop_state`, :meth:`Events.take_loop_state`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from auvid.control.law import Law
from auvid.control.loop import discretise as zoh
from auvid.gains.sampled import ControlLoop, split_delay, with_actuator
from auvid.models import StateSpaceMatrices

__all__ = ["DIVERGED_RAD", "Events"]

Array = NDArray[np.float64]

DIVERGED_RAD = 10.0  # |theta| beyond this (573 deg): the flight has left any linear model


class _Stepper:
    """Advances the continuous state [plant, servo] over a stretch with a constant command."""

    def __init__(self, plant: StateSpaceMatrices, loop: ControlLoop) -> None:
        A, B, C = with_actuator(plant.A, plant.B, plant.C, loop.actuator)
        self.rate_limit = loop.actuator_rate_limit_rad_s
        self.wa = (
            None
            if loop.actuator_bandwidth_hz is None
            else 2.0 * math.pi * loop.actuator_bandwidth_hz
        )
        n = plant.A.shape[0]
        self.n = n
        if self.rate_limit is not None and self.wa is None:
            # a servo that only slews: its state is the fin, held once it arrives
            A = np.zeros((n + 1, n + 1))
            A[:n, :n], A[:n, n:] = plant.A, plant.B
            B = np.zeros((n + 1, 1))
            C = np.hstack([C, np.zeros((2, 1))])
        self.A, self.B, self.C = A, B, C
        self.has_servo = A.shape[0] > n
        ns = A.shape[0]
        # slewing: the fin state moves at a constant rate, which is the input
        self.A_slew = np.zeros((ns, ns))
        self.A_slew[:n, :n], self.A_slew[:n, n:] = plant.A, plant.B
        self.B_slew = np.zeros((ns, 1))
        if self.has_servo:
            self.B_slew[n, 0] = 1.0
        self._cache: dict[tuple[str, float], tuple[Array, Array]] = {}

    def _mats(self, kind: str, T: float, keep: bool = True) -> tuple[Array, Array]:
        """Phi, Gamma of a stretch; stretches of the recurring lengths (the output grid, the
        delay's fraction) are kept, the one-off lengths of slews are not."""
        key = (kind, T)
        m = self._cache.get(key)
        if m is None:
            A, B = (self.A, self.B) if kind == "linear" else (self.A_slew, self.B_slew)
            m = zoh(A, B, T)
            if keep:
                self._cache[key] = m
        return m

    def linear(self, T: float) -> tuple[Array, Array]:
        """Phi and the input column of a stretch of length T with the command held (no
        rate limit), as :meth:`advance` takes it."""
        Phi, G = self._mats("linear", T)
        return Phi, np.ascontiguousarray(G[:, 0])

    def fin(self, s: Array, command: float) -> float:
        return float(s[self.n]) if self.has_servo else command

    def advance(self, s: Array, c: float, T: float) -> Array:
        if T <= 0:
            return s
        R = self.rate_limit
        if R is not None:
            gap = c - float(s[self.n])
            reach = R / self.wa if self.wa is not None else 0.0  # |c - d| below which no slew
            if abs(gap) > reach:
                t_slew = (abs(gap) - reach) / R
                rate = math.copysign(R, gap)
                if t_slew >= T:
                    Phi, G = self._mats("slew", T)
                    return Phi @ s + G[:, 0] * rate
                Phi, G = self._mats("slew", t_slew, keep=False)
                s = Phi @ s + G[:, 0] * rate
                if self.wa is None:
                    s[self.n] = c  # arrived exactly (rounding aside)
                T -= t_slew
                keep = False
            else:
                keep = True
            if self.wa is None:
                Phi, G = self._mats("slew", T, keep)
                return Phi @ s  # fin held at c
            Phi, G = self._mats("linear", T, keep)
            return Phi @ s + G[:, 0] * c
        Phi, G = self._mats("linear", T)
        return Phi @ s + G[:, 0] * c


class Events:
    """A flight of ``N`` controller samples from rest, flown a period at a time
    (:meth:`period`), with ``k`` output points a period (the samples among them); the
    traces it has flown so far in its arrays."""

    def __init__(
        self, plant: StateSpaceMatrices, law: Law, loop: ControlLoop, N: int, k: int
    ) -> None:
        self.h = h = loop.period_s
        self.m_d, self.f = split_delay(loop.delay_samples)
        self.st = st = _Stepper(plant, loop)
        self.N, self.k = N, k
        # split points in one period: the output grid and the instant the next command lands
        grid = [i / k for i in range(k)]
        cuts = sorted(set(grid + ([self.f] if self.f > 0 else [])))
        bounds = [*cuts, 1.0]
        self.segments = list(zip(bounds[:-1], bounds[1:], strict=True))
        self.at_grid = [grid.index(a) if a in grid else -1 for a, _ in self.segments]
        # without a rate limit every stretch of a period is one linear step: its matrices
        # are looked up once, not per sample
        self.steps = (
            None
            if st.rate_limit is not None
            else [st.linear((b - a) * h) for a, b in self.segments]
        )
        self.law = law
        self.m = law.matrices(h)
        self.sf = law.fin_per_command_rad
        self.bound = law.command_bound if law.command_bound is not None else math.inf
        self.s = np.zeros(st.A.shape[0])
        self.x = np.zeros(self.m.states)
        self.cmd = np.zeros(N)  # commands, by the sample that computed them
        self.demand = np.zeros(N)
        self.saturated = np.zeros(N, dtype=bool)
        n_out = N * k
        self.theta, self.q, self.fin, self.command, self.demand_out = (
            np.zeros(n_out) for _ in range(5)
        )

    def period(self, j: int, theta_r: float) -> bool:
        """Fly sample j's period; False (and theta, q NaN from here on) when theta has left
        any model at the sample."""
        st, k, f, m_d = self.st, self.k, self.f, self.m_d
        Ct, Cq = st.C[0], st.C[1]
        s = self.s
        theta_j, q_j = float(Ct @ s), float(Cq @ s)
        if not (abs(theta_j) < DIVERGED_RAD):
            self.theta[j * k :] = np.nan
            self.q[j * k :] = np.nan
            return False
        bound = self.bound
        u, self.x = self.law.demand(self.m, self.x, np.array([theta_r, theta_j, q_j]), bound)
        # the fin asked, and whether it saturates
        self.demand[j], self.saturated[j] = self.sf * u, abs(u) > bound
        cmd = self.cmd
        cmd[j] = self.sf * max(-bound, min(bound, u))
        early = cmd[j - m_d - 1] if j - m_d - 1 >= 0 else 0.0  # lands at f h into the period
        late = cmd[j - m_d] if j - m_d >= 0 else 0.0
        for si, (a, b) in enumerate(self.segments):
            c = early if (f > 0 and a < f) else late
            if self.at_grid[si] >= 0:
                i = j * k + self.at_grid[si]
                if si == 0:  # the state is the sample's own
                    self.theta[i], self.q[i] = theta_j, q_j
                else:
                    self.theta[i], self.q[i] = float(Ct @ s), float(Cq @ s)
                self.fin[i], self.command[i] = st.fin(s, c), c
                self.demand_out[i] = self.demand[j]
            if self.steps is None:
                s = st.advance(s, c, (b - a) * self.h)
            else:
                Phi, g = self.steps[si]
                s = Phi @ s + g * c
        self.s = s
        return True

    @property
    def in_flight(self) -> int:
        """The commands on their way at a sample: c[j-1] .. c[j-nb]."""
        return self.m_d + (1 if self.f > 0 else 0)

    def loop_state(self, j: int, plant_states: int) -> Array:
        """The state at sample j as the regimes' loops hold it: the plant's (and a servo's,
        ``plant_states`` of them), the law's, then the commands in flight, newest first."""
        past = [self.cmd[j - 1 - i] if j - 1 - i >= 0 else 0.0 for i in range(self.in_flight)]
        return np.concatenate([self.s[:plant_states], self.x, np.array(past)])

    def take_loop_state(self, j: int, z: Array, plant_states: int, fin: float) -> None:
        """Go on from sample j in the state ``z`` of :meth:`loop_state`'s layout; ``fin``:
        the fin held, for a servo that only slews (whose fin the regimes do not hold)."""
        n, nl = plant_states, self.m.states
        self.s = self.s.copy()
        self.s[:n] = z[:n]
        if self.s.size > n:
            self.s[n:] = fin
        self.x = np.array(z[n : n + nl], dtype=float)
        for i in range(self.in_flight):
            if j - 1 - i >= 0:
                self.cmd[j - 1 - i] = z[n + nl + i]
