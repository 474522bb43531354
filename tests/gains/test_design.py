"""Control design (19), (21)-(23), Routh (26) and margins: the paper's (41), (43), Table 2."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from auvid.analysis.decomposition import ErrorModel, error_model
from auvid.control.pid import PID
from auvid.errors import DesignError
from auvid.gains import margins, nominal_gains, robust_gains, routh_check
from auvid.models import SecondOrderModel
from auvid.pipeline import design

D = 1 / math.sqrt(2)


def test_nominal_gains_are_41(g0_paper):
    k = nominal_gains(g0_paper, 0.5, D)
    assert_allclose([k.kp, k.kd], [-5.217, -1.920], atol=5e-4)  # recomputed values
    assert_allclose([k.kp, k.kd], [-5.22, -1.91], atol=0.011)  # as printed


def test_nominal_gains_place_the_second_order_poles(g0_paper):
    k = nominal_gains(g0_paper, 0.5, D)
    poles = margins(g0_paper, k).closed_loop_poles
    w0 = math.pi
    assert_allclose(sorted(p.real for p in poles), [-D * w0] * 2, rtol=1e-9)
    assert_allclose(sorted(abs(p) for p in poles), [w0, w0], rtol=1e-9)


def test_robust_design_is_43(g0_paper, g3_paper):
    r = robust_gains(error_model(g3_paper, g0_paper), 0.5, D)
    assert r.feasible and r.condition_22
    assert_allclose([r.gamma_p, r.gamma_d], [2.124, 4.362], atol=1e-3)
    assert_allclose([r.gains.kp, r.gains.kd], [-6.372, -4.290], atol=1e-3)
    # The paper's printed (43), from its unrounded models: within the rounding effect.
    assert_allclose(
        [r.gamma_p, r.gamma_d, r.gains.kp, r.gains.kd], [2.17, 4.37, -6.40, -4.28], atol=0.05
    )


@pytest.mark.parametrize(
    ("gains", "model", "pm", "fa"),
    [
        ((-5.22, -1.91), "g0", 69.25, 0.663),
        ((-5.22, -1.91), "g3", 58.82, 0.560),
        ((-6.40, -4.28), "g0", 85.93, 1.272),
        ((-6.40, -4.28), "g3", 79.17, 0.975),
    ],
)
def test_table_2_to_its_last_digit_with_printed_gains(gains, model, pm, fa, g0_paper, g3_paper):
    m = margins(g0_paper if model == "g0" else g3_paper, PID.gain_set(*gains))
    assert m.phase_margin_deg == pytest.approx(pm, abs=0.005)
    assert m.actuator_bandwidth_hz == pytest.approx(fa, abs=0.0005)
    assert m.gain_margin_db is None  # infinite: no phase crossover


def test_table_2_with_computed_gains(g0_paper, g3_paper):
    """PAPER.md: 69.4/0.67, 59.0/0.56, 86.0/1.27, 79.3/0.98; tolerance 0.5 deg and 0.02 Hz."""
    d = design(g0_paper, g3_paper, f0_hz=0.5, damping=D)
    expect = {
        ("nominal", "second_order"): (69.4, 0.67),
        ("nominal", "third_order"): (59.0, 0.56),
        ("robust", "second_order"): (86.0, 1.27),
        ("robust", "third_order"): (79.3, 0.98),
    }
    for (g, m), (pm, fa) in expect.items():
        mm = getattr(getattr(d.margins, g), m)
        assert abs(mm.phase_margin_deg - pm) < 0.5
        assert abs(mm.actuator_bandwidth_hz - fa) < 0.02
    # The paper's Table 2 values themselves are within the same tolerance.
    assert abs(d.margins.robust.third_order.phase_margin_deg - 79.2) < 0.5


def test_routh_coefficients_match_the_closed_loop_poles(g0_paper, g3_paper):
    em = error_model(g3_paper, g0_paper)
    for k in (PID.gain_set(-5.22, -1.91), PID.gain_set(-6.40, -4.28), PID.gain_set(-0.3, 0.5)):
        r = routh_check(em, k)
        poles = np.roots(np.polyadd(g3_paper.den, np.polymul([k.kd, k.kp], g3_paper.num)))
        assert_allclose(np.poly(poles), [1.0, r.k2, r.k1, r.k0], rtol=1e-9, atol=1e-12)
        assert r.stable == bool(np.all(poles.real < 0))


def test_peak_sensitivity_matches_a_dense_grid(g0_paper, g3_paper):
    k = PID.gain_set(-5.22, -1.91)
    ms = margins(g3_paper, k).peak_sensitivity
    w = np.geomspace(1e-3, 1e3, 200001)
    L = np.polyval(np.polymul([k.kd, k.kp], g3_paper.num), 1j * w) / np.polyval(
        g3_paper.den, 1j * w
    )
    assert ms == pytest.approx(np.max(np.abs(1 / (1 + L))), rel=1e-6)
    assert ms > 1.05  # the nominal gains on G3 do amplify disturbances a little


def test_condition_22_failure_reports_the_damping_and_f0_that_fix_it(g0_paper, g3_paper):
    em = error_model(g3_paper, g0_paper)
    r = robust_gains(em, 0.3, 0.5)
    assert not r.condition_22 and not r.feasible
    assert r.min_damping is not None and r.min_damping > 0.5
    ok = robust_gains(em, 0.3, r.min_damping * 1.001)
    assert ok.condition_22
    assert r.min_f0_hz is None or robust_gains(em, r.min_f0_hz * 1.001, 0.5).condition_22
    assert any("(22)" in m for m in r.messages)


def test_failed_assumption_is_named_and_stability_still_verified(g0_paper):
    em = ErrorModel(dA33=-0.5, dA34=-0.2, dB31=0.3, pe=0.4, ze=-2.0, nominal=g0_paper)
    g3 = em.third_order()
    d = design(g0_paper, g3, f0_hz=0.5, damping=D)
    assert not d.robust.feasible
    assert any("pe" in m for m in d.robust.messages)
    assert "robust" in d.verification and "nominal" in d.verification
    assert d.warnings  # G0 stable, G3 not


def test_bad_design_settings_are_refused(g0_paper):
    with pytest.raises(DesignError, match="f0"):
        nominal_gains(g0_paper, -1.0)
    with pytest.raises(DesignError, match="damping"):
        nominal_gains(g0_paper, 0.5, 0.0)


@settings(max_examples=300, deadline=None)
@given(
    A33=st.floats(-4, 1),
    A34=st.floats(-4, 1),
    B31=st.floats(-4, -0.1),
    dA33=st.floats(-3, 3),
    dA34=st.floats(-3, 3),
    kb=st.floats(0.05, 1.95),
    pe=st.floats(-6, -0.02),
    ze=st.floats(-6, -0.02),
    f0=st.floats(0.05, 2.0),
    extra=st.floats(1.001, 2.0),
    safety=st.floats(1.0, 3.0),
)
def test_proposition_6_1_robust_gains_stabilise_third_order_plant(
    A33, A34, B31, dA33, dA34, kb, pe, ze, f0, extra, safety
):
    """Random error models meeting the assumptions; D chosen to meet (22) with room."""
    g0 = SecondOrderModel(A33, A34, B31)
    em = ErrorModel(dA33, dA34, B31 * (kb - 1), pe, ze, g0)
    probe = robust_gains(em, f0, 1.0, safety)
    assume(probe.min_damping is not None and probe.min_damping * extra < 5)
    r = robust_gains(em, f0, probe.min_damping * extra, safety)
    assert r.feasible
    g3 = em.third_order()
    poles = np.roots(np.polyadd(g3.den, np.polymul([r.gains.kd, r.gains.kp], g3.num)))
    assert np.all(poles.real < 0), poles
    assert routh_check(em, r.gains).stable


def test_a_routh_verdict_that_disagrees_with_the_poles_is_flagged():
    """Routh on the error model and the poles of G3 must agree; when rounding in a degenerate
    model makes them disagree (k0 < 0 yet stable poles), neither can be trusted."""
    from auvid.gains import RouthCheck, Verification

    bad = Verification(RouthCheck(k2=5.0, k1=3.0, k0=-3458310.8), (-1.0, -2.0, -3.0))
    assert bad.stable and not bad.routh.stable and not bad.agrees
    assert bad.to_dict()["agrees"] is False
    good = Verification(RouthCheck(k2=6.0, k1=11.0, k0=6.0), (-1.0, -2.0, -3.0))
    assert good.agrees
