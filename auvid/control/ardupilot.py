"""ArduPilot's pitch law (ArduSub, ArduCopter): an angle P feeding the AC_PID rate loop.

Both run every main-loop tick, at SCHED_LOOP_RATE (period h). In the linear region of the
square-root controller and without input shaping, the angle loop asks a rate target

    T_in = ATC_ANG_PIT_P (theta_r - theta),

and AC_PID's ``update_all`` (libraries/AC_PID/AC_PID.cpp) filters and combines, in this
order:

    T += a_T (T_in - T)                       target filter, FLTT
    E_last = E;  E += a_E ((T - q) - E)       error filter, FLTE
    D += a_D ((E - E_last) / h - D)           derivative filter, FLTD
    I += KI E h, clamped to +-IMAX            before the output
    u = KP E + KD D + I + FF T

with a = h / (h + 1 / (2 pi f)) for a filter at f Hz (a = 1: none, f = 0), and the gains
ATC_RAT_PIT_P/I/D/FF/FLTT/FLTE/FLTD/IMAX. The output u is normalised (the motors' or the
fin servo's +-1); the fin is ``fin_per_command_deg`` (signed) times u. The state is (T, E,
D, I) of the previous tick; the command uses the updated values, so the state-space output
is C A x + C B w.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.control.law import Law, LawMatrices, check_range

__all__ = ["ArduPilotPitch", "alpha"]

Array = NDArray[np.float64]

# The parameters the law reads, by their ArduPilot names.
PARAMS = (
    "ATC_ANG_PIT_P",
    "ATC_RAT_PIT_P",
    "ATC_RAT_PIT_I",
    "ATC_RAT_PIT_D",
    "ATC_RAT_PIT_FF",
    "ATC_RAT_PIT_IMAX",
    "ATC_RAT_PIT_FLTT",
    "ATC_RAT_PIT_FLTE",
    "ATC_RAT_PIT_FLTD",
    "SCHED_LOOP_RATE",
)


def alpha(h: float, f_hz: float) -> float:
    """A first-order filter's gain per tick: h / (h + 1 / (2 pi f)); 1 for f = 0 (none)."""
    if f_hz == 0:
        return 1.0
    return h / (h + 1.0 / (2.0 * math.pi * f_hz))


@dataclass(frozen=True)
class ArduPilotPitch(Law):
    """The ArduPilot pitch law with its gains (module docstring), at ``rate_hz``."""

    angle_p: float
    rate_p: float
    rate_i: float = 0.0
    rate_d: float = 0.0
    rate_ff: float = 0.0
    imax: float = 0.5
    fltt_hz: float = 0.0
    flte_hz: float = 0.0
    fltd_hz: float = 0.0
    rate_hz: float | None = 400.0
    delay_samples: float = 0
    fin_per_command_deg: float | None = None
    fin_limit_rad: float | None = None
    params_file: str | None = None
    params_sha256: str | None = None
    closed_loop: bool = field(default=True, init=False)

    @property
    def type(self) -> str:
        return "ardupilot"

    @property
    def discrete(self) -> bool:
        return True

    @property
    def fin_per_command_rad(self) -> float:
        f = self.fin_per_command_deg
        return 1.0 if f is None else math.radians(f)

    @property
    def command_units(self) -> bool:
        return self.fin_per_command_deg is None

    @property
    def output_limit(self) -> float:
        """The normalised output's clamp."""
        return 1.0

    @property
    def state_clamps(self) -> dict[int, float]:
        """The integrator, clamped to +-IMAX."""
        return {3: abs(self.imax)}

    @property
    def output_row(self) -> Array:  # type: ignore[override]
        """u = FF T + KP E + KD D + I of the updated state."""
        return np.array([[self.rate_ff, self.rate_p, self.rate_d, 1.0]])

    def matrices(self, period_s: float | None = None) -> LawMatrices:
        assert self.rate_hz is not None
        h = 1.0 / self.rate_hz
        aT, aE, aD = (alpha(h, f) for f in (self.fltt_hz, self.flte_hz, self.fltd_hz))
        Pa = self.angle_p
        # x' = Ax x + Bx w over x = (T, E, D, I), w = (theta_r, theta, q)
        A = np.zeros((4, 4))
        B = np.zeros((4, 3))
        A[0, 0], B[0, 0], B[0, 1] = 1 - aT, aT * Pa, -aT * Pa
        A[1] = aE * A[0]
        A[1, 1] += 1 - aE
        B[1] = aE * B[0]
        B[1, 2] -= aE
        A[2] = (aD / h) * A[1]
        A[2, 1] -= aD / h
        A[2, 2] += 1 - aD
        B[2] = (aD / h) * B[1]
        A[3] = self.rate_i * h * A[1]
        A[3, 3] += 1.0
        B[3] = self.rate_i * h * B[1]
        cu = self.output_row
        return LawMatrices(A, B, cu @ A, cu @ B, h)

    def initial_state(self, w0: Array, u0: float, period_s: float | None) -> Array:
        """AC_PID's reset on its first tick: T at its input, E = T - q, D = 0; the
        integrator where the command is ``u0``."""
        r, th, q = (float(v) for v in w0)
        T = self.angle_p * (r - th)
        E = T - q
        x = np.array([T, E, 0.0, 0.0])
        u_no_i = self.matrices(period_s).output(x, w0)  # the integrator enters u once
        return np.array([T, E, 0.0, u0 - u_no_i])

    #: ranges of the gains the design sets, from ArduSub's parameter metadata (@Range{Sub})
    RANGES = {"ATC_ANG_PIT_P": (0.0, 12.0), "ATC_RAT_PIT_P": (0.01, 0.5)}
    #: SCHED_LOOP_RATE's @Range in AP_Scheduler's metadata
    RATE_PARAMETER = ("SCHED_LOOP_RATE", 50.0, 400.0)

    def pd_equivalent(self) -> tuple[float, float]:
        """With E = T - q at low frequency: u = (KP + FF) P (theta_r - theta) - (KP + KD P) q,
        so Kp = fpc (KP + FF) P and Kd = fpc (KP + KD P) (fpc: the fin per command, rad)."""
        f, P = self.fin_per_command_rad, self.angle_p
        return f * (self.rate_p + self.rate_ff) * P, f * (self.rate_p + self.rate_d * P)

    def with_pd(self, kp: float, kd: float) -> ArduPilotPitch:
        """ATC_ANG_PIT_P and ATC_RAT_PIT_P solved from the PD equivalent: with a = Kp / fpc,
        b = Kd / fpc, KP = b - KD P and KD P^2 - (b + FF) P + a = 0 (P = a / (b + FF) when
        KD = 0; of two positive roots, the nearer the flown P)."""
        from dataclasses import replace

        f = self.fin_per_command_rad
        a, b, kd_r, ff = kp / f, kd / f, self.rate_d, self.rate_ff
        if kd_r == 0:
            roots = [a / (b + ff)] if b + ff != 0 else []
        else:
            disc = (b + ff) ** 2 - 4 * kd_r * a
            roots = (
                []
                if disc < 0
                else [((b + ff) + sg * math.sqrt(disc)) / (2 * kd_r) for sg in (1, -1)]
            )
        ok = [P for P in roots if P > 0 and b - kd_r * P > 0]
        if not ok:
            from auvid.errors import DesignError

            raise DesignError(
                f"ardupilot: no positive ATC_ANG_PIT_P and ATC_RAT_PIT_P give Kp = {kp:.4g}, "
                f"Kd = {kd:.4g} with the fin per command {math.degrees(f):.4g} deg and "
                f"ATC_RAT_PIT_D = {kd_r:g}, ATC_RAT_PIT_FF = {ff:g} as flown (the signs of the "
                "gains and of the fin per command disagree, or D asks for more damping than Kd "
                "leaves room for); check fin_per_command_deg, or lower ATC_RAT_PIT_D"
            )
        P = min(ok, key=lambda x: abs(x - self.angle_p))
        KP = b - kd_r * P
        check_range("ardupilot", "ATC_ANG_PIT_P", P, self.RANGES)
        check_range("ardupilot", "ATC_RAT_PIT_P", KP, self.RANGES)
        return replace(self, angle_p=P, rate_p=KP)

    @property
    def outer_gains(self) -> dict[str, float]:
        return {"ATC_ANG_PIT_P": self.angle_p, "ATC_RAT_PIT_P": self.rate_p}

    def parameters(self) -> dict[str, float]:
        """The law's parameters by their ArduPilot names."""
        assert self.rate_hz is not None
        return {
            "ATC_ANG_PIT_P": self.angle_p,
            "ATC_RAT_PIT_P": self.rate_p,
            "ATC_RAT_PIT_I": self.rate_i,
            "ATC_RAT_PIT_D": self.rate_d,
            "ATC_RAT_PIT_FF": self.rate_ff,
            "ATC_RAT_PIT_IMAX": self.imax,
            "ATC_RAT_PIT_FLTT": self.fltt_hz,
            "ATC_RAT_PIT_FLTE": self.flte_hz,
            "ATC_RAT_PIT_FLTD": self.fltd_hz,
            "SCHED_LOOP_RATE": self.rate_hz,
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": self.type,
            "rate_hz": self.rate_hz,
            "delay_samples": self.delay_samples,
            "fin_per_command_deg": self.fin_per_command_deg,
            "fin_limit_deg": self.fin_limit_deg,
            "parameters": self.parameters(),
            "params_file": self.params_file,
            "params_sha256": self.params_sha256,
        }


def ardupilot_from_params(values: dict[str, float], need: Any, **timing: Any) -> ArduPilotPitch:
    """The law an ArduPilot parameter set flies: ``need(name, why)`` gives a parameter the
    law cannot do without (or refuses, naming it), ``values`` the optional ones."""
    why = "the ardupilot preset"
    rate = timing.pop("rate_hz", None)
    return ArduPilotPitch(
        angle_p=need("ATC_ANG_PIT_P", why),
        rate_p=need("ATC_RAT_PIT_P", why),
        rate_i=values.get("ATC_RAT_PIT_I", 0.0),
        rate_d=values.get("ATC_RAT_PIT_D", 0.0),
        rate_ff=values.get("ATC_RAT_PIT_FF", 0.0),
        imax=values.get("ATC_RAT_PIT_IMAX", 0.5),
        fltt_hz=values.get("ATC_RAT_PIT_FLTT", 0.0),
        flte_hz=values.get("ATC_RAT_PIT_FLTE", 0.0),
        fltd_hz=values.get("ATC_RAT_PIT_FLTD", 0.0),
        rate_hz=rate if rate is not None else need("SCHED_LOOP_RATE", why),
        **timing,
    )
