"""Reports of the analyses of a physical parameter set: identifiability and stability."""

from __future__ import annotations

from typing import Any

from auvid.analysis.markov import Identifiability
from auvid.analysis.stability import StabilityAnalysis
from auvid.models import VehicleParameters
from auvid.output import clean
from auvid.schemas import envelope

__all__ = ["identifiability_report", "stability_report", "STABILITY_UNITS", "IDENTIFIABILITY_UNITS"]

STABILITY_UNITS = {
    "poles, truncated_poles, root_locus.poles": "[re, im], 1/s",
    "a32, a32_critical, root_locus.a32": "1/s^2",
    "*_ms": "m/s",
    "model": (
        "the coefficients of (1)/(2): a22, a33 in 1/s; a23 dimensionless; a32, a34 in 1/s^2; "
        "b21 in 1/s, b31 in 1/s^2"
    ),
    "vehicle_parameters": "SI, as the vehicle file gives them (kg, m, m^2, kg m^2, kg/m^3, m/s, N)",
}
IDENTIFIABILITY_UNITS = {
    "point": "the physical model's coefficients, as in a stability report's model",
    "singular_values": (
        "of the Jacobian with each column scaled by the parameter (relative changes; dimensionless)"
    ),
    "unidentifiable_directions": "unit vectors over parameters (dimensionless)",
}


def identifiability_report(vehicle: str, results: list[Identifiability]) -> dict[str, Any]:
    return clean(
        envelope(
            "identifiability",
            {
                "vehicle": vehicle,
                "results": [r.to_dict() for r in results],
                "units": IDENTIFIABILITY_UNITS,
            },
        )
    )


def stability_report(
    vehicle: str, parameters: VehicleParameters, analysis: StabilityAnalysis
) -> dict[str, Any]:
    body = {
        "vehicle": vehicle,
        "vehicle_parameters": parameters.to_dict(),
        **analysis.to_dict(),
        "units": STABILITY_UNITS,
    }
    return clean(envelope("stability", body))
