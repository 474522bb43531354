"""The pipeline as three calls: :func:`auvid.read_log`, :func:`fit` and :func:`design`.

The command line and batch runs call these; so does a notebook, with the same results.
"""

from auvid.pipeline.designrun import Design, design
from auvid.pipeline.fitrun import FitRun, Timing, fit

__all__ = ["FitRun", "Timing", "fit", "Design", "design"]
