"""What ``auvid inspect`` reports about a log before fitting."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from auvid.config import LogConfig
from auvid.identify.readiness import fit_problems
from auvid.logs.flightlog import FlightLog, RawLog
from auvid.output import clean
from auvid.schemas import envelope

__all__ = ["inspect_report", "partial_inspect_report", "grid_note", "signal_unit", "UNITS"]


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


UNITS = {
    "signals": "deg for theta, delta and theta_r; deg/s for q",
    "rate_hz": "Hz",
    "duration_s": "s",
    "window_s": "s from the first sample of the log",
    "range_deg": "deg",
    "band_hz": "Hz",
    "fields.sample": "the field's own units, as logged",
}


def signal_unit(name: str) -> str:
    return "deg/s" if name == "q" else "deg"


def inspect_report(log: FlightLog, config: LogConfig) -> dict[str, Any]:
    sig = {}
    cond = log.conditioning.signals if log.conditioning else {}
    for name in ("theta", "q", "delta", "theta_r"):
        if getattr(log, name) is None:
            continue
        v = np.degrees(getattr(log, name))
        c = cond.get(name)
        sig[name] = {
            "unit": signal_unit(name),
            "min": float(v.min()),
            "max": float(v.max()),
            "mean": float(v.mean()),
            "samples": c.samples if c is not None else log.n,
            "rate_hz": c.rate_hz if c is not None else log.rate_hz,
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
                "log": {**log.to_dict(), "grid": grid_note(log)},
                "sources": [s.to_dict() for s in log.sources],
                "config": config.to_dict(),
                "signals": sig,
                "excitation": exc,
                "fin_saturation_fraction": sat,
                "warnings": warnings + problems,
                "ready_to_fit": not problems,
                "units": UNITS,
            },
        )
    )


def grid_note(log: FlightLog) -> str:
    """What the grid holds, in words: its samples, span and rate, and why it holds fewer
    samples than a signal's messages when it does (the span every signal covers)."""
    w = log.window_s or [0.0, log.duration_s]
    text = (
        f"{log.n} samples at {log.rate_hz:g} Hz from {w[0]:.3f} to {w[1]:.3f} s "
        "(s from the first sample of the log)"
    )
    cond = log.conditioning.signals if log.conditioning else {}
    more = {s: c.samples for s, c in cond.items() if c.samples > log.n}
    if more:
        listed = ", ".join(f"{s} {k}" for s, k in more.items())
        text += (
            f"; fewer than read ({listed}): the grid spans only the time every signal covers"
            + (", within the configured window" if _windowed(log) else "")
        )
    return text


def _windowed(log: FlightLog) -> bool:
    cc = log.config.conditioning if log.config is not None else None
    return cc is not None and (cc.start_s is not None or cc.end_s is not None)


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
            "unit": signal_unit(name),
            "source": s.source,
            "samples": int(s.t.size),
            "rate_hz": (s.t.size - 1) / dur if dur > 0 else None,
            "duration_s": dur,
            "min": float(v.min()) if v.size else None,
            "max": float(v.max()) if v.size else None,
            "mean": float(v.mean()) if v.size else None,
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
                "units": UNITS,
            },
        )
    )
