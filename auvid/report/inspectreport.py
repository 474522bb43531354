"""What ``auvid inspect`` reports about a log before fitting."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from auvid.config import LogConfig
from auvid.fit import MIN_DURATION_S
from auvid.logs.flightlog import FlightLog
from auvid.report.jsonio import clean, envelope

__all__ = ["inspect_report"]


def _excitation(t: np.ndarray, r: np.ndarray) -> dict[str, Any]:
    jumps = np.nonzero(np.abs(np.diff(r)) > 1e-9)[0]
    steps = int(np.sum(np.abs(np.diff(r)) > math.radians(0.5)))
    out: dict[str, Any] = {
        "steps": steps,
        "changes": int(jumps.size),
        "range_deg": float(np.degrees(np.ptp(r))),
    }
    if r.size > 16 and np.ptp(r) > 0:
        spec = np.abs(np.fft.rfft(r - r.mean())) ** 2
        f = np.fft.rfftfreq(r.size, t[1] - t[0])
        c = np.cumsum(spec[1:]) / np.sum(spec[1:])
        out["band_hz"] = [
            float(f[1 + np.searchsorted(c, 0.05)]),
            float(f[1 + min(np.searchsorted(c, 0.95), c.size - 1)]),
        ]
    return out


def inspect_report(log: FlightLog, config: LogConfig) -> dict[str, Any]:
    sig = {}
    for name in ("theta", "q", "delta", "theta_r"):
        v = np.degrees(getattr(log, name))
        sig[name] = {
            "min_deg": float(v.min()),
            "max_deg": float(v.max()),
            "mean_deg": float(v.mean()),
        }
    warnings = list(log.conditioning.get("warnings", []))
    problems = []
    exc = _excitation(log.t, log.theta_r)
    if config.controller.closed_loop and exc["changes"] == 0:
        problems.append("theta_r is constant: no excitation, the fit will refuse this log")
    if log.duration_s < MIN_DURATION_S:
        problems.append(f"only {log.duration_s:.1f} s of data; a fit needs {MIN_DURATION_S:.0f} s")
    lim = config.controller.fin_limit_deg
    sat = None
    if lim is not None:
        sat = float(np.mean(np.abs(np.degrees(log.delta)) >= 0.99 * lim))
        if sat > 0:
            warnings.append(f"fin at its limit {100 * sat:.1f} % of the time")
    return clean(
        envelope(
            "inspect",
            {
                "log": log.to_dict(),
                "sources": [s.to_dict() for s in log.sources],
                "config": config.to_dict(),
                "signals": sig,
                "excitation": exc,
                "fin_saturation_fraction": sat,
                "warnings": warnings + problems,
                "ready_to_fit": not problems,
            },
        )
    )
