"""J is what it says: the nuisance fit is the plain least squares, and the reported J is
what simulating the reported model gives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvid.control import Controller
from auvid.identify import CostFunction
from auvid.identify.cost import model_matrices
from auvid.models import ThirdOrderModel
from auvid.pipeline import fit
from auvid.sampling import closed_loop, trim_input
from auvid.synth import synthesize

from .reference import lsim_residual_rms

G3 = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35])
TRUTH = np.array([-1.35, -2.77, 2.30, 1.74, 0.35])


@pytest.fixture(scope="module")
def flight():
    ctl = Controller(kp=-1.0, kd=-0.5, ki=-0.1)
    return synthesize(G3, ctl, duration_s=60.0, trim_rad=math.radians(1.0), seed=8), ctl


def _explicit(cost, order, p):
    """The nuisance fit done the plain way: base and regressors simulated by lsim over the
    whole log, the coefficients by a weighted np.linalg.lstsq. Returns (coefficients, sums
    of squared errors, condition number of the weighted regressors), None if unstable."""
    from scipy.signal import lsim

    ss = model_matrices(order, p)
    sys_ = closed_loop(ss, cost.ctl)
    if not np.all(np.linalg.eigvals(sys_.A).real < 0):
        return None
    t = np.arange(cost.n) * cost.h
    x0 = cost.x0(order, p)

    def sim(B, u, X0):
        D = np.zeros((sys_.C.shape[0], 1)) if B is not sys_.B else sys_.D
        return lsim((sys_.A, B, sys_.C, D), u, t, X0=X0, interp=False)[1].T

    base = sim(sys_.B, cost.u, x0)
    regs = []
    if order == 3:
        e = np.zeros(x0.size)
        e[0] = 1.0
        regs.append(sim(sys_.B, np.zeros(cost.n), e))
    law_dir = cost.law_direction(order)
    if law_dir is not None:  # the law's initial command
        regs.append(sim(sys_.B, np.zeros(cost.n), law_dir))
    if cost.estimate_trim:
        regs.append(sim(trim_input(ss, cost.ctl), np.ones(cost.n), np.zeros(x0.size)))
    w = np.sqrt(cost.w2)[:, None]
    A = np.column_stack([(w * R).ravel() for R in regs])
    c = np.linalg.lstsq(A, (w * (cost.measured - base)).ravel(), rcond=None)[0]
    r = base + sum(ci * R for ci, R in zip(c, regs, strict=True)) - cost.measured
    return c, np.einsum("ij,ij->i", r, r), np.linalg.cond(A)


@pytest.mark.parametrize("trim", [False, True])
def test_nuisance_fit_is_the_plain_least_squares(flight, trim):
    """The unmeasured state, the law's initial command and the trim are fitted from Gram
    products of free responses that are never formed; the plain way (lsim over the whole
    log, np.linalg.lstsq) gives the same fit. Random candidates around the truth (0.3x to 3x
    each coefficient) and extreme ones (slow, fast and nearly unstable modes). Sums of
    squared errors to 1e-9 relative (they are first-order insensitive to the coefficients,
    so this is the simulation's agreement); coefficients to 1e-9 times the regressors'
    condition number (rounding in the products, amplified by the solve)."""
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
        got, plain = cost.sse(3, p), _explicit(cost, 3, p)
        assert (got is None) == (plain is None)
        if got is not None:
            usable += 1
            c, sse, cond = plain
            np.testing.assert_allclose(got, sse, rtol=1e-9)
            coef = cost.coefficients(3, p)
            np.testing.assert_allclose(coef, c, rtol=0, atol=1e-9 * cond * np.abs(c).max())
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
