"""Fin demand and response: a pitch model flown by the sampled controller through a pitch step
or a logged theta_r, with the computation delay, the fin servo and the fin limit.

The simulation is exact. :func:`fly_events` flies the loop event by event, a period at a
time (:mod:`~auvid.gains.events`): nothing is integrated numerically, and a test checks it
against a reference that integrates the same loop with 40 Runge-Kutta steps per sample.
:func:`fly` flies the same flight as a sequence of linear loops wherever it can (the command
free or at its limit, each clamped state free or at its bound, the servo's rate limit not
acting), each many periods at once by matrix products, and leaves the periods in which the
rate limit may act to the events; a test holds it to the events for every law, delay, servo
and limit. Within a design the periods flown one at a time are bounded
(:func:`event_budget`), so that a design ends in bounded time whatever its loop options.

Angles are radians inside; the metrics are reported in degrees.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from auvid.control.law import Law
from auvid.errors import DesignError, checked_init, checked_keywords
from auvid.gains.events import DIVERGED_RAD, Events
from auvid.gains.sampled import ControlLoop, closed_loop_matrix, discrete_plant
from auvid.models import StateSpaceMatrices

if TYPE_CHECKING:
    from auvid.simulate import Regimes

__all__ = [
    "SETTLING_BAND",
    "Flight",
    "StepMetrics",
    "FlightMetrics",
    "EVENT_BUDGET",
    "event_budget",
    "fly",
    "fly_events",
    "step_duration",
    "first_demand_saturates",
    "fly_step",
    "step_oversample",
    "step_metrics",
    "flight_metrics",
    "reference_at_samples",
]

Array = NDArray[np.float64]

EVENT_BUDGET = 400_000  # periods flown event by event in one design: 8-15 s of CPU
BUDGET_STRIDE = 4096  # periods flown between looks at the budget

SETTLING_BAND = 0.02  # settled: within 2 % of the final value from then on


@checked_init
@dataclass(frozen=True)
class Flight:
    """A flown response on the output grid (``oversample`` points per controller period).

    ``demand``: what the controller asked, before the fin limit; ``command``: what reached
    the servo (saturated, delayed); ``fin``: the fin the plant saw (the servo's output).
    ``saturated``: per controller sample, whether the demand exceeded the limit;
    ``clamped``: whether a limit was flown at all (the fin's, or the command's own clamp);
    ``limit_rad``: the fin at which the demand saturates (the smaller of the fin limit and
    the command's clamp times the fin per command; inf: none).
    """

    t: Array
    theta: Array
    q: Array
    theta_r: Array
    demand: Array
    command: Array
    fin: Array
    saturated: Array
    period_s: float
    diverged: bool
    clamped: bool = False
    limit_rad: float = math.inf

    def to_dict(self) -> dict[str, Any]:
        """The traces in degrees, for plots and notebooks."""
        deg = np.degrees
        return {
            "t_s": self.t.tolist(),
            "theta_deg": deg(self.theta).tolist(),
            "theta_r_deg": deg(self.theta_r).tolist(),
            "demand_deg": deg(self.demand).tolist(),
            "fin_deg": deg(self.fin).tolist(),
        }


@checked_keywords
def fly(
    plant: StateSpaceMatrices,
    gains: Law,
    loop: ControlLoop,
    theta_r: Array,
    *,
    oversample: int = 1,
    anti_windup: bool = False,
) -> Flight:
    """Fly ``plant`` from rest through ``theta_r`` (rad, one value per controller sample).

    ``oversample``: output points per controller period (the samples themselves are among
    them). ``anti_windup``: the integrator holds while the demand exceeds the fin limit.

    The flight :func:`fly_events` flies, at one point a period flown as a sequence of linear
    loops wherever the servo's rate limit does not act (:func:`_fly_regimes`).
    """
    k = max(int(oversample), 1)
    law = loop.law_in(gains, anti_windup)
    r = np.asarray(theta_r, dtype=float)
    ev = Events(plant, law, loop, int(r.size), k)
    # a PID with anti-windup asks again with its integrator held, and flies that ask
    # within the limit: not one of the regimes
    if k > 1 or law.holds_when_saturated:
        _charge(ev, ev.N)  # all of it one at a time: refused before it is flown
        diverged = _fly_events(ev, r, 0, charged=True)
    else:
        diverged = _fly_regimes(ev, plant, law, loop, r)
    return _flight(ev, r, diverged)


@checked_keywords
def fly_events(
    plant: StateSpaceMatrices,
    gains: Law,
    loop: ControlLoop,
    theta_r: Array,
    *,
    oversample: int = 1,
    anti_windup: bool = False,
) -> Flight:
    """:func:`fly` event by event (:class:`~auvid.gains.events.Events`), every period: the
    reference the regimes are held to."""
    r = np.asarray(theta_r, dtype=float)
    ev = Events(plant, loop.law_in(gains, anti_windup), loop, int(r.size), max(int(oversample), 1))
    return _flight(ev, r, _fly_events(ev, r, 0))


def _fly_events(
    ev: Events, r: Array, j: int, periods: int | None = None, charged: bool = False
) -> bool:
    """Fly ``periods`` periods (None: the rest) from sample j event by event, within the
    budget in force (:func:`event_budget`; ``charged``: already taken from it); whether
    the flight diverged."""
    end = r.size if periods is None else min(r.size, j + periods)
    for start in range(j, end, BUDGET_STRIDE):
        if not charged:
            _charge(ev, min(end, start + BUDGET_STRIDE) - start)
        for i in range(start, min(end, start + BUDGET_STRIDE)):
            if not ev.period(i, float(r[i])):
                return True
    return False


class _Budget:
    """What is left of an :func:`event_budget`, in periods."""

    def __init__(self, periods: float) -> None:
        self.periods = self.left = periods


_BUDGET: ContextVar[_Budget | None] = ContextVar("auvid_event_budget", default=None)


@contextmanager
def event_budget(periods: float | None = None) -> Iterator[_Budget]:
    """Within it, the flights :func:`fly` flies event by event may take ``periods``
    periods between them (a servo that only slews counts five, for its slews' matrix
    exponentials), and a flight that would take more is refused (:class:`DesignError`)
    naming the loop options that make it so: a design then ends in bounded time whatever
    its options (a rate-limited servo at 2 kHz through two-minute steps is millions).
    ``periods`` None: :data:`EVENT_BUDGET`. Gives the budget, whose ``left`` says what is
    left of it."""
    budget = _Budget(EVENT_BUDGET if periods is None else periods)
    token = _BUDGET.set(budget)
    try:
        yield budget
    finally:
        _BUDGET.reset(token)


def _charge(ev: Events, periods: int) -> None:
    """Take ``periods`` flown one at a time from the budget in force, refusing the design
    when it runs out (:func:`event_budget`)."""
    budget = _BUDGET.get()
    if budget is None:
        return
    slews = ev.st.rate_limit is not None and ev.st.wa is None
    budget.left -= periods * (5 if slews else 1)
    if budget.left >= 0:
        return
    why, fix = [], ["lower --rate-hz"]
    if ev.st.rate_limit is not None:
        rl = f"the servo's rate limit ({math.degrees(ev.st.rate_limit):g} deg/s, "
        if slews:
            why.append(rl + "--actuator-rate-limit-deg-s) without a bandwidth")
            fix.append("give the servo's bandwidth (--actuator-bandwidth-hz)")
        else:
            assert ev.st.wa is not None
            why.append(
                rl + "--actuator-rate-limit-deg-s), which acts in most periods against its "
                f"{ev.st.wa / (2.0 * math.pi):g} Hz bandwidth (--actuator-bandwidth-hz)"
            )
        fix.append("raise or drop --actuator-rate-limit-deg-s")
    if ev.law.holds_when_saturated:
        why.append("the given PID's anti-windup")
    if ev.k > 1:
        why.append(f"{ev.k} output points a period")
    raise DesignError(
        f"this design's flights at {1.0 / ev.h:g} Hz (--rate-hz) would take more than "
        f"{budget.periods:,.0f} periods flown one at a time, for "
        f"{' and '.join(why) or 'its loop'} (the flight it was flying: {ev.N:,} periods, "
        f"{ev.N * ev.h:g} s); {', or '.join(fix)}"
    )


def _flight(ev: Events, r: Array, diverged: bool) -> Flight:
    return Flight(
        np.arange(ev.N * ev.k, dtype=np.float64) * (ev.h / ev.k),
        ev.theta,
        ev.q,
        np.repeat(r, ev.k),
        ev.demand_out,
        ev.command,
        ev.fin,
        ev.saturated,
        ev.h,
        diverged,
        math.isfinite(ev.bound),
        ev.bound * abs(ev.sf),
    )


def _fly_regimes(
    ev: Events, plant: StateSpaceMatrices, law: Law, loop: ControlLoop, r: Array
) -> bool:
    """Fly ``ev`` at one point a period as :func:`fly_events` would, stretch by stretch as a
    sequence of linear loops (:func:`auvid.simulate.run_regimes`: the command free or at
    its bound, each clamped state free or at its bound), each run in chunks by matrix
    products rather than a period at a time: a few regime switches a step, so a two-minute
    flight at 2 kHz takes milliseconds, not seconds. Where the servo's rate limit may act in
    a period (:class:`_ServoCheck`), that period is flown by the events, and the regimes
    take over again from the state it leaves; so too where theta leaves any model. A
    stretch that chatters (more than one switch in eight periods) is left to the events.
    Whether the flight diverged."""
    from auvid.simulate import Regimes, run_regimes

    servo = loop.actuator_bandwidth_hz is not None
    reg = Regimes(plant, law, ev.h, 0.0, loop.actuator if servo else None)
    ns = plant.A.shape[0] + (1 if servo else 0)  # the plant's states the regimes hold
    check = _ServoCheck(ev, loop, ns)
    N, j, backoff = r.size, 0, 16
    while j < N:
        fin = check.fin0 = float(ev.st.fin(ev.s, 0.0))
        # more than one regime switch in eight periods chatters: the events fly it
        Y, n, status, z = run_regimes(reg, r[j:], ev.loop_state(j, ns), check, N / 8 + 8, 4096)
        _record(ev, reg, j, Y[:, :n])
        j += n
        if status == "done":
            return False
        ev.take_loop_state(j, z, ns, float(Y[2, n - 1]) if n else fin)
        periods = N if status == "chatter" else (1 if n >= 16 else backoff)
        backoff = 16 if n >= 16 else min(2 * backoff, 4096)
        if _fly_events(ev, r, j, periods):
            return True
        j += periods
    return False


def _commands(ev: Events, Y: Array) -> Array:
    """The fin command each tick of the regimes' outputs ``Y`` computed: its ask, clamped."""
    return ev.sf * np.clip(Y[3], -ev.bound, ev.bound)


def _record(ev: Events, reg: Regimes, j: int, Y: Array) -> None:
    """Write the regimes' outputs ``Y`` (ticks j on) into the flight ``ev``."""
    n = Y.shape[1]
    if not n:
        return
    sl = slice(j, j + n)
    ev.theta[sl], ev.q[sl], ev.command[sl] = Y[0], Y[1], Y[2]
    ev.demand[sl] = ev.demand_out[sl] = ev.sf * Y[3]
    ev.saturated[sl] = np.abs(Y[3]) > ev.bound
    ev.fin[sl] = Y[-1] if reg.servo is not None else Y[2]
    ev.cmd[sl] = _commands(ev, Y)


class _ServoCheck:
    """The first period of a regimes' stretch (outputs ``Y`` from the loop state ``z``) in
    which the flight is not the regimes' linear loop: where theta has left any model, or
    where the servo's rate limit may act. With a bandwidth, the rate limit acts only while
    the fin is more than R / wa from its command; within a period the gap shrinks between
    the instants a command lands, so a period is linear when the fin at the sample is within
    R / wa of both commands of the period and they of each other (a bound, so that a period
    it leaves to the events may yet have been linear). A servo that only slews is linear
    only while it holds: both commands of the period equal the fin it arrived at."""

    def __init__(self, ev: Events, loop: ControlLoop, ns: int) -> None:
        self.ev, self.ns = ev, ns
        self.rate_limit = loop.actuator_rate_limit_rad_s
        bw = loop.actuator_bandwidth_hz
        self.reach = (
            None
            if bw is None or self.rate_limit is None
            else (self.rate_limit / (2.0 * math.pi * bw))
        )
        self.fin0 = 0.0  # a slewing servo's fin at the stretch's start

    def __call__(self, Y: Array, z: Array) -> int | None:
        bad = ~(np.abs(Y[0]) < DIVERGED_RAD)
        T = Y.shape[1]
        if self.rate_limit is not None and T:
            ev = self.ev
            nb, m_d = ev.in_flight, ev.m_d
            past = z[self.ns + ev.m.states :][::-1]  # c[-nb] .. c[-1] of this stretch
            cmds = np.concatenate([past, _commands(ev, Y)])
            t = np.arange(T) + nb
            late = cmds[t - m_d]
            early = cmds[t - m_d - 1] if ev.f > 0 else late
            if self.reach is not None:
                d0 = Y[-1]
                gap = np.maximum(np.abs(early - d0), np.abs(late - d0))
                bad |= np.maximum(gap, np.abs(late - early)) > self.reach
            else:
                held = np.concatenate([[self.fin0], late[:-1]])
                bad |= (early != held) | (late != held)
                self.fin0 = float(late[-1])
        return int(np.argmax(bad)) if bad.any() else None


def step_duration(plant: StateSpaceMatrices, gains: Law, loop: ControlLoop) -> float:
    """Long enough to settle: eight time constants of the slowest closed-loop pole of the
    linear sampled loop, at least 10 s and at most 120 s."""
    Acl, _, _ = closed_loop_matrix(discrete_plant(plant, loop), loop.law_in(gains))
    rho = float(np.max(np.abs(np.linalg.eigvals(Acl))))
    if not 0 < rho < 1:
        return 120.0
    tau = -loop.period_s / math.log(rho)
    return float(min(120.0, max(10.0, 8.0 * tau)))


def step_oversample(rate_hz: float) -> int:
    """Output points per period for a step: about 200 per second (intersample peaks within
    a fraction of the motion), 1 to 10 per period."""
    return int(min(10, max(1, round(200.0 / rate_hz))))


def first_demand_saturates(gains: Law, loop: ControlLoop, step_rad: float) -> bool:
    """Whether a step's first command, from rest, already asks beyond the limit the loop
    flies (the fin's, or the command's own clamp): the step's fin check then fails for
    certain, whatever follows, so a search need not fly it (what :func:`fly` computes at
    its first sample, alone)."""
    law = loop.law_in(gains)
    bound = law.command_bound if law.command_bound is not None else math.inf
    if not math.isfinite(bound):
        return False
    m = law.matrices(loop.period_s)
    u, _ = law.demand(m, np.zeros(m.states), np.array([float(step_rad), 0.0, 0.0]), bound)
    return bool(abs(u) > bound)


@checked_keywords
def fly_step(
    plant: StateSpaceMatrices,
    gains: Law,
    loop: ControlLoop,
    step_rad: float,
    duration_s: float | None = None,
    *,
    oversample: int | None = None,
    anti_windup: bool = False,
) -> Flight:
    """A pitch step of ``step_rad`` at t = 0 from rest (``oversample`` None: about 200
    output points per second)."""
    T = duration_s if duration_s is not None else step_duration(plant, gains, loop)
    N = int(math.ceil(T * loop.rate_hz)) + 1
    k = oversample if oversample is not None else step_oversample(loop.rate_hz)
    return fly(plant, gains, loop, np.full(N, step_rad), oversample=k, anti_windup=anti_windup)


def reference_at_samples(t_log: Array, theta_r: Array, rate_hz: float) -> Array:
    """A logged theta_r as the controller sees it: the last logged value at each sample."""
    T = float(t_log[-1] - t_log[0])
    tj = t_log[0] + np.arange(int(math.floor(T * rate_hz)) + 1) / rate_hz
    idx = np.clip(np.searchsorted(t_log, tj + 1e-9, side="right") - 1, 0, t_log.size - 1)
    out: Array = theta_r[idx].astype(float)
    return out


@dataclass(frozen=True)
class FlightMetrics:
    """What a flight asks of the fin and how well it tracks, degrees and seconds.

    ``peak_fin_deg``: the largest demand (before the limit); ``time_saturated_s``: time the
    demand spent beyond the limit; ``saturated``: it did at all; ``checked``: a limit was
    flown (the fin's, ``fin_limit_deg``, or the command's own clamp where delta is the
    autopilot's command); unchecked, both are null in the report, never a checked zero.
    """

    duration_s: float
    peak_fin_deg: float
    fin_limit_deg: float | None
    time_saturated_s: float
    saturated: bool
    rms_error_deg: float | None
    max_error_deg: float | None
    diverged: bool
    checked: bool = False
    #: the fin (deg) at which the demand saturated, when the command's clamp binds before
    #: ``fin_limit_deg`` (an autopilot's +-1 times its fin per command); None otherwise
    clamp_deg: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "duration_s": self.duration_s,
            "peak_fin_deg": self.peak_fin_deg,
            "fin_limit_deg": self.fin_limit_deg,
            # with no limit flown, saturation was not checked: null, never a checked zero
            "time_saturated_s": self.time_saturated_s if self.checked else None,
            "saturated": self.saturated if self.checked else None,
            "rms_error_deg": self.rms_error_deg,
            "max_error_deg": self.max_error_deg,
            "diverged": self.diverged,
        }


def flight_metrics(fl: Flight, loop: ControlLoop) -> FlightMetrics:
    """Fin demand and tracking of a flight (samples only: the demand is held between them)."""
    k = max(int(round(fl.t.size / max(fl.saturated.size, 1))), 1)
    dem = fl.demand[::k]
    err = np.degrees(fl.theta[::k] - fl.theta_r[::k])
    ok = not fl.diverged
    return FlightMetrics(
        duration_s=float(fl.saturated.size * fl.period_s),
        peak_fin_deg=float(np.degrees(np.max(np.abs(dem)))),
        fin_limit_deg=loop.fin_limit_deg,
        time_saturated_s=float(np.count_nonzero(fl.saturated) * fl.period_s),
        saturated=bool(np.any(fl.saturated)),
        rms_error_deg=float(np.sqrt(np.mean(err**2))) if ok else None,
        max_error_deg=float(np.max(np.abs(err))) if ok else None,
        diverged=fl.diverged,
        checked=fl.clamped or loop.fin_limit_deg is not None,
        clamp_deg=_clamp_deg(fl, loop.fin_limit_deg),
    )


def _clamp_deg(fl: Flight, fin_limit_deg: float | None) -> float | None:
    """The fin (deg) the command's clamp holds the demand to, when it binds inside the fin
    limit; None when the fin limit binds first (or no limit is known)."""
    clamp = math.degrees(fl.limit_rad) if math.isfinite(fl.limit_rad) else None
    if clamp is None or fin_limit_deg is None or clamp >= fin_limit_deg * (1.0 - 1e-9):
        return None
    return clamp


@dataclass(frozen=True)
class StepMetrics:
    """A step's response: ``final_deg`` is the linear loop's steady state (a PD loop on a
    plant with restoring moment settles short of the step: ``steady_state_error_deg``);
    overshoot in % of the final value; rise time 10 % -> 90 % of it; settling time into
    +-2 % of it for good (None: not within the flight, or no final value to settle to)."""

    step_deg: float
    final_deg: float | None
    steady_state_error_deg: float | None
    overshoot_pct: float | None
    rise_time_s: float | None
    settling_time_s: float | None
    fin: FlightMetrics

    def to_dict(self) -> dict[str, Any]:
        return {
            "step_deg": self.step_deg,
            "final_deg": self.final_deg,
            "steady_state_error_deg": self.steady_state_error_deg,
            "overshoot_pct": self.overshoot_pct,
            "rise_time_s": self.rise_time_s,
            "settling_time_s": self.settling_time_s,
            **self.fin.to_dict(),
        }


def _crossing(t: Array, y: Array, level: float) -> float | None:
    """First time y reaches ``level`` (y starting below it), linearly interpolated."""
    above = np.flatnonzero(y >= level)
    if not above.size:
        return None
    i = int(above[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))


def step_metrics(
    fl: Flight, plant: StateSpaceMatrices, gains: Law, loop: ControlLoop, step_rad: float
) -> StepMetrics:
    """Overshoot, rise and settling of a step flight, with its fin metrics."""
    fm = flight_metrics(fl, loop)
    dp = discrete_plant(plant, loop)
    Acl, Bcl, Ccl = closed_loop_matrix(dp, loop.law_in(gains))
    stable = bool(np.max(np.abs(np.linalg.eigvals(Acl))) < 1.0)
    step_deg = math.degrees(step_rad)
    final = None
    if stable:
        xs = np.linalg.solve(np.eye(Acl.shape[0]) - Acl, Bcl[:, 0] * step_rad)
        final = float(Ccl[0] @ xs)
    if final is None or fl.diverged or abs(final) < 1e-6 * abs(step_rad):
        return StepMetrics(
            step_deg, None if final is None else math.degrees(final), None, None, None, None, fm
        )
    y = fl.theta / final  # normalised: 0 -> 1
    overshoot = max(0.0, float(np.max(y)) - 1.0) * 100.0
    t10, t90 = _crossing(fl.t, y, 0.1), _crossing(fl.t, y, 0.9)
    rise = None if t10 is None or t90 is None else t90 - t10
    out = np.flatnonzero(np.abs(y - 1.0) > SETTLING_BAND)
    settle: float | None
    if not out.size:
        settle = 0.0
    elif out[-1] == y.size - 1:
        settle = None
    else:
        i = int(out[-1])
        d0, d1 = abs(y[i] - 1.0), abs(y[i + 1] - 1.0)
        settle = float(fl.t[i] + (d0 - SETTLING_BAND) / (d0 - d1) * (fl.t[i + 1] - fl.t[i]))
    return StepMetrics(
        step_deg=step_deg,
        final_deg=math.degrees(final),
        steady_state_error_deg=math.degrees(step_rad - final),
        overshoot_pct=overshoot,
        rise_time_s=rise,
        settling_time_s=settle,
        fin=fm,
    )
