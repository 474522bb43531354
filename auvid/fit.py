"""Identification by closed-loop simulation (paper section 7, equations (32)/(33), Figure 9).

A candidate model is flown, in simulation, by the logged commanded pitch theta_r through the
controller that flew; the simulated theta, q and delta are compared with the logged ones:

    J = theta_rms + tau q_rms + delta_rms      (degrees, deg/s; tau in s)

J is minimised with Nelder-Mead, first for the second-order model (A33, A34, B31), then for
the five canonical third-order coefficients, from several starts. Open-loop logs
(controller type "none") are simulated from the logged delta and J = theta_rms + tau q_rms.

Thresholds of the verdict (documented in the README too):
  * ``REL_DELTA_SUFFICES``: Delta(G0, G3) / ||G0|| at or below it -> second order suffices;
  * ``REL_DJ_NEGLIGIBLE``: (J2 - J3) / J2 below it -> the log cannot tell the models apart;
  * ``CANCELLATION``: |zero - nearest pole| / |pole| below it -> G3 has a near cancellation;
  * ``POOR_FIT``: a signal whose RMS error exceeds half its RMS is flagged (a wrong sign or
    unit in the config is the usual cause).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.analysis.error_model import ErrorModel, Realization, error_model, realization
from auvid.analysis.l2 import L2Distance, l2_report
from auvid.config import ControllerConfig
from auvid.errors import FitError, ModelError
from auvid.logs.flightlog import FlightLog
from auvid.models import (
    SecondOrderModel,
    StateSpaceMatrices,
    ThirdOrderModel,
    second_order_matrices,
    third_order_matrices,
)
from auvid.simulate import (
    Controller,
    closed_loop,
    sampled_loop,
    simulate_saturated,
    trim_input,
)

__all__ = [
    "CostFunction",
    "ModelFit",
    "FitResult",
    "fit_second_order",
    "fit_third_order",
    "fit_log",
    "fit_logs",
    "JointCost",
    "controller_from_config",
    "REL_DELTA_SUFFICES",
    "REL_DJ_NEGLIGIBLE",
    "CANCELLATION",
]

Array = NDArray[np.float64]
DEG = 180.0 / math.pi
REL_DELTA_SUFFICES = 0.25
REL_DJ_NEGLIGIBLE = 0.02
CANCELLATION = 0.1
POOR_FIT = 0.5
MIN_DURATION_S = 10.0


def _matrices(order: int, p: Array) -> StateSpaceMatrices:
    """The candidate's state space: p = [A33, A34, B31] or [b1, b0, a2, a1, a0]."""
    return second_order_matrices(*p) if order == 2 else third_order_matrices(*p)


def controller_from_config(ctl: ControllerConfig) -> Controller:
    """A :class:`Controller` from ``[controller]`` of a log config."""
    lim = ctl.fin_limit_deg
    return Controller(
        kp=ctl.kp,
        kd=ctl.kd,
        ki=ctl.ki,
        closed_loop=ctl.closed_loop,
        fin_limit_rad=None if lim is None else math.radians(lim),
        anti_windup=ctl.anti_windup,
    )


def _local_fit(t: Array, y: Array, span_s: float) -> float:
    """Value at t[0] of a quadratic fitted over the first ``span_s`` seconds (filters noise)."""
    m = max(5, int(np.searchsorted(t, t[0] + span_s)))
    return float(np.polyfit(t[:m] - t[0], y[:m], 2)[2])


class _Cost:
    """What both costs share: J and the RMS errors from :meth:`outputs` against ``measured``."""

    log: FlightLog
    n: int
    measured: Array
    weights: Array
    nfev: int

    def outputs(self, order: int, p: Array) -> Array | None:
        raise NotImplementedError

    def trims(self, order: int, p: Array) -> list[float] | None:
        """Fitted fin offsets (rad), one per log; None when not estimated."""
        return None

    def sse(self, order: int, p: Array) -> Array | None:
        """Sums of squared errors per output (rad^2) over the fitted samples; None if unusable."""
        y = self.outputs(order, p)
        if y is None:
            return None
        d = y - self.measured
        return np.einsum("ij,ij->i", d, d)

    def rms(self, order: int, p: Array) -> Array | None:
        """RMS errors of theta (deg), q (deg/s) and delta (deg) on the fitted samples."""
        e = self.sse(order, p)
        return None if e is None else np.sqrt(np.maximum(e, 0.0) / self.n) * DEG

    def __call__(self, order: int, p: Array) -> float:
        self.nfev += 1
        e = self.sse(order, p)
        if e is None:
            return math.inf
        J = float(np.sqrt(np.maximum(e, 0.0) / self.n) @ self.weights)
        return J if math.isfinite(J) else math.inf


class CostFunction(_Cost):
    """J of a candidate model on one log (optionally on samples [0, n_fit) only).

    ``order`` is 2 (p = [A33, A34, B31]) or 3 (p = [b1, b0, a2, a1, a0]). Unstable or
    overflowing candidates cost inf, silently.
    """

    def __init__(
        self,
        log: FlightLog,
        controller: Controller,
        tau_s: float = 1.0,
        n_fit: int | None = None,
        estimate_trim: bool = False,
    ) -> None:
        self.log = log
        self.estimate_trim = estimate_trim
        self.ctl = controller
        self.tau_s = tau_s
        self.h = log.dt
        n = log.n if n_fit is None else n_fit
        self.n = n
        self.u = (log.theta_r if controller.closed_loop else log.delta)[:n].copy()
        rows = [log.theta[:n], log.q[:n]] + ([log.delta[:n]] if controller.closed_loop else [])
        self.measured = np.array(rows)
        self.weights = np.array([1.0, tau_s, 1.0][: len(rows)]) * DEG
        self.w2 = (self.weights / DEG) ** 2  # weights of the least-squares coefficients
        self.theta0 = _local_fit(log.t, log.theta, 0.3)
        self.q0 = _local_fit(log.t, log.q, 0.3)
        self.delta0 = _local_fit(log.t, log.delta, 0.3)
        self.nfev = 0

    def x0(self, order: int, p: Array) -> Array:
        """Initial state from the first samples: theta, q measured (local quadratic fits); the
        third-order model's unmeasured state starts at 0 and is estimated in :meth:`outputs`;
        the integrator is set so that the controller's output matches the logged delta."""
        plant = [self.q0, self.theta0] if order == 2 else [0.0, self.q0, self.theta0]
        c = self.ctl
        if c.closed_loop and c.ki != 0.0:
            e0 = self.theta0 - float(self.log.theta_r[0])
            plant.append(-(self.delta0 + c.kp * e0 + c.kd * self.q0) / c.ki)
        return np.array(plant)

    def _linear(self, order: int, p: Array) -> _Linear | None:
        """The linear closed loop's outputs from the measured initial state, plus responses
        that enter linearly with coefficients fitted by weighted least squares for every
        candidate: the third-order model's unmeasured initial state (its free response phi,
        first samples only) and, with ``estimate_trim``, a constant fin offset (the step
        response psi). outputs = base + sum(coef * regressor). None if unusable."""
        ss = _matrices(order, p)
        x0 = self.x0(order, p)
        extra = trim_input(ss, self.ctl) if self.estimate_trim else None
        loop = sampled_loop(closed_loop(ss, self.ctl), self.h, extra)
        if loop is None:
            return None
        e = np.zeros(x0.size)
        e[0] = 1.0  # the third-order model's unmeasured state
        hist = loop.history(x0[None, :] if order == 2 else np.vstack([x0, e]))
        if hist is None:
            return None
        base = loop.run(self.u, hist[0])
        regs = []
        if order == 3:
            regs.append(loop.run(np.zeros(loop.free_length(self.n)), hist[1]))
        if self.estimate_trim:
            regs.append(loop.step_extra(self.n))
        if not regs:
            return _Linear(base, [], np.zeros(0), x0, None)
        r = self.measured - base
        m = len(regs)
        rR = np.array([np.einsum("ij,ij->i", r[:, : R.shape[1]], R) for R in regs])
        RR = np.empty((m, m, r.shape[0]))
        for i in range(m):
            for j in range(i, m):
                k = min(regs[i].shape[1], regs[j].shape[1])
                RR[i, j] = RR[j, i] = np.einsum("ij,ij->i", regs[i][:, :k], regs[j][:, :k])
        try:
            coef = np.asarray(np.linalg.solve(RR @ self.w2, rR @ self.w2), dtype=float)
        except np.linalg.LinAlgError:
            return None
        x_fit = x0 + coef[0] * e if order == 3 else x0
        return _Linear(base, regs, coef, x_fit, (np.einsum("ij,ij->i", r, r), rR, RR))

    def trims(self, order: int, p: Array) -> list[float] | None:
        """The fitted constant fin offset, rad (None unless ``estimate_trim``)."""
        lin = self._linear(order, p) if self.estimate_trim else None
        return [float(lin.coef[-1])] if lin is not None else None

    def outputs(self, order: int, p: Array) -> Array | None:
        """Simulated [theta, q(, delta)] (rows) for parameters ``p``; None if unusable."""
        lin = self._linear(order, p)
        y = None
        if lin is not None:
            y = lin.base.copy()
            for c, R in zip(lin.coef, lin.regs, strict=True):
                y[:, : R.shape[1]] += c * R
        if self.ctl.closed_loop and self.ctl.fin_limit_rad is not None:
            if y is None or np.max(np.abs(y[2])) > self.ctl.fin_limit_rad:
                ss = _matrices(order, p)
                x_init = lin.x0 if lin is not None else self.x0(order, p)
                y = simulate_saturated(ss, self.ctl, self.u, x_init, self.h)
        if y is None or not np.all(np.isfinite(y)):
            return None
        return y

    def sse(self, order: int, p: Array) -> Array | None:
        """Sums of squared errors per output, rad^2. For the linear loop they follow from inner
        products without forming the corrected outputs:
        |r - sum c_a R_a|^2 = |r|^2 - 2 sum c_a <r, R_a> + sum c_a c_b <R_a, R_b>."""
        if self.ctl.fin_limit_rad is not None:
            return super().sse(order, p)
        lin = self._linear(order, p)
        if lin is None:
            return None
        if lin.products is None:
            r = self.measured - lin.base
            out = np.einsum("ij,ij->i", r, r)
        else:
            rr, rR, RR = lin.products
            c = lin.coef
            out = rr - 2 * (c @ rR) + np.einsum("a,b,abj->j", c, c, RR)
        return out if np.all(np.isfinite(out)) else None


@dataclass(frozen=True)
class _Linear:
    base: Array
    regs: list[Array]
    coef: Array
    x0: Array
    products: tuple[Array, Array, Array] | None


class JointCost(_Cost):
    """J over several logs of one configuration: RMS errors pooled over all their samples
    (T in (33) is then the total duration). Each log keeps its own initial state."""

    def __init__(self, costs: list[CostFunction]) -> None:
        self.costs = costs
        self.log = max(costs, key=lambda c: c.n).log  # the equation-error starts use this one
        self.n = sum(c.n for c in costs)
        self.measured = np.hstack([c.measured for c in costs])
        self.weights = costs[0].weights
        self.nfev = 0

    def trims(self, order: int, p: Array) -> list[float] | None:
        out: list[float] = []
        for c in self.costs:
            t = c.trims(order, p)
            if t is None:
                return None
            out += t
        return out

    def sse(self, order: int, p: Array) -> Array | None:
        """Squared errors add up over the logs (each log's in closed form where it can)."""
        total = np.zeros(self.measured.shape[0])
        for c in self.costs:
            e = c.sse(order, p)
            if e is None:
                return None
            total += e
        return total

    def outputs(self, order: int, p: Array) -> Array | None:
        ys = []
        for c in self.costs:
            y = c.outputs(order, p)
            if y is None:
                return None
            ys.append(y)
        return np.hstack(ys)


@dataclass(frozen=True)
class ModelFit:
    """One identified model with its cost, per-signal RMS errors and search record."""

    order: int
    params: tuple[float, ...]
    J: float
    rms: tuple[float, ...]
    nfev: int
    converged: bool
    start_costs: tuple[float, ...]
    stderr: tuple[float, ...] | None = None
    trim_deg: tuple[float, ...] | None = None  # fitted fin offset per log, with estimate_trim

    @property
    def model(self) -> SecondOrderModel | ThirdOrderModel:
        if self.order == 2:
            return SecondOrderModel(*self.params)
        return ThirdOrderModel(*self.params)

    def rms_dict(self) -> dict[str, float]:
        names = ("theta", "q", "delta")
        return {k: float(v) for k, v in zip(names, self.rms, strict=False)}


def _nm(
    f: Callable[[Array], float],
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


def _search(
    f: Callable[[Array], float], starts: list[Array], adaptive: bool, maxfev: int
) -> tuple[Array, float, bool, tuple[float, ...]]:
    """Every start is explored coarsely; the best is polished, then probed along every axis
    (a simplex can stall on a ridge), an improvement there restarting Nelder-Mead from it."""
    coarse = []
    for x0 in starts:
        x0 = np.asarray(x0, float)
        if not math.isfinite(f(x0)):
            coarse.append((x0, math.inf))
            continue
        r = _nm(f, x0, maxfev // 6, adaptive, 1e-2, 1e-3)
        coarse.append((np.asarray(r.x, float), float(r.fun)))
    best_x, best_f = min(coarse, key=lambda c: c[1])
    ok = False
    if math.isfinite(best_f):
        # Polish from a smaller simplex (the coarse optimum is close). A simplex can stall on a
        # ridge, so the optimum is then probed along every axis; any improvement found there
        # restarts Nelder-Mead from it (cheaper than a blind restart, which costs ~200 calls).
        for i in range(4):
            r = _nm(f, best_x, maxfev, adaptive, 1e-5, 1e-8, 0.02 if i == 0 else 0.005)
            if float(r.fun) <= best_f:
                best_x, best_f = np.asarray(r.x, float), float(r.fun)
            ok = bool(r.success)
            probe = _probe(f, best_x, best_f)
            if probe is None:
                break
            best_x, best_f = probe
    return best_x, best_f, ok, tuple(c[1] for c in coarse)


def _probe(
    f: Callable[[Array], float], x: Array, fx: float, rel: float = 1e-3
) -> tuple[Array, float] | None:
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


def _equation_error_second(log: FlightLog, n: int) -> Array:
    """q - q(0) = A33 int q + A34 int theta + B31 int delta, by least squares."""
    I = _integrals(log, n)
    M = np.column_stack([I["q1"], I["theta1"], I["delta1"], np.ones(n)])
    c, *_ = np.linalg.lstsq(M, log.q[:n], rcond=None)
    return np.asarray(c[:3], dtype=float)


def _equation_error_third(log: FlightLog, n: int) -> Array:
    """q + a2 int q + a1 iint q + a0 iint theta = b1 int delta + b0 iint delta + c0 + c1 t."""
    I = _integrals(log, n)
    M = np.column_stack(
        [-I["q1"], -I["q2"], -I["theta2"], I["delta1"], I["delta2"], np.ones(n), I["t"]]
    )
    c, *_ = np.linalg.lstsq(M, log.q[:n], rcond=None)
    a2, a1, a0, b1, b0 = c[:5]
    return np.array([b1, b0, a2, a1, a0], dtype=float)


def _stderr(cost: _Cost, order: int, p: Array) -> tuple[float, ...] | None:
    """Standard errors from the Jacobian of the channel-normalised residuals at the optimum.

    Assumes white residuals; coloured residuals (unmodelled dynamics) make them optimistic.
    The third-order model's unmeasured initial state (and a fitted trim) is re-fitted at each
    perturbed point, so it counts as a nuisance parameter.
    """
    y = cost.outputs(order, p)
    if y is None:
        return None
    sd = np.sqrt(np.mean((y - cost.measured) ** 2, axis=1))
    sd = np.where(sd > 0, sd, 1.0)
    cols = []
    for k in range(p.size):
        step = 1e-6 * max(1.0, abs(p[k]))
        hi, lo = p.copy(), p.copy()
        hi[k] += step
        lo[k] -= step
        yh, yl = cost.outputs(order, hi), cost.outputs(order, lo)
        if yh is None or yl is None:
            return None
        cols.append((((yh - yl) / (2 * step)) / sd[:, None]).ravel())
    Jm = np.column_stack(cols)
    try:
        cov = np.linalg.inv(Jm.T @ Jm)
    except np.linalg.LinAlgError:
        return None
    return tuple(float(math.sqrt(max(v, 0.0))) for v in np.diag(cov))


def fit_second_order(cost: _Cost, starts: int = 3) -> ModelFit:
    """Nelder-Mead on (A33, A34, B31) from the equation-error estimate and perturbations."""
    f0 = cost.nfev
    guess = _equation_error_second(cost.log, min(cost.n, cost.log.n))
    cands = [guess, np.array([-1.0, -0.5, -1.0 * np.sign(guess[2] or -1.0)])]
    rng = np.random.default_rng(0)
    for _ in range(max(0, starts - 2)):
        cands.append(guess * rng.uniform(0.5, 1.5, 3))
    x, J, ok, start_costs = _search(lambda p: cost(2, p), cands, False, 1500)
    if not math.isfinite(J):
        raise FitError(
            f"{cost.log.path}: no stable second-order model reproduces this flight under the "
            "configured controller; check [controller] kp, kd, ki (signs: delta = -(kp e + kd q))"
        )
    return _model_fit(cost, 2, x, J, ok, start_costs, f0, _stderr(cost, 2, x))


def _third_from_second(g0: Array, pe: float) -> Array:
    """G0 (s - ze)/(s - pe) (pe/ze) with ze = 2 pe: G0's DC gain, a mode at pe."""
    A33, A34, B31 = g0
    ze = 2.0 * pe
    b1 = B31 * pe / ze
    den = np.polymul([1.0, -A33, -A34], [1.0, -pe])
    return np.array([b1, -b1 * ze, den[1], den[2], den[3]])


def fit_third_order(cost: _Cost, second: ModelFit, starts: int = 3) -> ModelFit:
    """Nelder-Mead on (b1, b0, a2, a1, a0) from the second-order result and other starts."""
    f0 = cost.nfev
    g0 = np.array(second.params)
    poles = np.abs(SecondOrderModel(*g0).poles())
    scale = float(np.max(poles)) if poles.size else 1.0
    pes = [-1.5 * scale, -0.3 * scale, -5.0 * scale, -0.05 * scale][: max(1, starts - 1)]
    cands = [_third_from_second(g0, pe) for pe in pes]
    cands.append(_equation_error_third(cost.log, min(cost.n, cost.log.n)))
    x, J, ok, start_costs = _search(lambda p: cost(3, p), cands, True, 3000)
    if not math.isfinite(J):
        raise FitError(f"{cost.log.path}: the third-order search found no stable model")
    return _model_fit(cost, 3, x, J, ok, start_costs, f0, _stderr(cost, 3, x))


def _model_fit(
    cost: _Cost,
    order: int,
    x: Array,
    J: float,
    ok: bool,
    start_costs: tuple[float, ...],
    nfev_before: int,
    stderr: tuple[float, ...] | None,
) -> ModelFit:
    rms = cost.rms(order, x)
    assert rms is not None  # x has a finite cost
    trims = cost.trims(order, x)
    return ModelFit(
        order=order,
        params=tuple(float(v) for v in x),
        J=J,
        rms=tuple(float(v) for v in rms),
        nfev=cost.nfev - nfev_before,
        converged=ok,
        start_costs=start_costs,
        stderr=stderr,
        trim_deg=None if trims is None else tuple(math.degrees(t) for t in trims),
    )


@dataclass(frozen=True)
class FitResult:
    """Both fits, what lies between them, and how far to trust them."""

    second: ModelFit
    third: ModelFit
    error_model: ErrorModel | None
    realization: Realization | None
    l2: L2Distance
    verdict: str
    flags: tuple[str, ...]
    validation: dict[str, Any] | None
    tau_s: float
    fit_s: float
    explained: dict[str, float] = field(default_factory=dict)  # share of each signal's motion

    def to_dict(self) -> dict[str, Any]:
        s, t = self.second, self.third
        g3 = t.model
        assert isinstance(g3, ThirdOrderModel)
        se = dict(zip(("A33", "A34", "B31"), s.stderr, strict=True)) if s.stderr else None
        names3 = ("b1", "b0", "a2", "a1", "a0")
        se3 = dict(zip(names3, t.stderr, strict=True)) if t.stderr else None
        method = "Jacobian of channel-normalised residuals at the optimum; assumes white residuals"
        return {
            "second_order": {
                **s.model.to_dict(),
                "J": s.J,
                "rms": s.rms_dict(),
                "trim_deg": _trim_value(s),
                "uncertainty": {"stderr": se, "method": method},
                "search": {
                    "nfev": s.nfev,
                    "converged": s.converged,
                    "start_costs": list(s.start_costs),
                },
            },
            "third_order": {
                **g3.to_dict(),
                "J": t.J,
                "rms": t.rms_dict(),
                "trim_deg": _trim_value(t),
                "poles": [[float(z.real), float(z.imag)] for z in g3.poles()],
                "zeros": [[float(z.real), float(z.imag)] for z in g3.zeros()],
                "realization": self.realization.to_dict() if self.realization else None,
                "uncertainty": {"stderr": se3, "method": method},
                "search": {
                    "nfev": t.nfev,
                    "converged": t.converged,
                    "start_costs": list(t.start_costs),
                },
            },
            "error_model": self.error_model.to_dict() if self.error_model else None,
            "l2": self.l2.to_dict(),
            "verdict": self.verdict,
            "flags": list(self.flags),
            "validation": self.validation,
            "tau_s": self.tau_s,
            "explained": self.explained,
        }


def _trim_value(m: ModelFit) -> float | list[float] | None:
    """One number for one log, a list for several, None when the trim was not estimated."""
    if m.trim_deg is None:
        return None
    return m.trim_deg[0] if len(m.trim_deg) == 1 else list(m.trim_deg)


def _explained(cost: _Cost, fit: ModelFit) -> dict[str, float]:
    """Per signal, 1 - RMS error / RMS of the signal about its mean: the share of the logged
    motion the model reproduces (1 is perfect, 0 no better than a constant)."""
    names = ("theta", "q", "delta")
    out = {}
    for i, err in enumerate(fit.rms):
        sig = float(np.std(cost.measured[i])) * DEG
        out[names[i]] = float(1.0 - err / sig) if sig > 0 else 0.0
    return out


def _verdict(J2: float, J3: float, l2: L2Distance) -> str:
    rel_d = l2.delta / l2.G0 if l2.G0 and math.isfinite(l2.delta) else math.inf
    rel_j = (J2 - J3) / J2 if J2 > 0 else 0.0
    facts = f"Delta/||G0|| = {rel_d:.2f}, J improves {100 * rel_j:.1f} % ({J2:.3f} -> {J3:.3f} deg)"
    if rel_d <= REL_DELTA_SUFFICES:
        return f"second-order model suffices: G0 is close to G3 in L2 ({facts})"
    if rel_j < REL_DJ_NEGLIGIBLE:
        return (
            f"models differ but the flight cannot tell them apart ({facts}): fly the robust "
            "gains, which cover the error model, or log a richer manoeuvre"
        )
    return (
        f"second-order model does not suffice ({facts}): design on the error model (robust "
        "gains) and check the third-order margins"
    )


def fit_log(
    log: FlightLog,
    controller: Controller,
    tau_s: float = 1.0,
    starts: int = 3,
    validate: float = 0.0,
    estimate_trim: bool = False,
) -> FitResult:
    """Fit both models to ``log``; ``validate`` > 0 holds out that final fraction."""
    return fit_logs([log], controller, tau_s, starts, validate, estimate_trim)


def _check_usable(log: FlightLog, controller: Controller) -> None:
    if log.duration_s < MIN_DURATION_S:
        raise FitError(
            f"{log.path}: {log.duration_s:.1f} s of usable data; a fit needs at least "
            f"{MIN_DURATION_S:.0f} s (the paper fits 180 s)"
        )
    u = log.theta_r if controller.closed_loop else log.delta
    if np.ptp(u) < 1e-6:
        name = "theta_r" if controller.closed_loop else "delta"
        raise FitError(
            f"{log.path}: {name} is constant: the flight has no excitation to identify from; "
            "fly steps or a doublet in commanded pitch"
        )


def fit_logs(
    logs: list[FlightLog],
    controller: Controller,
    tau_s: float = 1.0,
    starts: int = 3,
    validate: float = 0.0,
    estimate_trim: bool = False,
) -> FitResult:
    """Fit both models to one or several logs of the same configuration, jointly.

    ``estimate_trim``: also fit a constant fin offset per log (the fin angle that holds the
    vehicle level, from buoyancy and centre-of-gravity offsets), by least squares.
    """
    if not logs:
        raise FitError("no logs to fit")
    if estimate_trim and controller.fin_limit_rad is not None:
        raise FitError(
            "[fit] estimate_trim and [controller] fin_limit_deg do not combine yet: with "
            "saturation the offset no longer enters linearly; drop one of them"
        )
    for lg in logs:
        _check_usable(lg, controller)
    if validate > 0 and len(logs) > 1:
        raise FitError("--validate holds out the end of one log; give one log, not several")
    log = logs[0]
    t0 = time.perf_counter()
    n_fit = log.n if validate <= 0 else int(round(log.n * (1.0 - validate)))
    cost: _Cost
    if len(logs) == 1:
        cost = CostFunction(log, controller, tau_s, n_fit, estimate_trim)
    else:
        cost = JointCost([CostFunction(lg, controller, tau_s, None, estimate_trim) for lg in logs])
    with np.errstate(all="ignore"):  # overflowing candidates are rejected, not reported
        second = fit_second_order(cost)
        third = fit_third_order(cost, second, starts)
    fit_s = time.perf_counter() - t0
    g0, g3 = second.model, third.model
    assert isinstance(g0, SecondOrderModel) and isinstance(g3, ThirdOrderModel)
    flags = []
    em: ErrorModel | None
    try:
        em = error_model(g3, g0)
        real = realization(em, 1.0)
    except ModelError:  # b1 = 0: G3 has no finite zero
        em, real = None, None
        flags.append("third-order model has no finite zero: no error model")
    poles, zeros = g3.poles(), g3.zeros()
    if zeros.size and poles.size:
        gap = float(np.min(np.abs(poles - zeros[0])) / max(np.min(np.abs(poles)), 1e-12))
        if gap < CANCELLATION:
            flags.append(
                f"near pole-zero cancellation in G3 (zero {zeros[0].real:.3f}, gap {gap:.3f}): "
                "the third mode is not identifiable from this log and says nothing new"
            )
    if not second.converged or not third.converged:
        flags.append("a Nelder-Mead search stopped at its evaluation limit")
    if not g3.is_stable():
        flags.append("identified third-order model is unstable")
    quality = _explained(cost, third)
    poor = [k for k, v in quality.items() if v < POOR_FIT]
    if poor:
        flags.append(
            f"the third-order model explains little of {', '.join(poor)} (under "
            f"{100 * POOR_FIT:.0f} % of its RMS): check the controller's gains, their signs and "
            "units in [controller], and the signals' units and signs in [signals]"
        )
    l2 = l2_report(g0, g3)
    validation = None
    if validate > 0:
        full = CostFunction(log, controller, tau_s, None, estimate_trim)
        hold: dict[str, Any] = {
            "fraction": validate,
            "fit_samples": n_fit,
            "holdout_samples": log.n - n_fit,
        }
        for name, mf in (("second_order", second), ("third_order", third)):
            y = full.outputs(mf.order, np.array(mf.params))
            if y is None:
                hold[name] = None
                continue
            d = (y - full.measured)[:, n_fit:]
            r = np.sqrt(np.mean(d**2, axis=1)) * DEG
            hold[name] = {
                "J": float(r @ (full.weights / DEG)),
                "rms": dict(zip(("theta", "q", "delta"), map(float, r), strict=False)),
            }
        validation = hold
    return FitResult(
        second=second,
        third=third,
        error_model=em,
        realization=real,
        l2=l2,
        verdict=_verdict(second.J, third.J, l2),
        flags=tuple(flags),
        validation=validation,
        tau_s=tau_s,
        fit_s=fit_s,
        explained=quality,
    )
