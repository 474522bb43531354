"""The conditioning stage: a reader's :class:`RawLog` and its config in, a
:class:`FlightLog` on one uniform grid out.

The work (checks, units, gaps, the grid) is in :mod:`auvid.logs.grid`; this module is the
stage's entry point, standing above both the grid and the FlightLog it builds, so that
neither imports the other back.
"""

from __future__ import annotations

from typing import Any

from auvid.config import ConditioningConfig, LogConfig
from auvid.logs.flightlog import FlightLog
from auvid.logs.grid import MAX_FILLED_SHARE, MIN_SAMPLES, sample_rate, time_unit_hint
from auvid.logs.rawlog import RawLog

__all__ = [
    "condition",
    "condition_arrays",
    "sample_rate",
    "time_unit_hint",
    "MIN_SAMPLES",
    "MAX_FILLED_SHARE",
]


def condition(raw: RawLog, config: LogConfig, config_source: str) -> FlightLog:
    """Check, convert to radians and resample ``raw`` onto one uniform grid."""
    return FlightLog.from_raw(raw, config, config_source)


def condition_arrays(
    *,
    t: Any,
    signals: dict[str, Any],
    unit: str,
    name: str,
    conditioning: ConditioningConfig | None,
) -> FlightLog:
    """A FlightLog from arrays (see :meth:`FlightLog.from_arrays`); the result carries no
    config, since the arrays say nothing of the controller that flew."""
    return FlightLog.from_arrays(
        t=t,
        theta=signals.get("theta"),
        q=signals.get("q"),
        delta=signals.get("delta"),
        theta_r=signals.get("theta_r"),
        unit=unit,
        name=name,
        conditioning=conditioning,
    )
