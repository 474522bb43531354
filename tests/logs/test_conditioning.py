"""Conditioning is indifferent to stamp jitter: a stamp within a quarter period of a grid
point belongs to it, for held and interpolated signals alike."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from auvid.config import LogConfig
from auvid.control import Controller
from auvid.identify import CostFunction
from auvid.logs.condition import condition
from auvid.logs.flightlog import RawLog, RawSignal
from auvid.models import ThirdOrderModel
from auvid.synth import synthesize

G3 = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35])
PD = Controller(kp=-1.0, kd=-0.5)
CFG = LogConfig(name="jitter", controller=PD)


def _raw(sim, stamps) -> RawLog:
    """The simulated flight as a reader would give it, each signal with its own stamps (s)."""
    signals = {
        name: RawSignal(name, name, stamps[name], np.degrees(getattr(sim, name)))
        for name in ("theta", "q", "delta", "theta_r")
    }
    return RawLog("jittered", "test", signals, ())


def _exact(sim):
    return {name: sim.t.copy() for name in ("theta", "q", "delta", "theta_r")}


@pytest.fixture(scope="module")
def flights():
    out = {}
    for rate in (50.0, 100.0):
        sim = synthesize(G3, PD, duration_s=60.0, rate_hz=rate, seed=3)
        out[rate] = (sim, condition(_raw(sim, _exact(sim)), CFG, "exact"))
    return out


def _same(a, b) -> None:
    assert a.n == b.n  # no sample dropped at either end
    for name in ("theta", "q", "delta", "theta_r"):
        assert_array_equal(getattr(a, name), getattr(b, name))
    p = np.array([-1.35, -2.77, 2.30, 1.74, 0.35])
    Ja, Jb = CostFunction(a, PD)(3, p), CostFunction(b, PD)(3, p)
    assert Ja == pytest.approx(Jb, rel=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stamps_jittered_by_five_percent_give_the_exact_samples(flights, seed):
    sim, exact = flights[50.0]
    rng = np.random.default_rng(seed)
    h = 1.0 / 50.0
    stamps = {k: t + rng.uniform(-0.05 * h, 0.05 * h, t.size) for k, t in _exact(sim).items()}
    _same(condition(_raw(sim, stamps), CFG, "jittered"), exact)


def test_stamps_quantised_to_a_coarse_clock_give_the_exact_samples(flights):
    """100 Hz stamps on a 1/4096 s clock: up to 1.2e-4 s late or early (1.2 % of the period);
    half the held samples used to be taken one period late, and the last sample dropped."""
    sim, exact = flights[100.0]
    t0 = 1731500000.0  # an epoch, as ROS exports have
    stamps = {k: np.round((t0 + t) * 4096.0) / 4096.0 - t0 for k, t in _exact(sim).items()}
    late = stamps["delta"] - sim.t
    assert late.max() > 1e-4 and late.min() < -1e-4
    got = condition(_raw(sim, stamps), CFG, "quantised")
    _same(got, exact)
    info = got.conditioning.signals["delta"]
    assert info.max_stamp_offset_s == pytest.approx(np.abs(late).max(), rel=1e-6)
    assert info.jitter_s > 0  # reported in seconds


def test_a_signal_sampled_faster_than_the_grid_is_interpolated_not_snapped(flights):
    """theta at 100 Hz on a 50 Hz grid: stamps between grid points stay where they are."""
    from dataclasses import replace

    from auvid.config import ConditioningConfig

    sim, _ = flights[100.0]
    cfg = replace(CFG, conditioning=ConditioningConfig(rate_hz=50.0))
    got = condition(_raw(sim, _exact(sim)), cfg, "decimated")
    assert got.rate_hz == 50.0 and got.n == (sim.n - 1) // 2 + 1
    # on the grid points themselves, to rounding of the stamps' arithmetic (t * rate)
    np.testing.assert_allclose(got.theta, sim.theta[::2], rtol=0, atol=1e-13)


def test_a_signal_sampled_about_as_slowly_as_the_longest_gap_is_told_the_gap_to_allow(flights):
    """theta_r logged at 2 Hz, its steps 0.49 and 0.51 s in turn: half its steps are past
    max_gap_s = 0.5 s and fill most of its time. No window has fewer: the refusal says the
    signal's spacing and the max_gap_s that takes it (twice its spacing), not to cut the
    log."""
    from auvid.errors import LogError

    sim, _ = flights[50.0]
    stamps = _exact(sim)
    slow = np.arange(0.0, sim.t[-1], 0.5) + 0.01 * (np.arange(0.0, sim.t[-1], 0.5) * 2 % 2)
    stamps["theta_r"] = slow
    raw = _raw(sim, stamps)
    raw.signals["theta_r"] = RawSignal(
        "theta_r", "theta_r", slow, np.interp(slow, sim.t, np.degrees(sim.theta_r))
    )
    with pytest.raises(LogError, match=r"sampled every 0\.5\d* s .*max_gap_s to 1(\.\d+)? s or"):
        condition(raw, CFG, "slow")
