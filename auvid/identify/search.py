"""The searches of J over a parameter vector.

The default: Levenberg-Marquardt on the residuals of J (:func:`gauss_newton`), run from
several points in lockstep (:func:`gauss_newton_many`: every point takes the steps it would
take alone, while the points' finite-difference Jacobians and trial steps are each evaluated
as one batch, a trial with its own forward points once a run is under way), with successive
halving over the starts (:func:`multistart_gn`), which continues the better runs where they
stopped. Also the
paper's own: multi-start Nelder-Mead (Lagarias et al.), every start explored coarsely, the
best polished, then probed along every axis (:func:`multistart`)."""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.identify.differences import (
    JACOBIAN_VALUES,
    Differences,
    ResidualFn,
    difference,
    fd_jacobian,
    fd_jacobians,
    forward_points,
)

__all__ = [
    "SearchResult",
    "LocalFit",
    "nelder_mead",
    "multistart",
    "probe",
    "gauss_newton",
    "multistart_gn",
    "fd_jacobian",
    "fd_jacobians",
    "Differences",
    "gauss_newton_many",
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


@dataclass(frozen=True)
class LocalFit:
    """Where a local search ended: the point, J there, its residuals (channels x samples),
    whether it converged, and the iterations used. ``descent``: the search's own state there
    (its damping and curvature correction), from which :func:`_go_on` continues it."""

    x: Array
    fun: float
    residuals: Array
    converged: bool
    iterations: int
    descent: _Descent | None = field(default=None, repr=False, compare=False)


def cost_of(r: Array, weights: Array) -> float:
    """J = sum_c w_c rms_c from residuals (channels x samples)."""
    with np.errstate(all="ignore"):
        J = float(np.sqrt(np.einsum("ij,ij->i", r, r) / r.shape[1]) @ weights)
    return J if math.isfinite(J) else math.inf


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
    called with J after every iteration (progress; it changes nothing); run from several
    points in lockstep, once a round with the lowest J.
    """
    r = res([np.asarray(x0, dtype=float)], [0])[0] if r0 is None else r0
    return gauss_newton_many(
        res, weights, [x0], [r], max_iter, ftol, xtol, rel_step, on_iteration=on_iteration
    )[0]


class _Descent:
    """One point's Levenberg-Marquardt state (see :func:`gauss_newton`)."""

    def __init__(self, x: Array, r: Array, J: float, tag: int) -> None:
        self.x, self.r, self.J, self.tag = x, r, J, tag
        self.mu = 1e-3
        self.S = np.zeros((x.size, x.size))  # the secant correction of the Hessian
        self.prev: tuple[Array, Array] | None = None  # (step, gradient) of the last step
        self.use_secant = False  # which model predicted the last decrease better
        self.it = 0
        self.converged = False
        self.done = False
        self.g = self.H = self.Hgn = self.d = np.zeros(0)
        self.jac: Differences | None = None  # the differences at x, once evaluated
        self.accepted = False  # whether its last trial step was accepted

    def model(self, diffs: Differences, weights: Array) -> None:
        """Gradient and model Hessian at x from the residuals' differences."""
        P = self.x.size
        M = diffs.products()  # per channel: [dr/dx, r] inner products
        n = self.r.shape[1]
        ss = np.maximum(M[:, P, P], 1e-300)
        a = weights / np.sqrt(n * ss)  # J = sum_c w_c sqrt(ss_c / n): dJ = sum a_c r_c . dr_c
        G = M[:, :P, P]  # r_c . dr_c/dp
        g = a @ G  # = grad J
        H0 = np.einsum("c,ckl->kl", a, M[:, :P, :P])
        Hgn = H0 - np.einsum("c,ck,cl->kl", a / ss, G, G)
        S = self.S
        if self.prev is not None:
            step, g_old = self.prev
            y = g - g_old
            sts = float(step @ step)
            if sts > 0:
                # size the correction to the curvature seen along the step (NL2SOL), then
                # update it so that (Hgn + S) step = y
                sSs = float(step @ S @ step)
                if sSs > 0:
                    S = S * min(1.0, abs(float(step @ (y - Hgn @ step))) / sSs)
                e = y - (Hgn + S) @ step
                S = (
                    S
                    + (np.outer(e, step) + np.outer(step, e)) / sts
                    - (float(e @ step) / sts**2) * np.outer(step, step)
                )
        self.S = S
        self.g, self.Hgn = g, Hgn
        self.H = Hgn + S if self.use_secant else Hgn
        d = np.diag(H0).copy()
        d[d <= 0] = 1.0
        self.d = d

    def step(self) -> Array | None:
        """The damped step at the current damping (raised until it is a descent direction);
        None when the damping has run out."""
        while self.mu < 1e10:
            try:
                dx = np.linalg.solve(self.H + self.mu * np.diag(self.d), -self.g)
            except np.linalg.LinAlgError:
                self.mu *= 10.0
                continue
            if not float(self.g @ dx) < 0:  # not a descent direction: damp more
                self.mu *= 4.0
                continue
            return np.asarray(dx, dtype=float)
        return None

    def reject(self, dx: Array, Jn: float) -> None:
        """Raise the damping after the step ``dx`` raised J to ``Jn`` (inf: unusable): as a
        trust region shrinks (More, 1978), to shorten the step to where a quadratic through
        J, its slope along the step and Jn has its minimum, between 0.1 and 0.5 of the step
        (0.1 when Jn is not finite); and at least 4 times. Raising it 4 times a try alone, a
        start whose Gauss-Newton step overshoots took up to 7 tries (a batch each) to damp
        it enough, since a damping below the Hessian's smallest scaled eigenvalues hardly
        shortens the step."""
        slope = float(self.g @ dx)
        t = 0.1
        curvature = Jn - self.J - slope
        if math.isfinite(Jn) and curvature > 0:
            t = min(0.5, max(0.1, -slope / (2.0 * curvature)))
        mu = _damping_for(self.H, self.d, self.g, self.mu, t)
        self.mu = max(4.0 * self.mu, mu if mu is not None else 0.0)
        self.accepted = False

    def accept(self, dx: Array, rn: Array, Jn: float, ftol: float, xtol: float) -> None:
        J, x, g, Hgn = self.J, self.x, self.g, self.Hgn
        small = abs(J - Jn) <= ftol * max(J, 1e-300) or np.all(
            np.abs(dx) <= xtol * np.maximum(np.abs(x), 1e-3)
        )
        # which model foresaw this decrease better steers the next step
        pred_gn = -float(g @ dx + 0.5 * dx @ Hgn @ dx)
        pred_sec = -float(g @ dx + 0.5 * dx @ (Hgn + self.S) @ dx)
        self.use_secant = abs(pred_sec - (J - Jn)) < abs(pred_gn - (J - Jn))
        self.prev = (dx, g)
        self.x, self.r, self.J = x + dx, rn, Jn
        self.mu = max(self.mu / 3.0, 1e-12)
        self.converged = bool(small)
        self.accepted = True


def _damping_for(H: Array, d: Array, g: Array, mu: float, t: float) -> float | None:
    """The damping m > ``mu`` whose step -(H + m diag(d))^-1 g is ``t`` (< 1) times as long as
    the step at ``mu``, in the scaled norm |diag(d)^(1/2) dx|; None where H + mu diag(d) is
    not positive definite (the length is then not monotonic in the damping) or the numbers
    are not finite. From the eigenvalues of the scaled H, by Newton's method on 1/length
    (More and Sorensen, 1983: it approaches the root from below without overshooting)."""
    with np.errstate(all="ignore"):
        try:
            s = 1.0 / np.sqrt(d)
            lam, Q = np.linalg.eigh(H * s[:, None] * s[None, :])
            if not lam[0] + mu > 0:
                return None
            b2 = (Q.T @ (g * s)) ** 2
            target = t * float(np.sqrt(np.sum(b2 / (lam + mu) ** 2)))
            if not 0 < target < math.inf:
                return None
            m = mu
            for _ in range(50):
                e = lam + m
                length = float(np.sqrt(np.sum(b2 / e**2)))
                if abs(length - target) <= 1e-3 * target:
                    break
                slope = float(np.sum(b2 / e**3)) / length**3  # d(1/length)/dm
                m += (1.0 / target - 1.0 / length) / slope
        except (np.linalg.LinAlgError, ArithmeticError):
            return None
    return m if math.isfinite(m) and m > mu else None


def gauss_newton_many(
    res: ResidualFn,
    weights: Array,
    x0s: list[Array],
    r0s: list[Array | None],
    max_iter: int = 30,
    ftol: float = 1e-10,
    xtol: float = 1e-9,
    rel_step: float = 1e-7,
    merge: bool = False,
    on_iteration: Callable[[float], None] | None = None,
    resume: list[_Descent] | None = None,
    ahead: bool = True,
) -> list[LocalFit | None]:
    """:func:`gauss_newton` from each of ``x0s`` (with residuals ``r0s`` there), in lockstep:
    every point takes the same steps it would take alone, but the points' Jacobians are
    evaluated as one batch, and so are their trial steps. ``merge``: a point that comes
    within 1e-3 (relative) of a better one is stopped there, the two being one descent.
    ``resume``: descents to continue for up to ``max_iter`` more iterations, instead of new
    ones from ``x0s`` and ``r0s`` (see :func:`_go_on`). ``ahead``: evaluate differences
    ahead (see :func:`_trials`); not worth it where a batch costs what its candidates do
    alone (a saturating loop)."""
    runs: list[_Descent | None] = []
    if resume is not None:
        runs += resume
    else:
        for tag, (x0, r0) in enumerate(zip(x0s, r0s, strict=True)):
            x = np.asarray(x0, dtype=float).copy()
            J = cost_of(r0, weights) if r0 is not None and np.all(np.isfinite(r0)) else math.inf
            runs.append(_Descent(x, r0, J, tag) if r0 is not None and math.isfinite(J) else None)
    live = [d for d in runs if d is not None]
    limit = {id(d): d.it + max_iter for d in live}
    while True:
        active = [d for d in live if not d.done and d.it < limit[id(d)]]
        if merge:
            active = [d for d in active if not _merged(d, live)]
        if not active:
            break
        for d in active:
            d.it += 1
        # the differences at each point are kept (for the next iteration, if the point does
        # not move, and for the covariance, if it ends there) while they fit the budget; an
        # hour-long log's are formed one at a time and let go once used
        keep = sum((d.x.size + 1) * d.r.size for d in active) <= JACOBIAN_VALUES
        pending = []
        need = [d for d in active if d.jac is None]
        jacs = fd_jacobians(
            res, [d.x for d in need], [d.r for d in need], rel_step, [d.tag for d in need]
        )
        ready = [(d, d.jac) for d in active if d.jac is not None]
        diffs: Differences | None = None
        for d, diffs in itertools.chain(ready, zip(need, jacs, strict=True)):
            if diffs is None:
                d.done = True
                continue
            d.model(diffs, weights)
            d.jac = diffs if keep else None
            pending.append(d)
        del ready, diffs
        while pending:
            pending = _trials(res, weights, pending, limit, ftol, xtol, rel_step, ahead)
        if on_iteration is not None:  # once a round: the points move together
            on_iteration(min(d.J for d in active))
    return [None if d is None else LocalFit(d.x, d.J, d.r, d.converged, d.it, d) for d in runs]


def _trials(
    res: ResidualFn,
    weights: Array,
    pending: list[_Descent],
    limit: dict[int, int],
    ftol: float,
    xtol: float,
    rel_step: float,
    ahead: bool = True,
) -> list[_Descent]:
    """One trial step of each of ``pending``, evaluated as one batch; the descents whose
    step was rejected (their damping raised) are returned to try again.

    A descent that is under way (its last step was accepted) and has another iteration to
    go has its trial point's forward points evaluated in the same batch: such a step is
    nearly always accepted, and then the next iteration's differences are already there
    (the same ones, from the same points), a batch of evaluations fewer per iteration. A
    rejected step wastes them, so a retry is not evaluated ahead, nor a start's first
    iteration (the last of its round in a successive halving)."""
    plans: list[tuple[_Descent, Array, Array | None]] = []  # descent, step, forward steps
    points: list[Array] = []
    tags: list[int] = []
    room = JACOBIAN_VALUES
    for d in pending:
        dx = d.step()
        if dx is None:  # no decrease in any direction tried: a minimum to rounding
            d.converged = d.done = True
            continue
        y = d.x + dx
        st = None
        values = (y.size + 1) * d.r.size
        if ahead and d.accepted and d.it < limit[id(d)] and values <= room:
            room -= values
            st, forward = forward_points(y, rel_step)
        points += [y] + ([] if st is None else forward)
        tags += [d.tag] * (1 if st is None else 1 + y.size)
        plans.append((d, dx, st))
    out = res(points, tags) if points else []
    again = []
    at = 0
    for d, dx, st in plans:
        rn = out[at]
        fwd = out[at + 1 : at + 1 + (0 if st is None else dx.size)]
        at += 1 + len(fwd)
        Jn = cost_of(rn, weights) if rn is not None else math.inf
        if Jn < d.J:
            assert rn is not None
            d.accept(dx, rn, Jn, ftol, xtol)
            d.jac = None if st is None else difference(res, d.x, rn, st, fwd, d.tag)
            d.done = d.converged
        else:
            d.reject(dx, Jn)
            again.append(d)
    return again


def _merged(d: _Descent, runs: list[_Descent]) -> bool:
    """Whether ``d`` has come within 1e-3 (relative) of a run with a lower J."""
    return any(
        o is not d and o.J < d.J and np.linalg.norm(d.x - o.x) <= 1e-3 * np.linalg.norm(o.x)
        for o in runs
    )


def _go_on(
    res: ResidualFn,
    weights: Array,
    fits: list[LocalFit],
    max_iter: int,
    merge: bool = False,
    on_iteration: Callable[[float], None] | None = None,
    ahead: bool = True,
) -> list[LocalFit]:
    """Each of ``fits`` continued for up to ``max_iter`` iterations, in lockstep; a
    converged one (or one that cannot go on) as it was. A fit that carries its descent goes
    on with it, as if it had never stopped: the damping it had reached (a start that needed
    heavy damping would otherwise have to find it again, step by rejected step) and its
    curvature correction."""
    going = [f for f in fits if not f.converged]
    runs: list[_Descent] = []
    for tag, f in enumerate(going):
        d = f.descent
        if d is None or d.done:
            d = _Descent(np.array(f.x, dtype=float), f.residuals, f.fun, tag)
        d.tag = tag
        runs.append(d)
    more = gauss_newton_many(
        res,
        weights,
        [],
        [],
        max_iter,
        merge=merge,
        on_iteration=on_iteration,
        resume=runs,
        ahead=ahead,
    )
    after = dict(zip(map(id, going), more, strict=True))
    return [f if f.converged else (after[id(f)] or f) for f in fits]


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
    ahead: bool = True,
) -> tuple[LocalFit | None, tuple[float, ...]]:
    """Successive halving over the starts: one Gauss-Newton iteration from every start, one
    more for the better half, then the ``polish`` best distinct ones continued to
    convergence. Returns the best fit (None when no start was usable) and the cost each start
    reached in the first round (inf: unusable). ``on_iteration``: see :func:`gauss_newton`;
    ``ahead``: see :func:`gauss_newton_many`."""
    it = on_iteration
    r0s = res([np.asarray(x0, dtype=float) for x0 in starts], list(range(len(starts))))
    first = gauss_newton_many(res, weights, starts, r0s, 1, on_iteration=it)
    start_costs = tuple(f.fun if f is not None else math.inf for f in first)
    alive = [f for f in first if f is not None]
    half = _distinct(alive, max(polish, -(-len(alive) // 2)))
    del first, alive, r0s  # the residuals of the starts left behind (an hour's log: 9 MB each)
    second = _go_on(res, weights, half, 1, on_iteration=it, ahead=ahead)
    chosen = _distinct(second, polish)
    del half, second
    finals = _go_on(res, weights, chosen, max_iter, merge=True, on_iteration=it, ahead=ahead)
    best = min(finals, key=lambda f: f.fun) if finals else None
    return best, start_costs
