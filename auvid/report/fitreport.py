"""The fit report: one JSON document for a fitted log (schema: schema/fit.schema.json)."""

from __future__ import annotations

from typing import Any

from auvid.config import LogConfig
from auvid.fit import CANCELLATION, REL_DELTA_SUFFICES, REL_DJ_NEGLIGIBLE, FitResult
from auvid.logs.flightlog import FlightLog
from auvid.report.jsonio import clean, envelope

__all__ = ["fit_report"]


def fit_report(
    log: FlightLog, config: LogConfig, result: FitResult, timing: dict[str, float]
) -> dict[str, Any]:
    body = result.to_dict()
    body["log"] = {**log.to_dict(), "sources": [s.to_dict() for s in log.sources]}
    body["controller"] = config.controller.to_dict()
    body["config"] = config.to_dict()
    body["thresholds"] = {
        "rel_delta_suffices": REL_DELTA_SUFFICES,
        "rel_dJ_negligible": REL_DJ_NEGLIGIBLE,
        "cancellation": CANCELLATION,
    }
    body["units"] = {
        "J": "deg",
        "rms": {"theta": "deg", "q": "deg/s", "delta": "deg"},
        "coefficients": "paper's units (same in deg and rad)",
    }
    body["timing"] = timing
    return clean(envelope("fit", body))
