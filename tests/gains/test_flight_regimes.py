"""fly's regimes against its events: the same flight, computed stretch by stretch as linear
loops where the events fly it a period at a time, for every law, delay, servo and limit; and
the budget that bounds what a design flies event by event."""

from __future__ import annotations

import math

import numpy as np
import pytest

import auvid.gains.response as response
from auvid.control.ardupilot import ArduPilotPitch
from auvid.control.pid import PID
from auvid.control.px4 import PX4MulticopterPitch, PX4UUVPitch
from auvid.errors import DesignError
from auvid.gains.response import event_budget, fly, fly_events, fly_step
from auvid.gains.sampled import ControlLoop
from auvid.models import SecondOrderModel, ThirdOrderModel

G3 = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35]).state_space()
G0 = SecondOrderModel(A33=-0.91, A34=-0.27, B31=-1.84).state_space()
LAWS = {
    "pd": PID.gain_set(-6.40, -4.28),
    "pid": PID.gain_set(-1.0, -0.5, -0.3),
    "diverging": PID.gain_set(-60.0, 2.0),
    "ardupilot": ArduPilotPitch(
        angle_p=3.0, rate_p=0.3, rate_i=0.1, rate_d=0.01, rate_ff=0.05, imax=10.0,
        fltt_hz=5.0, fltd_hz=20.0, rate_hz=50, fin_per_command_deg=-20.0,
    ),
    "px4-mc": PX4MulticopterPitch(
        pitch_p=3.0, rate_p=0.3, rate_i=0.1, rate_d=0.01, rate_ff=0.02, rate_k=1.1,
        int_lim=10.0, dgyro_cutoff_hz=20.0, rate_hz=50, fin_per_command_deg=-20.0,
    ),
    "px4-uuv": PX4UUVPitch(pitch_p=0.15, pitch_d=0.05, rate_hz=50, fin_per_command_deg=-20.0),
}  # fmt: skip
SERVOS = [(None, None), (2.0, None), (2.0, 30.0), (0.5, 5.0), (None, 60.0)]


def _reference(kind, n, seed=0):
    if kind == "step":
        return np.full(n, math.radians(10.0))
    rng = np.random.default_rng(seed)  # a logged theta_r: steps of random size every 50
    return np.repeat(rng.normal(0.0, 0.2, n // 50 + 1), 50)[:n]


def _assert_same_flight(a, b, tol):
    assert a.diverged == b.diverged
    np.testing.assert_array_equal(np.isfinite(a.theta), np.isfinite(b.theta))
    ok = np.isfinite(b.theta)
    for x, y in ((a.theta[ok], b.theta[ok]), (a.q[ok], b.q[ok]), (a.fin, b.fin)):
        assert np.max(np.abs(x - y), initial=0.0) < tol
    assert np.max(np.abs(a.command - b.command)) < tol
    scale = max(1.0, float(np.max(np.abs(b.demand))))
    assert np.max(np.abs(a.demand - b.demand)) < tol * scale
    # a demand on its limit to rounding may be called saturated by one and not the other
    assert np.mean(a.saturated != b.saturated) < 0.002


@pytest.mark.parametrize("law", list(LAWS))
@pytest.mark.parametrize("servo", SERVOS, ids=lambda s: f"bw{s[0]}-rl{s[1]}")
@pytest.mark.parametrize("delay", [0.0, 0.4, 1.7])
def test_the_regimes_fly_what_the_events_fly(law, servo, delay):
    """200 Hz, 20 s, a step and a logged theta_r, on G3 and G0, a 25 deg fin (5 deg for the
    autopilots' commands), every law. Within 1e-9 rad (both exact: rounding alone, measured
    1e-15 to 1e-8 where a loop near its stability limit amplifies it), 1e-6 rad for a servo
    that only slews (a loop that limit-cycles on its rate limit grows rounding to 3e-7)."""
    rate = 200.0
    bw, rl = servo
    lim = 25.0 if isinstance(LAWS[law], PID) else 5.0
    loop = ControlLoop(rate, delay / rate, bw, None if rl is None else math.radians(rl),
                       math.radians(lim))  # fmt: skip
    tol = 1e-6 if (rl is not None and bw is None) else 1e-9
    for kind in ("step", "log"):
        r = _reference(kind, 4000)
        for plant in (G3, G0):
            _assert_same_flight(
                fly(plant, LAWS[law], loop, r), fly_events(plant, LAWS[law], loop, r), tol
            )


def test_a_diverging_flight_stops_at_the_same_sample():
    loop = ControlLoop(200.0, 0.4 / 200.0, None, None, None)
    r = _reference("step", 4000)
    a, b = fly(G3, LAWS["diverging"], loop, r), fly_events(G3, LAWS["diverging"], loop, r)
    assert b.diverged and a.diverged
    assert np.argmax(~np.isfinite(a.theta)) == np.argmax(~np.isfinite(b.theta)) > 0


def test_a_slow_servo_at_2_khz_is_flown_without_the_events():
    """What took a design 84 s (six two-minute flights at 2 kHz behind a 0.01 Hz servo, 1.7
    million periods): with no rate limit not one period is flown event by event."""
    loop = ControlLoop(2000.0, 1 / 2000.0, 0.01, None, math.radians(25.0))
    with event_budget(1) as budget:
        fl = fly_step(G3, PID.gain_set(-6.40, -4.28), loop, math.radians(10.0), 120.0)
    assert fl.t.size == 240_001 and fl.saturated.any()
    assert budget.left == 1


def test_a_flight_beyond_the_event_budget_is_refused_naming_the_options():
    loop = ControlLoop(2000.0, 1 / 2000.0, None, math.radians(30.0), math.radians(25.0))
    with event_budget(10_000), pytest.raises(DesignError) as e:
        fly_step(G3, PID.gain_set(-6.40, -4.28), loop, math.radians(10.0), 20.0)
    msg = str(e.value)
    for needle in ("--rate-hz", "--actuator-rate-limit-deg-s", "--actuator-bandwidth-hz", "40,001"):
        assert needle in msg, msg
    # outside a design nothing bounds a flight: the same flight is flown
    assert fly_step(G3, PID.gain_set(-6.40, -4.28), loop, math.radians(10.0), 1.0).t.size == 2001


def test_a_design_ends_within_its_event_budget(monkeypatch, g0_paper, g3_paper):
    """The budget is a design's: a slewing servo at 2 kHz is refused in one line."""
    import auvid

    monkeypatch.setattr(response, "EVENT_BUDGET", 20_000)
    with pytest.raises(DesignError, match="periods flown one at a time"):
        auvid.design(g0_paper, g3_paper, f0_hz=0.5, control_rate_hz=2000, fin_limit_deg=25,
                     actuator_rate_limit_deg_s=30, robustness_samples=0)  # fmt: skip


def test_a_rate_limit_that_acts_behind_a_bandwidth_is_named_with_it():
    """A servo whose rate limit acts in every period despite its bandwidth: the message
    names both, and asks for a higher limit, not for the bandwidth already given."""
    loop = ControlLoop(2000.0, 1 / 2000.0, 0.01, math.radians(0.5), math.radians(25.0))
    with event_budget(5_000), pytest.raises(DesignError) as e:
        fly_step(G3, PID.gain_set(-6.40, -4.28), loop, math.radians(10.0), 20.0)
    msg = str(e.value)
    assert "0.01 Hz bandwidth" in msg and "raise or drop --actuator-rate-limit-deg-s" in msg, msg
    assert "give the servo's bandwidth" not in msg, msg


def test_a_flight_flown_all_by_events_is_refused_before_it_is_flown():
    """A PID with anti-windup is flown event by event throughout: the whole flight is taken
    from the budget at once, so that its refusal costs nothing."""
    loop = ControlLoop(2000.0, 1 / 2000.0, None, None, math.radians(25.0))
    with event_budget(1_000) as budget, pytest.raises(DesignError, match="anti-windup"):
        fly_step(
            G3, PID.gain_set(-1.0, -0.5, -0.3), loop, math.radians(10.0), 20.0, anti_windup=True
        )
    assert budget.left == 1_000 - 40_001
