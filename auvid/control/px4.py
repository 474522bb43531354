"""PX4's pitch laws: the multicopter cascade (px4-mc) and the UUV attitude PD (px4-uuv).

**px4-mc** (mc_att_control feeding src/lib/rate_control/rate_control.cpp), both at the gyro
rate IMU_GYRO_RATEMAX (period h), small angles:

    rate_sp = MC_PITCH_P (theta_r - theta);   e = rate_sp - q
    a = h / (h + 1 / (2 pi IMU_DGYRO_CUTOFF))          (a = 1 when the cutoff is 0)
    Dq += a ((q - q_last) / h - Dq)                     the gyro's difference, low-passed
    u = K (P e - D Dq) + I_int + FF rate_sp
    I_int += K I e h, clamped to +-MC_PR_INT_LIM        after the output

with K = MC_PITCHRATE_K and P, I, D, FF = MC_PITCHRATE_P/I/D/FF. (PX4 v1.14 and later
low-pass the difference with a first-order filter, as here; the rate controller's
i_factor, which shrinks I for rate errors of hundreds of deg/s, is 1 in the linear region.)
The state is (q_last, Dq, I_int) of the previous tick.

**px4-uuv** (uuv_att_control, small angles), at the rate of the logged command:

    u = UUV_PITCH_P (theta_r - theta) - UUV_PITCH_D q

Both outputs are normalised torques (+-1); the fin is ``fin_per_command_deg`` times u.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.control.ardupilot import alpha
from auvid.control.law import Law, LawMatrices, check_range

__all__ = ["PX4MulticopterPitch", "PX4UUVPitch"]

Array = NDArray[np.float64]


class _Normalised(Law):
    """What both PX4 laws share: a normalised output and a signed fin per command."""

    fin_per_command_deg: float | None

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
        return 1.0


@dataclass(frozen=True)
class PX4MulticopterPitch(_Normalised):
    """The px4-mc cascade (module docstring)."""

    pitch_p: float = 6.5
    rate_p: float = 0.15
    rate_i: float = 0.2
    rate_d: float = 0.003
    rate_ff: float = 0.0
    rate_k: float = 1.0
    int_lim: float = 0.3
    dgyro_cutoff_hz: float = 0.0
    fin_per_command_deg: float | None = None
    fin_limit_rad: float | None = None
    rate_hz: float | None = 800.0
    delay_samples: float = 0
    params_file: str | None = None
    params_sha256: str | None = None
    closed_loop: bool = field(default=True, init=False)

    @property
    def type(self) -> str:
        return "px4-mc"

    @property
    def state_clamps(self) -> dict[int, float]:
        """The integrator, clamped to +-MC_PR_INT_LIM."""
        return {2: abs(self.int_lim)}

    def matrices(self, period_s: float | None = None) -> LawMatrices:
        assert self.rate_hz is not None
        h = 1.0 / self.rate_hz
        a = alpha(h, self.dgyro_cutoff_hz)
        Pa, K = self.pitch_p, self.rate_k
        # x = (q_last, Dq, I): x' = A x + B w
        A = np.array([[0.0, 0.0, 0.0], [-a / h, 1.0 - a, 0.0], [0.0, 0.0, 1.0]])
        B = np.zeros((3, 3))
        B[0, 2] = 1.0
        B[1, 2] = a / h
        kie = K * self.rate_i * h  # I' = I + K I h (Pa (r - theta) - q)
        B[2] = [kie * Pa, -kie * Pa, -kie]
        kd = K * self.rate_d  # u uses the updated Dq
        kpe = K * self.rate_p + self.rate_ff
        C = np.array([[kd * a / h, -kd * (1.0 - a), 1.0]])
        D = np.array([[kpe * Pa, -kpe * Pa, -K * self.rate_p - kd * a / h]])
        return LawMatrices(A, B, C, D, h)

    def initial_state(self, w0: Array, u0: float, period_s: float | None) -> Array:
        """At rest: q_last = q, no derivative, the integrator where the command is u0."""
        q = float(w0[2])
        x = np.array([q, 0.0, 0.0])
        return np.array([q, 0.0, u0 - self.matrices(period_s).output(x, w0)])

    #: ranges of the gains the design sets, from PX4's parameter metadata (@min, @max)
    RANGES = {"MC_PITCH_P": (0.0, 12.0), "MC_PITCHRATE_P": (0.01, 0.6)}
    #: IMU_GYRO_RATEMAX's @min and @max in PX4's metadata
    RATE_PARAMETER = ("IMU_GYRO_RATEMAX", 100.0, 2000.0)

    def pd_equivalent(self) -> tuple[float, float]:
        """At low frequency u = (K P + FF) P_att (theta_r - theta) - K P q (D acts on dq/dt),
        so Kp = fpc (K P + FF) P_att and Kd = fpc K P."""
        f, K = self.fin_per_command_rad, self.rate_k
        return f * (K * self.rate_p + self.rate_ff) * self.pitch_p, f * K * self.rate_p

    def with_pd(self, kp: float, kd: float) -> PX4MulticopterPitch:
        """MC_PITCHRATE_P = Kd / (fpc K), MC_PITCH_P = Kp / (Kd + fpc FF)."""
        from dataclasses import replace

        f = self.fin_per_command_rad
        rate_p = kd / (f * self.rate_k)
        denom = kd + f * self.rate_ff
        pitch_p = kp / denom if denom != 0 else math.nan
        check_range("px4-mc", "MC_PITCHRATE_P", rate_p, self.RANGES)
        check_range("px4-mc", "MC_PITCH_P", pitch_p, self.RANGES)
        return replace(self, pitch_p=pitch_p, rate_p=rate_p)

    @property
    def outer_gains(self) -> dict[str, float]:
        return {"MC_PITCH_P": self.pitch_p, "MC_PITCHRATE_P": self.rate_p}

    def parameters(self) -> dict[str, float]:
        assert self.rate_hz is not None
        return {
            "MC_PITCH_P": self.pitch_p,
            "MC_PITCHRATE_P": self.rate_p,
            "MC_PITCHRATE_I": self.rate_i,
            "MC_PITCHRATE_D": self.rate_d,
            "MC_PITCHRATE_FF": self.rate_ff,
            "MC_PITCHRATE_K": self.rate_k,
            "MC_PR_INT_LIM": self.int_lim,
            "IMU_DGYRO_CUTOFF": self.dgyro_cutoff_hz,
            "IMU_GYRO_RATEMAX": self.rate_hz,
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


@dataclass(frozen=True)
class PX4UUVPitch(_Normalised):
    """The px4-uuv attitude PD (module docstring)."""

    pitch_p: float = 4.0
    pitch_d: float = 1.5
    fin_per_command_deg: float | None = None
    fin_limit_rad: float | None = None
    rate_hz: float | None = None
    delay_samples: float = 0
    params_file: str | None = None
    params_sha256: str | None = None
    closed_loop: bool = field(default=True, init=False)

    @property
    def type(self) -> str:
        return "px4-uuv"

    def matrices(self, period_s: float | None = None) -> LawMatrices:
        h = 1.0 / self.rate_hz if self.rate_hz is not None else period_s
        P, D = self.pitch_p, self.pitch_d
        return LawMatrices(
            np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((1, 0)), np.array([[P, -P, -D]]), h
        )

    def pd_equivalent(self) -> tuple[float, float]:
        """u = P (theta_r - theta) - D q: Kp = fpc P, Kd = fpc D."""
        f = self.fin_per_command_rad
        return f * self.pitch_p, f * self.pitch_d

    def with_pd(self, kp: float, kd: float) -> PX4UUVPitch:
        """UUV_PITCH_P = Kp / fpc, UUV_PITCH_D = Kd / fpc (PX4 gives them no range)."""
        from dataclasses import replace

        f = self.fin_per_command_rad
        check_range("px4-uuv", "UUV_PITCH_P", kp / f, {})
        check_range("px4-uuv", "UUV_PITCH_D", kd / f, {})
        return replace(self, pitch_p=kp / f, pitch_d=kd / f)

    @property
    def outer_gains(self) -> dict[str, float]:
        return self.parameters()

    def parameters(self) -> dict[str, float]:
        return {"UUV_PITCH_P": self.pitch_p, "UUV_PITCH_D": self.pitch_d}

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


def px4_mc_from_params(values: dict[str, float], need: Any, **timing: Any) -> PX4MulticopterPitch:
    """The px4-mc law of a PX4 parameter set (``need`` as for the ardupilot preset)."""
    why = "the px4-mc preset"
    rate = timing.pop("rate_hz", None)
    return PX4MulticopterPitch(
        pitch_p=need("MC_PITCH_P", why),
        rate_p=need("MC_PITCHRATE_P", why),
        rate_i=values.get("MC_PITCHRATE_I", 0.0),
        rate_d=values.get("MC_PITCHRATE_D", 0.0),
        rate_ff=values.get("MC_PITCHRATE_FF", 0.0),
        rate_k=values.get("MC_PITCHRATE_K", 1.0),
        int_lim=values.get("MC_PR_INT_LIM", 0.3),
        dgyro_cutoff_hz=values.get("IMU_DGYRO_CUTOFF", 0.0),
        rate_hz=rate if rate is not None else need("IMU_GYRO_RATEMAX", why),
        **timing,
    )


def px4_uuv_from_params(values: dict[str, float], need: Any, **timing: Any) -> PX4UUVPitch:
    """The px4-uuv law of a PX4 parameter set; its rate is the logged command's unless
    ``rate_hz`` is given."""
    why = "the px4-uuv preset"
    return PX4UUVPitch(pitch_p=need("UUV_PITCH_P", why), pitch_d=need("UUV_PITCH_D", why), **timing)
