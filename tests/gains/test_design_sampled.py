"""The loop as it will run: sampled margins against python-control's c2d(..., "zoh") on the
same loop, exact fractional delays, and what the margins mean (the loop at its gain margin is
on the edge of stability)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from auvid.control.pid import PID
from auvid.gains import margins
from auvid.gains.sampled import (
    ControlLoop,
    closed_loop_matrix,
    discrete_plant,
    loop_gain,
    sampled_margins,
)

control = pytest.importorskip(
    "control", reason="python-control gives the reference margins (a dependency of auvid)"
)

NOMINAL, ROBUST, GIVEN_PID = (
    PID.gain_set(-5.22, -1.91),
    PID.gain_set(-6.40, -4.28),
    PID.gain_set(-1.0, -0.5, -0.2),
)


def _plant_tf(model, servo_hz):
    P = control.tf(model.num, model.den)
    if servo_hz is not None:
        wa = 2 * math.pi * servo_hz
        P = P * control.tf([wa], [1.0, wa])
    return P


def _control_loop(model, k, rate, delay_samples, servo_hz=None, form="ss"):
    """L(z) built with python-control alone: c2d(zoh) of theta/delta and of q/delta (q =
    theta'), the discrete PD/PID, and a delay of whole samples as z^-m. In state space by
    default: as a transfer function, its evaluation near z = 1 loses digits (the poles
    cluster there at 50 Hz) and an integrator's low-frequency gain suffers most."""
    h = 1.0 / rate
    S = control.ss(_plant_tf(model, servo_hz))
    Pth = control.c2d(S, h, "zoh")
    Pq = control.c2d(control.ss(S.A, S.B, S.C @ S.A, S.C @ S.B), h, "zoh")
    if form == "tf":
        Pth, Pq = control.tf(Pth), control.tf(Pq)
    L = k.kp * Pth + k.kd * Pq
    if k.ki:
        integ = control.tf([k.ki * h, 0.0], [1.0, -1.0], h)
        L = L + (control.ss(integ) if form == "ss" else integ) * Pth
    delay = control.tf([1.0], [1.0, 0.0], h)
    for _ in range(delay_samples):
        L = L * (control.ss(delay) if form == "ss" else delay)
    return L


def _frd_margins(L, rate):
    """python-control's stability_margins on the loop's own frequency response, 4000 points
    up to Nyquist. Its 'poly' method is not used here: for these loops at 50 Hz it loses and
    invents crossings (unit-circle roots of high-degree polynomials whose roots cluster near
    z = 1), while the same margins from the FRD agree."""
    w = np.geomspace(1e-3, math.pi * rate * (1 - 1e-9), 4000)
    F = control.frd(L(np.exp(1j * w / rate)), w)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return control.stability_margins(F)


CASES = [
    ("g0", NOMINAL, 50, 1, None),
    ("g3", NOMINAL, 50, 1, None),
    ("g3", ROBUST, 50, 1, None),
    ("g3", ROBUST, 20, 1, None),
    ("g3", ROBUST, 20, 2, 3.0),
    ("g0", ROBUST, 10, 2, None),
    ("g3", GIVEN_PID, 50, 1, None),
    ("g3", GIVEN_PID, 20, 1, 2.0),
]


@pytest.mark.parametrize(("model", "k", "rate", "m", "servo"), CASES)
def test_sampled_margins_agree_with_python_control_c2d_zoh(
    model, k, rate, m, servo, g0_paper, g3_paper
):
    """Tolerances: 1e-6 deg / 1e-6 dB, 1e-8 relative on frequencies and |S|, for the FRD's
    spline interpolation between 4000 points (measured agreement: 2e-10 deg, 6e-12 dB)."""
    g = g0_paper if model == "g0" else g3_paper
    mine = sampled_margins(g.state_space(), k, ControlLoop(rate, m / rate, servo))
    gm, pm, sm, wpc, wgc, _ = _frd_margins(_control_loop(g, k, rate, m, servo), rate)
    assert mine.phase_margin_deg == pytest.approx(pm, abs=1e-6)
    assert 2 * math.pi * mine.crossover_hz == pytest.approx(wgc, rel=1e-8)
    # python-control gives the margin closest to 0 dB of either side
    ours = [v for v in (mine.gain_margin_db, mine.gain_reduction_margin_db) if v is not None]
    assert min(ours, key=abs) == pytest.approx(20 * math.log10(gm), abs=1e-6)
    assert mine.peak_sensitivity == pytest.approx(1 / sm, rel=1e-8)
    # the plants are open-loop stable: the sampled loop is stable exactly when PM > 0 (the
    # robust gains at 10 Hz with 0.2 s of delay are not)
    assert mine.stable is bool(pm > 0)


def test_python_control_poly_method_agrees_where_it_is_well_conditioned(g0_paper):
    """At 10 Hz with two samples of delay the polynomial method is accurate: 1e-3 deg."""
    L = _control_loop(g0_paper, NOMINAL, 10, 2, form="tf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _, _, wgc, _ = control.stability_margins(L, method="poly")
    mine = sampled_margins(g0_paper.state_space(), NOMINAL, ControlLoop(10, 0.2))
    assert mine.phase_margin_deg == pytest.approx(pm, abs=1e-3)
    assert mine.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=1e-3)


def test_without_delay_the_phase_crosses_at_nyquist(g3_paper):
    """ZOH alone on a strictly proper plant: L(-1) is real and negative, so the (finite) gain
    margin sits at Nyquist; python-control's L(z = -1) gives it."""
    mine = sampled_margins(g3_paper.state_space(), ROBUST, ControlLoop(50, 0.0))
    L_nyq = complex(_control_loop(g3_paper, ROBUST, 50, 0)(-1.0))
    assert abs(L_nyq.imag) < 1e-12 and L_nyq.real < 0
    assert mine.phase_crossover_hz == pytest.approx(25.0, rel=1e-9)
    assert mine.gain_margin_db == pytest.approx(-20 * math.log10(-L_nyq.real), abs=1e-9)


@pytest.mark.parametrize(("rate", "delay_s", "servo"), [(50, 0.013, None), (20, 0.07, 2.0)])
def test_a_fractional_delay_is_exact_against_a_finer_zoh(rate, delay_s, servo, g3_paper):
    """A delay of 0.65 or 1.4 samples: the reference discretises with python-control at 20
    times the rate, where the delay is a whole number of fine steps, and lifts the fine steps
    to one period. Relative agreement of L(e^jwh) to 1e-9 (rounding). A Pade delay would not
    do: its error at high frequency folds back onto the sampled loop (a percent near
    Nyquist whatever its order)."""
    N, h = 20, 1.0 / rate
    d = delay_s * rate * N  # delay in fine steps
    assert abs(d - round(d)) < 1e-9
    m, p = divmod(round(d), N)  # whole periods, then fine steps into the period
    S = control.ss(_plant_tf(g3_paper, servo))
    fine = control.c2d(S, h / N, "zoh")
    Af, Bf = np.asarray(fine.A), np.asarray(fine.B)
    n = Af.shape[0]
    # one period: fine steps 0..p-1 see u[j-m-1], steps p..N-1 see u[j-m]
    Phi = np.linalg.matrix_power(Af, N)
    early = sum(np.linalg.matrix_power(Af, N - 1 - i) @ Bf for i in range(p))
    late = sum(np.linalg.matrix_power(Af, N - 1 - i) @ Bf for i in range(p, N))
    C = np.asarray(S.C)
    Cq = C @ np.asarray(S.A)
    w = np.geomspace(0.05, math.pi * rate * 0.999, 40)
    z = np.exp(1j * w * h)
    ref = []
    for zz in z:
        # x = (zI - Phi)^-1 (late z^-m + early z^-(m+1)) u
        x = np.linalg.solve(zz * np.eye(n) - Phi, late * zz**-m + early * zz ** -(m + 1))
        ref.append(ROBUST.kp * (C @ x)[0, 0] + ROBUST.kd * (Cq @ x)[0, 0])
    dp = discrete_plant(g3_paper.state_space(), ControlLoop(rate, delay_s, servo))
    assert_allclose(loop_gain(dp, ROBUST, w), np.array(ref), rtol=1e-9)


def test_the_hold_and_the_delay_cost_the_phase_they_should(g3_paper):
    """At crossover w_c the hold costs about w_c h / 2 and a one-sample delay w_c h more:
    robust gains on G3 (Table 2: 79.17 deg at 0.975 Hz) at 20 Hz lose ~8.8 and ~26.3 deg.
    Approximate (the loop's gain changes too): within 0.5 deg."""
    cont = margins(g3_paper, ROBUST)
    fc, h = cont.actuator_bandwidth_hz, 1 / 20
    zoh = sampled_margins(g3_paper.state_space(), ROBUST, ControlLoop(20, 0.0))
    one = sampled_margins(g3_paper.state_space(), ROBUST, ControlLoop(20, h))
    cost = 360 * fc * h
    assert zoh.phase_margin_deg == pytest.approx(cont.phase_margin_deg - cost / 2, abs=0.5)
    assert one.phase_margin_deg == pytest.approx(cont.phase_margin_deg - 1.5 * cost, abs=0.5)


def test_at_its_gain_margin_the_sampled_loop_is_on_the_edge(g3_paper):
    """Gains scaled by the gain margin put a closed-loop pole on the unit circle (to 1e-9:
    the margin is found by root refinement); 1 % less and the loop is stable, 1 % more not."""
    loop = ControlLoop(20, 0.05, 2.0)
    m = sampled_margins(g3_paper.state_space(), ROBUST, loop)
    dp = discrete_plant(g3_paper.state_space(), loop)

    def rho(scale):
        k = PID.gain_set(ROBUST.kp * scale, ROBUST.kd * scale)
        return float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(dp, k)[0]))))

    g = 10 ** (m.gain_margin_db / 20)
    assert rho(g) == pytest.approx(1.0, abs=1e-9)
    assert rho(0.99 * g) < 1 < rho(1.01 * g)


def test_sampled_poles_tend_to_the_continuous_ones_at_a_fast_rate(g3_paper):
    """At 2 kHz without delay, ln(z)/h of the closed-loop poles is the continuous closed
    loop's to 0.2 % (the hold is an O(h) perturbation)."""
    m = sampled_margins(g3_paper.state_space(), NOMINAL, ControlLoop(2000, 0.0))
    cont = np.array(margins(g3_paper, NOMINAL).closed_loop_poles)
    s = np.array(m.closed_loop_poles_s)
    for p in cont:
        assert np.min(np.abs(s - p)) < 2e-3 * abs(p)
    zs = np.array(m.closed_loop_poles_z)
    assert_allclose(np.exp(s / 2000), zs[np.abs(zs) > 1e-12], rtol=1e-12)


def test_a_bad_loop_setting_names_its_parameter():
    from auvid.errors import DesignError

    with pytest.raises(DesignError, match="control_rate_hz = -1: "):
        ControlLoop(-1.0)
    with pytest.raises(DesignError, match="delay_s = -0.1: "):
        ControlLoop(50.0, -0.1)
