"""Signal conditioning: checks, units, gaps, and one uniform time grid.

Measured signals (theta, q) are interpolated linearly onto the grid; commanded ones (delta,
theta_r) are held piecewise constant from their last sample, as the vehicle held them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.config import SIGNALS, LogConfig
from auvid.errors import LogError
from auvid.logs.flightlog import FlightLog, RawLog, RawSignal

__all__ = ["condition", "MIN_SAMPLES"]

Array = NDArray[np.float64]
MEASURED = ("theta", "q")
MIN_SAMPLES = 10


def _rate(t: Array) -> float:
    """The sampling rate, snapped to a whole Hz within 0.2 %: one over the mean interval,
    leaving out gaps (intervals over 1.5 medians). The mean, unlike the median, is not
    thrown off by jittered stamps; leaving out the gaps keeps missing samples from biasing it."""
    if t.size < 2 or t[-1] <= t[0]:
        return math.nan
    d = np.diff(t)
    d = d[d <= 1.5 * np.median(d)]
    r = 1.0 / float(np.mean(d)) if d.size and np.mean(d) > 0 else math.nan
    whole = round(r)
    return float(whole) if whole > 0 and abs(r - whole) <= 2e-3 * r else r


def _clean(sig: RawSignal, where: str, max_gap_s: float) -> tuple[Array, Array, dict[str, Any]]:
    t, v = sig.t, sig.values
    info: dict[str, Any] = {"samples": int(t.size)}
    if not np.all(np.isfinite(t)):
        raise LogError(f"{where}: {sig.name} ({sig.source}) has non-finite time stamps")
    d = np.diff(t)
    bad = np.nonzero(d <= 0)[0]
    if bad.size:
        i = int(bad[0])
        what = "is duplicated" if d[i] == 0 else "goes backwards"
        raise LogError(
            f"{where}: time of {sig.name} ({sig.source}) {what} at t = {t[i + 1]:.6f} s "
            f"(sample {i + 1}); sort the log or drop the duplicate samples"
        )
    finite = np.isfinite(v)
    dropped = int((~finite).sum())
    if dropped:
        # Runs of NaN/inf: a short one is bridged, a long one refused with its time range.
        idx = np.nonzero(~finite)[0]
        runs = np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1)
        for r in runs:
            lo = t[r[0] - 1] if r[0] > 0 else t[r[0]]
            hi = t[r[-1] + 1] if r[-1] + 1 < t.size else t[r[-1]]
            if hi - lo > max_gap_s:
                raise LogError(
                    f"{where}: {sig.name} ({sig.source}) is NaN or infinite from t = "
                    f"{t[r[0]]:.3f} to {t[r[-1]]:.3f} s, longer than max_gap_s = {max_gap_s} s; "
                    "set [conditioning] start_s/end_s to leave it out"
                )
        t, v = t[finite], v[finite]
        info["filled_nan"] = dropped
    gaps = np.nonzero(np.diff(t) > max(max_gap_s, 0.0))[0]
    if gaps.size:
        i = int(gaps[0])
        raise LogError(
            f"{where}: {sig.name} ({sig.source}) has no samples from t = {t[i]:.3f} to "
            f"{t[i + 1]:.3f} s, longer than max_gap_s = {max_gap_s} s; set [conditioning] "
            "start_s/end_s to leave the gap out"
        )
    info["rate_hz"] = _rate(t)
    d = np.diff(t)
    info["jitter"] = float(np.std(d) * info["rate_hz"]) if t.size > 2 else 0.0
    # Missing samples (intervals over 1.5 periods) shorter than max_gap_s are interpolated over.
    missing = d > 1.5 / info["rate_hz"] if t.size > 2 and np.isfinite(info["rate_hz"]) else []
    if np.any(missing):
        info["gaps_filled"] = int(np.sum(missing))
        info["gap_time_s"] = float(np.sum(d[missing]))
    return t, v, info


def _plausibility(name: str, v: Array, unit: str, where: str) -> None:
    if unit == "rad" and name != "q" and np.nanmax(np.abs(v)) > 2 * math.pi:
        raise LogError(
            f"{where}: {name} reaches {np.nanmax(np.abs(v)):.1f} rad, more than a full turn; "
            'the log is probably in degrees: set [signals] unit = "deg"'
        )


def condition(raw: RawLog, config: LogConfig, config_source: str) -> FlightLog:
    """Check, convert to radians and resample ``raw`` onto one uniform grid."""
    where = raw.path
    cc = config.conditioning
    cleaned = {}
    report: dict[str, Any] = {"signals": {}, "notes": list(raw.notes), "warnings": []}
    for s in SIGNALS:
        t, v, info = _clean(raw.signals[s], where, cc.max_gap_s)
        if t.size < 2:
            raise LogError(f"{where}: {s} has {t.size} usable sample(s); a fit needs a flight")
        _plausibility(s, v, config.signals.unit, where)
        cleaned[s] = (t, v)
        report["signals"][s] = info
        if info.get("filled_nan"):
            report["notes"].append(f"{s}: bridged {info['filled_nan']} NaN/inf sample(s)")
        if info.get("gaps_filled"):
            report["notes"].append(
                f"{s}: filled {info['gaps_filled']} gap(s) in time, {info['gap_time_s']:.3f} s"
            )
    scale = math.pi / 180.0 if config.signals.unit == "deg" else 1.0
    t_start = max(cleaned[s][0][0] for s in SIGNALS)
    t_end = min(cleaned[s][0][-1] for s in SIGNALS)
    t_first = min(cleaned[s][0][0] for s in SIGNALS)
    if cc.start_s is not None:
        t_start = max(t_start, t_first + cc.start_s)
    if cc.end_s is not None:
        t_end = min(t_end, t_first + cc.end_s)
    rate = cc.rate_hz if cc.rate_hz is not None else report["signals"]["theta"]["rate_hz"]
    if not (rate > 0 and math.isfinite(rate)):
        raise LogError(f"{where}: cannot tell the rate of theta; set [conditioning] rate_hz")
    if t_end <= t_start:
        raise LogError(
            f"{where}: the signals share no time span (or the window start_s/end_s is empty); "
            "check that all four come from the same flight"
        )
    n = (
        int(math.floor((t_end - t_start) * rate + 1e-6)) + 1
    )  # rounding must not drop the last sample
    if n < MIN_SAMPLES:
        raise LogError(
            f"{where}: only {n} samples on the common time grid; the log is too short to use"
        )
    grid = t_start + np.arange(n) / rate
    out: dict[str, Array] = {}
    for s in SIGNALS:
        t, v = cleaned[s]
        outside = int(np.sum((t < grid[0] - 0.5 / rate) | (t > grid[-1] + 0.5 / rate)))
        report["signals"][s]["dropped_outside_window"] = outside
        if s in MEASURED:
            out[s] = np.interp(grid, t, v) * scale
        else:
            i = np.clip(np.searchsorted(t, grid + 1e-9 / rate, side="right") - 1, 0, t.size - 1)
            out[s] = v[i] * scale
    report.update(
        {
            "grid_rate_hz": rate,
            "window_s": [float(grid[0] - t_first), float(grid[-1] - t_first)],
            "interpolated": list(MEASURED),
            "held": ["delta", "theta_r"],
            "unit_in": config.signals.unit,
        }
    )
    return FlightLog(
        path=raw.path,
        format=raw.format,
        t=grid - grid[0],
        theta=out["theta"],
        q=out["q"],
        delta=out["delta"],
        theta_r=out["theta_r"],
        rate_hz=float(rate),
        config_name=config.name,
        config_source=config_source,
        conditioning=report,
        sources=raw.sources,
    )
