"""The golden cases: every shipped sample's fit and design, and loops the samples do not fly
(a continuous PID with ki != 0, a digital PID with a delay, a fin limit, a digital design).

Captured before a restructuring (``python tests/golden/cases.py`` writes ``*.json`` beside
this file); ``tests/pipeline/test_golden.py`` holds the code to them within 1e-12, timings and paths
aside. Regenerate them only with a change whose numbers are meant to move, and say so in
CHANGELOG.md.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SAMPLES = ROOT / "sample_logs"
CONFIGS = ROOT / "configs"

# Keys whose values say when or where a report was made, not what it found.
VOLATILE = {"timing", "auvid_version", "file", "file_resolved", "plots", "config_source"}


def _simulated(ki: float, *, sampled: bool = False, delay: int = 0, fin_limit_deg=None):
    import auvid
    from auvid.models import ThirdOrderModel

    g3 = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35])
    lim = None if fin_limit_deg is None else math.radians(fin_limit_deg)
    ctl = auvid.Controller(
        kp=-1.5, kd=-0.6, ki=ki, sampled=sampled, delay_samples=delay, fin_limit_rad=lim
    )
    return auvid.synthesize(g3, ctl, duration_s=90.0, rate_hz=20.0 if sampled else 50.0, seed=3)


def _gains(kp: float, kd: float, ki: float) -> Any:
    from auvid.control.pid import PID

    return PID.gain_set(kp=kp, kd=kd, ki=ki)


def _fit_and_design(log: Any, **design: Any) -> dict[str, Any]:
    import auvid

    run = auvid.fit(log)
    d = auvid.design(run, **design)
    return {"fit": run.to_dict(), "design": d.to_dict()}


def _sample(name: str, config: str | None = None, **design: Any) -> Callable[[], dict]:
    def make() -> dict[str, Any]:
        import auvid

        log = auvid.read_log(SAMPLES / name, config=None if config is None else CONFIGS / config)
        return _fit_and_design(log, **design)

    return make


CASES: dict[str, Callable[[], dict[str, Any]]] = {
    "nominal-mcap": _sample("vt475-nominal.mcap", f0_hz=0.5, fin_limit_deg=25.0),
    "sonar-mcap": _sample("vt475-sonar.mcap"),
    "tsa-csv": _sample("vt475-tsa.csv", "vt475-tsa.toml"),
    "nominal-json-mcap": _sample("vt475-nominal.json.mcap", f0_hz=0.4),
    "pid-continuous": lambda: _fit_and_design(_simulated(-0.3), fin_limit_deg=30.0),
    "pid-digital-delay": lambda: _fit_and_design(
        _simulated(-0.3, sampled=True, delay=1), delay_s=0.07, actuator_bandwidth_hz=4.0
    ),
    "pid-fin-limit": lambda: _fit_and_design(
        _simulated(-0.3, fin_limit_deg=12.0),
        actuator_rate_limit_deg_s=60.0,
        control_rate_hz=25.0,
    ),
    "pd-digital-given-pid": lambda: _fit_and_design(
        _simulated(0.0, sampled=True, delay=2), given=_gains(-2.0, -0.8, -0.25)
    ),
}


def strip(doc: Any) -> Any:
    """The report without what says when or where it was made."""
    if isinstance(doc, dict):
        return {k: strip(v) for k, v in doc.items() if k not in VOLATILE}
    if isinstance(doc, list):
        return [strip(v) for v in doc]
    if isinstance(doc, str):  # a path inside the project, wherever it is cloned
        return doc.replace(f"{ROOT}/", "<root>/")
    return doc


def compute(name: str) -> dict[str, Any]:
    return strip(json.loads(json.dumps(CASES[name](), allow_nan=True)))


if __name__ == "__main__":
    names = sys.argv[1:] or list(CASES)
    for name in names:
        (HERE / f"{name}.json").write_text(json.dumps(compute(name), indent=1) + "\n")
        print("wrote", name)
