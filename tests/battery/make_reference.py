"""The dense reference of the fit battery: the best J2 and J3 found for each case by many
starts (python tests/battery/make_reference.py; about three minutes).

Each search runs Gauss-Newton to convergence from the default starts and from 60 random
ones spread over decades of pole frequency, damping and gain, then polishes the best with
Nelder-Mead. The result, with a fingerprint of each simulated log, is written to
reference.json; tests/identify/test_battery.py checks the default fit against it.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from auvid.threads import limit_threads_before_import  # noqa: E402

limit_threads_before_import()

from auvid.identify import CostFunction  # noqa: E402
from auvid.identify.cost import loop_input  # noqa: E402
from auvid.identify.search import gauss_newton, nelder_mead  # noqa: E402
from auvid.identify.starts import (  # noqa: E402
    equation_error_second,
    equation_error_third,
    second_order_starts,
    third_order_starts,
)
from auvid.logs.excitation import excitation_band  # noqa: E402
from tests.battery.cases import CASES, make_log  # noqa: E402

N_RANDOM = 60


def fingerprint(log) -> list[float]:  # type: ignore[no-untyped-def]
    """Sums that change when the simulated log changes (the reference is then stale)."""
    parts = [log.theta, log.q, log.delta] + ([log.theta_r] if log.theta_r is not None else [])
    return [float(np.sum(p)) for p in parts] + [float(log.n)]


def _loguniform(rng, lo, hi):  # type: ignore[no-untyped-def]
    return math.exp(rng.uniform(math.log(lo), math.log(hi)))


def _random_den(rng, order):  # type: ignore[no-untyped-def]
    roots = []
    while len(roots) < order:
        if order - len(roots) >= 2 and rng.uniform() < 0.5:
            w, z = _loguniform(rng, 0.01, 40.0), rng.uniform(0.02, 1.2)
            roots += list(np.roots([1.0, 2 * z * w, w * w]))
        else:
            roots.append(-_loguniform(rng, 0.005, 40.0))
    return np.real(np.poly(roots))


def random_second(rng, ee):  # type: ignore[no-untyped-def]
    den = _random_den(rng, 2)
    sign = np.sign(ee[2]) or -1.0
    if rng.uniform() < 0.1:
        sign = -sign
    return np.array([-den[1], -den[2], sign * _loguniform(rng, 0.05, 20.0) * max(abs(ee[2]), 0.1)])


def random_third(rng, B31):  # type: ignore[no-untyped-def]
    den = _random_den(rng, 3)
    b1 = (np.sign(B31) or -1.0) * _loguniform(rng, 0.05, 20.0) * max(abs(B31), 0.1)
    ze = -_loguniform(rng, 0.005, 40.0) * (1 if rng.uniform() < 0.9 else -1)
    return np.array([b1, -b1 * ze, den[1], den[2], den[3]])


def dense(cost, order, starts):  # type: ignore[no-untyped-def]
    best_x, best_J = None, math.inf
    for x0 in starts:
        f = gauss_newton(
            lambda ps, _: cost.residuals_many(order, ps), cost.weights, x0, max_iter=100
        )
        if f is not None and f.fun < best_J:
            best_x, best_J = f.x, f.fun
    assert best_x is not None
    r = nelder_mead(lambda p: cost(order, p), best_x, 20000, order == 3, 1e-10, 1e-12, 0.01)
    if r.fun < best_J:
        best_x, best_J = np.asarray(r.x), float(r.fun)
    f = gauss_newton(
        lambda ps, _: cost.residuals_many(order, ps), cost.weights, best_x, max_iter=100
    )
    if f is not None and f.fun < best_J:
        best_x, best_J = f.x, f.fun
    return best_x, best_J


def main() -> None:
    out = {}
    for case in CASES:
        t0 = time.perf_counter()
        log = make_log(case)
        st = case.fit
        cost = CostFunction(log, case.controller, st.tau_s, None, st.estimate_trim)
        rng = np.random.default_rng(1000 + case.seed)
        with np.errstate(all="ignore"):
            ee = equation_error_second(log, log.n)
            band = excitation_band(loop_input(log, case.controller), log.rate_hz)
            s2 = second_order_starts(ee, band) + [random_second(rng, ee) for _ in range(N_RANDOM)]
            x2, J2 = dense(cost, 2, s2)
            ee3 = equation_error_third(log, log.n)
            s3 = third_order_starts(x2, ee3) + [random_third(rng, x2[2]) for _ in range(N_RANDOM)]
            x3, J3 = dense(cost, 3, s3)
        out[case.name] = {
            "J2": J2,
            "J3": J3,
            "second_order": list(map(float, x2)),
            "third_order": list(map(float, x3)),
            "starts": {"second_order": len(s2), "third_order": len(s3)},
            "fingerprint": fingerprint(log),
        }
        print(f"{case.name:40s} J2 {J2:.6f} J3 {J3:.6f} ({time.perf_counter() - t0:.1f} s)")
    (HERE / "reference.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
