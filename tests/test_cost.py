"""J is what it says: the closed form of the squared errors agrees with the residuals, and
the reported J is what simulating the reported model gives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvid.controller import Controller
from auvid.identify import CostFunction
from auvid.models import ThirdOrderModel
from auvid.pipeline import fit
from auvid.synth import synthesize

from .reference import lsim_residual_rms

G3 = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35])
TRUTH = np.array([-1.35, -2.77, 2.30, 1.74, 0.35])


@pytest.fixture(scope="module")
def flight():
    ctl = Controller(kp=-1.0, kd=-0.5, ki=-0.1)
    return synthesize(G3, ctl, duration_s=60.0, trim_rad=math.radians(1.0), seed=8), ctl


def _direct(cost, order, p):
    y = cost.outputs(order, p)
    return None if y is None else np.einsum("ij,ij->i", y - cost.measured, y - cost.measured)


@pytest.mark.parametrize("trim", [False, True])
def test_closed_form_squared_errors_agree_with_the_residuals(flight, trim):
    """Random candidates around the truth (0.3x to 3x each coefficient) and extreme ones
    (slow, fast and nearly unstable modes): relative 1e-9, or both unusable."""
    log, ctl = flight
    cost = CostFunction(log, ctl, 1.0, None, trim)
    rng = np.random.default_rng(4)
    cands = [TRUTH * np.exp(rng.uniform(-1.2, 1.2, 5)) for _ in range(40)]
    cands += [
        np.array([-1.35, -2.77, 0.3, 1e-3, 1e-6]),  # poles near 0
        np.array([-1.35, -2.77, 60.0, 900.0, 500.0]),  # a fast real pole
        np.array([-1e-4, -2.77, 2.3, 1.74, 0.35]),  # almost no direct fin effect
        TRUTH,  # the model that made the log: regressors explain nearly all of r
    ]
    usable = 0
    for p in cands:
        a, b = cost.sse(3, p), _direct(cost, 3, p)
        assert (a is None) == (b is None)
        if a is not None:
            usable += 1
            np.testing.assert_allclose(a, b, rtol=1e-9)
            assert np.all(a >= 0)
    assert usable > 20


def test_reported_j_is_what_simulating_the_reported_model_gives(flight):
    """An independent simulation (scipy.signal.lsim of the closed loop, zero-order hold) from
    the reported initial state, plus the reported trim's response, gives the reported J."""
    log, ctl = flight
    run = fit(log, estimate_trim=True)
    for mf in (run.second, run.third):
        rms = lsim_residual_rms(mf, log, ctl)
        assert float(rms @ [1.0, 1.0, 1.0]) == pytest.approx(mf.J, rel=1e-9)
        np.testing.assert_allclose(rms, mf.rms, rtol=1e-9)
