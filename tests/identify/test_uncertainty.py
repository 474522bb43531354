"""Honest uncertainty: with coloured residuals the moving-block bootstrap's 1-sigma
intervals cover the truth about 68 % of the time (the Jacobian's, which assume white
residuals, far less)."""

from __future__ import annotations

import numpy as np
import pytest

from auvid.control import Controller
from auvid.identify.estimate import bootstrap_covariance
from auvid.pipeline import fit

from ..battery.cases import Case, make_log

TRUTH = np.array([-1.35, -2.77, 2.30, 1.74, 0.35])


@pytest.mark.slow
def test_block_bootstrap_intervals_cover_the_truth_with_coloured_residuals():
    """50 seeds of a third-order plant with AR(1) measurement noise (coefficient 0.8), 120 s at
    20 Hz: the share of the 250 coefficient estimates within one bootstrap standard error of
    the truth lies in 60-76 % (68 % +- 2 binomial standard deviations of 250 trials; 64 %
    measured with 40 resamples per seed, 67 % with the default 100). The Jacobian's
    intervals, which assume white residuals, cover under half (31 %) on the same fits."""
    boot = jac = total = 0
    for seed in range(50):
        case = Case(
            "coverage",
            (-1.35, -2.77),
            (1.0, 2.30, 1.74, 0.35),
            Controller(kp=-1.0, kd=-0.5),
            kind="3211",
            period_s=14.0,
            duration_s=120.0,
            rate_hz=20.0,
            noise=(0.3, 0.6, 0.4),
            ar=0.8,
            seed=100 + seed,
        )
        log = make_log(case)
        run = fit(log)
        cov, block = bootstrap_covariance(
            list(run.logs), run.controller, run.config.fit, run.third, samples=40, seed=seed
        )
        assert block > 1  # the residuals are coloured: blocks longer than a sample
        err = np.abs(np.array(run.third.params) - TRUTH)
        boot += int(np.sum(err <= np.sqrt(np.diag(cov))))
        jac += int(np.sum(err <= np.array(run.third.stderr)))
        total += TRUTH.size
    assert 0.60 <= boot / total <= 0.76, boot / total
    assert jac / total < 0.5
