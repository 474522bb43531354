"""The law that flies: one interface for a linear pitch law.

A law reads w = [theta_r, theta, q] (rad, rad, rad/s) and gives the autopilot's command u.
It is linear, in state-space form, either continuous

    x' = A x + B w,          u = C x + D w,

or discrete at its own loop rate (period h):

    u[k] = C x[k] + D w[k],  x[k+1] = A x[k] + B w[k]

(at tick k the law reads theta, q and theta_r, gives its command and updates its state). The
command reaches the fin ``delay_samples`` loop ticks later (whole ticks from a config; a
fraction where a design asks for a delay in seconds) and is held there (zero-order hold)
until the next one. The fin is ``fin_per_command_rad * u``: a signed physical gain, 1 for a
law whose command is the fin angle itself (rad). The fin limit belongs to the law too; the
actuator (servo bandwidth, rate limit) belongs to the loop (:mod:`auvid.control.loop`).

Every implementation (:class:`~auvid.control.pid.PID`,
:class:`~auvid.control.statespace.StateSpaceLaw`) states its equations once, as
:meth:`Law.matrices`; the loop assembly, the fit's cost, the law check, the margins, the
flights and the export take every law through this interface.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from auvid.bounds import BOUNDS

__all__ = [
    "MAX_DELAY_SAMPLES",
    "LawMatrices",
    "Law",
    "check_delay",
    "check_fin_limit_rad",
    "law_response",
]

Array = NDArray[np.float64]

# The longest loop delay, in loop ticks, that auvid models (a state each): the bounds table's.
MAX_DELAY_SAMPLES = int(BOUNDS["delay_samples"].hi)

# Columns of B and D: the law's inputs.
THETA_R, THETA, Q = 0, 1, 2


def check_delay(delay_s: float, rate_hz: float) -> None:
    """Refuse a loop delay of more than :data:`MAX_DELAY_SAMPLES` loop ticks (a DesignError
    naming ``delay_s``): each tick of delay is a state of the sampled loop."""
    from auvid.errors import DesignError

    if delay_s * rate_hz > MAX_DELAY_SAMPLES + 1e-9:
        raise DesignError.bad_value(
            "delay_s",
            delay_s,
            f"at most {MAX_DELAY_SAMPLES} samples of the {rate_hz:g} Hz controller "
            f"({MAX_DELAY_SAMPLES / rate_hz:g} s); is it in ms?",
        )


def check_fin_limit_rad(value: Any) -> None:
    """Refuse a law's ``fin_limit_rad`` outside the bounds table's fin limit, named and
    bounded in the unit the caller gave it (rad: not as fin_limit_deg -5.73)."""
    import numbers

    from auvid.bounds import BOUNDS, within
    from auvid.errors import ConfigError

    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError.bad_value("fin_limit_rad", value, "give a number (rad)")
    if not within("fin_limit_deg", math.degrees(value)):
        hi = math.radians(BOUNDS["fin_limit_deg"].hi)
        raise ConfigError.bad_value(
            "fin_limit_rad", value, f"a fin limit must be > 0 and <= {hi:.4g} rad (90 deg)"
        )


@dataclass(frozen=True)
class LawMatrices:
    """A law's state space: ``A`` (n x n), ``B`` (n x 3), ``C`` (1 x n), ``D`` (1 x 3) on
    w = [theta_r, theta, q]; continuous when ``period_s`` is None, else discrete at that
    period. n may be 0 (a static law such as a PD)."""

    A: Array
    B: Array
    C: Array
    D: Array
    period_s: float | None

    @property
    def states(self) -> int:
        return int(self.A.shape[0])

    def output(self, x: Array, w: Array) -> float:
        """u = C x + D w at one instant."""
        return float(self.C[0] @ x + self.D[0] @ w)

    def step(self, x: Array, w: Array) -> tuple[float, Array]:
        """One tick of a discrete law: the command and the next state."""
        return self.output(x, w), self.A @ x + self.B @ w


class Law(ABC):
    """What every law gives the loop: its state space, its timing and its fin.

    Implementations are frozen dataclasses with the fields ``fin_limit_rad`` (the fin
    saturates there; None: unknown) and ``delay_samples`` (loop ticks from command to fin),
    and the properties below.
    """

    #: the fin saturates there (rad; None: unknown)
    fin_limit_rad: float | None
    #: loop ticks from the command to the fin
    delay_samples: float
    #: whether the law closes the loop (an open-loop log has none)
    closed_loop: bool
    #: a discrete law's loop rate, Hz (None: the rate of the log it flew in)
    rate_hz: float | None
    #: the autopilot parameter an export writes the loop rate to, and the rates it takes
    #: (Hz, its parameter metadata; integers); None: an export holds no loop rate
    RATE_PARAMETER: ClassVar[tuple[str, float, float] | None] = None

    @property
    @abstractmethod
    def type(self) -> str:
        """The config's ``type``."""

    @property
    @abstractmethod
    def discrete(self) -> bool:
        """Whether the law runs at loop ticks (else it acts continuously)."""

    @property
    def fin_per_command_rad(self) -> float:
        """The fin (rad, in the log's sign convention) at command +1."""
        return 1.0

    @property
    def command_units(self) -> bool:
        """Whether the logged delta is the autopilot's normalised command, not a fin angle
        (an autopilot's law with no fin per command: the model's input is the command)."""
        return False

    @property
    def has_gains(self) -> bool:
        """Whether theta, q or theta_r reach the command at all."""
        m = self.matrices(None if not self.discrete else 1.0)
        through = np.any(m.D != 0) or (m.states and np.any(m.C != 0) and np.any(m.B != 0))
        return bool(through)

    @property
    def holds_when_saturated(self) -> bool:
        """Whether the law's state holds while the fin is saturated (anti-windup)."""
        return False

    @property
    def output_limit(self) -> float | None:
        """The autopilot's clamp on its own command (+-1 for a normalised output; None:
        none)."""
        return None

    @property
    def state_clamps(self) -> dict[int, float]:
        """The law's states that the autopilot clamps (its integrators), by index, each to
        +-its bound."""
        return {}

    @property
    def command_bound(self) -> float | None:
        """The largest command that reaches the fin unclamped: the output clamp, or the fin
        limit divided by the fin per command, whichever is smaller (None: neither)."""
        bounds = [] if self.output_limit is None else [self.output_limit]
        if self.fin_limit_rad is not None:
            bounds.append(self.fin_limit_rad / abs(self.fin_per_command_rad))
        return min(bounds) if bounds else None

    @property
    def fin_bound_rad(self) -> float | None:
        """The largest fin (rad) the law commands unclamped: its :attr:`command_bound` in fin
        (None: unbounded)."""
        bound = self.command_bound
        return None if bound is None else bound * abs(self.fin_per_command_rad)

    @property
    def saturable(self) -> bool:
        """Whether the loop can leave its linear region: a command bound or a state clamp."""
        return self.closed_loop and (self.command_bound is not None or bool(self.state_clamps))

    #: the row c with u = c x' (the command from the updated state), for a law whose command
    #: reads its state after the update (ArduPilot's); None: the command reads x as it is
    output_row: Array | None = None

    def clamped(
        self, period_s: float | None, held: dict[int, float | None]
    ) -> tuple[LawMatrices, Array, float]:
        """The law with some states held, as an affine law x' = A x + B w + a0, u = C x + D
        w + u0: each state in ``held`` at that value (a clamp's bound), or where it is (None:
        an anti-windup hold)."""
        m = self.matrices(period_s)
        A, B = m.A.copy(), m.B.copy()
        a0 = np.zeros(m.states)
        for i, v in held.items():
            A[i], B[i] = 0.0, 0.0
            if v is None:
                A[i, i] = 1.0
            else:
                a0[i] = v
        if self.output_row is None:
            return LawMatrices(A, B, m.C, m.D, m.period_s), a0, 0.0
        c = self.output_row  # u = c x' + (what reads w and x directly)
        C = c @ A + (m.C - c @ m.A)
        D = c @ B + (m.D - c @ m.B)
        return LawMatrices(A, B, C, D, m.period_s), a0, float(c[0] @ a0)

    @abstractmethod
    def matrices(self, period_s: float | None = None) -> LawMatrices:
        """The law's state space: continuous for a continuous law; for a discrete one at its
        own period, or at ``period_s`` when it runs at the log's rate (``rate_hz`` None)."""

    def period_for(self, log_period_s: float) -> float:
        """The loop period this law runs at in a log of period ``log_period_s``."""
        r = self.rate_hz
        return log_period_s if r is None else 1.0 / r

    def initial_state(self, w0: Array, u0: float, period_s: float | None) -> Array:
        """The law's state at the start of a log: the least-norm state whose command is
        ``u0`` at inputs ``w0`` (a static law has none)."""
        m = self.matrices(period_s)
        if not m.states:
            return np.zeros(0)
        x, *_ = np.linalg.lstsq(m.C, np.array([u0 - float(m.D[0] @ w0)]), rcond=None)
        return np.asarray(x, dtype=float)

    def demand(self, m: LawMatrices, x: Array, w: Array, limit: float) -> tuple[float, Array]:
        """One tick of a discrete law as its autopilot runs it, with the command's bound
        ``limit`` (in command units): the command it asks and its next state, the clamped
        states held at their bounds (a law with anti-windup overrides this)."""
        if not self.state_clamps:
            return m.step(x, w)
        x_next = m.A @ x + m.B @ w
        for i, b in self.state_clamps.items():
            x_next[i] = min(b, max(-b, x_next[i]))
        c = self.output_row
        if c is None:  # the command reads the state as it was
            return m.output(x, w), x_next
        # the command reads the updated, clamped state (and w, x directly where it does)
        u = float(c[0] @ x_next + (m.C - c @ m.A)[0] @ x + (m.D - c @ m.B)[0] @ w)
        return u, x_next

    @property
    def fin_limit_deg(self) -> float | None:
        """The limit in degrees, rounded to 12 digits so that a config's 25 deg reads back as
        25 (degrees -> radians -> degrees is not exact in floating point)."""
        if self.fin_limit_rad is None:
            return None
        return float(f"{math.degrees(self.fin_limit_rad):.12g}")

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The ``[controller]`` table that gives this law back."""

    def timed(
        self, rate_hz: float | None, delay_samples: float, fin_limit_rad: float | None
    ) -> Law:
        """This law at a loop rate, with a delay (ticks) and a fin limit, all else as it is."""
        from dataclasses import replace

        return replace(  # type: ignore[type-var]
            self, rate_hz=rate_hz, delay_samples=delay_samples, fin_limit_rad=fin_limit_rad
        )

    def pd_equivalent(self) -> tuple[float, float]:
        """The law's low-frequency PD equivalent (Kp rad/rad, Kd s) in the paper's sign, delta
        = -(Kp e + Kd q): its command's dependence on theta and q at DC, filters passed."""
        from auvid.errors import DesignError

        raise DesignError(f"a {self.type} law has no PD equivalent that auvid knows")

    def parameters(self) -> dict[str, float]:
        """The law's parameters by its autopilot's names (none for auvid's own laws)."""
        return {}

    @property
    def outer_gains(self) -> dict[str, float]:
        """The two gains the design sets (:meth:`with_pd`), by the autopilot's names (none
        for a law whose gains are auvid's own)."""
        return {}

    def with_pd(self, kp: float, kd: float) -> Law:
        """The same law with its two outer gains set so that its low-frequency PD equivalent
        is (kp, kd), every other parameter as it is (a DesignError where no positive set of
        its gains within their ranges gives them)."""
        from auvid.errors import DesignError

        raise DesignError(
            f"a {self.type} law has no named outer gains for the design to set; assess it as "
            "it flew (--gains) or give a law that has them"
        )


def law_response(m: LawMatrices, z: Any) -> Any:
    """The law's transfer from w to u at the points ``z`` (continuous: s), shape (..., 3):
    D + C (z I - A)^-1 B."""
    z = np.asarray(z, dtype=complex)
    if not m.states:
        return np.broadcast_to(m.D[0].astype(complex), (*z.shape, 3)).copy()
    n = m.states
    M = z[..., None, None] * np.eye(n) - m.A
    X = np.linalg.solve(M, np.broadcast_to(m.B, (*z.shape, n, 3)))
    return (m.C[0] @ X) + m.D[0]


def check_range(law: str, name: str, value: float, ranges: dict[str, tuple[float, float]]) -> None:
    """Refuse a mapped parameter outside its autopilot's metadata range (a DesignError
    naming the parameter, its value and the range), or that is not positive."""
    from auvid.errors import DesignError

    lo, hi = ranges.get(name, (0.0, math.inf))
    if not (math.isfinite(value) and value > 0 and lo <= value <= hi):
        span = f"{lo:g} to {hi:g}" if math.isfinite(hi) else f"> {lo:g}"
        raise DesignError(
            f"{law}: the design's gains need {name} = {value:.6g}, outside its range ({span} in "
            "the autopilot's parameter metadata): no set of this law's gains gives them; "
            "lower f0 (--f0-hz) or fly another law"
        )
