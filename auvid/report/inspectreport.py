"""What ``auvid inspect`` reports about a log before fitting."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from auvid.config import LogConfig
from auvid.identify.readiness import fit_problems
from auvid.logs.flightlog import FlightLog, RawLog
from auvid.output import clean
from auvid.report.schemas import envelope

__all__ = ["inspect_report", "partial_inspect_report"]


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
        if getattr(log, name) is None:
            continue
        v = np.degrees(getattr(log, name))
        sig[name] = {
            "min_deg": float(v.min()),
            "max_deg": float(v.max()),
            "mean_deg": float(v.mean()),
        }
    warnings = list(log.conditioning.warnings) if log.conditioning else []
    # the checks auvid fit refuses a log by: "ready to fit" means the fit accepts it
    problems = [
        f"the fit will refuse this log: {p}"
        for p in fit_problems(log, config.controller, config.fit)
    ]
    closed = config.controller.closed_loop and log.theta_r is not None
    driver = "theta_r" if closed else "delta"
    exc = _excitation(log.t, log.theta_r if closed and log.theta_r is not None else log.delta)
    exc["signal"] = driver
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


def partial_inspect_report(
    raw: RawLog, config: LogConfig | None, used: str, problem: str | None = None
) -> dict[str, Any]:
    """What can be said of a log whose four signals are not all there (or not mapped), or
    whose signals cannot be conditioned (``problem`` says why)."""
    scale = 180.0 / math.pi if config is None or config.signals.unit == "rad" else 1.0
    sig: dict[str, Any] = {}
    for name, s in raw.signals.items():
        v = s.values[np.isfinite(s.values)] * scale  # q in deg/s
        dur = float(s.t[-1] - s.t[0]) if s.t.size > 1 else 0.0
        sig[name] = {
            "source": s.source,
            "samples": int(s.t.size),
            "rate_hz": (s.t.size - 1) / dur if dur > 0 else None,
            "duration_s": dur,
            "min_deg": float(v.min()) if v.size else None,
            "max_deg": float(v.max()) if v.size else None,
            "mean_deg": float(v.mean()) if v.size else None,
        }
    return clean(
        envelope(
            "inspect",
            {
                "log": {
                    "file": raw.path,
                    "format": raw.format,
                    "config_source": used,
                    "notes": list(raw.notes),
                },
                "sources": [s.to_dict() for s in raw.sources],
                "config": config.to_dict() if config is not None else None,
                "signals": sig,
                "missing": raw.missing,
                "excitation": None,
                "warnings": [f"{k}: {v}" for k, v in raw.missing.items()]
                + ([f"the fit will refuse this log: {problem}"] if problem else []),
                "ready_to_fit": False,
            },
        )
    )
