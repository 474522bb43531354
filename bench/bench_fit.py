"""Benchmark of `auvid fit` (run with `make bench`). Ratios within one run, never timed tests.

1. The same fit of the same log with auvid and with the straightforward implementation a user
   would write from the paper: scipy.signal.lsim of the closed loop for every cost evaluation
   (same closed-loop matrices, same initial-state estimate, same Nelder-Mead search).
2. How fit time grows with log length (1x, 4x, 16x of 180 s at 50 Hz): it should be linear.
3. End to end: `auvid fit` on the ROS 2 sample log and `auvid --help`, wall clock.

`--quick` times 60 cost evaluations of the baseline instead of its whole search.
"""

from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from auvid.controller import Controller  # noqa: E402
from auvid.identify import CostFunction, fit_logs  # noqa: E402
from auvid.identify.cost import Cost, model_matrices  # noqa: E402
from auvid.logs import read_log  # noqa: E402
from auvid.models import ThirdOrderModel  # noqa: E402
from auvid.simulate import closed_loop  # noqa: E402
from auvid.synth import synthesize  # noqa: E402

DEG = 180 / math.pi


class LsimCost(CostFunction):
    """J evaluated with scipy.signal.lsim (zero-order hold on theta_r, exact for that input)."""

    def sse(self, order, p):  # type: ignore[no-untyped-def]
        # residuals of the simulated outputs, as written from the paper (no closed forms)
        return Cost.sse(self, order, p)

    def outputs(self, order, p):  # type: ignore[no-untyped-def]
        from scipy.signal import lsim

        ss = model_matrices(order, p)
        sys_ = closed_loop(ss, self.ctl)
        if not np.all(np.linalg.eigvals(sys_.A).real < 0):
            return None
        t = np.arange(self.u.size) * self.h
        x0 = self.x0(order, p)
        lti = (sys_.A, sys_.B, sys_.C, sys_.D)
        _, y, _ = lsim(lti, self.u, t, X0=x0, interp=False)
        y = np.atleast_2d(y.T)
        if order == 3:
            e = np.zeros(x0.size)
            e[0] = 1.0
            _, phi, _ = lsim(lti, np.zeros_like(self.u), t, X0=e, interp=False)
            phi = np.atleast_2d(phi.T)
            w2 = (self.weights / DEG) ** 2
            r = self.measured - y
            c = float(w2 @ np.sum(r * phi, axis=1)) / float(w2 @ np.sum(phi * phi, axis=1))
            y = y + c * phi
        return y if np.all(np.isfinite(y)) else None


def fit_with(cost_cls, log, ctl):  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    r = fit_logs([log], ctl, cost_type=cost_cls)
    return r, time.perf_counter() - t0


def per_eval(cost, order, p, n):  # type: ignore[no-untyped-def]
    """Seconds per evaluation: the best of three batches (this machine is shared and noisy)."""
    cost(order, p)
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(max(1, n // 3)):
            cost(order, p)
        best = min(best, (time.perf_counter() - t0) / max(1, n // 3))
    return best


def wall(cmd: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="baseline: 60 evaluations, not a fit")
    args = ap.parse_args()

    t0 = time.perf_counter()
    log = read_log(ROOT / "sample_logs" / "vt475-nominal.mcap")
    read_s = time.perf_counter() - t0
    ctl = log.config.controller
    fit_logs([log], ctl)  # warm up imports
    r_fast, t_fast = min((fit_with(CostFunction, log, ctl) for _ in range(3)), key=lambda rt: rt[1])
    n_eval = r_fast.second.nfev + r_fast.third.nfev
    p3 = np.array(r_fast.third.params)
    fast_eval = per_eval(CostFunction(log, ctl), 3, p3, 300)
    slow_eval = per_eval(LsimCost(log, ctl), 3, p3, 60)
    print(f"log: {log.n} samples at {log.rate_hz:g} Hz, read (ROS 2 MCAP) in {read_s:.2f} s")
    print(f"auvid fit (both models): {t_fast:.3f} s, {n_eval} cost evaluations")
    print(
        f"one third-order cost evaluation: auvid {1e6 * fast_eval:.0f} us, "
        f"lsim {1e6 * slow_eval:.0f} us, ratio {slow_eval / fast_eval:.1f}x"
    )
    if not args.quick:
        r_slow, t_slow = fit_with(LsimCost, log, ctl)
        print(
            f"straightforward fit (lsim): {t_slow:.1f} s; ratio {t_slow / t_fast:.1f}x; "
            f"J3 {r_fast.third.J:.6f} vs {r_slow.third.J:.6f} deg"
        )

    g3 = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35])
    pd = Controller(kp=-1.0, kd=-0.5)
    base = None
    print("scaling with log length (auvid fit, per-evaluation cost and whole fit):")
    for mult in (1, 4, 16):
        s = synthesize(g3, pd, duration_s=180.0 * mult, seed=1)
        fl = s
        ev = per_eval(CostFunction(fl, pd), 3, p3, 100)
        base = base or ev
        r, t = min((fit_with(CostFunction, fl, pd) for _ in range(2)), key=lambda rt: rt[1])
        print(
            f"  {mult:2d}x ({fl.n:6d} samples): {1e6 * ev:7.0f} us per evaluation "
            f"({ev / base:5.2f}x), fit {t:6.2f} s, {r.second.nfev + r.third.nfev} evaluations"
        )

    auvid = str(Path(sys.executable).parent / "auvid")
    e2e = wall(
        [auvid, "fit", "sample_logs/vt475-nominal.mcap", "--out", "reports/bench.fit.json"], 3
    )
    help_s = wall([auvid, "--help"], 5)
    print(
        f"end to end: auvid fit on the ROS 2 sample log {e2e:.2f} s wall; "
        f"auvid --help {help_s:.2f} s wall"
    )


if __name__ == "__main__":
    main()
