"""The closed-loop simulator against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from auvid.control import Controller
from auvid.models import SecondOrderModel, ThirdOrderModel
from auvid.sampling import closed_loop, simulate_linear
from auvid.simulate import simulate

G3 = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35])
H = 0.02


def _steps(n=4000, seed=0):
    rng = np.random.default_rng(seed)
    return np.repeat(rng.choice([-0.17, -0.08, 0.08, 0.17], n // 250 + 1), 250)[:n]


@pytest.mark.parametrize("ki", [0.0, -0.3])
@pytest.mark.parametrize("model", [G3, SecondOrderModel(-0.91, -0.27, -1.84)], ids=["G3", "G0"])
def test_linear_simulation_matches_lsim_with_zero_order_hold(model, ki):
    """scipy.signal.lsim (interp=False) is exact for a held input. Agreement to 1e-7 of the
    signal: the all-pole form with four poles near z = 1 (PID) loses about eight digits; with
    three (PD) the error is ~1e-11."""
    from scipy.signal import lsim

    ctl = Controller(kp=-2.0, kd=-1.0, ki=ki)
    sys = closed_loop(model.state_space(), ctl)
    u = _steps()
    x0 = np.r_[np.linspace(0.01, 0.05, sys.A.shape[0] - (1 if ki else 0)), [0.1] if ki else []]
    y = simulate_linear(sys, u, x0, H)
    _, yl, _ = lsim((sys.A, sys.B, sys.C, sys.D), u, np.arange(u.size) * H, X0=x0, interp=False)
    assert_allclose(y.T, yl, rtol=0, atol=1e-7 * np.abs(yl).max())


def test_unstable_closed_loop_gives_none():
    sys = closed_loop(G3.state_space(), Controller(kp=2.0, kd=1.0))  # wrong signs
    assert simulate_linear(sys, _steps(), np.zeros(3), H) is None


def _substepped(plant, ctl, u, x0, h, m):
    """Reference: the continuous controller evaluated m times per sample, fin clipped."""
    import scipy.linalg

    n = plant.A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = plant.A * h / m, plant.B * h / m
    E = scipy.linalg.expm(M)
    Ad, Bd = E[:n, :n], E[:n, n]
    x, xi = np.array(x0[:n], float), float(x0[n]) if len(x0) > n else 0.0
    out = np.empty((3, u.size))
    lim = ctl.fin_limit_rad
    for k in range(u.size):
        for s in range(m):
            th, q = plant.C[1] @ x, plant.C[0] @ x
            asked = -(ctl.kp * (th - u[k]) + ctl.kd * q + ctl.ki * xi)
            d = float(np.clip(asked, -lim, lim))
            if s == 0:
                out[:, k] = th, q, d
            x = Ad @ x + Bd * d
            if not (ctl.anti_windup and abs(asked) > lim):
                xi += (th - u[k]) * h / m
    return out


@pytest.mark.parametrize(("ki", "anti_windup"), [(0.0, False), (-0.2, False), (-0.2, True)])
def test_saturated_simulation_converges_to_the_continuous_reference(ki, anti_windup):
    """Fin limited to 6 deg against steps that ask for 20, against a reference that evaluates
    the controller 40 times per sample. Switching is rounded to the samples and the saturated
    integrator is summed per sample, so agreement is to 1e-4 deg RMS (PD) and 4e-3 deg (PID),
    not to rounding; the tolerance, 0.01 deg, sits above both."""
    ctl = Controller(
        kp=-2.0, kd=-1.0, ki=ki, fin_limit_rad=math.radians(6.0), anti_windup=anti_windup
    )
    u = _steps(3000)
    x0 = np.array([0.0, 0.0, 0.05] + ([0.0] if ki else []))
    y = simulate(G3.state_space(), ctl, u, x0, H)
    ref = _substepped(G3.state_space(), ctl, u, x0, H, 40)
    assert np.max(np.abs(y[2])) <= ctl.fin_limit_rad + 1e-12
    assert np.mean(np.abs(y[2]) >= ctl.fin_limit_rad - 1e-9) > 0.05  # it did saturate
    rms = np.sqrt(np.mean((y - ref) ** 2, axis=1))
    assert np.all(np.degrees(rms) < 0.01), np.degrees(rms)


@pytest.mark.parametrize("N", [1, 15, 16, 17, 1003])
def test_free_response_products_without_forming_them(N):
    """The inner products, sums and products with a signal of free responses, taken from
    their chunk starts, equal those of the responses formed sample by sample (x[k+1] =
    Ad x[k], y = C x): relative 1e-13 (rounding over ~1000 samples); the log lengths cover
    a partial first chunk, whole chunks and a partial last one."""
    from auvid.loopbatch import LoopBatch

    rng = np.random.default_rng(1)
    b, n, p = 3, 4, 3
    Ad = np.stack([np.diag(rng.uniform(0.9, 0.999, n)) + 0.01 * rng.normal(size=(n, n))] * b)
    Ad[1] *= 0.9
    C = rng.normal(size=(b, p, n))
    loops = LoopBatch(Ad, rng.normal(size=(b, n, 1)), C, np.zeros((b, p, 1)), np.ones(b))
    X0 = rng.normal(size=(b, 2, n))
    f = np.empty((b, 2, p, N))  # the free responses, sample by sample
    x = X0.transpose(0, 2, 1).copy()
    for k in range(N):
        f[..., k] = (C @ x).transpose(0, 2, 1)
        x = Ad @ x
    nc = -(-N // loops.L)
    G = np.zeros((b, p, nc * loops.L))
    G[..., :N] = rng.normal(size=(b, p, N))
    starts = loops.free_starts(X0, nc)
    ff, fsum, Gf = loops.free_products(starts, N, G)

    def close(a, ref):
        assert_allclose(a, ref, rtol=0, atol=1e-13 * np.abs(ref).max())

    close(loops.free_of(starts, N), f)
    close(ff, np.einsum("bajk,bcjk->bjac", f, f))
    close(fsum, f.sum(axis=3).transpose(0, 2, 1))
    close(Gf, np.einsum("bjk,bajk->bja", G[..., :N], f))


def _saturated_by_samples(plant, ctl, u, x0, h):
    """The saturating loop stepped sample by sample (scipy's expm for the zero-order
    holds): each sample the controller's demand, the fin at it or at the nearer limit."""
    from scipy.linalg import expm

    lim, n = ctl.fin_limit_rad, plant.A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = plant.A * h, plant.B * h
    E = expm(M)
    Ad, Bd = E[:n, :n], E[:n, n:]
    x, xi = np.array(x0[:n], float), float(x0[n]) if ctl.ki else 0.0
    out = np.empty((3, u.size))
    for k in range(u.size):
        q, th = plant.C @ x
        e = th - u[k]
        fin = float(np.clip(-(ctl.kp * e + ctl.kd * q + ctl.ki * xi), -lim, lim))
        out[:, k] = th, q, fin
        x = Ad @ x + Bd[:, 0] * fin
        xi += h * e
    return out


@pytest.mark.parametrize("ki", [0.0, -0.5])
def test_saturation_follows_a_demand_that_jumps_from_one_limit_past_the_other(ki):
    """A stiff loop on a doublet: the demand leaps from beyond one fin limit to beyond the
    other. The fin must follow it there at once (it used to stay at the old limit for the
    rest of the log). Agreement with the sample-by-sample loop to 1e-12 rad: both hold the
    fin over each sample, so only rounding separates them (1e-15 measured)."""
    from auvid.simulate import simulate_saturated

    ctl = Controller(kp=-3.0, kd=-1.0, ki=ki, fin_limit_rad=math.radians(10))
    h = 0.02
    t = np.arange(1500) * h
    u = np.radians(10.0) * np.sign(np.sin(2 * np.pi * t / 1.2))  # a doublet, period 1.2 s
    x0 = np.zeros(4 if ki else 3)
    y = simulate_saturated(G3.state_space(), ctl, u, x0, h)
    ref = _saturated_by_samples(G3.state_space(), ctl, u, x0, h)
    lim = ctl.fin_limit_rad
    at = np.abs(ref[2]) >= lim - 1e-12
    flips = np.sum(at[1:] & at[:-1] & (np.sign(ref[2][1:]) != np.sign(ref[2][:-1])))
    assert flips > 0  # the case this is about: limit to limit in one sample
    assert y is not None
    assert_allclose(y, ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("window", [1, 7, 64])
def test_a_clamp_is_released_on_its_tick_whatever_the_stretches(window):
    """The regimes run in stretches (a first window, doubled while nothing switches); a
    command that comes back within its limit on a stretch's first tick is released on that
    tick. Windows of 1, 7 and 64 ticks give the flight one run gives (it used to hold the
    clamp one tick longer there: 0.7 deg of fin)."""
    from auvid.control.pid import PID
    from auvid.simulate import Regimes, run_regimes

    law = PID.gain_set(-6.40, -4.28).digital("before", 50.0, 1.0, math.radians(25.0))
    reg = Regimes(G3.state_space(), law, 1 / 50.0, 0.0)
    r = _steps(2000) * 2.0  # steps that drive the fin onto its limit and off again
    z0 = np.zeros(reg.loop(0, ()).batch.n)

    def never(Y, z):
        return None

    whole, _, status, _ = run_regimes(reg, r, z0, never, 1e9)
    assert status == "done" and np.any(np.abs(whole[2]) >= math.radians(25.0) - 1e-12)
    stretched, _, _, _ = run_regimes(reg, r, z0, never, 1e9, window=window)
    assert_allclose(stretched[:3], whole[:3], rtol=0, atol=1e-12)


def test_a_trial_model_past_any_number_flies_as_unusable_not_an_error():
    """A search's trial model whose loop matrices overflow (a pole at +5e4 /s: e^1000 over
    one period): the clamped loop is unusable (None), as a diverging one is, not a
    linear-algebra error."""
    from auvid.control.pid import PID

    law = PID.gain_set(-6.40, -4.28).digital("before", 50.0, 1.0, math.radians(25.0))
    huge = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, -5e4, 1.74, 0.35])
    with np.errstate(all="ignore"):  # as a fit's search flies its trial models
        y = simulate(huge.state_space(), law, _steps(500), np.zeros(3), 1 / 50.0)
    assert y is None
