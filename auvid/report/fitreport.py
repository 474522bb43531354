"""The fit report: one JSON document for a fit (schema ``schema/fit.schema.json``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from auvid.identify import CANCELLATION, REL_DELTA_SUFFICES, REL_DJ_NEGLIGIBLE, ModelFit
from auvid.models import ThirdOrderModel
from auvid.output import clean, complex_pairs
from auvid.schemas import envelope

if TYPE_CHECKING:
    from auvid.pipeline import FitRun

__all__ = ["fit_report", "UNITS"]

UNITS = {
    "J": "deg",
    "rms": {"theta": "deg", "q": "deg/s", "delta": "deg"},
    "coefficients": "paper's units (same in deg and rad)",
}


def _trim_value(m: ModelFit) -> float | list[float] | None:
    """One number for one log, a list for several, None when the trim was not estimated."""
    if m.trim_deg is None:
        return None
    return m.trim_deg[0] if len(m.trim_deg) == 1 else list(m.trim_deg)


def _model_block(m: ModelFit) -> dict[str, Any]:
    return {
        **m.model.to_dict(),
        "J": m.J,
        "rms": m.rms_dict(),
        "trim_deg": _trim_value(m),
        "initial_states": [list(x) for x in m.initial_states],
        "uncertainty": {
            "stderr": m.stderr_dict(),
            "covariance": [list(row) for row in m.covariance] if m.covariance else None,
            "parameters": list(m.param_names),
            "method": m.uncertainty_method,
        },
        "search": {"nfev": m.nfev, "converged": m.converged, "start_costs": list(m.start_costs)},
    }


def fit_report(run: FitRun) -> dict[str, Any]:
    """Both models (Table 1), the error model, L2, verdict, flags, validation, the logs and
    config they came from, the thresholds, units and timing."""
    r = run.result
    g3 = r.third.model
    assert isinstance(g3, ThirdOrderModel)
    third = _model_block(r.third)
    third["poles"] = complex_pairs(g3.poles())
    third["zeros"] = complex_pairs(g3.zeros())
    third["realization"] = r.realization.to_dict() if r.realization else None
    body = {
        "second_order": _model_block(r.second),
        "third_order": third,
        "error_model": r.error_model.to_dict() if r.error_model else None,
        "l2": {**r.l2.to_dict(), "band": r.band_l2.to_dict() if r.band_l2 else None},
        "verdict": r.verdict,
        "flags": [f.message for f in r.flags],
        "flag_details": [f.to_dict() for f in r.flags],
        "validation": r.validation.to_dict() if r.validation else None,
        "tau_s": r.tau_s,
        "explained": r.explained,
        "noise_floor": r.noise_floor,
        "log": {**run.log.to_dict(), "sources": [s.to_dict() for s in run.log.sources]},
        "logs": [lg.to_dict() for lg in run.logs],
        "controller": run.config.controller.to_dict(),
        "config": run.config.to_dict(),
        "thresholds": {
            "rel_delta_suffices": REL_DELTA_SUFFICES,
            "rel_dJ_negligible": REL_DJ_NEGLIGIBLE,
            "cancellation": CANCELLATION,
        },
        "units": UNITS,
        "timing": run.timing.to_dict(),
    }
    return clean(envelope("fit", body))
