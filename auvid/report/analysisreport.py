"""Reports of the analyses of a physical parameter set: identifiability and stability."""

from __future__ import annotations

from typing import Any

from auvid.analysis.markov import Identifiability
from auvid.analysis.stability import StabilityAnalysis
from auvid.models import VehicleParameters
from auvid.output import clean
from auvid.report.schemas import envelope

__all__ = ["identifiability_report", "stability_report"]


def identifiability_report(vehicle: str, results: list[Identifiability]) -> dict[str, Any]:
    return clean(
        envelope("identifiability", {"vehicle": vehicle, "results": [r.to_dict() for r in results]})
    )


def stability_report(
    vehicle: str, parameters: VehicleParameters, analysis: StabilityAnalysis
) -> dict[str, Any]:
    body = {"vehicle": vehicle, "vehicle_parameters": parameters.to_dict(), **analysis.to_dict()}
    return clean(envelope("stability", body))
