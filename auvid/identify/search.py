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

__all__ = [
    "SearchResult",
    "LocalFit",
    "nelder_mead",
    "multistart",
    "probe",
    "gauss_newton",
    "multistart_gn",
    "fd_jacobian",
    "cost_of",
]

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


ResidualFn = Callable[[Array], "Array | None"]


@dataclass(frozen=True)
class LocalFit:
    """Where a local search ended: the point, J there, its residuals (channels x samples),
    whether it converged, and the iterations used."""

    x: Array
    fun: float
    residuals: Array
    converged: bool
    iterations: int


def cost_of(r: Array, weights: Array) -> float:
    """J = sum_c w_c rms_c from residuals (channels x samples)."""
    with np.errstate(all="ignore"):
        J = float(np.sqrt(np.einsum("ij,ij->i", r, r) / r.shape[1]) @ weights)
    return J if math.isfinite(J) else math.inf


def fd_jacobian(res: ResidualFn, x: Array, r: Array, rel: float) -> Array | None:
    """d r / d x by forward differences (backward where the forward point is unusable),
    shape (parameters, channels, samples)."""
    jac = np.empty((x.size, *r.shape))
    for k in range(x.size):
        step = rel * max(abs(x[k]), 1e-3)
        for sgn in (1.0, -1.0):
            y = x.copy()
            y[k] += sgn * step
            ry = res(y)
            if ry is not None and np.all(np.isfinite(ry)):
                np.subtract(ry, r, out=jac[k])
                jac[k] /= sgn * step
                break
        else:
            return None
    return jac


def gauss_newton(
    res: ResidualFn,
    weights: Array,
    x0: Array,
    max_iter: int = 30,
    ftol: float = 1e-10,
    xtol: float = 1e-9,
    rel_step: float = 1e-7,
    r0: Array | None = None,
    on_iteration: Callable[[float], None] | None = None,
) -> LocalFit | None:
    """Levenberg-Marquardt on J = sum_c w_c rms_c itself (not on a sum of squares).

    The gradient is exactly grad J (from the residual Jacobian by forward differences). The
    model Hessian is the Gauss-Newton one of J, sum_c a_c Jc' (I - r_c r_c' / ss_c) Jc (it keeps
    the square root's curvature, since the channels trade off at the optimum), plus a
    correction for what Gauss-Newton leaves out when the residuals are large (a model that
    cannot explain the log), updated from successive gradients by the symmetric secant rule as
    NL2SOL does. Steps are accepted only when J decreases; the damping grows on a rejected step
    and shrinks on an accepted one. None when the start is unusable. ``on_iteration`` is
    called with J after every iteration (progress; it changes nothing).
    """
    x = np.asarray(x0, dtype=float).copy()
    r = res(x) if r0 is None else r0
    if r is None or not np.all(np.isfinite(r)):
        return None
    J = cost_of(r, weights)
    if not math.isfinite(J):
        return None
    n = r.shape[1]
    mu = 1e-3
    converged = False
    S = np.zeros((x.size, x.size))  # the secant correction of the Hessian
    prev: tuple[Array, Array] | None = None  # (step, gradient) of the last accepted step
    use_secant = False  # which model predicted the last decrease better
    it = 0
    while it < max_iter:
        it += 1
        jac = fd_jacobian(res, x, r, rel_step)
        if jac is None:
            break
        ss = np.maximum(np.einsum("ij,ij->i", r, r), 1e-300)
        a = weights / np.sqrt(n * ss)  # J = sum_c w_c sqrt(ss_c / n): dJ = sum a_c r_c . dr_c
        G = np.stack([jac[:, c, :] @ r[c] for c in range(r.shape[0])])  # r_c . dr_c/dp
        g = a @ G  # = grad J
        Js = (jac * np.sqrt(a)[None, :, None]).reshape(x.size, -1)
        H0 = Js @ Js.T
        Hgn = H0 - np.einsum("c,ck,cl->kl", a / ss, G, G)
        if prev is not None:
            step, g_old = prev
            y = g - g_old
            sts = float(step @ step)
            if sts > 0:
                # size the correction to the curvature seen along the step (NL2SOL), then
                # update it so that (Hgn + S) step = y
                sSs = float(step @ S @ step)
                if sSs > 0:
                    S *= min(1.0, abs(float(step @ (y - Hgn @ step))) / sSs)
                e = y - (Hgn + S) @ step
                S = (
                    S
                    + (np.outer(e, step) + np.outer(step, e)) / sts
                    - (float(e @ step) / sts**2) * np.outer(step, step)
                )
        H = Hgn + S if use_secant else Hgn
        d = np.diag(H0).copy()
        d[d <= 0] = 1.0
        accepted = False
        while mu < 1e10:
            try:
                dx = np.linalg.solve(H + mu * np.diag(d), -g)
            except np.linalg.LinAlgError:
                mu *= 10.0
                continue
            if not float(g @ dx) < 0:  # not a descent direction: damp more
                mu *= 4.0
                continue
            xn = x + dx
            rn = res(xn)
            Jn = cost_of(rn, weights) if rn is not None else math.inf
            if Jn < J:
                small = abs(J - Jn) <= ftol * max(J, 1e-300) or np.all(
                    np.abs(dx) <= xtol * np.maximum(np.abs(x), 1e-3)
                )
                # which model foresaw this decrease better steers the next step
                pred_gn = -float(g @ dx + 0.5 * dx @ Hgn @ dx)
                pred_sec = -float(g @ dx + 0.5 * dx @ (Hgn + S) @ dx)
                use_secant = abs(pred_sec - (J - Jn)) < abs(pred_gn - (J - Jn))
                prev = (dx, g)
                x, r, J = xn, rn, Jn
                assert r is not None
                mu = max(mu / 3.0, 1e-12)
                accepted = True
                converged = bool(small)
                break
            mu *= 4.0
        if on_iteration is not None:
            on_iteration(J)
        if not accepted:
            converged = True  # no decrease in any direction tried: a minimum to within rounding
            break
        if converged:
            break
    return LocalFit(x, J, r, converged, it)


def _distinct(fits: list[LocalFit], k: int) -> list[LocalFit]:
    """The best ``k`` fits whose points differ (relative distance over 1e-3)."""
    chosen: list[LocalFit] = []
    for f in sorted(fits, key=lambda f: f.fun):
        if all(np.linalg.norm(f.x - c.x) > 1e-3 * np.linalg.norm(c.x) for c in chosen):
            chosen.append(f)
        if len(chosen) == k:
            break
    return chosen


def multistart_gn(
    res: ResidualFn,
    weights: Array,
    starts: list[Array],
    polish: int = 2,
    max_iter: int = 40,
    on_iteration: Callable[[float], None] | None = None,
) -> tuple[LocalFit | None, tuple[float, ...]]:
    """Successive halving over the starts: one Gauss-Newton iteration from every start, one
    more for the better half, then the ``polish`` best distinct ones continued to
    convergence. Returns the best fit (None when no start was usable) and the cost each start
    reached in the first round (inf: unusable). ``on_iteration``: see :func:`gauss_newton`."""
    it = on_iteration
    first = [gauss_newton(res, weights, x0, max_iter=1, on_iteration=it) for x0 in starts]
    start_costs = tuple(f.fun if f is not None else math.inf for f in first)
    alive = [f for f in first if f is not None]
    half = _distinct(alive, max(polish, -(-len(alive) // 2)))
    second = []
    for f in half:
        g = (
            f
            if f.converged
            else gauss_newton(res, weights, f.x, 1, r0=f.residuals, on_iteration=it)
        )
        second.append(g if g is not None else f)
    finals = []
    for c in _distinct(second, polish):
        done = (
            c
            if c.converged
            else gauss_newton(res, weights, c.x, max_iter, r0=c.residuals, on_iteration=it)
        )
        finals.append(done if done is not None else c)
    best = min(finals, key=lambda f: f.fun) if finals else None
    return best, start_costs
