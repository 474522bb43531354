"""Small numeric helpers where numpy's own is slow for auvid's use.

``numpy.median`` checks for NaN through ``numpy.ma``, whose import costs about 8 ms of every
``auvid fit``, and takes about 100 us a call on a 9,000-sample log; the fit path takes a few
dozen medians of finite data.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["median"]


def median(x: ArrayLike) -> float:
    """The median of the values of ``x`` (finite; nan when there are none): the middle
    value, or the mean of the two middle ones, found by one partial sort."""
    a = np.asarray(x, dtype=float).ravel()
    n = a.size
    if n == 0:
        return float("nan")
    k = n // 2
    p = np.partition(a, k)
    if n % 2:
        return float(p[k])
    return 0.5 * (float(p[:k].max()) + float(p[k]))  # everything before k is <= p[k]
