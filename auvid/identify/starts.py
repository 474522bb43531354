"""Starting points for the searches: equation-error estimates (made stable when they are
not), and placements that cover the modes a log may hide.

Second order: the equation-error estimate, a well-damped mode at the scale it suggests, a
slow lightly damped mode at the low edge of the excited band, a fast one at its high edge,
and the fin's sign reversed. Third order, from the second-order optimum G0 (its poles at
scale w0): an extra real mode a decade slower and faster (0.1, 0.3, 1.5, 3, 10 w0), a
lightly damped pair slower and faster than G0 beside a real pole at w0, and the
equation-error estimate (made stable).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from auvid.logs.flightlog import FlightLog

__all__ = [
    "equation_error_second",
    "equation_error_third",
    "third_from_second",
    "stable_second",
    "stable_third",
    "second_order_starts",
    "third_order_starts",
    "random_starts",
    "THIRD_ORDER_MODES",
]

Array = NDArray[np.float64]
THIRD_ORDER_MODES = (0.1, 0.3, 1.5, 3.0, 10.0)  # extra real mode, in units of G0's scale
LIGHT_DAMPING = 0.15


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
    """q - q(0) = A33 int q + A34 int theta + B31 int delta + c1 t, by least squares: a fin
    trim offset adds B31 trim t (without the ramp, a trim of 1 deg took B31 to about 0)."""
    I = _integrals(log, n)
    M = np.column_stack([I["q1"], I["theta1"], I["delta1"], np.ones(n), I["t"]])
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


def _stable_poly(den: Array, floor: float) -> Array:
    """The monic polynomial with the roots of ``den`` reflected into the left half plane
    (and moved off the imaginary axis by ``floor``)."""
    roots = np.roots(den)
    roots = np.where(
        roots.real > -floor, -np.maximum(np.abs(roots.real), floor) + 1j * roots.imag, roots
    )
    return np.real(np.poly(roots))


def stable_second(p: Array, floor: float = 1e-3) -> Array:
    """(A33, A34, B31) with unstable poles reflected: the search starts from a stable model."""
    A33, A34, B31 = p
    den = _stable_poly(np.array([1.0, -A33, -A34]), floor)
    return np.array([-den[1], -den[2], B31])


def stable_third(p: Array, floor: float = 1e-3) -> Array:
    """(b1, b0, a2, a1, a0) with unstable poles and a right-half-plane zero reflected (a
    pitch model's zero is in the left half plane; a start with it on the right rarely flies
    the logged loop stably)."""
    b1, b0, *a = p
    den = _stable_poly(np.array([1.0, *a]), floor)
    if b1 != 0 and -b0 / b1 > 0:
        b0 = -b0
    return np.array([b1, b0, den[1], den[2], den[3]])


def _second_from_mode(w: float, zeta: float, B31: float) -> Array:
    return np.array([-2.0 * zeta * w, -(w**2), B31])


def second_order_starts(ee: Array, band_hz: tuple[float, float] | None) -> list[Array]:
    """Distinct starts for (A33, A34, B31); the fin's high-frequency effect B31 is the
    equation-error estimate's in each (it is the best-determined number in any log)."""
    B31 = ee[2] if ee[2] != 0 else -1.0
    poles = np.roots([1.0, -ee[0], -ee[1]])
    w_ee = float(np.sqrt(np.prod(np.maximum(np.abs(poles), 1e-6))))
    lo, hi = band_hz if band_hz is not None else (0.02, 0.5)
    w_lo = 2 * math.pi * max(lo, 1e-3)
    w_hi = 2 * math.pi * max(hi, 2 * lo, 1e-3)
    w_mid = min(max(w_ee, w_lo), w_hi)
    return [
        stable_second(ee),
        _second_from_mode(w_mid, 0.7, B31),
        _second_from_mode(w_lo, LIGHT_DAMPING, B31),
        _second_from_mode(w_hi, 0.7, B31),
        # the fin's sign opposite to what the log suggests: with a wrong sign in the config
        # only such a model flies the logged loop stably, and the fit then says so
        _second_from_mode(w_mid, 0.7, -B31),
    ]


def third_from_second(g0: Array, pe: float) -> Array:
    """G0 (s - ze)/(s - pe) (pe/ze) with ze = 2 pe: G0's DC gain, a mode at pe."""
    A33, A34, B31 = g0
    ze = 2.0 * pe
    b1 = B31 * pe / ze
    den = np.polymul([1.0, -A33, -A34], [1.0, -pe])
    return np.array([b1, -b1 * ze, den[1], den[2], den[3]])


def _third_with_pair(g0: Array, w_pair: float, zeta: float, w_real: float) -> Array:
    """A lightly damped pair at ``w_pair`` and a real pole at ``w_real``; the fin's
    high-frequency effect b1 = B31 and the DC gain of G0 (when it has one)."""
    A33, A34, B31 = g0
    den = np.polymul([1.0, 2.0 * zeta * w_pair, w_pair**2], [1.0, w_real])
    dc0 = B31 / -A34 if abs(A34) > 1e-9 * max(1.0, A33**2) else None
    b0 = den[3] * dc0 if dc0 is not None else B31 * w_real
    return np.array([B31, b0, den[1], den[2], den[3]])


def third_order_starts(g0: Array, ee3: Array) -> list[Array]:
    """Starts for (b1, b0, a2, a1, a0) around the second-order optimum ``g0``."""
    poles = np.roots([1.0, -g0[0], -g0[1]])
    w0 = float(np.sqrt(np.prod(np.maximum(np.abs(poles), 1e-6))))
    out = [third_from_second(g0, -k * w0) for k in THIRD_ORDER_MODES]
    out.append(_third_with_pair(g0, 0.2 * w0, LIGHT_DAMPING, w0))
    out.append(_third_with_pair(g0, 3.0 * w0, LIGHT_DAMPING, w0))
    out.append(stable_third(ee3))
    return out


def random_starts(base: list[Array], k: int, seed: int = 0) -> list[Array]:
    """``k`` more starts: the base ones with every coefficient scaled by a log-uniform factor
    in [1/3, 3] (signs kept), reproducibly."""
    if k <= 0:
        return []
    rng = np.random.default_rng(seed)
    out = []
    for i in range(k):
        b = base[i % len(base)]
        out.append(b * np.exp(rng.uniform(-math.log(3), math.log(3), b.size)))
    return out
