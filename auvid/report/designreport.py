"""The design report: one JSON document for a design (schema ``schema/design.schema.json``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from auvid.output import clean
from auvid.report.schemas import envelope

if TYPE_CHECKING:
    from auvid.pipeline import Design

__all__ = ["design_report"]


def design_report(d: Design) -> dict[str, Any]:
    """Settings, models, gains, error model, L2, Table 2 and the third-order verification."""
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
        "warnings": list(d.warnings),
    }
    return clean(envelope("design", body))
