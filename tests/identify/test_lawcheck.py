"""Does the logged fin follow [controller]'s law? Checked on the logged signals alone.

The fin is built from the nominal sample's own theta, q and theta_r, so every expected
mismatch is known exactly: a fin that is the law one sample late has zero mismatch at lag 1.
"""

from __future__ import annotations

import numpy as np
import pytest

import auvid
from auvid.control import Controller
from auvid.identify.lawcheck import LAW_HOLDS, law_check, law_flags

from ..conftest import ROOT

CTL = Controller(kp=-1.0, kd=-0.5)  # configs/vt475-nominal.toml


@pytest.fixture(scope="module")
def sample():
    return auvid.read_log(ROOT / "sample_logs" / "vt475-nominal.mcap")


def _with_fin(log, fin):
    deg = np.degrees
    return auvid.FlightLog.from_arrays(
        t=log.t, theta=deg(log.theta), q=deg(log.q), delta=deg(fin), theta_r=deg(log.theta_r)
    )


def _law(log, ctl=CTL):
    return -(ctl.kp * (log.theta - log.theta_r) + ctl.kd * log.q)


def test_the_sample_logs_follow_their_law(sample):
    """The sample was flown under its config's law with white sensor noise: the mismatch is
    the noise itself (measured 0.5 % from its white level; 2 % allows the MAD estimate's own
    spread over 9000 samples), and no flag is raised."""
    c = law_check(sample, CTL)
    assert c is not None and c.holds and c.best_lag == 0
    assert c.mismatch_deg[0] == pytest.approx(c.noise_deg, rel=0.02)
    assert law_flags([sample], CTL) == []


@pytest.mark.parametrize("lag", [1, 2])
def test_a_fin_that_acts_late_is_a_controller_delay(sample, lag):
    law = _law(sample)
    fin = np.concatenate([np.full(lag, law[0]), law[:-lag]])  # the law, lag samples late
    log = _with_fin(sample, fin + np.radians(1.5))  # and a trim, which is no fault
    c = law_check(log, CTL)
    assert c.best_lag == lag and c.mismatch_deg[lag] < 1e-9
    (flag,) = law_flags([log], CTL)
    assert flag.code == "controller_delay" and not flag.untrustworthy
    assert f"{lag} sample(s) ({20 * lag} ms) after its sample, the config says 0" in flag.message
    assert f"delay_samples = {lag}" in flag.message


def test_gains_that_did_not_fly_are_a_controller_mismatch(sample):
    """Fin flown with twice the configured gains: the mismatch is the law itself, half of
    the fin's motion and more, so the fit cannot be trusted."""
    fin = _law(sample, Controller(kp=-2.0, kd=-1.0))
    c = law_check(_with_fin(sample, fin), CTL)
    assert c.mismatch_deg[0] / c.fin_rms_deg == pytest.approx(0.5, abs=1e-6)
    (flag,) = law_flags([_with_fin(sample, 1.2 * fin)], CTL)
    assert flag.code == "controller_mismatch" and flag.untrustworthy


def test_an_unstated_fin_limit_is_a_mismatch_and_a_stated_one_is_not(sample):
    law = _law(sample)
    lim = 0.5 * float(np.max(np.abs(law)))
    log = _with_fin(sample, np.clip(law, -lim, lim))
    assert not law_check(log, CTL).holds
    assert [f.code for f in law_flags([log], CTL)] == ["controller_mismatch"]
    stated = Controller(kp=-1.0, kd=-0.5, fin_limit_rad=lim)
    assert law_check(log, stated).mismatch_deg[0] < 1e-9 and law_flags([log], stated) == []


def test_small_mismatches_within_the_threshold_pass(sample):
    """A gain 5 % off leaves 5 % of the fin unexplained: under LAW_HOLDS, no flag."""
    fin = _law(sample, Controller(kp=-1.05, kd=-0.525))
    c = law_check(_with_fin(sample, fin), CTL)
    assert c.mismatch_deg[0] / c.fin_rms_deg < LAW_HOLDS and c.holds


def test_open_loop_and_logs_without_theta_r_are_not_checked(sample):
    assert law_check(sample, Controller(closed_loop=False)) is None
    log = auvid.FlightLog.from_arrays(
        t=sample.t, theta=sample.theta, q=sample.q, delta=sample.delta, unit="rad"
    )
    assert law_check(log, CTL) is None


def test_a_stated_delay_longer_than_the_logs_is_caught_and_corrected(sample):
    """A continuous-law log configured as a digital loop 1 sample late: the check finds the
    fin at lag 0 and says so, with the delay_samples to set."""
    digital = Controller(kp=-1.0, kd=-0.5, sampled=True, delay_samples=1)
    c = law_check(sample, digital)
    assert c.stated == 1 and c.best_lag == 0
    (flag,) = law_flags([sample], digital)
    assert flag.code == "controller_delay" and "delay_samples = 0" in flag.message


def test_a_delay_beyond_what_auvid_models_says_so(sample):
    law = _law(sample)
    lag = 27
    fin = np.concatenate([np.full(lag, law[0]), law[:-lag]])
    (flag,) = law_flags([_with_fin(sample, fin)], CTL)
    assert flag.code == "controller_delay" and flag.untrustworthy
    assert "more than the 25 samples auvid models" in flag.message
