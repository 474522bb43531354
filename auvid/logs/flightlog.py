"""The conditioned log: :class:`FlightLog`, on one uniform grid, in radians.

A reader's :class:`~auvid.logs.rawlog.RawLog` becomes one through :meth:`FlightLog.from_raw`
(the work is :mod:`auvid.logs.grid`); arrays through :meth:`FlightLog.from_arrays`. The
records it is made from are importable from here too, where they have always been.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from auvid.logs.grid import Conditioning, SignalConditioning, raw_from_arrays, to_grid
from auvid.logs.rawlog import RawLog, RawSignal, SourceInfo

if TYPE_CHECKING:
    from auvid.config import ConditioningConfig, LogConfig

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
class FlightLog:
    """A conditioned log on one uniform grid: t (s, from 0), theta, q, delta, theta_r in rad
    and rad/s. ``theta_r`` is None for a log without a commanded pitch (open loop).

    ``config`` is the log config it was read with (None for arrays given directly, which
    then need a controller to be fitted); ``config_source`` says which config that was.
    ``sources`` and ``about`` are what the reader listed of the file (for inspection).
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
    about: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_raw(cls, raw: RawLog, config: LogConfig, config_source: str) -> FlightLog:
        """A reader's log checked, in radians and on one uniform grid
        (:func:`auvid.logs.grid.to_grid`), carrying the config it was read with and which
        config that was."""
        grid = to_grid(raw, config)
        return cls(
            path=raw.path,
            format=raw.format,
            t=grid.t,
            theta=grid.signals["theta"],
            q=grid.signals["q"],
            delta=grid.signals["delta"],
            theta_r=grid.signals.get("theta_r"),
            rate_hz=grid.rate_hz,
            config=config,
            config_source=config_source,
            conditioning=grid.conditioning,
            sources=raw.sources,
            about=raw.about,
        )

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
        signals would be (theta, q interpolated; delta, theta_r held). The log carries no
        config: the arrays say nothing of the controller that flew."""
        raw, config = raw_from_arrays(
            t=t,
            signals={"theta": theta, "q": q, "delta": delta, "theta_r": theta_r},
            unit=unit,
            name=name,
            conditioning=conditioning,
        )
        return replace(cls.from_raw(raw, config, "arrays"), config=None)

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
