"""The identification itself: the second-order model, then the third-order model, by
multi-start search of J on one log or several logs of one configuration, jointly."""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.typing import NDArray

from auvid.analysis.decomposition import ErrorModel, Realization, error_model, realization
from auvid.analysis.l2 import l2_report
from auvid.config import FitSettings
from auvid.controller import Controller
from auvid.errors import FitError, ModelError
from auvid.identify.cost import DEG, Cost, CostFunction, JointCost
from auvid.identify.readiness import MIN_DURATION_S, fit_problems
from auvid.identify.result import (
    SIGNAL_NAMES,
    FitResult,
    HoldoutScore,
    ModelFit,
    Validation,
    explained,
    model_flags,
    verdict,
)
from auvid.identify.search import multistart
from auvid.identify.starts import equation_error_second, equation_error_third, third_from_second
from auvid.identify.uncertainty import jacobian_covariance
from auvid.logs.flightlog import FlightLog
from auvid.models import SecondOrderModel, ThirdOrderModel

__all__ = ["MIN_DURATION_S", "fit_second_order", "fit_third_order", "fit_logs", "check_usable"]

Array = NDArray[np.float64]


def fit_second_order(cost: Cost, starts: int = 3) -> ModelFit:
    """Nelder-Mead on (A33, A34, B31) from the equation-error estimate and perturbations."""
    f0 = cost.nfev
    guess = equation_error_second(cost.log, min(cost.n, cost.log.n))
    cands = [guess, np.array([-1.0, -0.5, -1.0 * np.sign(guess[2] or -1.0)])]
    rng = np.random.default_rng(0)
    for _ in range(max(0, starts - 2)):
        cands.append(guess * rng.uniform(0.5, 1.5, 3))
    s = multistart(lambda p: cost(2, p), cands, False, 1500)
    if not math.isfinite(s.fun):
        raise FitError(
            f"{cost.log.path}: no stable second-order model reproduces this flight under the "
            "configured controller; check [controller] kp, kd, ki (signs: delta = -(kp e + kd q))"
        )
    return _model_fit(cost, 2, s.x, s.fun, s.converged, s.start_costs, f0)


def fit_third_order(cost: Cost, second: ModelFit, starts: int = 3) -> ModelFit:
    """Nelder-Mead on (b1, b0, a2, a1, a0) from the second-order result and other starts."""
    f0 = cost.nfev
    g0 = np.array(second.params)
    poles = np.abs(SecondOrderModel(*g0).poles())
    scale = float(np.max(poles)) if poles.size else 1.0
    pes = [-1.5 * scale, -0.3 * scale, -5.0 * scale, -0.05 * scale][: max(1, starts - 1)]
    cands = [third_from_second(g0, pe) for pe in pes]
    cands.append(equation_error_third(cost.log, min(cost.n, cost.log.n)))
    s = multistart(lambda p: cost(3, p), cands, True, 3000)
    if not math.isfinite(s.fun):
        raise FitError(f"{cost.log.path}: the third-order search found no stable model")
    return _model_fit(cost, 3, s.x, s.fun, s.converged, s.start_costs, f0)


def _model_fit(
    cost: Cost,
    order: int,
    x: Array,
    J: float,
    ok: bool,
    start_costs: tuple[float, ...],
    nfev_before: int,
) -> ModelFit:
    nfev = cost.nfev - nfev_before
    cov = jacobian_covariance(cost, order, x)
    stderr = None if cov is None else tuple(math.sqrt(max(v, 0.0)) for v in np.diag(cov))
    rms = cost.rms(order, x)
    assert rms is not None  # x has a finite cost
    trims = cost.trims(order, x)
    return ModelFit(
        order=order,
        params=tuple(float(v) for v in x),
        J=J,
        rms=tuple(float(v) for v in rms),
        nfev=nfev,
        converged=ok,
        start_costs=start_costs,
        stderr=stderr,
        covariance=None if cov is None else tuple(tuple(map(float, row)) for row in cov),
        trim_deg=None if trims is None else tuple(math.degrees(t) for t in trims),
    )


def check_usable(
    log: FlightLog, controller: Controller, settings: FitSettings | None = None
) -> None:
    """Refuse a log that cannot identify anything (too short, no excitation, ...): the
    first of :func:`auvid.identify.readiness.fit_problems`, which ``inspect`` reports."""
    problems = fit_problems(log, controller, settings)
    if problems:
        raise FitError(f"{log.path}: {problems[0]}")


def fit_logs(
    logs: list[FlightLog],
    controller: Controller,
    settings: FitSettings | None = None,
    *,
    cost_type: type[CostFunction] = CostFunction,
) -> FitResult:
    """Fit both models to one or several logs of the same configuration, jointly.

    ``settings.estimate_trim``: also fit a constant fin offset per log (the fin angle that
    holds the vehicle level, from buoyancy and centre-of-gravity offsets), by least squares.
    ``settings.validate`` > 0 holds out that final fraction of a single log. ``cost_type``
    evaluates J on each log (the benchmark passes a reference implementation).
    """
    st = settings or FitSettings()
    if not logs:
        raise FitError("no logs to fit")
    if st.estimate_trim and controller.fin_limit_rad is not None:
        raise FitError(
            "[fit] estimate_trim and [controller] fin_limit_deg do not combine yet: with "
            "saturation the offset no longer enters linearly; drop one of them"
        )
    for lg in logs:
        check_usable(lg, controller, st)
    if st.validate > 0 and len(logs) > 1:
        raise FitError.bad_value(
            "validate", st.validate, "hold-out validation uses the end of one log; give one log"
        )
    log = logs[0]
    t0 = time.perf_counter()
    n_fit = log.n if st.validate <= 0 else int(round(log.n * (1.0 - st.validate)))
    cost: Cost
    if len(logs) == 1:
        cost = cost_type(log, controller, st.tau_s, n_fit, st.estimate_trim)
    else:
        cost = JointCost(
            [cost_type(lg, controller, st.tau_s, None, st.estimate_trim) for lg in logs]
        )
    with np.errstate(all="ignore"):  # overflowing candidates are rejected, not reported
        second = fit_second_order(cost, st.starts)
        third = fit_third_order(cost, second, st.starts)
    fit_s = time.perf_counter() - t0
    g0, g3 = second.model, third.model
    assert isinstance(g0, SecondOrderModel) and isinstance(g3, ThirdOrderModel)
    em: ErrorModel | None
    real: Realization | None
    try:
        em = error_model(g3, g0)
        real = realization(em, 1.0)
    except ModelError:  # b1 = 0: G3 has no finite zero
        em, real = None, None
    quality = explained(cost, third)
    l2 = l2_report(g0, g3)
    validation = None
    if st.validate > 0:
        validation = _validate(log, controller, st, n_fit, second, third)
    return FitResult(
        second=second,
        third=third,
        error_model=em,
        realization=real,
        l2=l2,
        verdict=verdict(second.J, third.J, l2),
        flags=tuple(model_flags(second, third, quality, em is not None)),
        validation=validation,
        tau_s=st.tau_s,
        fit_s=fit_s,
        explained=quality,
    )


def _validate(
    log: FlightLog,
    controller: Controller,
    st: FitSettings,
    n_fit: int,
    second: ModelFit,
    third: ModelFit,
) -> Validation:
    """J of both models on the samples after ``n_fit``."""
    full = CostFunction(log, controller, st.tau_s, None, st.estimate_trim)
    scores: dict[str, HoldoutScore | None] = {}
    for name, mf in (("second_order", second), ("third_order", third)):
        y = full.outputs(mf.order, np.array(mf.params))
        if y is None:
            scores[name] = None
            continue
        d = (y - full.measured)[:, n_fit:]
        r = np.sqrt(np.mean(d**2, axis=1)) * DEG
        scores[name] = HoldoutScore(
            J=float(r @ (full.weights / DEG)),
            rms=dict(zip(SIGNAL_NAMES, map(float, r), strict=False)),
        )
    return Validation(
        fraction=st.validate,
        fit_samples=n_fit,
        holdout_samples=log.n - n_fit,
        second_order=scores["second_order"],
        third_order=scores["third_order"],
    )
