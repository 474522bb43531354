"""What a log excites: the frequency band holding most of an input's power."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["excitation_band"]

Array = NDArray[np.float64]


def excitation_band(u: Array, rate_hz: float, share: float = 0.9) -> tuple[float, float] | None:
    """The band (Hz) holding the central ``share`` of the power of ``u`` about its mean
    (5 % to 95 % of the cumulative spectrum for 0.9); None for a constant or tiny input."""
    if u.size <= 16 or not np.ptp(u) > 0:
        return None
    spec = np.abs(np.fft.rfft(u - u.mean())) ** 2
    f = np.fft.rfftfreq(u.size, 1.0 / rate_hz)
    total = float(np.sum(spec[1:]))
    if not total > 0:
        return None
    c = np.cumsum(spec[1:]) / total
    lo = (1.0 - share) / 2.0
    i_lo = int(np.searchsorted(c, lo))
    i_hi = min(int(np.searchsorted(c, 1.0 - lo)), c.size - 1)
    return float(f[1 + i_lo]), float(f[1 + i_hi])
