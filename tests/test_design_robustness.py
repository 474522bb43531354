"""Robustness over what the fit does not know: models drawn from a covariance, seeded, and
the recommended gains' stable share and 5th-percentile phase margin on them."""

from __future__ import annotations

import numpy as np
import pytest

import auvid
from auvid.gains import Gains
from auvid.gains.robustness import assess_robustness, gaussian_models
from auvid.gains.sampled import ControlLoop, sampled_margins

from .conftest import ROOT

LOOP = ControlLoop(50, 0.02)
ROBUST = Gains(-6.40, -4.28)


def _params(g):
    return np.array([g.b1, g.b0, g.a2, g.a1, g.a0])


def test_draws_are_seeded_and_follow_the_covariance(g3_paper):
    """4000 draws: sample mean within 4 standard errors of the model, sample covariance
    within 10 % of the given one (statistical tolerances for n = 4000)."""
    sd = np.array([0.05, 0.1, 0.04, 0.03, 0.01])
    corr = np.eye(5)
    corr[0, 1] = corr[1, 0] = 0.6
    cov = corr * np.outer(sd, sd)
    a = gaussian_models(g3_paper, cov, 4000, seed=3)
    b = gaussian_models(g3_paper, cov, 4000, seed=3)
    assert [m.to_dict() for m in a[:20]] == [m.to_dict() for m in b[:20]]
    assert a[0] != gaussian_models(g3_paper, cov, 1, seed=4)[0]
    P = np.array([_params(m) for m in a])
    assert np.all(np.abs(P.mean(axis=0) - _params(g3_paper)) < 4 * sd / np.sqrt(4000))
    np.testing.assert_allclose(np.cov(P.T), cov, atol=0.1 * np.outer(sd, sd).max(), rtol=0.1)


def test_a_singular_covariance_draws_only_along_what_is_uncertain(g3_paper):
    """A direction the log does not inform (zero variance) stays at the fitted value."""
    cov = np.zeros((5, 5))
    cov[4, 4] = 1e-4
    draws = gaussian_models(g3_paper, cov, 50, seed=0)
    P = np.array([_params(m) for m in draws])
    np.testing.assert_array_equal(P[:, :4], np.tile(_params(g3_paper)[:4], (50, 1)))
    assert np.std(P[:, 4]) > 0


def test_no_uncertainty_gives_the_model_itself(g3_paper):
    r = assess_robustness(
        gaussian_models(g3_paper, np.zeros((5, 5)), 20, seed=0),
        ROBUST,
        LOOP,
        name="robust",
        source="none",
        seed=0,
    )
    pm = sampled_margins(g3_paper.state_space(), ROBUST, LOOP, points=800).phase_margin_deg
    assert r.stable_share == 1.0
    assert r.phase_margin_p5_deg == pytest.approx(pm, abs=1e-9)
    assert r.phase_margin_median_deg == pytest.approx(pm, abs=1e-9)


def test_a_wide_uncertainty_counts_unstable_draws_and_withholds_the_percentile(g3_paper):
    """b0 spread so wide (sd 2 around -2.77) that some draws turn the fin's static effect
    round, which the gains cannot hold: the share of stable loops is counted draw by draw,
    and with more than 5 % unstable no 5th percentile of the margin is claimed."""
    cov = np.diag([0, 4.0, 0, 0, 0])
    draws = gaussian_models(g3_paper, cov, 200, seed=1)
    r = assess_robustness(draws, ROBUST, LOOP, name="robust", source="test", seed=1)
    stable = [sampled_margins(m.state_space(), ROBUST, LOOP, points=800).stable for m in draws]
    assert r.stable_share == pytest.approx(np.mean(stable))
    assert 0.05 < 1 - r.stable_share < 1
    assert r.phase_margin_p5_deg is None


def test_the_design_reports_robustness_for_the_recommended_gains_reproducibly():
    run = auvid.fit(auvid.read_log(ROOT / "sample_logs" / "vt475-tsa.json.mcap"))
    a = auvid.design(run, robustness_samples=60, seed=5)
    b = auvid.design(run, robustness_samples=60, seed=5)
    assert a.robustness == b.robustness
    rec = a.recommendation
    assert a.robustness.gains == rec.fly and a.robustness.samples == 60
    # the fit's covariance is small: every draw stable, the percentile near the fitted PM
    pm = a.sampled[rec.fly].third_order.phase_margin_deg
    assert a.robustness.stable_share == 1.0
    assert pm - 5 < a.robustness.phase_margin_p5_deg <= a.robustness.phase_margin_median_deg
    c = auvid.design(run, robustness_samples=60, seed=6)
    assert c.robustness.phase_margin_p5_deg != a.robustness.phase_margin_p5_deg
