"""PD gains from identified models: the paper's laws (19), (21)-(23), the Routh check (26)
and the margins of every gain set (Table 2); and the loop as it will run: sampled margins
(:mod:`~auvid.gains.sampled`), flown responses (:mod:`~auvid.gains.response`), the
recommendation (:mod:`~auvid.gains.recommend`), f0 auto (:mod:`~auvid.gains.autof0`),
robustness over the fit's uncertainty (:mod:`~auvid.gains.robustness`) and export to an
autopilot (:mod:`~auvid.gains.export`)."""

from auvid.gains.continuous import Margins, MarginTable, PlantMargins, margins
from auvid.gains.laws import (
    Proposition61,
    RobustDesign,
    RouthCheck,
    Verification,
    nominal_gains,
    robust_gains,
    routh_check,
)

__all__ = [
    "Proposition61",
    "RobustDesign",
    "RouthCheck",
    "Verification",
    "nominal_gains",
    "robust_gains",
    "routh_check",
    "Margins",
    "PlantMargins",
    "MarginTable",
    "margins",
]
