"""The records a log becomes: raw signals as read, and the conditioned :class:`FlightLog`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from auvid.config import ConditioningConfig, LogConfig
    from auvid.logs.listing import FieldInfo

__all__ = [
    "RawSignal",
    "RawLog",
    "SourceInfo",
    "SignalConditioning",
    "Conditioning",
    "FlightLog",
]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class RawSignal:
    """One signal as read: its own time stamps (s) and values (config units, scaled)."""

    name: str
    source: str
    t: Array
    values: Array


@dataclass(frozen=True)
class SourceInfo:
    """A topic or column of the file: name, type, message count and rate; for inspection,
    the numeric fields in it (:mod:`auvid.logs.listing`), and whether that list was cut."""

    name: str
    type: str
    count: int
    rate_hz: float | None
    fields: tuple[FieldInfo, ...] | None = None
    fields_cut: bool = False

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "type": self.type,
            "count": self.count,
            "rate_hz": self.rate_hz,
        }
        if self.fields is not None:
            out["fields"] = [f.to_dict() for f in self.fields]
            if self.fields_cut:
                out["fields_cut"] = True
        return out


@dataclass(frozen=True)
class RawLog:
    """Everything a reader found: the signals (those present) and what the file holds."""

    path: str
    format: str
    signals: dict[str, RawSignal]
    sources: tuple[SourceInfo, ...]
    notes: tuple[str, ...] = ()
    embedded_config: dict[str, Any] | None = None
    missing: dict[str, str] = field(default_factory=dict)  # signal -> why (partial reads)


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

    def to_dict(self) -> dict[str, Any]:
        return {
            "signals": {k: v.to_dict() for k, v in self.signals.items()},
            "notes": list(self.notes),
            "warnings": list(self.warnings),
            "grid_rate_hz": self.grid_rate_hz,
            "window_s": list(self.window_s),
            "interpolated": list(self.interpolated),
            "held": list(self.held),
            "unit_in": self.unit_in,
        }


@dataclass(frozen=True, eq=False)
class FlightLog:
    """A conditioned log on one uniform grid: t (s, from 0), theta, q, delta, theta_r in rad
    and rad/s. ``theta_r`` is None for a log without a commanded pitch (open loop).

    ``config`` is the log config it was read with (None for arrays given directly, which
    then need a controller to be fitted); ``config_source`` says which config that was.
    """

    path: str
    format: str
    t: Array
    theta: Array
    q: Array
    delta: Array
    theta_r: Array | None
    rate_hz: float
    config: LogConfig | None = None
    config_source: str = "none"
    conditioning: Conditioning | None = None
    sources: tuple[SourceInfo, ...] = ()

    @classmethod
    def from_arrays(
        cls,
        *,
        t: Any,
        theta: Any,
        q: Any,
        delta: Any,
        theta_r: Any = None,
        unit: str = "deg",
        name: str = "arrays",
        conditioning: ConditioningConfig | None = None,
    ) -> FlightLog:
        """A log from arrays of equal length: t in s; theta, delta, theta_r in ``unit``
        ("deg" or "rad"), q in unit/s. They are checked and put on a uniform grid as a file's
        signals would be (theta, q interpolated; delta, theta_r held)."""
        from auvid.logs.condition import condition_arrays

        return condition_arrays(
            t=t,
            signals={"theta": theta, "q": q, "delta": delta, "theta_r": theta_r},
            unit=unit,
            name=name,
            conditioning=conditioning,
        )

    @property
    def config_name(self) -> str:
        return self.config.name if self.config is not None else self.path

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    @property
    def window_s(self) -> list[float] | None:
        """The span the grid covers, s from the first sample of the log (the conditioning's
        window; for arrays without conditioning, the grid's own times)."""
        if self.conditioning is not None:
            return list(self.conditioning.window_s)
        return [float(self.t[0]), float(self.t[-1])] if self.n else None

    def to_dict(self) -> dict[str, Any]:
        return {
            "file": self.path,
            "file_resolved": str(Path(self.path).resolve()),
            "format": self.format,
            "config": self.config_name,
            "config_source": self.config_source,
            "samples": self.n,
            "rate_hz": self.rate_hz,
            "window_s": self.window_s,
            "duration_s": self.duration_s,
            "conditioning": self.conditioning.to_dict() if self.conditioning else {},
        }

    def __repr__(self) -> str:
        return (
            f"FlightLog({self.path!r}, {self.n} samples at {self.rate_hz:g} Hz, "
            f"{self.duration_s:.1f} s, config {self.config_source!r})"
        )
