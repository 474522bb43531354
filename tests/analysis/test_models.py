"""Models (1)-(6): transfer functions, realisations and the reduction (4)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from auvid.config import load_vehicle
from auvid.errors import ModelError
from auvid.models import PhysicalModel, SecondOrderModel, ThirdOrderModel

from ..conftest import ROOT


def _theta_tf(ss):
    import control

    sys = control.ss(ss.A, ss.B, ss.C[-1:, :], ss.D[-1:, :])
    tf = control.tf(sys)
    num = np.trim_zeros(np.round(np.asarray(tf.num[0][0], float), 12), "f")
    return num / tf.den[0][0][0], np.asarray(tf.den[0][0], float) / tf.den[0][0][0]


def test_second_order_transfer_function_is_B31_over_pendulum(g0_paper):
    num, den = _theta_tf(g0_paper.state_space())
    assert_allclose(num, [-1.84], rtol=1e-12)
    assert_allclose(den, [1.0, 0.91, 0.27], rtol=1e-12)


def test_third_order_realisation_has_q_and_theta_as_states(g3_paper):
    ss = g3_paper.state_space()
    num, den = _theta_tf(ss)
    assert_allclose(num, [-1.35, -2.77], rtol=1e-10)
    assert_allclose(den, g3_paper.den, rtol=1e-10)
    # q = s theta: the q output is the derivative of the theta state.
    assert_allclose(ss.A[2], [0.0, 1.0, 0.0])


def test_physical_model_reduces_to_canonical_through_equation_4():
    p = PhysicalModel(a22=-1.2, a23=0.5, a32=0.8, a33=-0.7, a34=-0.3, b21=0.2, b31=-1.5)
    c = p.canonical()
    num, den = _theta_tf(p.state_space())
    assert_allclose(num, c.num, rtol=1e-10)
    assert_allclose(den, c.den, rtol=1e-10)
    assert_allclose(np.sort_complex(p.poles()), np.sort_complex(np.roots(c.den)), rtol=1e-10)


def test_shipped_vehicle_reproduces_the_identified_third_order_model():
    """configs/vt475-vehicle.toml was built to give (37) through (2) and (4) at 1 m/s.

    Tolerance 0.5 %: its coefficients are rounded to four or five digits.
    """
    _, vp = load_vehicle(ROOT / "configs" / "vt475-vehicle.toml")
    c = vp.model().canonical()
    assert_allclose(c.num, [-1.35, -2.77], rtol=5e-3)
    assert_allclose(c.den, [1.0, 2.30, 1.74, 0.35], rtol=5e-3)


def test_conversion_to_python_control(g0_paper, g3_paper):
    assert_allclose(np.sort(g0_paper.to_tf().poles().real), np.sort(g0_paper.poles().real))
    assert g3_paper.to_ss().nstates == 3
    assert_allclose(np.sort(g3_paper.to_tf().zeros().real), [-2.77 / 1.35])


def test_bad_coefficients_are_refused():
    with pytest.raises(ModelError, match="A33"):
        SecondOrderModel(A33=float("nan"), A34=-0.27, B31=-1.84)
    with pytest.raises(ModelError, match="den"):
        ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.3, 1.74])


@pytest.mark.parametrize("order", [2, 3])
def test_each_row_of_a_batch_of_model_arrays_realises_its_transfer_function(order):
    """The fit builds a batch's state spaces at once: each row's theta / delta is its own
    parameters' transfer function (B31 / (s^2 - A33 s - A34), or G3's), to 1e-10."""
    from auvid.models import StateSpaceMatrices, model_arrays

    rng = np.random.default_rng(order)
    P = (
        rng.uniform(0.3, 3.0, size=(4, 3 if order == 2 else 5))
        * rng.choice([-1, 1], 5)[: 3 if order == 2 else 5]
    )
    A, B, C = model_arrays(order, P)
    for i, p in enumerate(P):
        num, den = _theta_tf(StateSpaceMatrices(A[i], B[i], C[i], np.zeros((2, 1))))
        if order == 2:
            want_num, want_den = [p[2]], [1.0, -p[0], -p[1]]
        else:
            want_num, want_den = p[:2], [1.0, *p[2:]]
        assert_allclose(num, want_num, rtol=1e-10)
        assert_allclose(den, want_den, rtol=1e-10)
