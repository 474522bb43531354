"""Fin demand and response: the exact event-by-event flight against a sub-stepped Runge-Kutta
reference of the same sampled loop, and its metrics against analytic answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvid.control.pid import PID
from auvid.gains import nominal_gains
from auvid.gains.response import (
    flight_metrics,
    fly,
    fly_step,
    reference_at_samples,
    step_metrics,
)
from auvid.gains.sampled import ControlLoop

D = 1 / math.sqrt(2)
ROBUST = PID.gain_set(-6.40, -4.28)


def substepped(plant, k, rate, delay_sub, n_sub, r, lim, servo_hz, rate_limit, anti_windup):
    """The same loop integrated with n_sub RK4 steps per sample: the controller samples
    theta, q every period, its saturated command lands delay_sub sub-steps later and is held;
    the servo is d' = clip(wa (c - d), +-R), integrated with the plant; without a bandwidth
    the fin slews at R until it arrives, a path known in closed form (so that RK4 does not
    chatter across the arrival)."""
    A, B = plant.A, plant.B[:, 0]
    cq, cth = plant.C[0], plant.C[1]
    h = 1.0 / rate
    dt = h / n_sub
    wa = None if servo_hz is None else 2 * math.pi * servo_hz
    servo = wa is not None or rate_limit is not None
    x, d, xi, applied = np.zeros(A.shape[0]), 0.0, 0.0, 0.0
    queue = {}
    th, fin = [], []

    def f(x, d, c):
        if not servo:
            return A @ x + B * c, 0.0
        dd = wa * (c - d)
        if rate_limit is not None:
            dd = max(-rate_limit, min(rate_limit, dd))
        return A @ x + B * d, dd

    def slew(d, c, tau):  # the fin of a servo that only slews, tau after d
        return d + math.copysign(min(rate_limit * tau, abs(c - d)), c - d)

    for j in range(r.size):
        e = cth @ x - r[j]
        xn = xi + h * e
        u = -(k.kp * e + k.kd * (cq @ x) + k.ki * xn)
        if anti_windup and abs(u) > lim:
            xn = xi
            u = -(k.kp * e + k.kd * (cq @ x) + k.ki * xi)
        xi = xn
        queue[j * n_sub + delay_sub] = max(-lim, min(lim, u))
        th.append(cth @ x)
        fin.append(d if servo else applied)
        for i in range(n_sub):
            applied = queue.pop(j * n_sub + i, applied)
            if servo and wa is None:
                u0, u1, u2 = (slew(d, applied, tau) for tau in (0.0, dt / 2, dt))
                k1 = A @ x + B * u0
                k2 = A @ (x + dt / 2 * k1) + B * u1
                k3 = A @ (x + dt / 2 * k2) + B * u1
                k4 = A @ (x + dt * k3) + B * u2
                x, d = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), u2
                continue
            k1 = f(x, d, applied)
            k2 = f(x + dt / 2 * k1[0], d + dt / 2 * k1[1], applied)
            k3 = f(x + dt / 2 * k2[0], d + dt / 2 * k2[1], applied)
            k4 = f(x + dt * k3[0], d + dt * k3[1], applied)
            x = x + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            d = d + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return np.array(th), np.array(fin)


CASES = [
    # gains, servo Hz, rate limit deg/s, fin limit deg, anti-windup, tolerance deg
    (ROBUST, None, None, 25.0, False, 1e-7),
    (ROBUST, 2.0, None, 25.0, False, 1e-7),
    (ROBUST, 2.0, 60.0, 25.0, False, 1e-3),
    (ROBUST, None, 120.0, 25.0, False, 1e-3),
    (PID.gain_set(-1.0, -0.5, -0.3), 3.0, 30.0, 5.0, True, 1e-3),
    (PID.gain_set(-1.0, -0.5, -0.3), None, None, 5.0, False, 1e-7),
]


@pytest.mark.parametrize(("k", "servo", "rl", "lim", "aw", "tol"), CASES)
def test_step_agrees_with_a_substepped_runge_kutta_reference(k, servo, rl, lim, aw, tol, g3_paper):
    """20 Hz, a delay of 0.4 samples (16 of 40 sub-steps), a 10 deg step for 20 s; theta and
    the fin at every sample. Tolerance 1e-7 deg where the loop is smooth between events (RK4
    at h/40 is good to ~1e-10 deg there); 1e-3 deg with a rate limit, whose switch from slew
    to first-order approach falls inside an RK4 step (first-order error there; measured
    1e-4 deg)."""
    rate, n_sub, delay_sub = 20, 40, 16
    loop = ControlLoop(
        rate,
        delay_sub / n_sub / rate,
        servo,
        None if rl is None else math.radians(rl),
        math.radians(lim),
    )
    r = np.full(400, math.radians(10.0))
    fl = fly(g3_paper.state_space(), k, loop, r, anti_windup=aw)
    th, fin = substepped(
        g3_paper.state_space(),
        k,
        rate,
        delay_sub,
        n_sub,
        r,
        math.radians(lim),
        servo,
        None if rl is None else math.radians(rl),
        aw,
    )
    assert fl.saturated.any()  # the limit is exercised
    assert np.max(np.abs(np.degrees(fl.theta - th))) < tol
    assert np.max(np.abs(np.degrees(fl.fin - fin))) < max(tol, 1e-7) * 10


def test_between_samples_the_flight_follows_the_plant(g3_paper):
    """Oversampled output points agree with the reference run at 5 times the sample rate
    (the controller still at 20 Hz): the same trajectory seen more often."""
    loop = ControlLoop(20, 0.05, None, None, math.radians(25))
    r = np.full(100, math.radians(10.0))
    fine = fly(g3_paper.state_space(), ROBUST, loop, r, oversample=5)
    coarse = fly(g3_paper.state_space(), ROBUST, loop, r, oversample=1)
    np.testing.assert_allclose(fine.theta[::5], coarse.theta, atol=1e-14)
    th, _ = substepped(
        g3_paper.state_space(), ROBUST, 20, 40, 40, r, math.radians(25), None, None, False
    )
    np.testing.assert_allclose(coarse.theta, th, atol=1e-9)


def test_step_metrics_of_the_nominal_design_on_g0_are_the_second_order_ones(g0_paper):
    """Nominal gains (19) on G0 place s^2 + 2 D w0 s + w0^2 (no zero): overshoot
    exp(-pi D / sqrt(1 - D^2)) = 4.32 % and the final value (A34 + w0^2) / w0^2 of the
    step; rise (10 -> 90 %) and 2 % settling times solved from the analytic step response
    1 - e^(-D w0 t) (cos wd t + D / sqrt(1 - D^2) sin wd t). Sampled at 1 kHz without
    delay the hold delays the response by h / 2 = 0.5 ms: tolerance 0.05 % on the
    overshoot, 2 ms on the times."""
    from scipy.optimize import brentq

    k = nominal_gains(g0_paper, 0.5, D)
    w0 = math.pi
    wd, c = w0 * math.sqrt(1 - D**2), D / math.sqrt(1 - D**2)

    def y(t):
        return 1 - np.exp(-D * w0 * t) * (np.cos(wd * t) + c * np.sin(wd * t))

    rise = brentq(lambda t: y(t) - 0.9, 0.01, 1.5) - brentq(lambda t: y(t) - 0.1, 0.0, 1.0)
    t = np.linspace(0, 5, 500001)
    last = int(np.flatnonzero(np.abs(y(t) - 1) > 0.02)[-1])
    settle = brentq(lambda s: abs(y(s) - 1) - 0.02, t[last], t[last + 1])
    loop = ControlLoop(1000, 0.0)
    step = math.radians(10)
    plant = g0_paper.state_space()
    fl = fly_step(plant, k, loop, step, 5.0, oversample=1)
    m = step_metrics(fl, plant, k, loop, step)
    final = (g0_paper.A34 + w0**2) / w0**2 * 10
    assert m.final_deg == pytest.approx(final, rel=1e-9)  # exact: the loop's DC gain
    overshoot = 100 * math.exp(-math.pi * D / math.sqrt(1 - D**2))
    assert m.overshoot_pct == pytest.approx(overshoot, abs=0.05)
    assert m.rise_time_s == pytest.approx(rise, abs=2e-3)
    assert m.settling_time_s == pytest.approx(settle, abs=2e-3)
    assert m.steady_state_error_deg == pytest.approx(10 - final, rel=1e-9)


def test_the_fin_demand_of_a_step_from_rest_is_kp_times_the_step(g3_paper):
    """The first sample sees the whole error: demand Kp * step, the largest for a PD step."""
    loop = ControlLoop(50, 0.02, None, None, math.radians(25))
    step = math.radians(10)
    fl = fly_step(g3_paper.state_space(), ROBUST, loop, step)
    m = flight_metrics(fl, loop)
    assert m.peak_fin_deg == pytest.approx(abs(ROBUST.kp) * 10, rel=1e-12)
    assert m.saturated and m.fin_limit_deg == pytest.approx(25)
    assert m.time_saturated_s == pytest.approx(np.count_nonzero(fl.saturated) / 50)
    assert np.max(np.abs(fl.command)) <= math.radians(25) + 1e-15  # never beyond the limit


def test_a_logged_theta_r_is_held_at_the_controller_samples():
    t = np.arange(0, 2.0001, 0.02)  # 50 Hz log
    r = np.where(t >= 1.0, 0.1, 0.0)
    at10 = reference_at_samples(t, r, 10.0)
    assert at10.size == 21
    np.testing.assert_array_equal(at10, np.where(np.arange(21) >= 10, 0.1, 0.0))


def test_an_unstable_loop_gives_no_confident_step_numbers(g3_paper):
    """PID of the wrong sign: the linear loop is unstable, the flight diverges (or is held
    by the fin limit); no final value, overshoot, rise or settling time is claimed."""
    k = PID.gain_set(5.0, 2.0)
    loop = ControlLoop(50, 0.02)
    fl = fly_step(g3_paper.state_space(), k, loop, math.radians(10), 20.0)
    m = step_metrics(fl, g3_paper.state_space(), k, loop, math.radians(10))
    assert m.final_deg is None and m.overshoot_pct is None and m.settling_time_s is None
    assert fl.diverged and m.fin.diverged
