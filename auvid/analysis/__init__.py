"""Analysis of identified models: error model, L2 distance, identifiability, stability."""

from auvid.analysis.decomposition import ErrorModel, Realization, error_model, realization
from auvid.analysis.l2 import L2Distance, l2_distance, l2_norm, l2_report
from auvid.analysis.markov import Identifiability, identifiability
from auvid.analysis.stability import StabilityAnalysis, critical_a32, stability_analysis

__all__ = [
    "ErrorModel",
    "Realization",
    "error_model",
    "realization",
    "Identifiability",
    "identifiability",
    "L2Distance",
    "l2_distance",
    "l2_norm",
    "l2_report",
    "StabilityAnalysis",
    "critical_a32",
    "stability_analysis",
]
