"""Starting estimates for the searches: equation-error least squares on integrated signals,
and third-order candidates built from the second-order optimum with an extra mode."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from auvid.logs.flightlog import FlightLog

__all__ = ["equation_error_second", "equation_error_third", "third_from_second"]

Array = NDArray[np.float64]


def _cumtrapz(v: Array, t: Array) -> Array:
    """Running trapezoidal integral from t[0] (numpy: scipy.integrate costs 0.2 s to import)."""
    out = np.zeros_like(v)
    np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t), out=out[1:])
    return out


def _integrals(log: FlightLog, n: int) -> dict[str, Array]:
    t = log.t[:n]
    out: dict[str, Array] = {}
    for name in ("theta", "q", "delta"):
        i1 = _cumtrapz(getattr(log, name)[:n], t)
        out[name + "1"] = i1
        out[name + "2"] = _cumtrapz(i1, t)
    out["t"] = t - t[0]
    return out


def equation_error_second(log: FlightLog, n: int) -> Array:
    """q - q(0) = A33 int q + A34 int theta + B31 int delta, by least squares."""
    I = _integrals(log, n)
    M = np.column_stack([I["q1"], I["theta1"], I["delta1"], np.ones(n)])
    c, *_ = np.linalg.lstsq(M, log.q[:n], rcond=None)
    return np.asarray(c[:3], dtype=float)


def equation_error_third(log: FlightLog, n: int) -> Array:
    """q + a2 int q + a1 iint q + a0 iint theta = b1 int delta + b0 iint delta + c0 + c1 t."""
    I = _integrals(log, n)
    M = np.column_stack(
        [-I["q1"], -I["q2"], -I["theta2"], I["delta1"], I["delta2"], np.ones(n), I["t"]]
    )
    c, *_ = np.linalg.lstsq(M, log.q[:n], rcond=None)
    a2, a1, a0, b1, b0 = c[:5]
    return np.array([b1, b0, a2, a1, a0], dtype=float)


def third_from_second(g0: Array, pe: float) -> Array:
    """G0 (s - ze)/(s - pe) (pe/ze) with ze = 2 pe: G0's DC gain, a mode at pe."""
    A33, A34, B31 = g0
    ze = 2.0 * pe
    b1 = B31 * pe / ze
    den = np.polymul([1.0, -A33, -A34], [1.0, -pe])
    return np.array([b1, -b1 * ze, den[1], den[2], den[3]])
