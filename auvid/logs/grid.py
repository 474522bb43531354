"""Signal conditioning: checks, units, gaps, and one uniform time grid.

Measured signals (theta, q) are interpolated linearly onto the grid; commanded ones (delta,
theta_r) are held piecewise constant from their last sample, as the vehicle held them.
theta_r may be absent when the log is open loop (the logged delta drives the model).

Stamps jitter (a logger's clock, a quantised time base, scheduling): a stamp within
``SNAP`` (a quarter) of the period from a grid point belongs to that point, for held and
interpolated signals alike, so a jittered log gives exactly the samples of the same log with
exact stamps. The grid's phase is the median phase of theta's stamps. Signals sampled
faster than the grid are interpolated (or held) from their stamps as they are.

:func:`to_grid` does the work on a :class:`RawLog` and says what it did in a
:class:`Conditioning`; :class:`~auvid.logs.flightlog.FlightLog` is built from its result.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.bounds import BOUNDS, MAX_GRID_SAMPLES, within
from auvid.config import SIGNALS, ConditioningConfig, LogConfig, SignalsConfig
from auvid.control import PID
from auvid.errors import LogError, checked_init
from auvid.logs.rawlog import RawLog, RawSignal
from auvid.numeric import median

__all__ = [
    "Grid",
    "Conditioning",
    "SignalConditioning",
    "to_grid",
    "raw_from_arrays",
    "sample_rate",
    "time_unit_hint",
    "MIN_SAMPLES",
    "MAX_FILLED_SHARE",
]

Array = NDArray[np.float64]
MEASURED = ("theta", "q")
HELD = ("delta", "theta_r")
MIN_SAMPLES = 10
SNAP = 0.25  # a stamp this close to a grid point (fraction of the period) is on it
# Bridged over more than this share of the log, a signal is worth a warning: the fit then
# follows the interpolation as much as the vehicle.
MAX_FILLED_SHARE = 0.05


@dataclass(frozen=True)
class SignalConditioning:
    """What conditioning found and did to one signal.

    ``jitter_s``: standard deviation of the sample intervals, s. ``max_stamp_offset_s``: the
    largest distance of a stamp from its nearest grid point, s (stamps within a quarter period
    are put on the grid point).
    """

    samples: int
    rate_hz: float
    jitter_s: float
    max_stamp_offset_s: float = 0.0
    filled_nan: int = 0
    gaps_filled: int = 0
    gap_time_s: float = 0.0
    dropped_outside_window: int = 0

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"samples": self.samples, "rate_hz": self.rate_hz}
        d["jitter_s"] = self.jitter_s
        d["max_stamp_offset_s"] = self.max_stamp_offset_s
        if self.filled_nan:
            d["filled_nan"] = self.filled_nan
        if self.gaps_filled:
            d["gaps_filled"] = self.gaps_filled
            d["gap_time_s"] = self.gap_time_s
        d["dropped_outside_window"] = self.dropped_outside_window
        return d


@checked_init
@dataclass(frozen=True)
class Gap:
    """A stretch a signal has no samples in, longer than ``max_gap_s``: s from the log's
    first sample (as ``window_s``), and what it is, in words."""

    start_s: float
    end_s: float
    text: str

    def to_dict(self) -> dict[str, Any]:
        return {"start_s": self.start_s, "end_s": self.end_s, "what": self.text}


@checked_init
@dataclass(frozen=True)
class Conditioning:
    """How a log was put on its grid: per-signal findings, the grid and the window (s from
    the first sample of the log), which signals were interpolated and which held."""

    signals: dict[str, SignalConditioning]
    grid_rate_hz: float
    window_s: tuple[float, float]
    unit_in: str
    interpolated: tuple[str, ...] = ("theta", "q")
    held: tuple[str, ...] = ("delta", "theta_r")
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    gaps: tuple[Gap, ...] = ()

    def gaps_within(self, window_s: tuple[float, float] | list[float]) -> list[Gap]:
        """The gaps too long to bridge that fall inside ``window_s`` (s from the log's first
        sample)."""
        a, b = window_s
        return [g for g in self.gaps if g.start_s < b and g.end_s > a]

    def to_dict(self) -> dict[str, Any]:
        return {
            "signals": {k: v.to_dict() for k, v in self.signals.items()},
            "notes": list(self.notes),
            **({"gaps": [g.to_dict() for g in self.gaps]} if self.gaps else {}),
            "warnings": list(self.warnings),
            "grid_rate_hz": self.grid_rate_hz,
            "window_s": list(self.window_s),
            "interpolated": list(self.interpolated),
            "held": list(self.held),
            "unit_in": self.unit_in,
        }


def sample_rate(t: Array) -> float:
    """The sampling rate, snapped to a whole Hz within 0.2 %: one over the mean interval,
    leaving out gaps (intervals over 1.5 medians). The mean, unlike the median, is not
    thrown off by jittered stamps; leaving out the gaps keeps missing samples from biasing it.
    NaN when it cannot be told (fewer than two increasing stamps)."""
    t = t[np.isfinite(t)]
    if t.size < 2 or t[-1] <= t[0]:
        return math.nan
    d = np.diff(t)
    d = d[d > 0]
    d = d[d <= 1.5 * median(d)]
    r = 1.0 / float(np.mean(d)) if d.size and np.mean(d) > 0 else math.nan
    if not math.isfinite(r):
        return math.nan
    whole = round(r)
    return float(whole) if whole > 0 and abs(r - whole) <= 2e-3 * r else r


def time_unit_hint(t: Array, time: str, max_gap_s: float) -> str | None:
    """When stamps ``t`` step by more than a second and a power of 1000 would make them
    seconds at a rate a pitch log has (1 to 1000 Hz; the nearest to 50 Hz when several do):
    the config line that says so. None otherwise."""
    d = np.diff(t[np.isfinite(t)])
    d = d[d > 0]
    if d.size < 2:
        return None
    step = median(d)
    if step <= 1.0:
        return None
    fits = [
        (abs(math.log(step * scale * 50.0)), text, unit)
        for scale, text, unit in (
            (1e-3, "1e-3", "milliseconds"),
            (1e-6, "1e-6", "microseconds"),
            (1e-9, "1e-9", "nanoseconds"),
        )
        if within("rate_hz", 1.0 / (step * scale))
    ]
    if not fits:
        return None
    _, text, unit = min(fits)
    gaps = (
        f" (as seconds, a gap longer than max_gap_s = {max_gap_s:g} s)" if step > max_gap_s else ""
    )
    return (
        f"its stamps step by {step:.4g} per sample{gaps}: if they count {unit}, set [signals] "
        f"time = {{ source = {json.dumps(time)}, scale = {text} }}"
    )


def _clean(
    sig: RawSignal, where: str, max_gap_s: float, time: str | None = None
) -> tuple[Array, Array, dict[str, Any]]:
    """``time``: the time column or field the stamps came from when they may be in another
    unit than seconds (a CSV column, a message field), for the hint that says so."""
    t, v = sig.t, sig.values
    info: dict[str, Any] = {"samples": int(t.size)}
    if not np.all(np.isfinite(t)):
        raise LogError(f"{where}: {sig.name} ({sig.source}) has non-finite time stamps")
    if time is not None:
        hint = time_unit_hint(t, time, max_gap_s)
        if hint is not None:
            raise LogError(f"{where}: {sig.name} ({sig.source}): {hint}")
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
    d = np.diff(t)
    long = d > max(max_gap_s, 0.0)
    if np.any(long):
        # a gap too long to bridge: the grid runs through it, and the log records it, so that
        # a fit leaves it out of its windows (auvid.identify.windows) or refuses it
        info["long_gaps"] = [
            (
                float(t[i]),
                float(t[i + 1]),
                f"{sig.name} ({sig.source}) has no samples from "
                f"t = {t[i]:.3f} to {t[i + 1]:.3f} s, longer than max_gap_s = {max_gap_s} s",
            )
            for i in np.flatnonzero(long)
        ]
        if np.sum(d[long]) > 0.5 * (t[-1] - t[0]):
            g = info["long_gaps"][0]
            step = float(np.median(d))
            if step >= 0.5 * max_gap_s:  # the signal's own spacing: no window has fewer gaps
                raise LogError(
                    f"{where}: {sig.name} ({sig.source}) is sampled every {step:.3g} s "
                    f"({1 / step:.3g} Hz), and with its jitter most steps are longer than "
                    f"max_gap_s = {max_gap_s} s; set [conditioning] max_gap_s to "
                    f"{max(2 * step, 2 * max_gap_s):.3g} s or more, or log it faster"
                )
            raise LogError(
                f"{where}: {g[2]}, and gaps fill most of its time; set [conditioning] "
                "start_s/end_s to leave them out"
            )
    info["rate_hz"] = sample_rate(t)
    info["jitter_s"] = float(np.std(d)) if t.size > 2 else 0.0
    # Missing samples (intervals over 1.5 periods) shorter than max_gap_s are interpolated over.
    missing = (
        (d > 1.5 / info["rate_hz"]) & ~long if t.size > 2 and np.isfinite(info["rate_hz"]) else []
    )
    if np.any(missing):
        info["gaps_filled"] = int(np.sum(missing))
        info["gap_time_s"] = float(np.sum(d[missing]))
    return t, v, info


def _filled_warnings(infos: dict[str, dict[str, Any]], n: int, rate: float) -> list[str]:
    """A warning for the signals whose bridged time (gaps in time and NaN runs, filled by
    interpolation or hold) exceeds :data:`MAX_FILLED_SHARE` of the grid's span; signals
    bridged alike (the columns of one CSV) share one warning."""
    span = (n - 1) / rate if n > 1 else 0.0
    found: dict[tuple[float, str], list[str]] = {}
    for s, info in infos.items():
        own = info.get("rate_hz")
        period = 1.0 / own if own and math.isfinite(own) and own > 0 else 1.0 / rate
        # the spans of the gaps (as the notes give them), and the NaN runs
        filled = info.get("gap_time_s", 0.0) + info.get("filled_nan", 0) * period
        if span > 0 and filled > MAX_FILLED_SHARE * span:
            parts = []
            if info.get("gaps_filled"):
                parts.append(f"{info['gaps_filled']} gap(s) in time")
            if info.get("filled_nan"):
                parts.append(f"{info['filled_nan']} NaN/inf sample(s)")
            found.setdefault((round(filled, 1), " and ".join(parts)), []).append(s)
    return [
        f"{', '.join(names)}: {filled:.1f} s of the {span:.1f} s log "
        f"({100 * filled / span:.1f} %, more than {100 * MAX_FILLED_SHARE:.0f} %) is bridged "
        f"over {how}: the fit sees interpolated or held values there; choose a window with "
        "fewer gaps ([conditioning] start_s/end_s) or refuse them (a smaller max_gap_s)"
        for (filled, how), names in found.items()
    ]


def _phase(t: Array, rate: float) -> float:
    """The time of grid point 0 that best fits stamps ``t`` sampled at ``rate``: the first
    stamp, moved by the median offset of all stamps from their nearest grid point (a median
    is unmoved by a few late stamps and by quantised ones)."""
    k = (t - t[0]) * rate
    return float(t[0] + median(k - np.round(k)) / rate)


def _plausibility(
    name: str, v: Array, unit: str, where: str, own: str | None = None, logged: str = ""
) -> None:
    """Refuse a signal no pitch axis can give; ``own``: the signal's source where its config
    is the log's own (an autopilot's, in rad, each signal scaled: a unit for them all would
    rescale the others); ``logged``: the unit the log gave it (a servo's "PWM us")."""
    if unit == "rad" and name != "q" and np.nanmax(np.abs(v)) > 2 * math.pi:
        src = json.dumps(own)
        if "PWM" in logged:
            fix = (
                f"it is a servo's PWM (us), not an angle: map it as the command, [signals] "
                f"{name} = {{ source = {src}, scale = 0.0025, offset = -3.75 }} (1100 to 1900 "
                "us about 1500 as -1 to 1; the servo's own MIN, MAX and TRIM if they differ)"
            )
        elif own is None:
            fix = 'the log is probably in degrees: set [signals] unit = "deg"'
        else:
            fix = f"the log is probably in degrees: scale it alone: [signals] {name} = "
            fix += f"{{ source = {src}, scale = 0.0174533 }}"
        raise LogError(
            f"{where}: {name} reaches {np.nanmax(np.abs(v)):.1f} rad, more than a full turn; " + fix
        )
    # What a pitch axis can reach at all: a value beyond is not a measurement (wrong column,
    # scale or unit), and would only surface later as a fit that blames the controller.
    key, u = ("rate_dps", "deg/s") if name == "q" else ("angle_deg", "deg")
    peak = float(np.max(np.abs(v))) * (1.0 if unit == "deg" else 180.0 / math.pi) if v.size else 0.0
    if not within(key, peak):
        raise LogError(
            f"{where}: {name} reaches {peak:.4g} {u}, beyond what a pitch axis can (at most "
            f"{BOUNDS[key].hi:g} {u}); check its [signals] source, scale and unit"
        )


@dataclass(frozen=True, eq=False)
class Grid:
    """A log's signals on one uniform grid: ``t`` in s from the grid's first point,
    ``signals`` in rad and rad/s (theta, q, delta and theta_r when it was read), and what
    conditioning found and did."""

    t: Array
    signals: dict[str, Array]
    rate_hz: float
    conditioning: Conditioning


def to_grid(raw: RawLog, config: LogConfig) -> Grid:
    """Check, convert to radians and resample ``raw`` onto one uniform grid."""
    where = raw.path
    names = [s for s in SIGNALS if s in raw.signals]
    if "theta_r" not in raw.signals and config.controller.closed_loop:
        raise LogError(
            f"{where}: no theta_r: a closed-loop log needs the commanded pitch; map it in "
            '[signals] theta_r, or set [controller] type = "none" for an open-loop log'
        )
    cleaned, infos, notes = _cleaned(raw, names, config)
    cc = config.conditioning
    rate = cc.rate_hz if cc.rate_hz is not None else infos["theta"]["rate_hz"]
    if not (rate > 0 and math.isfinite(rate)):
        raise LogError(f"{where}: cannot tell the rate of theta; set [conditioning] rate_hz")
    if not within("rate_hz", rate):
        raise LogError(
            f"{where}: theta is sampled at {rate:.4g} Hz; auvid fits on a grid of "
            f"{BOUNDS['rate_hz'].text()}: set [conditioning] rate_hz"
        )
    t_first = min(cleaned[s][0][0] for s in names)
    theta_rate = infos["theta"]["rate_hz"]
    phase = _phase(cleaned["theta"][0], theta_rate if math.isfinite(theta_rate) else rate)
    j0, n = _span(cleaned, names, phase, rate, t_first, cc, where)
    grid = phase + (j0 + np.arange(n)) / rate
    scale = math.pi / 180.0 if config.signals.unit == "deg" else 1.0
    out = _resample(cleaned, infos, names, phase, rate, j0, n, scale)
    gaps = _gaps(infos, t_first)
    report = Conditioning(
        signals={s: SignalConditioning(**infos[s]) for s in names},
        grid_rate_hz=float(rate),
        window_s=(float(grid[0] - t_first), float(grid[-1] - t_first)),
        unit_in=config.signals.unit,
        interpolated=MEASURED,
        held=tuple(s for s in HELD if s in names),
        notes=tuple(notes),
        warnings=tuple(_filled_warnings(infos, n, rate)),
        gaps=gaps,
    )
    return Grid(grid - grid[0], out, float(rate), report)


def _gaps(infos: dict[str, dict[str, Any]], t_first: float) -> tuple[Gap, ...]:
    """Every signal's gaps too long to bridge, s from the log's first sample, in order."""
    found = [
        Gap(a - t_first, b - t_first, text)
        for info in infos.values()
        for a, b, text in info.pop("long_gaps", [])
    ]
    return tuple(sorted(found, key=lambda g: g.start_s))


def _cleaned(
    raw: RawLog, names: list[str], config: LogConfig
) -> tuple[dict[str, tuple[Array, Array]], dict[str, dict[str, Any]], list[str]]:
    """Each signal checked and cleaned on its own stamps (s, config units); what was found
    in each; the notes so far (the reader's, then what cleaning bridged)."""
    where = raw.path
    cc = config.conditioning
    sc = config.signals
    cleaned = {}
    infos: dict[str, dict[str, Any]] = {}
    notes = list(raw.notes)
    own_unit = sc.time_scale == 1.0 and not raw.stamps_in_seconds
    for s in names:
        t, v, info = _clean(raw.signals[s], where, cc.max_gap_s, sc.time if own_unit else None)
        if t.size < 2:
            raise LogError(f"{where}: {s} has {t.size} usable sample(s); a fit needs a flight")
        own = getattr(sc, s).source if raw.autopilot is not None else None
        _plausibility(s, v, sc.unit, where, own, raw.signals[s].unit)
        cleaned[s] = (t, v)
        infos[s] = info
        if info.get("filled_nan"):
            notes.append(f"{s}: bridged {info['filled_nan']} NaN/inf sample(s)")
        if info.get("gaps_filled"):
            notes.append(
                f"{s}: filled {info['gaps_filled']} gap(s) in time, {info['gap_time_s']:.3f} s"
            )
        for _, _, text in info.get("long_gaps", []):
            notes.append(f"{text}: no fit window holds it")
    return cleaned, infos, notes


def _span(
    cleaned: dict[str, tuple[Array, Array]],
    names: list[str],
    phase: float,
    rate: float,
    t_first: float,
    cc: ConditioningConfig,
    where: str,
) -> tuple[int, int]:
    """The grid's first point (index from ``phase``) and its number of points: the time
    every signal covers, within the configured window."""

    def index(t: Array) -> Array:
        """Fractional grid index of times t (grid point j at phase + j / rate)."""
        return (t - phase) * rate

    j0 = math.ceil(max(float(index(cleaned[s][0][:1])[0]) for s in names) - SNAP)
    j1 = math.floor(min(float(index(cleaned[s][0][-1:])[0]) for s in names) + SNAP)
    if cc.start_s is not None:
        j0 = max(j0, math.ceil(float(index(np.array([t_first + cc.start_s]))[0]) - SNAP))
    if cc.end_s is not None:
        j1 = min(j1, math.floor(float(index(np.array([t_first + cc.end_s]))[0]) + SNAP))
    if j1 <= j0:
        raise LogError(
            f"{where}: the signals share no time span (or the window start_s/end_s is empty); "
            "check that all of them come from the same flight"
        )
    n = j1 - j0 + 1
    if not n < MAX_GRID_SAMPLES:
        raise LogError(
            f"{where}: the grid would hold {n:.3g} samples ({n / rate:.4g} s at {rate:g} Hz), "
            f"more than the {MAX_GRID_SAMPLES} auvid fits; set [conditioning] rate_hz lower, "
            "or a window start_s/end_s"
        )
    if n < MIN_SAMPLES:
        raise LogError(
            f"{where}: only {n} samples on the common time grid; the log is too short to use"
        )
    return j0, n


def _resample(
    cleaned: dict[str, tuple[Array, Array]],
    infos: dict[str, dict[str, Any]],
    names: list[str],
    phase: float,
    rate: float,
    j0: int,
    n: int,
    scale: float,
) -> dict[str, Array]:
    """Each signal on the ``n`` grid points from ``j0``, times ``scale`` (to radians):
    measured ones interpolated, commanded ones held; the stamps' offsets from the grid and
    the samples outside it recorded in ``infos``."""
    at = np.arange(n, dtype=float)
    out: dict[str, Array] = {}
    for s in names:
        t, v = cleaned[s]
        x = (t - phase) * rate - j0
        near = np.abs(x - np.round(x))
        infos[s]["max_stamp_offset_s"] = float(near.max()) / rate if near.size else 0.0
        if x.size < 2 or np.min(np.diff(x)) > 2 * SNAP:  # at most one stamp per grid point
            x = np.where(near <= SNAP, np.round(x), x)
        infos[s]["dropped_outside_window"] = int(np.sum((x < -SNAP) | (x > n - 1 + SNAP)))
        if s in MEASURED:
            out[s] = np.interp(at, x, v) * scale
        else:
            i = np.clip(np.searchsorted(x, at, side="right") - 1, 0, t.size - 1)
            out[s] = v[i] * scale
    return out


def raw_from_arrays(
    *,
    t: Any,
    signals: dict[str, Any],
    unit: str,
    name: str,
    conditioning: ConditioningConfig | None,
) -> tuple[RawLog, LogConfig]:
    """Arrays as a reader would give them (see :meth:`FlightLog.from_arrays`), checked,
    and the config that conditions them: closed loop when theta_r is given."""
    if unit not in ("deg", "rad"):
        raise LogError(f'{name}: unit = {unit!r}; use "deg" or "rad"')
    tt = _array(name, "t", t)
    raw: dict[str, RawSignal] = {}
    for key, values in signals.items():
        if values is None:
            continue
        v = _array(name, key, values)
        if v.size != tt.size:
            raise LogError(f"{name}: {key} has {v.size} samples but t has {tt.size}")
        raw[key] = RawSignal(key, key, tt, v)
    for key in ("theta", "q", "delta"):
        if key not in raw:
            raise LogError(f"{name}: {key} is required")
    cfg = LogConfig(
        name=name,
        signals=SignalsConfig(unit=unit),
        controller=PID(closed_loop="theta_r" in raw),
        conditioning=conditioning or ConditioningConfig(),
        source="arrays",
    )
    return RawLog(name, "arrays", raw, ()), cfg


def _array(name: str, key: str, values: Any) -> Array:
    kind = np.asarray(values).dtype.kind
    if kind in "cbUSMm":  # complex, boolean, text, times: a float conversion would lie
        what = {"c": "complex", "b": "true/false"}.get(kind, "non-numeric")
        raise LogError(f"{name}: {key} holds {what} values; give real numbers")
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise LogError(f"{name}: {key} must be an array of numbers") from None
    if a.ndim != 1:
        raise LogError(f"{name}: {key} must be one-dimensional (got shape {a.shape})")
    return a
