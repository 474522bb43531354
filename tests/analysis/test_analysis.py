"""Identifiability (Corollaries 4.2, 4.3) and inherent stability (17)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from auvid.analysis.markov import identifiability, markov_parameters
from auvid.analysis.stability import (
    critical_a32,
    critical_speed,
    speed_crossings,
    stability_analysis,
)
from auvid.config import load_vehicle
from auvid.models import PhysicalModel

from ..conftest import ROOT


@pytest.fixture
def vehicle():
    return load_vehicle(ROOT / "configs" / "vt475-vehicle.toml")[1]


def test_corollary_4_2_q_theta_leave_two_directions_unidentifiable(vehicle):
    r = identifiability(vehicle.model(), "q,theta")
    assert (r.rank, r.n_parameters) == (5, 7)
    assert len(r.unidentifiable_directions) == 2
    # Moving along an unidentifiable direction leaves the Markov parameters unchanged.
    p = vehicle.model().vector
    for d in r.unidentifiable_directions:
        step = 1e-6 * np.asarray(d)
        g0 = markov_parameters(p, "q,theta")
        g1 = markov_parameters(p + step, "q,theta")
        assert np.linalg.norm(g1 - g0) < 1e-10 * np.linalg.norm(g0)


def test_corollary_4_3_all_states_measured_identify_all_parameters(vehicle):
    r = identifiability(vehicle.model(), "alpha,q,theta")
    assert (r.rank, r.n_parameters) == (7, 7)
    assert r.identifiable and not r.unidentifiable_directions


def test_corollaries_hold_at_random_parameter_points():
    rng = np.random.default_rng(3)
    for _ in range(20):
        p = PhysicalModel.from_vector(rng.uniform(-2, 2, 7))
        assert identifiability(p, "q,theta").rank == 5
        assert identifiability(p, "alpha,q,theta").rank == 7


def test_characteristic_polynomial_is_the_decomposition_17():
    p = PhysicalModel(a22=-1.2, a23=0.5, a32=0.8, a33=-0.7, a34=-0.3, b21=0.2, b31=-1.5)
    # (s - a22)(s^2 - a33 s - a34) - a23 a32 s, equation (17)
    char = np.polysub(np.polymul([1, -p.a22], [1, -p.a33, -p.a34]), [0, 0, p.a23 * p.a32, 0])
    assert_allclose(char, p.canonical().den, rtol=1e-12)


def test_critical_a32_puts_poles_on_the_imaginary_axis():
    p = PhysicalModel(a22=-1.2, a23=0.5, a32=0.8, a33=-0.7, a34=-0.3, b21=0.2, b31=-1.5)
    a32c = critical_a32(p)
    assert a32c is not None
    assert np.max(replace(p, a32=a32c).poles().real) == pytest.approx(0.0, abs=1e-7)
    assert np.all(replace(p, a32=a32c - 0.01).poles().real < 0)
    assert np.sum(replace(p, a32=a32c + 0.01).poles().real > 0) == 2


def test_critical_speed_separates_stable_and_unstable_speeds(vehicle):
    """Weak fins and little damping: damping (~V0^3) beats Munk (~V0^2) only above V_crit."""
    weak = replace(vehicle, Cma=-1.0)
    v = critical_speed(weak)
    assert v is not None and 0.3 < v < 2.0
    assert np.any(weak.at_speed(0.9 * v).model().poles().real > 0)
    assert np.all(weak.at_speed(1.1 * v).model().poles().real < 0)
    assert speed_crossings(weak) == [(pytest.approx(v), True)]


def test_warning_when_truncated_model_is_stable_but_plant_is_not(vehicle):
    weak = replace(vehicle, Cma=-1.0)
    slow = weak.at_speed(0.5 * critical_speed(weak))
    s = stability_analysis(slow.model(), slow)
    assert s.truncated_stable and not s.stable
    assert s.warnings and "truncated" in s.warnings[0]
    ok = stability_analysis(vehicle.model(), vehicle)
    assert ok.stable and not ok.warnings and ok.speed_critical_ms is None


def test_the_speed_scan_holds_the_vehicles_own_speed():
    """0.05 to 20 m/s, widened to a quarter and twice V0: a 50 m/s vehicle is scanned to
    100 m/s, not stopped at 20 below its own speed."""
    from auvid.analysis.stability import speed_range

    assert speed_range(None) == (0.05, 20.0) and speed_range(2.0) == (0.05, 20.0)
    assert speed_range(50.0) == (0.05, 100.0) and speed_range(0.1) == (0.025, 20.0)
