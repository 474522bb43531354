"""An exported parameter file flies as the design said: the file read back, its law run by the
firmware's own update order (tests/laws/firmware.py, written apart from auvid's control/),
its frequency response measured from its steady response to sinusoids, closed around the
judged model sampled with the loop's delay: the phase margin within 1 deg and the gain
margin within 0.5 dB of the design report's (measured within 1e-6 deg and 1e-6 dB: the
sinusoid fits are exact for a linear law, to rounding)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

import auvid
from auvid.config.params import read_params
from tests.identify.test_autopilot_fits import _ardupilot, _flown, _px4_mc, _px4_uuv
from tests.laws.firmware import PX4UUV, ArduPilot, PX4Multicopter

AMPLITUDE = 1e-4  # rad: small enough that no clamp is reached


def _reference(kind, params):
    if kind == "ardupilot":
        ref = ArduPilot(params)
        ref.reset_filter = False
        return ref
    if kind == "px4-mc":
        ref = PX4Multicopter(params)
        ref.q_last = 0.0
        return ref
    return PX4UUV(params)


def _law_response(kind, params, w, h):
    """The law's response K(e^{jwh}) from theta and from q to its command, each from its
    steady response to a sampled sinusoid (the law's transient, an integrator's offset
    included, fitted away with a constant)."""
    out = []
    for which in (1, 2):
        ref = _reference(kind, params)
        n = max(4000, int(40 * 2 * math.pi / (w * h)))
        k = np.arange(n)
        x = AMPLITUDE * np.sin(w * h * k)
        u = np.array(
            [ref.step(0.0, x[i] if which == 1 else 0.0, x[i] if which == 2 else 0.0) for i in k]
        )
        tail = slice(n // 2, n)
        X = np.column_stack([np.sin(w * h * k[tail]), np.cos(w * h * k[tail]), np.ones(n - n // 2)])
        a, b, _ = np.linalg.lstsq(X, u[tail], rcond=None)[0]
        out.append((a + 1j * b) / AMPLITUDE)
    return out


def _plant_response(model, w, h, delay):
    """P_theta, P_q from the fin to the samples at w: the model held over a tick, the fin
    ``delay`` ticks late."""
    ss = model.state_space()
    A, B, C = ss.A, ss.B, ss.C
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A * h, B * h
    E = expm(M)
    Phi, Gam = E[:n, :n], E[:n, n:]
    z = np.exp(1j * w * h)
    x = np.linalg.solve(z * np.eye(n) - Phi, Gam[:, 0]) * z ** (-delay)
    q, theta = C @ x
    return theta, q


def _margins(kind, params, fpc_rad, model, h, delay):
    """The phase and gain margins of L = -fpc (K_theta P_theta + K_q P_q), by bisection on
    |L| = 1 and on Im L = 0 over a log grid to Nyquist."""

    def L(w):
        kt, kq = _law_response(kind, params, w, h)
        pt, pq = _plant_response(model, w, h, delay)
        return -fpc_rad * (kt * pt + kq * pq)

    grid = np.geomspace(0.02, math.pi / h * 0.999, 60)
    vals = [L(w) for w in grid]

    def bisect(f, lo, hi):
        flo = f(lo)
        for _ in range(40):
            mid = math.sqrt(lo * hi)
            fm = f(mid)
            if (fm > 0) == (flo > 0):
                lo, flo = mid, fm
            else:
                hi = mid
        return math.sqrt(lo * hi)

    pm = gm = None
    for i in range(grid.size - 1):
        a, b = abs(vals[i]) - 1, abs(vals[i + 1]) - 1
        if a * b < 0:
            wc = bisect(lambda w: abs(L(w)) - 1, grid[i], grid[i + 1])
            p = (math.degrees(np.angle(L(wc))) % 360.0) - 180.0
            pm = p if pm is None or abs(p) < abs(pm) else pm
        ia, ib = vals[i].imag, vals[i + 1].imag
        if ia * ib < 0:
            wp = bisect(lambda w: L(w).imag, grid[i], grid[i + 1])
            lv = L(wp)
            if lv.real < 0:
                g = -20 * math.log10(abs(lv))
                if g > 0 and (gm is None or g < gm):
                    gm = g
    return pm, gm


@pytest.mark.slow
@pytest.mark.parametrize(
    ("make", "fmt", "name"),
    [
        (_ardupilot, "ardupilot", "v.param"),
        (_px4_mc, "px4", "v.params"),
        (_px4_uuv, "px4", "v.params"),
    ],
)
def test_an_exported_law_flies_with_the_reports_margins(tmp_path, make, fmt, name):
    log, law = _flown(make, 4, 1)
    run = auvid.fit(log, controller=law)
    out = tmp_path / name
    d = auvid.design(
        run, f0_hz=0.2, fin_limit_deg=25, robustness_samples=0, export=fmt, params_out=out
    )
    rec = d.recommendation
    assert rec is not None and rec.fly is not None, rec
    report = d.sampled[rec.fly].third_order
    pf = read_params(out)
    kind = law.type
    h = 1.0 / d.loop.rate_hz
    pm, gm = _margins(
        kind, pf.values, law.fin_per_command_rad, d.third_order, h, round(d.loop.delay_samples)
    )
    assert pm == pytest.approx(report.phase_margin_deg, abs=1.0)
    assert gm == pytest.approx(report.gain_margin_db, abs=0.5)
    # the file holds the outer gains the recommendation names, and what else flew
    assert rec.parameters is not None
    for k, v in rec.parameters.items():
        assert pf.values[k] == pytest.approx(v, rel=1e-8)
    assert set(law.parameters()) <= set(pf.values)
