"""The design report: one JSON document for a design (schema ``schema/design.schema.json``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from auvid.output import clean
from auvid.schemas import envelope

if TYPE_CHECKING:
    from auvid.pipeline import Design

__all__ = ["design_report", "UNITS"]

UNITS = {
    "Kp, gamma_p": "rad/rad",
    "Kd, gamma_d": "s",
    "Ki": "1/s",
    "*_deg": "deg",
    "*_hz": "Hz",
    "*_s": "s",
    "*_db": "dB",
    "*_pct": "% of the final value",
    "*_samples": "sample periods",
    "A33, dA33, pe, ze": "1/s",
    "A34, B31, dA34, dB31": "1/s^2",
    "num, den": "G3 (3): b1 1/s^2, b0 1/s^3; a2 1/s, a1 1/s^2, a0 1/s^3",
    "closed_loop_poles, closed_loop_poles_s": "[re, im], 1/s",
    "closed_loop_poles_z": "[re, im], z-plane",
    "peak_sensitivity, stable_share": "dimensionless",
}


def design_report(d: Design) -> dict[str, Any]:
    """Settings, models, gains, error model, L2, Table 2 and the third-order verification;
    the loop as it will run, its margins, the flown responses, the recommendation, the f0
    search and the robustness over the fit's uncertainty."""
    g3 = d.third_order
    body = {
        "model": d.models.to_dict(),
        "settings": d.settings.to_dict(),
        "second_order": d.second_order.to_dict(),
        "third_order": g3.to_dict() if g3 else None,
        "nominal": d.nominal.to_dict(),
        "robust": d.robust.to_dict() if d.robust else None,
        "given": d.given.to_dict() if d.given else None,
        "error_model": d.error_model.to_dict() if d.error_model else None,
        "l2": d.l2.to_dict() if d.l2 else None,
        "margins": d.margins.to_dict(),
        "verification": {g: v.to_dict() for g, v in d.verification.items()},
        "given_source": d.given_source,
        "given_anti_windup": d.given_anti_windup,
        "fit": d.fit.to_dict() if d.fit is not None else None,
        "loop": (
            {**d.loop.to_dict(), "sources": dict(d.loop_sources)}
            if d.loop is not None
            else {"rate_hz": None, "sources": dict(d.loop_sources)}
        ),
        "sampled_margins": {g: row.to_dict() for g, row in d.sampled.items()},
        "responses": {g: r.to_dict() for g, r in d.responses.items()},
        "recommended": d.recommendation.to_dict() if d.recommendation is not None else None,
        "f0_search": d.f0_search.to_dict() if d.f0_search is not None else None,
        "robustness": d.robustness.to_dict() if d.robustness is not None else None,
        "warnings": list(d.warnings),
        "units": UNITS,
    }
    return clean(envelope("design", body))
