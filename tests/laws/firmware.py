"""The autopilots' pitch laws as their firmware runs them: a plain loop over ticks, in the
firmware's update order, written apart from auvid's control/ (which states each law as a
state space). Tests fly logs with these, so that a fit under auvid's law is not checked
against auvid's own assembly.

Each law is a class with ``reset(r, theta, q)`` (the first tick's filter resets) and
``step(r, theta, q) -> u`` (one tick: read, update, command), clamps included.
"""

from __future__ import annotations

import math


def _alpha(dt: float, f_hz: float) -> float:
    return 1.0 if f_hz == 0 else dt / (dt + 1.0 / (2.0 * math.pi * f_hz))


class ArduPilot:
    """Angle P, then AC_PID::update_all with update_i before the output (AC_PID.cpp)."""

    def __init__(self, p: dict[str, float]) -> None:
        self.p = p
        self.dt = 1.0 / p["SCHED_LOOP_RATE"]
        self.target = self.error = self.derivative = self.integrator = 0.0
        self.reset_filter = True

    def step(self, r: float, theta: float, q: float, limit: bool = False) -> float:
        p, dt = self.p, self.dt
        target = p["ATC_ANG_PIT_P"] * (r - theta)
        if self.reset_filter:
            self.reset_filter = False
            self.target = target
            self.error = self.target - q
            self.derivative = 0.0
        else:
            error_last = self.error
            self.target += _alpha(dt, p["ATC_RAT_PIT_FLTT"]) * (target - self.target)
            self.error += _alpha(dt, p["ATC_RAT_PIT_FLTE"]) * ((self.target - q) - self.error)
            derivative = (self.error - error_last) / dt
            self.derivative += _alpha(dt, p["ATC_RAT_PIT_FLTD"]) * (derivative - self.derivative)
        ki, imax = p["ATC_RAT_PIT_I"], abs(p["ATC_RAT_PIT_IMAX"])
        if ki != 0:
            shrinking = (self.integrator > 0 > self.error) or (self.integrator < 0 < self.error)
            if not limit or shrinking:
                self.integrator += self.error * ki * dt
                self.integrator = max(-imax, min(imax, self.integrator))
        else:
            self.integrator = 0.0
        out = p["ATC_RAT_PIT_P"] * self.error + p["ATC_RAT_PIT_D"] * self.derivative
        return out + self.integrator + p["ATC_RAT_PIT_FF"] * self.target


class PX4Multicopter:
    """MC_PITCH_P attitude loop, then RateControl::update with updateIntegral after the
    output; the gyro difference low-passed first-order at IMU_DGYRO_CUTOFF."""

    def __init__(self, p: dict[str, float]) -> None:
        self.p = p
        self.dt = 1.0 / p["IMU_GYRO_RATEMAX"]
        self.q_last: float | None = None
        self.accel = 0.0
        self.rate_int = 0.0

    def step(self, r: float, theta: float, q: float) -> float:
        p, dt = self.p, self.dt
        a = _alpha(dt, p["IMU_DGYRO_CUTOFF"])
        q_last = q if self.q_last is None else self.q_last
        self.accel += a * ((q - q_last) / dt - self.accel)
        self.q_last = q
        rate_sp = p["MC_PITCH_P"] * (r - theta)
        e = rate_sp - q
        k = p["MC_PITCHRATE_K"]
        torque = k * p["MC_PITCHRATE_P"] * e + self.rate_int - k * p["MC_PITCHRATE_D"] * self.accel
        torque += p["MC_PITCHRATE_FF"] * rate_sp
        rate_i = self.rate_int + k * p["MC_PITCHRATE_I"] * e * dt
        lim = p["MC_PR_INT_LIM"]
        self.rate_int = max(-lim, min(lim, rate_i))
        return torque


class PX4UUV:
    """uuv_att_control's pitch PD, small angles."""

    def __init__(self, p: dict[str, float]) -> None:
        self.p = p

    def step(self, r: float, theta: float, q: float) -> float:
        return self.p["UUV_PITCH_P"] * (r - theta) - self.p["UUV_PITCH_D"] * q


def fly(
    plant,
    law,
    theta_r,
    *,
    ticks_per_sample,
    delay_ticks,
    fin_per_command,
    x0,
    h_tick,
    fin_limit=None,
    output_limit=None,
    trim=0.0,
):
    """A log flown tick by tick: ``plant`` (A, B, C with outputs [q, theta]) sampled with
    the fin held over each tick; at tick k the law reads theta, q and theta_r (held over the
    ticks of a log sample), its command (clamped to ``output_limit``) reaches the fin
    ``delay_ticks`` ticks later, as ``fin_per_command`` times the command, clamped to
    ``fin_limit``. Returns theta, q and the fin applied at each log sample (every N-th tick),
    and the command the law computed there."""
    import numpy as np
    from scipy.linalg import expm

    A, B, C = plant.A, plant.B, plant.C
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A * h_tick, B * h_tick
    E = expm(M)
    Phi, Gam = E[:n, :n], E[:n, n]
    x = np.array(x0, dtype=float)
    queue = [0.0] * delay_ticks
    N = ticks_per_sample
    rows = np.zeros((4, theta_r.size))
    for j in range(theta_r.size):
        for i in range(N):
            q, theta = C @ x
            u = law.step(float(theta_r[j]), float(theta), float(q))
            if output_limit is not None:
                u = max(-output_limit, min(output_limit, u))
            fin = fin_per_command * u
            if fin_limit is not None:
                fin = max(-fin_limit, min(fin_limit, fin))
            queue.append(fin)
            applied = queue.pop(0)
            if i == 0:
                rows[:, j] = theta, q, applied, u
            x = Phi @ x + Gam * (applied + trim)
    return rows


class Lead:
    """A research vehicle's discrete lead on the pitch error with rate feedback, written as
    its difference equations: u[k] = -K (e[k] + (b - a) x[k]) - kd q[k], x[k+1] = b x[k] +
    e[k] (the lead (z - a) / (z - b) on e = theta - theta_r)."""

    def __init__(self, K: float, a: float, b: float, kd: float) -> None:
        self.K, self.a, self.b, self.kd = K, a, b, kd
        self.x = 0.0

    def step(self, r: float, theta: float, q: float) -> float:
        e = theta - r
        u = -self.K * (e + (self.b - self.a) * self.x) - self.kd * q
        self.x = self.b * self.x + e
        return u

    def law(self, rate_hz: float, delay: int):
        """The same law as auvid writes any discrete law: (A, B, C, D) on [theta_r, theta, q]."""
        from auvid.control import StateSpaceLaw

        K, a, b, kd = self.K, self.a, self.b, self.kd
        return StateSpaceLaw(
            A=[[b]],
            B=[[-1.0, 1.0, 0.0]],
            C=[[-K * (b - a)]],
            D=[[K, -K, -kd]],
            rate_hz=rate_hz,
            delay_samples=delay,
        )
