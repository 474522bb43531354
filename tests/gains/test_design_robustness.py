"""Robustness over what the fit does not know: models drawn from a covariance, seeded, and
the recommended gains' stable share and 5th-percentile phase margin on them."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

import auvid
from auvid.control.pid import PID
from auvid.gains.robustness import assess_robustness, gaussian_models
from auvid.gains.sampled import ControlLoop, sampled_margins

LOOP = ControlLoop(50, 0.02)
ROBUST = PID.gain_set(-6.40, -4.28)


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


@pytest.mark.slow
def test_the_design_reports_robustness_for_the_recommended_gains_reproducibly(sample_fit):
    run = sample_fit("vt475-tsa.json.mcap").run()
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


@pytest.fixture(scope="module")
def sample_report(tmp_path_factory, sample_fit):
    d = tmp_path_factory.mktemp("rob")
    return d, sample_fit("vt475-nominal.mcap").report_dict()


def _with_covariance(sample_report, name, cov):
    d, report = sample_report
    report = json.loads(json.dumps(report))
    report["third_order"]["uncertainty"]["covariance"] = cov
    path = d / f"{name}.fit.json"
    path.write_text(json.dumps(report))
    return path


def test_a_covariance_that_is_not_one_gives_no_robustness(sample_report, g3_paper):
    """A negative-definite covariance (a hand-edited report; a degenerate fit's can be
    indefinite) would draw every model at the fitted one and report no spread at all: the
    design says why it gives no robustness instead."""
    with pytest.raises(auvid.AuvidError, match="not positive semi-definite"):
        gaussian_models(g3_paper, -np.eye(5), 5, seed=0)
    path = _with_covariance(sample_report, "neg", (-np.eye(5)).tolist())
    d = auvid.design(path, robustness_samples=20)
    assert d.robustness is None
    assert any("not positive semi-definite" in w for w in d.warnings), d.warnings


@pytest.mark.parametrize("cov", [[[1.0]], [[1.0, 2.0], [3.0]]])
def test_a_malformed_covariance_is_named(sample_report, cov):
    """A covariance of the wrong shape is refused naming the file and the field."""
    path = _with_covariance(sample_report, "bad", cov)
    with pytest.raises(auvid.AuvidError) as e:
        auvid.design(path, robustness_samples=20)
    msg = str(e.value)
    assert str(path) in msg and "third_order.uncertainty.covariance" in msg and "5 x 5" in msg


def test_draws_without_a_gain_crossover_are_not_called_unstable(sample_report):
    """Draws whose loop gain never reaches 1 have no phase margin: when they are more than
    5 % of a stable set, the line says so, not that over 5 % are unstable."""
    from rich.console import Console

    from auvid.report.text import design_summary

    path = _with_covariance(sample_report, "huge", (1e300 * np.eye(5)).tolist())
    d = auvid.design(path, robustness_samples=20)
    assert d.robustness is not None and d.robustness.phase_margin_p5_deg is None
    assert d.robustness.stable_share >= 0.95
    out = io.StringIO()
    Console(file=out, width=1000).print(design_summary(d.to_dict()))
    line = [ln for ln in out.getvalue().splitlines() if ln.startswith("robustness")]
    assert line and "over 5 % unstable" not in line[0] and "no gain crossover" in line[0], line
