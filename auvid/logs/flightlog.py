"""The records a log becomes: raw signals as read, and the conditioned FlightLog."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["RawSignal", "RawLog", "SourceInfo", "FlightLog"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RawSignal:
    """One signal as read: its own time stamps (s) and values (config units, scaled)."""

    name: str
    source: str
    t: Array
    values: Array


@dataclass(frozen=True)
class SourceInfo:
    """A topic or column of the file: name, type, message count and rate."""

    name: str
    type: str
    count: int
    rate_hz: float | None

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "type": self.type, "count": self.count, "rate_hz": self.rate_hz}


@dataclass(frozen=True)
class RawLog:
    """Everything a reader found: the four signals (those present) and what the file holds."""

    path: str
    format: str
    signals: dict[str, RawSignal]
    sources: tuple[SourceInfo, ...]
    notes: tuple[str, ...] = ()
    embedded_config: dict[str, Any] | None = None
    missing: dict[str, str] = field(default_factory=dict)  # signal -> why (partial reads)


@dataclass(frozen=True)
class FlightLog:
    """A conditioned log on one uniform grid: t (s), theta, q, delta, theta_r in rad and rad/s.

    ``conditioning`` records what was done (rates found, samples dropped, gaps filled).
    """

    path: str
    format: str
    t: Array
    theta: Array
    q: Array
    delta: Array
    theta_r: Array
    rate_hz: float
    config_name: str
    config_source: str
    conditioning: dict[str, Any] = field(default_factory=dict)
    sources: tuple[SourceInfo, ...] = ()

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    def window(self, i0: int, i1: int) -> FlightLog:
        """Samples i0 .. i1-1 as a new log."""
        from dataclasses import replace

        return replace(
            self,
            t=self.t[i0:i1],
            theta=self.theta[i0:i1],
            q=self.q[i0:i1],
            delta=self.delta[i0:i1],
            theta_r=self.theta_r[i0:i1],
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "file": self.path,
            "file_resolved": str(Path(self.path).resolve()),
            "format": self.format,
            "config": self.config_name,
            "config_source": self.config_source,
            "samples": self.n,
            "rate_hz": self.rate_hz,
            "window_s": [float(self.t[0]), float(self.t[-1])] if self.n else None,
            "duration_s": self.duration_s,
            "conditioning": self.conditioning,
        }
