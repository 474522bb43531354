"""The cost J of a candidate model (paper section 7, equations (32)/(33), Figure 9).

A candidate is flown, in simulation, by the logged commanded pitch theta_r through the
controller that flew; the simulated theta, q and delta are compared with the logged ones:

    J = theta_rms + tau q_rms + delta_rms      (degrees, deg/s; tau in s)

Open-loop logs (controller type "none") are simulated from the logged delta and
J = theta_rms + tau q_rms. ``order`` is 2 (p = [A33, A34, B31]) or 3 (p = [b1, b0, a2, a1,
a0]); unstable or overflowing candidates cost inf, silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from auvid.controller import Controller
from auvid.logs.flightlog import FlightLog
from auvid.models import StateSpaceMatrices, second_order_matrices, third_order_matrices
from auvid.simulate import loop_batch, simulate_saturated

__all__ = [
    "DEG",
    "Cost",
    "CostFunction",
    "JointCost",
    "model_matrices",
    "loop_input",
    "residuals_across",
]

Array = NDArray[np.float64]
DEG = 180.0 / math.pi
CANCEL = 1e-6  # closed-form squared errors below this share of |r|^2 are formed directly
BATCH_SAMPLES = 2_000_000  # samples per log simulated at once (candidates x log length)


def model_matrices(order: int, p: Array) -> StateSpaceMatrices:
    """The candidate's state space: p = [A33, A34, B31] or [b1, b0, a2, a1, a0]."""
    return second_order_matrices(*p) if order == 2 else third_order_matrices(*p)


def loop_input(log: FlightLog, controller: Controller) -> Array:
    """What drives the simulated loop: theta_r closed loop, the logged delta open loop."""
    if not controller.closed_loop:
        return log.delta
    assert log.theta_r is not None  # a closed-loop log without theta_r is refused on reading
    return log.theta_r


def _local_fit(t: Array, y: Array, span_s: float) -> float:
    """Value at t[0] of a quadratic fitted over the first ``span_s`` seconds (filters noise)."""
    m = max(5, int(np.searchsorted(t, t[0] + span_s)))
    return float(np.polyfit(t[:m] - t[0], y[:m], 2)[2])


class Cost:
    """What every cost shares: J and the RMS errors from :meth:`sse` against ``measured``."""

    log: FlightLog
    ctl_of_log: Controller
    n: int
    measured: Array
    weights: Array
    nfev: int

    def outputs(self, order: int, p: Array) -> Array | None:
        raise NotImplementedError

    def trims(self, order: int, p: Array) -> list[float] | None:
        """Fitted fin offsets (rad), one per log; None when not estimated."""
        return None

    def initial_states(self, order: int, p: Array) -> list[Array] | None:
        """The initial state each log's simulation starts from (plant states, then the
        integrator's): measured theta and q, and the fitted unmeasured state."""
        raise NotImplementedError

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

    def J_of_sse(self, e: Array | None) -> float:
        """J (32) from the per-channel sums of squared errors; inf when unusable."""
        if e is None:
            return math.inf
        J = float(np.sqrt(np.maximum(e, 0.0) / self.n) @ self.weights)
        return J if math.isfinite(J) else math.inf

    def outputs_many(self, order: int, ps: list[Array]) -> list[Array | None]:
        """:meth:`outputs` of each of the candidates ``ps``."""
        return [self.outputs(order, p) for p in ps]

    def residuals_many(self, order: int, ps: list[Array]) -> list[Array | None]:
        """Simulated minus logged outputs (channels x samples, rad) of each candidate, None
        for an unusable one; one cost evaluation each (a batch is simulated together)."""
        self.nfev += len(ps)
        return [None if y is None else y - self.measured for y in self.outputs_many(order, ps)]

    def residuals(self, order: int, p: Array) -> Array | None:
        """:meth:`residuals_many` of one candidate."""
        return self.residuals_many(order, [p])[0]

    def __call__(self, order: int, p: Array) -> float:
        self.nfev += 1
        return self.J_of_sse(self.sse(order, p))


def _solve_each(A: Array, b: Array) -> list[Array | None]:
    """x with A[i] x = b[i] for each of a batch, None where A[i] is singular."""
    try:
        return list(np.linalg.solve(A, b[..., None])[..., 0])
    except np.linalg.LinAlgError:  # one singular system fails the batch: solve one by one
        out: list[Array | None] = []
        for Ai, bi in zip(A, b, strict=True):
            try:
                out.append(np.linalg.solve(Ai, bi))
            except np.linalg.LinAlgError:
                out.append(None)
        return out


@dataclass(frozen=True)
class _Linear:
    """A candidate's linear-loop outputs: base (from the measured initial state; kept as
    ``gap`` = ``measured`` minus base, which the residuals need) plus regressors with fitted
    coefficients ``coef``. Regressor a is the constant ``levels[a]``
    (per channel) over the whole log plus ``shorts[a]`` over its first samples: the
    unmeasured state's free response is short, the trim's step response a constant minus a
    short free response, so neither is ever formed over the whole log."""

    measured: Array  # the cost's, shared
    gap: Array  # measured minus base
    levels: Array  # (regressors, channels)
    shorts: list[Array]  # each (channels, samples it spans)
    coef: Array
    x0: Array
    products: tuple[Array, Array, Array] | None

    def outputs(self) -> Array:
        """base + sum_a coef_a regressor_a (a new array)."""
        return self._plus_regressors(self.measured - self.gap, 1.0)

    def residuals(self) -> Array:
        """outputs minus measured (a new array), without forming the outputs."""
        return self._plus_regressors(self.gap, -1.0)

    def _plus_regressors(self, a: Array, sign: float) -> Array:
        """sign a + sum_a coef_a regressor_a (``a`` itself when new and positive)."""
        if not self.shorts:
            return a if sign > 0 else np.negative(a)
        level = (self.coef @ self.levels)[:, None]
        y = a + level if sign > 0 else level - a
        for c, R in zip(self.coef, self.shorts, strict=True):
            y[:, : R.shape[1]] += c * R
        return y


class CostFunction(Cost):
    """J of a candidate model on one log (optionally on samples [0, n_fit) only)."""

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
        self.ctl = self.ctl_of_log = controller
        self.tau_s = tau_s
        self.h = log.dt
        n = log.n if n_fit is None else n_fit
        self.n = n
        self.u = loop_input(log, controller)[:n].copy()
        rows = [log.theta[:n], log.q[:n]] + ([log.delta[:n]] if controller.closed_loop else [])
        self.measured = np.array(rows)
        self.weights = np.array([1.0, tau_s, 1.0][: len(rows)]) * DEG
        self.w2 = (self.weights / DEG) ** 2  # weights of the least-squares coefficients
        self.theta0 = _local_fit(log.t, log.theta, 0.3)
        self.q0 = _local_fit(log.t, log.q, 0.3)
        # the command at the start: the fin logged delay_samples later in a digital loop
        d = controller.delay_samples if controller.sampled else 0
        self.delta0 = _local_fit(log.t[d:], log.delta[d:], 0.3)
        self.nfev = 0
        self._last: tuple[tuple[int, bytes, bytes | None], _Linear | None] | None = None

    def x0(self, order: int, p: Array) -> Array:
        """Initial state from the first samples: theta, q measured (local quadratic fits); the
        third-order model's unmeasured state starts at 0 and is estimated in :meth:`outputs`;
        the integrator is set so that the controller's output matches the logged delta."""
        plant = [self.q0, self.theta0] if order == 2 else [0.0, self.q0, self.theta0]
        c = self.ctl
        if c.closed_loop and c.ki != 0.0:
            e0 = self.theta0 - float(self.u[0])
            plant.append(-(self.delta0 + c.kp * e0 + c.kd * self.q0) / c.ki)
        if c.closed_loop and c.sampled and c.delay_samples:
            # a digital loop's commands in flight at the start are the fins logged next:
            # the command j + 1 samples old reaches the fin at sample d - 1 - j
            d = c.delay_samples
            plant += [float(self.log.delta[d - 1 - j]) for j in range(d)]
        return np.array(plant)

    def _linear(self, order: int, p: Array, coef: Array | None = None) -> _Linear | None:
        """:meth:`_linear_many` of one candidate; the last one is remembered (a fit's report
        asks for the residuals, trims and initial states at its optimum in turn)."""
        key = (order, np.asarray(p, float).tobytes(), None if coef is None else coef.tobytes())
        if self._last is None or self._last[0] != key:
            self._last = (key, self._linear_many(order, [p], coef)[0])
        return self._last[1]

    def _linear_many(
        self,
        order: int,
        ps: list[Array],
        coef: Array | None = None,
        owners: list[CostFunction] | None = None,
    ) -> list[_Linear | None]:
        """The linear closed loop's outputs from the measured initial state, plus responses
        that enter linearly with coefficients fitted by weighted least squares for every
        candidate: the third-order model's unmeasured initial state (its free response phi,
        first samples only) and, with ``estimate_trim``, a constant fin offset (the step
        response psi). outputs = base + sum(coef * regressor). None for an unusable
        candidate. ``coef`` given: use those coefficients (fitted elsewhere, e.g. on the
        fitted part of a log that is validated on the rest) instead of fitting them here.

        The candidates ``ps`` (of one order) are simulated together as one batch of loops.
        ``owners``: the cost each candidate is measured against (:func:`residuals_across`;
        costs of the same input on the same grid), else this one."""
        out: list[_Linear | None] = [None] * len(ps)
        loops, keep = loop_batch(
            [model_matrices(order, p) for p in ps], self.ctl, self.h, self.estimate_trim
        )
        if loops is None:
            return out
        b = loops.size
        if owners is None:  # the measured initial state: the same for every candidate
            x0 = self.x0(order, ps[0])
            x0s = np.broadcast_to(x0, (b, x0.size))
            measured = [self.measured] * b
        else:
            x0s = np.array([owners[i].x0(order, ps[i]) for i in keep])
            measured = [owners[i].measured for i in keep]
        e = np.zeros(x0s.shape[1])
        e[0] = 1.0  # the third-order model's unmeasured state
        r = loops.run(self.u, x0s)[0]
        # the gap, in place: the base outputs are not kept
        if owners is None:
            np.subtract(self.measured, r, out=r)
        else:
            for j in range(b):
                np.subtract(measured[j], r[j], out=r[j])
        rr = np.einsum("bij,bij->bi", r, r)  # finite only when the whole base is

        # both regressors are short free responses, computed together: the unmeasured
        # state's, and the trim's step response, which is a constant minus one
        starts = ([np.broadcast_to(e, (b, e.size))] if order == 3 else []) + (
            [loops.step_state()] if self.estimate_trim else []
        )
        free = loops.free(np.stack(starts, axis=1), loops.free_length(self.n)) if starts else None
        # the regressors as a level over the whole log plus a short part (see _Linear)
        lv: list[Array] = []  # each (B, channels)
        shorts: list[Array] = []  # each (B, channels, samples it spans)
        if order == 3:
            assert free is not None
            lv.append(np.zeros(r.shape[:2]))
            shorts.append(free[:, 0])
        if self.estimate_trim:
            assert free is not None  # a unit fin offset: C x_inf minus the free response
            lv.append(np.einsum("bjn,bn->bj", loops.C, starts[-1]))
            shorts.append(-free[:, -1])
        m = len(shorts)
        levels = np.stack(lv, axis=1) if m else np.zeros((b, 0, r.shape[1]))
        sums = [R.sum(axis=2) for R in shorts]
        usable = np.all(np.isfinite(rr), axis=1)
        for S in sums + [levels.reshape(b, -1)]:
            usable &= np.all(np.isfinite(S), axis=1)
        if m == 0 or coef is not None:
            c = np.zeros(0) if m == 0 else np.asarray(coef, dtype=float)
            for j, i in enumerate(keep):
                if usable[j]:
                    x_given = x0s[j] + c[0] * e if (m and order == 3) else x0s[j]
                    regs = [R[j] for R in shorts]
                    out[i] = _Linear(measured[j], r[j], levels[j], regs, c, x_given, None)
            return out
        ch, n = r.shape[1], r.shape[2]
        rsum = r.sum(axis=2)
        rR = np.stack(
            [
                levels[:, i] * rsum + np.einsum("bij,bij->bi", r[:, :, : R.shape[2]], R)
                for i, R in enumerate(shorts)
            ],
            axis=1,
        )
        RR = np.empty((b, m, m, ch))
        for i in range(m):
            for j in range(i, m):
                k = min(shorts[i].shape[2], shorts[j].shape[2])
                li, lj = levels[:, i], levels[:, j]
                RR[:, i, j] = RR[:, j, i] = (
                    li * lj * n
                    + li * sums[j]
                    + lj * sums[i]
                    + np.einsum("bij,bij->bi", shorts[i][:, :, :k], shorts[j][:, :, :k])
                )
        coefs = _solve_each(RR @ self.w2, rR @ self.w2)
        for j, i in enumerate(keep):
            cj = coefs[j]
            if usable[j] and cj is not None and np.all(np.isfinite(cj)):
                x_fit = x0s[j] + cj[0] * e if order == 3 else x0s[j]
                regs = [R[j] for R in shorts]
                products = (rr[j], rR[j], RR[j])
                out[i] = _Linear(measured[j], r[j], levels[j], regs, cj, x_fit, products)
        return out

    def trims(self, order: int, p: Array) -> list[float] | None:
        """The fitted constant fin offset, rad (None unless ``estimate_trim``)."""
        lin = self._linear(order, p) if self.estimate_trim else None
        return [float(lin.coef[-1])] if lin is not None else None

    def initial_states(self, order: int, p: Array) -> list[Array] | None:
        lin = self._linear(order, p)
        return None if lin is None else [lin.x0]

    def coefficients(self, order: int, p: Array) -> Array | None:
        """The linear nuisance coefficients fitted for ``p`` (unmeasured state, trim)."""
        lin = self._linear(order, p)
        return None if lin is None else lin.coef

    def outputs(self, order: int, p: Array, coef: Array | None = None) -> Array | None:
        """Simulated [theta, q(, delta)] (rows) for parameters ``p``; None if unusable.
        ``coef``: nuisance coefficients to use instead of fitting them."""
        return self._outputs_of(order, [p], [self._linear(order, p, coef)])[0]

    def outputs_many(self, order: int, ps: list[Array]) -> list[Array | None]:
        """:meth:`outputs` of each candidate."""
        return self._outputs_of(order, ps, self._linear_batches(order, ps))

    def residuals_many(self, order: int, ps: list[Array]) -> list[Array | None]:
        """Residuals of each candidate; on the linear loop straight from the least-squares
        fit (measured minus base is formed there already)."""
        if self.ctl.closed_loop and self.ctl.fin_limit_rad is not None:
            return super().residuals_many(order, ps)
        self.nfev += len(ps)
        return [None if lin is None else lin.residuals() for lin in self._linear_batches(order, ps)]

    def residuals_for(
        self, owners: list[CostFunction], order: int, ps: list[Array]
    ) -> list[Array | None]:
        """Residuals of each candidate ``ps[i]`` against the data of ``owners[i]`` (costs of
        the same input on the same grid as this one, e.g. a bootstrap's resampled logs),
        simulated as one batch; one evaluation of each owner's."""
        for o in owners:
            o.nfev += 1
        lins = self._linear_batches(order, ps, owners)
        return [None if lin is None else lin.residuals() for lin in lins]

    def shares_input_with(self, other: Cost) -> bool:
        """Whether ``other`` flies the same input on the same grid and loop (its candidates
        can join this one's batches)."""
        return (
            isinstance(other, CostFunction)
            and other.n == self.n
            and other.h == self.h
            and other.ctl == self.ctl
            and other.estimate_trim == self.estimate_trim
            and (other.u is self.u or np.array_equal(other.u, self.u))
            and (self.ctl.fin_limit_rad is None or not self.ctl.closed_loop)
        )

    def _linear_batches(
        self, order: int, ps: list[Array], owners: list[CostFunction] | None = None
    ) -> list[_Linear | None]:
        """:meth:`_linear_many` in batches of at most BATCH_SAMPLES samples in all (a long
        log's batch stays small in memory); one candidate of this cost's through
        :meth:`_linear`."""
        if len(ps) == 1 and owners is None:
            return [self._linear(order, ps[0])]
        size = max(1, BATCH_SAMPLES // max(self.n, 1))
        out: list[_Linear | None] = []
        for k in range(0, len(ps), size):
            part = None if owners is None else owners[k : k + size]
            out += self._linear_many(order, ps[k : k + size], owners=part)
        return out

    def _outputs_of(
        self, order: int, ps: list[Array], lins: list[_Linear | None]
    ) -> list[Array | None]:
        """Outputs of each candidate from its linear loop (through the fin limit if any)."""
        out: list[Array | None] = []
        for p, lin in zip(ps, lins, strict=True):
            y = None if lin is None else lin.outputs()
            if self.ctl.closed_loop and self.ctl.fin_limit_rad is not None:
                if y is None or np.max(np.abs(y[2])) > self.ctl.fin_limit_rad:
                    # the nuisance (unmeasured state, trim) as fitted on the linear loop:
                    # exact while the fin is free, and the saturated stretches follow from it
                    ss = model_matrices(order, p)
                    x_init = lin.x0 if lin is not None else self.x0(order, p)
                    trim = float(lin.coef[-1]) if lin is not None and self.estimate_trim else 0.0
                    y = simulate_saturated(ss, self.ctl, self.u, x_init, self.h, trim)
            out.append(y if y is not None and np.all(np.isfinite(y)) else None)
        return out

    def sse(self, order: int, p: Array) -> Array | None:
        """Sums of squared errors per output, rad^2. For the linear loop they follow from inner
        products without forming the corrected outputs:
        |r - sum c_a R_a|^2 = |r|^2 - 2 sum c_a <r, R_a> + sum c_a c_b <R_a, R_b>.
        That sum cancels when the regressors explain most of r; below CANCEL of |r|^2 it
        has lost digits (its error is about 1e-16 |r|^2), and the residual is formed
        directly instead."""
        if self.ctl.fin_limit_rad is not None:
            return super().sse(order, p)
        lin = self._linear(order, p)
        if lin is None:
            return None
        if lin.products is None:
            out = np.einsum("ij,ij->i", lin.gap, lin.gap)
        else:
            rr, rR, RR = lin.products
            c = lin.coef
            out = rr - 2 * (c @ rR) + np.einsum("a,b,abj->j", c, c, RR)
            if np.any(out < CANCEL * rr):
                d = lin.outputs() - self.measured
                out = np.einsum("ij,ij->i", d, d)
        return out if np.all(np.isfinite(out)) else None


class JointCost(Cost):
    """J over several logs of one configuration: RMS errors pooled over all their samples
    (T in (33) is then the total duration). Each log keeps its own initial state."""

    def __init__(self, costs: list[CostFunction]) -> None:
        self.costs = costs
        longest = max(costs, key=lambda c: c.n)
        self.log = longest.log  # the equation-error starts use this one
        self.ctl_of_log = longest.ctl_of_log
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

    def initial_states(self, order: int, p: Array) -> list[Array] | None:
        out: list[Array] = []
        for c in self.costs:
            x = c.initial_states(order, p)
            if x is None:
                return None
            out += x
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

    def outputs_many(self, order: int, ps: list[Array]) -> list[Array | None]:
        """Every log's outputs of each candidate, side by side."""
        per_log = [c.outputs_many(order, ps) for c in self.costs]
        out: list[Array | None] = []
        for ys in zip(*per_log, strict=True):
            out.append(None if any(y is None for y in ys) else np.hstack(ys))
        return out

    def outputs(self, order: int, p: Array) -> Array | None:
        return self.outputs_many(order, [p])[0]


def residuals_across(costs: list[Cost], order: int, ps: list[Array]) -> list[Array | None]:
    """Residuals of each candidate ``ps[i]`` on ``costs[i]``: costs that fly the same input
    on the same grid (a bootstrap's resampled copies of one log) are simulated as one batch,
    any others each by its own."""
    first = costs[0] if costs else None
    if isinstance(first, CostFunction) and all(first.shares_input_with(c) for c in costs):
        owners = [c for c in costs if isinstance(c, CostFunction)]
        return first.residuals_for(owners, order, ps)
    out: list[Array | None] = [None] * len(ps)
    groups: dict[int, list[int]] = {}
    for i, c in enumerate(costs):
        groups.setdefault(id(c), []).append(i)
    for idx in groups.values():
        for i, r in zip(
            idx, costs[idx[0]].residuals_many(order, [ps[i] for i in idx]), strict=True
        ):
            out[i] = r
    return out
