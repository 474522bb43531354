"""Benchmark of ``design`` at high loop rates (``python bench/bench_design.py``): ratios
within one run, never a timed test.

1. ``--f0-hz auto`` at 2000 Hz on the paper's nominal models with a 25 deg fin, against the
   same search flying every set's step (the sets whose first command already saturates the
   fin included, as before the search skipped them): CPU time of each, their ratio, and that
   both find the same f0.
2. One design at 500 Hz behind a 0.01 Hz servo (two-minute steps: 60,000 periods a flight),
   its flights flown as linear regimes against the same design flown event by event, a
   period at a time: CPU time of each, their ratio, and that both reports agree.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from auvid.threads import limit_threads_before_import  # noqa: E402

limit_threads_before_import()

import auvid  # noqa: E402
import auvid.gains.response as response  # noqa: E402
import auvid.pipeline.designflight as designflight  # noqa: E402
import auvid.pipeline.designsteps as designsteps  # noqa: E402

MODEL = ROOT / "sample_logs" / "vt475-nominal.model.json"
OPTS = dict(f0_hz="auto", control_rate_hz=2000, fin_limit_deg=25, robustness_samples=0)
SLOW_SERVO = dict(
    f0_hz=0.5,
    control_rate_hz=500,
    actuator_bandwidth_hz=0.01,
    fin_limit_deg=25,
    robustness_samples=0,
)


def _search() -> tuple[float, float]:
    t0 = time.process_time()
    d = auvid.design(str(MODEL), **OPTS)
    assert d.f0_search is not None
    return time.process_time() - t0, d.f0_search.f0_hz


def _slow_servo(events: bool) -> tuple[float, dict]:
    real = response.fly
    if events:  # every flight a period at a time, as before the regimes
        response.fly = response.fly_events
        designflight.fly = response.fly_events
    try:
        t0 = time.process_time()
        d = auvid.design(str(MODEL), **SLOW_SERVO)
        return time.process_time() - t0, d.to_dict()
    finally:
        response.fly = designflight.fly = real


def _max_difference(a: object, b: object) -> float:
    if isinstance(a, dict) and isinstance(b, dict):
        return max((_max_difference(a[k], b.get(k)) for k in a), default=0.0)
    if isinstance(a, list) and isinstance(b, list):
        return max((_max_difference(x, y) for x, y in zip(a, b, strict=False)), default=0.0)
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) / max(1.0, abs(a))
    return 0.0 if a == b else float("inf")


def main() -> None:
    _search()  # imports and caches, not timed
    pruned_s, f_pruned = _search()
    real = designsteps.first_demand_saturates
    designsteps.first_demand_saturates = lambda *a: False  # fly every set, as before
    try:
        every_s, f_every = _search()
    finally:
        designsteps.first_demand_saturates = real
    assert f_pruned == f_every, (f_pruned, f_every)
    print(f"f0 auto at 2000 Hz (f0 = {f_pruned:.4f} Hz either way), CPU seconds:")
    print(f"  flying every set's step: {every_s:6.2f} s")
    print(f"  skipping saturated ones: {pruned_s:6.2f} s   ({every_s / pruned_s:.1f}x faster)")
    _slow_servo(False)
    regimes_s, a = _slow_servo(False)
    events_s, b = _slow_servo(True)
    diff = _max_difference(a, b)
    assert diff < 1e-6, diff
    print("one design at 500 Hz behind a 0.01 Hz servo (six flights), CPU seconds:")
    print(f"  flown event by event:    {events_s:6.2f} s")
    print(f"  flown as linear regimes: {regimes_s:6.2f} s   ({events_s / regimes_s:.1f}x faster)")
    print(f"  (the two reports agree to {diff:.1e} relative)")


if __name__ == "__main__":
    main()
