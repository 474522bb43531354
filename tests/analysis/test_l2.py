"""L2 norms and distance (40), computed exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from auvid.analysis.l2 import l2_distance, l2_norm
from auvid.models import SecondOrderModel, ThirdOrderModel


def _l2_by_quadrature(num, den):
    from scipy.integrate import quad

    def f(w):
        s = 1j * w
        return abs(np.polyval(num, s) / np.polyval(den, s)) ** 2

    val = sum(quad(f, a, b, limit=400)[0] for a, b in ((0, 1), (1, 10), (10, 100), (100, np.inf)))
    return math.sqrt(val / math.pi)


def test_norms_and_distance_of_the_paper(g0_paper, g3_paper):
    """PAPER.md: 2.625, 2.674 recomputed (paper 2.62, 2.68, tolerance 0.03); Delta in 0.35-0.45."""
    assert abs(l2_norm(g0_paper) - 2.62) < 0.03
    assert abs(l2_norm(g3_paper) - 2.68) < 0.03
    assert_allclose(l2_norm(g0_paper), 2.625, atol=5e-4)
    assert_allclose(l2_norm(g3_paper), 2.674, atol=5e-4)
    d = l2_distance(g0_paper, g3_paper)
    assert 0.35 <= d <= 0.45
    assert_allclose(d, 0.396, atol=5e-4)


def test_second_order_norm_has_closed_form():
    """||B/(s^2 + a s + b)||^2 = B^2 / (2 a b) for a, b > 0."""
    g = SecondOrderModel(A33=-1.3, A34=-0.6, B31=2.0)
    assert_allclose(l2_norm(g), math.sqrt(4.0 / (2 * 1.3 * 0.6)), rtol=1e-12)


def test_gramian_agrees_with_quadrature(g0_paper, g3_paper):
    assert_allclose(l2_norm(g3_paper), _l2_by_quadrature(g3_paper.num, g3_paper.den), rtol=1e-7)
    num = np.polysub(np.polymul(g0_paper.num, g3_paper.den), np.polymul(g3_paper.num, g0_paper.den))
    den = np.polymul(g0_paper.den, g3_paper.den)
    assert_allclose(l2_distance(g0_paper, g3_paper), _l2_by_quadrature(num, den), rtol=1e-7)


def test_unstable_model_without_imaginary_poles_has_finite_norm():
    """1/(s - 1) has the same |G(jw)| as 1/(s + 1): norm sqrt(1/2)."""
    g = ThirdOrderModel.from_tf([0.0, 1.0], np.poly([1.0, -2.0, -3.0]))
    expected = _l2_by_quadrature([1.0], np.poly([1.0, -2.0, -3.0]))
    assert_allclose(l2_norm(g), expected, rtol=1e-7)


def test_pole_on_imaginary_axis_has_infinite_norm():
    g = SecondOrderModel(A33=0.0, A34=-1.0, B31=1.0)
    assert l2_norm(g) == pytest.approx(float("inf"))
