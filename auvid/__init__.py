"""auvid: pitch-axis identification and PD design for AUVs from their own flight logs.

The method is Petrich and Stilwell's: fit second- and third-order pitch models by simulating
the closed loop against the logged flight, quantify what the second-order model leaves out,
and design nominal and robust PD gains with their margins.

Public names are imported on first use, so ``auvid --help`` does not pay for scipy.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_WHERE = {
    "AuvidError": "auvid.errors",
    "SecondOrderModel": "auvid.models",
    "ThirdOrderModel": "auvid.models",
    "PhysicalModel": "auvid.models",
    "VehicleParameters": "auvid.models",
    "ErrorModel": "auvid.analysis.error_model",
    "Realization": "auvid.analysis.error_model",
    "error_model": "auvid.analysis.error_model",
    "realization": "auvid.analysis.error_model",
    "l2_norm": "auvid.analysis.l2",
    "l2_distance": "auvid.analysis.l2",
    "identifiability": "auvid.analysis.identifiability",
    "stability_analysis": "auvid.analysis.stability",
    "Gains": "auvid.design",
    "design": "auvid.design",
    "margins": "auvid.design",
    "nominal_gains": "auvid.design",
    "robust_gains": "auvid.design",
}

__all__ = ["__version__", *_WHERE]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'auvid' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
