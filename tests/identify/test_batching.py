"""Batches give what one at a time gives: the fit's speed comes from simulating candidates
together (a Jacobian's points, lockstep runs, a bootstrap's refits), and none of it may
change a number beyond rounding."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from auvid.control import PID, Controller
from auvid.gains.sampled import ControlLoop, sampled_margins, sampled_phase_margin
from auvid.identify import CostFunction
from auvid.identify import search as search_mod
from auvid.identify.cost import residuals_across
from auvid.identify.estimate import fit_second_order
from auvid.identify.search import fd_jacobian, fd_jacobians, gauss_newton, gauss_newton_many
from auvid.identify.starts import equation_error_third, third_order_starts
from auvid.identify.uncertainty import jacobian_covariance
from auvid.logs import read_log
from auvid.loopbatch import _recursion, _scan
from auvid.models import SecondOrderModel, ThirdOrderModel
from auvid.sampling import loop_batch, loop_of
from auvid.synth import synthesize

SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "vt475-nominal.mcap"
G3 = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35])
P3 = np.array([-1.35, -2.77, 2.30, 1.74, 0.35])
CONTROLLERS = {
    "pd": Controller(kp=-1.0, kd=-0.5),
    "pid": Controller(kp=-1.0, kd=-0.5, ki=-0.1),
    "digital": Controller(kp=-1.0, kd=-0.5, sampled=True, delay_samples=2),
    "open": Controller(closed_loop=False),
}


def _plants(n, seed=0):
    """Third-order plants around G3 (each coefficient scaled by 0.7-1.4), and one with the
    sign of its fin reversed (an unstable closed loop under these gains)."""
    rng = np.random.default_rng(seed)
    ps = [P3 * rng.uniform(0.7, 1.4, 5) for _ in range(n)]
    ps.append(P3 * np.array([-1.0, -1.0, 1.0, 1.0, 1.0]))
    return ps


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("trim", [False, True])
def test_a_batch_of_loops_simulates_each_loop_as_alone(name, trim):
    """A batch's outputs equal each loop's own run to 1e-12 of the signal (the same products
    in other shapes), and an unstable loop is left out of the batch, as alone it is None."""
    ctl = CONTROLLERS[name]
    plants = [ThirdOrderModel(*p).state_space() for p in _plants(6)]
    rng = np.random.default_rng(1)
    u = np.repeat(rng.choice([-0.1, 0.1], 40), 60)
    batch, keep = loop_batch(plants, ctl, 0.02, trim)
    assert batch is not None
    alone = [loop_of(pl, ctl, 0.02, trim) for pl in plants]
    assert keep == [i for i, lp in enumerate(alone) if lp is not None]
    x0 = np.linspace(0.01, 0.03, batch.n)
    Y, _ = batch.run(u, np.broadcast_to(x0, (batch.size, batch.n)))
    for j, i in enumerate(keep):
        lp = alone[i]
        assert lp is not None
        y, _ = lp.run(u, x0)
        assert_allclose(Y[j], y, rtol=0, atol=1e-12 * np.abs(y).max())


def test_the_prefix_scan_is_the_recursion():
    """x[k+1] = M x[k] + E[k] stepped one sample at a time, against the scan (any length) and
    the chunked recursion above it: 1e-13 of the states, for a lightly damped M."""
    th = 0.05
    M = 0.999 * np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    rng = np.random.default_rng(2)
    for K in (1, 2, 7, 64, 1000, 5000):
        E = rng.normal(size=(1, K, 2))
        x0 = np.array([[1.0, -0.5]])
        ref = np.empty((K + 1, 2))
        ref[0] = x0[0]
        for k in range(K):
            ref[k + 1] = M @ ref[k] + E[0, k]
        for got in (_scan(M[None], E, x0)[0], _recursion(M[None], E, x0)[0]):
            assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


@pytest.fixture(scope="module")
def flights():
    """A 40 s flight under each controller; the open-loop case fits the PD flight from its
    logged fin."""
    out = {}
    for name, ctl in CONTROLLERS.items():
        flown = CONTROLLERS["pd"] if name == "open" else ctl
        log = synthesize(G3, flown, duration_s=40.0, trim_rad=math.radians(0.5), seed=3)
        out[name] = log, ctl
    return out


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("order", [2, 3])
def test_residuals_of_a_batch_are_each_candidates_own(flights, name, order):
    """residuals_many on a list equals residuals one by one (1e-12 of the residual), an
    unusable candidate is None in both, and each counts as one evaluation."""
    log, ctl = flights[name]
    cost = CostFunction(log, ctl, 1.0, None, estimate_trim=name != "open")
    ps = _plants(5) if order == 3 else [np.array([-0.9, -0.27, -1.8]) * s for s in (0.8, 1, 1.3)]
    ps.append(np.full(ps[0].size, np.nan))
    n0 = cost.nfev
    many = cost.residuals_many(order, ps)
    assert cost.nfev - n0 == len(ps)
    for p, r in zip(ps, many, strict=True):
        one = cost.residuals(order, p)
        assert (r is None) == (one is None)
        if r is not None:
            assert one is not None
            assert_allclose(r, one, rtol=0, atol=1e-12 * np.abs(one).max())
    assert many[-1] is None


def test_lockstep_runs_take_the_steps_each_takes_alone(flights):
    """Levenberg-Marquardt from four starts in lockstep ends where each run alone ends (to
    1e-10 relative: the batch's rounding is not the single run's), after as many
    iterations."""
    log, ctl = flights["pd"]
    cost = CostFunction(log, ctl, 1.0, None, True)

    def res(xs, _):
        return cost.residuals_many(3, xs)

    starts = [P3 * s for s in (0.8, 1.1, 1.25, 0.9)]
    r0s = res(starts, list(range(4)))
    together = gauss_newton_many(res, cost.weights, starts, r0s, 6)
    for x0, f in zip(starts, together, strict=True):
        alone = gauss_newton(res, cost.weights, x0, 6)
        assert f is not None and alone is not None
        assert f.iterations == alone.iterations
        assert_allclose(f.x, alone.x, rtol=1e-10)
        assert f.fun == pytest.approx(alone.fun, rel=1e-12)


def test_differences_evaluated_ahead_change_no_step(flights, monkeypatch):
    """A trial point's forward points evaluated with it (the next iteration's differences,
    ahead) give the descent it takes without them: the same iterations and end (1e-10: the
    batches differ, so does their rounding), in fewer batches; the differences it ends with
    are the ones formed at its end point afresh (1e-9 of the Jacobian's scale: see the
    small-groups test)."""
    log, ctl = flights["pid"]
    cost = CostFunction(log, ctl, 1.0, None, True)
    calls = [0]

    def res(xs, _):
        calls[0] += 1
        return cost.residuals_many(3, xs)

    starts = [P3 * s for s in (0.8, 1.2)]
    r0s = res(starts, [0, 1])
    calls[0] = 0
    ahead = search_mod.gauss_newton_many(res, cost.weights, starts, r0s, 8)
    batches_ahead = calls[0]
    monkeypatch.setattr(search_mod, "JACOBIAN_VALUES", 1)  # no room to evaluate ahead
    calls[0] = 0
    plain = search_mod.gauss_newton_many(res, cost.weights, starts, r0s, 8)
    assert calls[0] > batches_ahead
    ends = 0
    for a, b in zip(ahead, plain, strict=True):
        assert a is not None and b is not None
        assert a.iterations == b.iterations
        assert_allclose(a.x, b.x, rtol=1e-10)
        assert a.fun == pytest.approx(b.fun, rel=1e-12)
        assert a.descent is not None
        if a.descent.jac is None:  # its last step was a retry, not evaluated ahead
            continue
        ends += 1
        fresh = fd_jacobian(res, a.x, a.residuals, 1e-7)
        assert fresh is not None
        J = fresh.jacobian
        assert_allclose(a.descent.jac.jacobian, J, rtol=0, atol=1e-9 * np.abs(J).max())
    assert ends, "no descent ended with its differences: the test no longer tests them"


def test_a_continued_descent_is_the_uninterrupted_one(flights):
    """Successive halving stops a descent after an iteration and continues the better ones:
    continued, a descent takes the steps it would have taken never stopped (its damping and
    curvature correction kept), to 1e-10. Begun afresh from where it stopped, it took other
    steps: 2e-3 apart after 5 iterations here."""
    log, ctl = flights["pd"]
    cost = CostFunction(log, ctl, 1.0, None, True)

    def res(xs, _):
        return cost.residuals_many(3, xs)

    starts = [P3 * s for s in (0.7, 1.3)]
    r0s = res(starts, [0, 1])
    whole = gauss_newton_many(res, cost.weights, starts, r0s, 5)
    first = gauss_newton_many(res, cost.weights, starts, r0s, 1)
    fits = [f for f in first if f is not None]
    assert len(fits) == 2 and all(f.descent is not None for f in fits)
    resumed = search_mod._go_on(res, cost.weights, fits, 4)
    for w, f in zip(whole, resumed, strict=True):
        assert w is not None
        assert f.iterations == w.iterations
        assert_allclose(f.x, w.x, rtol=1e-10)
        assert f.fun == pytest.approx(w.fun, rel=1e-12)


def test_jacobians_in_small_groups_are_the_batched_ones(flights, monkeypatch):
    """A memory budget that evaluates one point's Jacobian at a time (an hour-long log) gives
    the same Jacobians as one batch of all points."""
    log, ctl = flights["pid"]
    cost = CostFunction(log, ctl, 1.0, None, True)

    def res(xs, _):
        return cost.residuals_many(3, xs)

    xs = [P3 * s for s in (0.9, 1.0, 1.1)]
    rs = res(xs, [0, 1, 2])
    whole = list(fd_jacobians(res, xs, rs, 1e-7))
    monkeypatch.setattr(search_mod, "JACOBIAN_VALUES", 1)
    grouped = list(fd_jacobians(res, xs, rs, 1e-7))
    # batches of another size may round the residuals differently, by ~1e-16 of them; over
    # a step of 1e-7 that is ~1e-9 of the Jacobian's scale
    for a, b in zip(whole, grouped, strict=True):
        assert a is not None and b is not None
        assert_allclose(a.jacobian, b.jacobian, rtol=0, atol=1e-9 * np.abs(a.jacobian).max())
    single = fd_jacobian(res, xs[1], rs[1], 1e-7)
    assert single is not None and whole[1] is not None
    J1 = single.jacobian
    assert_allclose(J1, whole[1].jacobian, rtol=0, atol=1e-9 * np.abs(J1).max())


def test_residuals_across_resampled_logs_are_each_logs_own(flights):
    """A bootstrap's resampled copies of one log share its input: their candidates are
    simulated as one batch, and each residual is its own log's (1e-12)."""
    log, ctl = flights["pid"]
    rng = np.random.default_rng(5)
    costs = []
    for _ in range(4):
        noisy = replace(log, theta=log.theta + rng.normal(0, 1e-3, log.n))
        costs.append(CostFunction(noisy, ctl, 1.0, None, True))
    ps = [P3 * s for s in (0.9, 1.0, 1.1, 1.2)]
    got = residuals_across(costs, 3, ps)
    for c, p, r in zip(costs, ps, got, strict=True):
        one = c.residuals(3, p)
        assert r is not None and one is not None
        assert_allclose(r, one, rtol=0, atol=1e-12 * np.abs(one).max())


@pytest.mark.parametrize("ki", [0.0, 0.2])
def test_the_phase_margin_alone_is_the_full_margins_one(ki):
    """sampled_phase_margin gives exactly the stability and phase margin sampled_margins
    reports, on models from well damped to unstable under the gains."""
    loop = ControlLoop(rate_hz=20.0, delay_s=0.025)  # half a sample
    rng = np.random.default_rng(6)
    for _ in range(12):
        g0 = SecondOrderModel(*(np.array([-0.91, -0.27, -1.84]) * rng.uniform(0.3, 2.5, 3)))
        for gains in (
            PID.gain_set(kp=-3.0, kd=-1.5, ki=-ki),
            PID.gain_set(kp=-40.0, kd=-8.0, ki=-ki),
        ):
            full = sampled_margins(g0.state_space(), gains, loop, points=400)
            stable, pm = sampled_phase_margin(g0.state_space(), gains, loop, points=400)
            assert stable == full.stable
            assert pm == full.phase_margin_deg


def test_differences_are_the_jacobian_and_fall_back_backward():
    """On r(x) = [x0^2 t + x1, sin(x1) t] (t in [0, 1]) the differences give the analytic
    Jacobian to the forward-difference error (step 1e-7 relative: ~1e-7 of the scale), their
    Gram matrix equals the explicit inner products (1e-12), and a forward point that is
    unusable (None) or not finite (inf) is replaced by a backward one."""
    t = np.linspace(0.0, 1.0, 50)

    def r_of(x):
        return np.array([x[0] ** 2 * t + x[1], np.sin(x[1]) * t])

    x = np.array([1.5, 0.7])
    exact = np.array([[2 * x[0] * t, 0 * t], [np.ones_like(t), np.cos(x[1]) * t]])
    for spoil in ("nothing", "inf", "none"):
        calls = []

        def res(xs, _tags, spoil=spoil, calls=calls):
            calls.extend(y.copy() for y in xs)
            out = [r_of(y) for y in xs]
            if len(xs) == 2 and spoil != "nothing":  # the forward point along x1
                out[1] = None if spoil == "none" else np.full((2, t.size), np.inf)
            return out

        d = fd_jacobian(res, x, r_of(x), 1e-7)
        assert d is not None
        assert_allclose(d.jacobian, exact, rtol=0, atol=1e-6)
        X = np.concatenate([d.jacobian.transpose(1, 0, 2), r_of(x)[:, None]], axis=1)
        assert_allclose(d.products(), X @ X.transpose(0, 2, 1), rtol=1e-12, atol=1e-12)
        backward = [y for y in calls if np.any(y < x)]
        assert len(backward) == (0 if spoil == "nothing" else 1)
        if backward:  # along the parameter whose forward point was spoilt
            assert backward[0][1] < x[1] and backward[0][0] == x[0]

    def never(xs, _tags):
        return [None] * len(xs)

    assert fd_jacobian(never, x, r_of(x), 1e-7) is None


def test_a_rejected_step_is_shortened_to_the_fraction_asked():
    """The damping after a rejected step gives a step t times as long in the scaled norm
    (to the 1e-3 the Newton iteration stops at), from an SPD model Hessian; where H + mu D is
    not positive definite there is no such damping (None)."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        A = rng.standard_normal((5, 5))
        H = A @ A.T + np.diag(rng.uniform(1e-6, 1e-3, 5))  # ill-conditioned, as J's is
        d = np.diag(H) * rng.uniform(0.5, 2.0, 5)
        g = rng.standard_normal(5)
        mu = 10.0 ** rng.uniform(-4, 0)

        def length(m, H=H, d=d, g=g):
            dx = np.linalg.solve(H + m * np.diag(d), -g)
            return float(np.linalg.norm(np.sqrt(d) * dx))

        for t in (0.1, 0.3, 0.5):
            m = search_mod._damping_for(H, d, g, mu, t)
            assert m is not None and m > mu
            assert length(m) == pytest.approx(t * length(mu), rel=1e-3)
    indefinite = np.diag([1.0, -2.0, 1.0])
    assert search_mod._damping_for(indefinite, np.ones(3), np.ones(3), 1.0, 0.5) is None
    # nothing to shorten, or numbers that are not: no damping (the rejection raises it x4)
    unusable = [
        (np.eye(2), np.ones(2), np.zeros(2)),
        (np.array([[1.0, np.nan], [np.nan, 1.0]]), np.ones(2), np.ones(2)),
        (np.diag([1e300, 1.0]), np.ones(2), np.array([1e300, 1.0])),
    ]
    for H, d, g in unusable:
        assert search_mod._damping_for(H, d, g, 1e-3, 0.3) is None


def test_an_overshooting_start_is_damped_in_a_few_tries(monkeypatch):
    """On the sample's third-order fit the starts whose Gauss-Newton steps overshoot (J up
    to inf) are damped enough within 2 rejected tries each, where raising the damping 4
    times a try took up to 7; each try raises it at least 4 times."""
    log = read_log(SAMPLE)
    cost = CostFunction(log, log.config.controller, 1.0, None, True)
    second = fit_second_order(cost)
    starts = third_order_starts(np.array(second.params), equation_error_third(log, log.n))

    def res(xs, _):
        return cost.residuals_many(3, xs)

    r0s = res(starts, list(range(len(starts))))
    tries: dict[int, int] = {}
    original = search_mod._Descent.reject

    def reject(self, dx, Jn):
        before = self.mu
        original(self, dx, Jn)
        assert self.mu >= 4.0 * before
        tries[self.tag] = tries.get(self.tag, 0) + 1

    monkeypatch.setattr(search_mod._Descent, "reject", reject)
    gauss_newton_many(res, cost.weights, starts, r0s, 1)
    assert tries, "no start overshot: the test no longer tests the damping"
    assert max(tries.values()) <= 2


def test_no_differences_ahead_where_the_fin_saturates(flights):
    """A saturating loop's candidates are simulated one by one, so evaluating differences
    ahead would only waste a rejected step's: with ``ahead=False`` no batch holds a trial
    with its forward points (sizes 1 + 5 a point), as with ``ahead=True`` some do."""
    log, ctl = flights["pd"]
    cost = CostFunction(log, ctl, 1.0, None, True)
    starts = [P3 * s for s in (0.8, 1.2)]
    r0s = cost.residuals_many(3, starts)
    for ahead in (True, False):
        sizes: list[int] = []

        def res(xs, _, sizes=sizes):
            sizes.append(len(xs))
            return cost.residuals_many(3, xs)

        gauss_newton_many(res, cost.weights, starts, r0s, 8, ahead=ahead)
        assert any(s in (6, 12) for s in sizes) == ahead, sizes


def test_a_saturating_fits_covariance_forms_its_own_differences():
    """Where the fin saturates J is only piecewise smooth: the covariance never takes the
    search's differences (steps of 1e-7) but forms its own over steps of 1e-6, the same
    whether or not differences are offered."""
    ctl = Controller(kp=-3.0, kd=-1.0, fin_limit_rad=math.radians(5))
    log = synthesize(G3, ctl, duration_s=30.0, amplitude_rad=math.radians(20), seed=6)
    cost = CostFunction(log, ctl, 1.0, None, True)
    assert cost.saturable and not CostFunction(log, CONTROLLERS["pd"]).saturable

    def res(xs, _):
        return cost.residuals_many(3, xs)

    r = cost.residuals(3, P3)
    assert r is not None
    offered = fd_jacobian(res, P3, r, 1e-7)
    own = jacobian_covariance(cost, 3, P3, r)
    given = jacobian_covariance(cost, 3, P3, r, offered)
    assert own is not None and given is not None
    assert_allclose(given, own, rtol=1e-12)
