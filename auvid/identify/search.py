"""Multi-start Nelder-Mead (Lagarias et al., as the paper uses) on a cost of a parameter
vector: every start explored coarsely, the best polished, then probed along every axis."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["SearchResult", "nelder_mead", "multistart", "probe"]

Array = NDArray[np.float64]
Objective = Callable[[Array], float]


@dataclass(frozen=True)
class SearchResult:
    """The best point and its cost, whether the last local search converged, and the cost
    each start reached in the coarse phase (inf for a start that was unusable)."""

    x: Array
    fun: float
    converged: bool
    start_costs: tuple[float, ...]


def nelder_mead(
    f: Objective,
    x0: Array,
    maxfev: int,
    adaptive: bool,
    xatol: float,
    fatol: float,
    step: float = 0.05,
) -> Any:
    """scipy's Nelder-Mead from a simplex that moves each coordinate by ``step`` (relative;
    absolute 0.00025 for a zero coordinate, as scipy does)."""
    from scipy.optimize import minimize

    x0 = np.asarray(x0, float)
    simplex = np.tile(x0, (x0.size + 1, 1))
    for k in range(x0.size):
        simplex[k + 1, k] = x0[k] * (1 + step) if x0[k] != 0 else 0.00025
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return minimize(
            f,
            x0,
            method="Nelder-Mead",
            options={
                "xatol": xatol,
                "fatol": fatol,
                "maxfev": maxfev,
                "adaptive": adaptive,
                "initial_simplex": simplex,
            },
        )


def multistart(f: Objective, starts: list[Array], adaptive: bool, maxfev: int) -> SearchResult:
    """Every start is explored coarsely; the best is polished, then probed along every axis
    (a simplex can stall on a ridge), an improvement there restarting Nelder-Mead from it."""
    coarse = []
    for x0 in starts:
        x0 = np.asarray(x0, float)
        if not math.isfinite(f(x0)):
            coarse.append((x0, math.inf))
            continue
        r = nelder_mead(f, x0, maxfev // 6, adaptive, 1e-2, 1e-3)
        coarse.append((np.asarray(r.x, float), float(r.fun)))
    best_x, best_f = min(coarse, key=lambda c: c[1])
    ok = False
    if math.isfinite(best_f):
        # Polish from a smaller simplex (the coarse optimum is close). A simplex can stall on a
        # ridge, so the optimum is then probed along every axis; any improvement found there
        # restarts Nelder-Mead from it (cheaper than a blind restart, which costs ~200 calls).
        for i in range(4):
            r = nelder_mead(f, best_x, maxfev, adaptive, 1e-5, 1e-8, 0.02 if i == 0 else 0.005)
            if float(r.fun) <= best_f:
                best_x, best_f = np.asarray(r.x, float), float(r.fun)
            ok = bool(r.success)
            better = probe(f, best_x, best_f)
            if better is None:
                break
            best_x, best_f = better
    return SearchResult(best_x, best_f, ok, tuple(c[1] for c in coarse))


def probe(f: Objective, x: Array, fx: float, rel: float = 1e-3) -> tuple[Array, float] | None:
    """A better point among x +- rel |x_k| e_k, or None when x is optimal along every axis."""
    tol = 1e-10 * max(1.0, abs(fx))
    for k in range(x.size):
        step = rel * max(abs(x[k]), 1e-3)
        for sgn in (1.0, -1.0):
            y = x.copy()
            y[k] += sgn * step
            fy = f(y)
            if fy < fx - tol:
                return y, fy
    return None
