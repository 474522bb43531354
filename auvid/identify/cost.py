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

from auvid.config.settings import COMMAND_WEIGHT
from auvid.control.law import Law
from auvid.identify.lawrun import reaches_limits
from auvid.logs.flightlog import FlightLog
from auvid.loopbatch import LoopBatch
from auvid.models import (
    StateSpaceMatrices,
    model_arrays,
    second_order_matrices,
    third_order_matrices,
)
from auvid.sampling import (
    commands_in_flight,
    delay_in_samples,
    law_states,
    loop_batch_of,
    loop_state,
    ticks_per_sample,
)
from auvid.simulate import simulate_clamped, simulate_saturated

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
BATCH_SAMPLES = 2_000_000  # samples per log simulated at once (candidates x log length)


def model_matrices(order: int, p: Array) -> StateSpaceMatrices:
    """The candidate's state space: p = [A33, A34, B31] or [b1, b0, a2, a1, a0]."""
    return second_order_matrices(*p) if order == 2 else third_order_matrices(*p)


def loop_input(log: FlightLog, controller: Law) -> Array:
    """What drives the simulated loop: theta_r closed loop, the logged delta open loop."""
    if not controller.closed_loop:
        return log.delta
    assert log.theta_r is not None  # a closed-loop log without theta_r is refused on reading
    return log.theta_r


def _local_fit(t: Array, y: Array, span_s: float) -> float:
    """Value at t[0] of a quadratic fitted over the first ``span_s`` seconds (filters noise).
    The span ends half a sample short, so that a sample at its very end is left out whether
    its stamp rounds just below or just above it (stamps of 1.7e9 s, as epoch nanoseconds
    scaled to seconds, are only good to 2e-7 s)."""
    k = min(t.size - 1, 10)
    half = 0.5 * (t[k] - t[0]) / k if k > 0 else 0.0
    m = max(5, int(np.searchsorted(t, t[0] + span_s - half)))
    return float(np.polyfit(t[:m] - t[0], y[:m], 2)[2])


class Cost:
    """What every cost shares: J and the RMS errors from :meth:`sse` against ``measured``."""

    log: FlightLog
    ctl_of_log: Law
    n: int
    measured: Array
    weights: Array
    scales: Array
    nfev: int

    def outputs(self, order: int, p: Array) -> Array | None:
        raise NotImplementedError

    #: a discrete law's clamps were neared in the logged flight (reaches_limits)
    near_limits: bool = False

    @property
    def saturable(self) -> bool:
        """Whether the loop can be nonlinear in this fit: J is then only piecewise smooth (a
        fin's switching times fall on samples or ticks), and every candidate is simulated
        alone. A continuous law with a fin limit always; a discrete law whose clamps (the
        command's bound, its clamped states) the logged flight came near."""
        c = self.ctl_of_log
        if not c.closed_loop:
            return False
        if c.discrete:
            return self.near_limits
        return c.fin_limit_rad is not None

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
        """RMS errors of theta (deg), q (deg/s) and delta (deg, or a command's own unit when
        delta is the autopilot's command) on the fitted samples."""
        e = self.sse(order, p)
        return None if e is None else np.sqrt(np.maximum(e, 0.0) / self.n) * self.scales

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
    """A candidate's linear-loop fit: its residuals (simulated minus measured, channels x
    samples, finite), their sums of squares per channel, the nuisance coefficients ``coef``
    and the initial state they give."""

    measured: Array  # the cost's, shared
    residual: Array
    sse: Array
    coef: Array
    x0: Array

    def outputs(self) -> Array:
        """The simulated outputs (a new array)."""
        return self.measured + self.residual


class CostFunction(Cost):
    """J of a candidate model on one log (optionally on samples [0, n_fit) only)."""

    def __init__(
        self,
        log: FlightLog,
        controller: Law,
        tau_s: float = 1.0,
        n_fit: int | None = None,
        estimate_trim: bool = False,
        *,
        command_weight: float = COMMAND_WEIGHT,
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
        # the channels' units as reported (deg, deg/s, and deg or a command's own), and their
        # weights in J: a command counts as command_weight deg of fin per unit
        cmd = controller.closed_loop and controller.command_units
        self.scales = np.array([DEG, DEG, 1.0 if cmd else DEG][: len(rows)])
        self.weights = np.array([1.0, tau_s, command_weight if cmd else 1.0][: len(rows)])
        self.weights = self.weights * np.array([DEG, DEG, 1.0 if cmd else DEG][: len(rows)])
        self.w2 = (self.weights / DEG) ** 2  # weights of the least-squares coefficients
        self.theta0 = _local_fit(log.t, log.theta, 0.3)
        self.q0 = _local_fit(log.t, log.q, 0.3)
        # the command at the start: the fin logged delay_samples later in a digital loop
        d = int(math.ceil(delay_in_samples(controller, self.h)))
        self.delta0 = _local_fit(log.t[d:], log.delta[d:], 0.3)
        self.near_limits = reaches_limits(log, controller)
        self.nfev = 0
        self._last: tuple[tuple[int, bytes, bytes | None], _Linear | None] | None = None

    def x0(self, order: int, p: Array) -> Array:
        """Initial state from the first samples: theta, q measured (local quadratic fits); the
        third-order model's unmeasured state starts at 0 and is estimated in :meth:`outputs`;
        the law's state is set so that its command matches the logged delta; a digital loop's
        commands in flight at the start are the fins logged next (the command j + 1 ticks old
        reaches the fin at tick d - 1 - j)."""
        plant = np.array([self.q0, self.theta0] if order == 2 else [0.0, self.q0, self.theta0])
        c = self.ctl
        if not c.closed_loop:
            return plant
        w0 = np.array([float(self.u[0]), self.theta0, self.q0])
        law_x = c.initial_state(w0, self.delta0 / c.fin_per_command_rad, self.h)
        d, N = commands_in_flight(c), ticks_per_sample(c, self.h)
        flight = np.array([float(self.log.delta[(d - 1 - j) // N]) for j in range(d)])
        return loop_state(plant, c, self.h, law_x=law_x, commands=flight)

    def law_direction(self, order: int) -> Array | None:
        """How the loop's initial state moves with the law's initial command (per rad of fin):
        the law's state (its integrator, where it has one) is a nuisance fitted with the
        others, as the command at the start is known only as well as a local fit of the first
        samples gives it (noise, or a step in theta_r where a span starts, would otherwise
        stay in the integrator for the whole log). None for a law without states."""
        c = self.ctl
        if not c.closed_loop or not law_states(c, self.h):
            return None
        w0 = np.array([float(self.u[0]), self.theta0, self.q0])
        unit = 1.0 / c.fin_per_command_rad
        step = c.initial_state(w0, unit, self.h) - c.initial_state(w0, 0.0, self.h)
        if not np.any(step):
            return None
        return loop_state(np.zeros(order), c, self.h, law_x=step)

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
        candidate: the third-order model's unmeasured initial state (its free response) and,
        with ``estimate_trim``, a constant fin offset (its step response: a constant minus a
        free response). None for an unusable candidate. ``coef`` given: use those
        coefficients (fitted elsewhere, e.g. on the fitted part of a log that is validated
        on the rest) instead of fitting them here.

        Every regressor is a level plus a free response, so the least-squares products come
        without forming one: from the free responses' states at the chunk starts, a chunk's
        Gram matrix of C Ad^l gives their inner products, and each chunk of the base
        residual against C Ad^l their products with it (:meth:`LoopBatch.free_products`).
        The fitted regressors then add up to one level and one free response, from the
        combined initial state, added to the base residual in place.

        The candidates ``ps`` (of one order) are simulated together as one batch of loops.
        ``owners``: the cost each candidate is measured against (:func:`residuals_across`;
        costs of the same input on the same grid), else this one."""
        out: list[_Linear | None] = [None] * len(ps)
        loops, keep = loop_batch_of(
            *model_arrays(order, np.array(ps, dtype=float)), self.ctl, self.h, self.estimate_trim
        )
        if loops is None:
            return out
        b, N = loops.size, self.n
        if owners is None:  # the measured initial state: the same for every candidate
            x0 = self.x0(order, ps[0])
            x0s = np.repeat(x0[None], b, axis=0)
            measured = [self.measured] * b
        else:
            x0s = np.array([owners[i].x0(order, ps[i]) for i in keep])
            measured = [owners[i].measured for i in keep]
        # the base residual d, simulated minus measured, in place, zero past the log
        Y = loops.run(self.u, x0s, padded=True)[0]
        d = Y[:, :, :N]
        if owners is None:
            np.subtract(d, self.measured, out=d)
        else:
            for j in range(b):
                np.subtract(d[j], measured[j], out=d[j])
        Y[:, :, N:] = 0.0
        # the regressors: a level per channel plus a free response from X0
        X0: list[Array] = []  # each (B, n)
        lv: list[Array] = []  # each (B, channels)
        if order == 3:  # the unmeasured state
            e1 = np.zeros((b, loops.n))
            e1[:, 0] = 1.0
            X0.append(e1)
            lv.append(np.zeros((b, loops.p)))
        law_dir = self.law_direction(order)
        if law_dir is not None:  # the law's initial command (see law_direction)
            X0.append(np.repeat(law_dir[None], b, axis=0))
            lv.append(np.zeros((b, loops.p)))
        if self.estimate_trim:  # a unit fin offset: C x_inf minus the free response from x_inf
            x_inf = loops.step_state()
            X0.append(-x_inf)
            lv.append((loops.C @ x_inf[:, :, None])[:, :, 0])
        m = len(X0)
        if m:
            starts = loops.free_starts(np.stack(X0, axis=1), -(-loops.free_length(N) // loops.L))
            levels = np.stack(lv, axis=1)
        if m and coef is None:
            c_fit = self._coefficients(loops, Y, starts, levels)
        else:
            given = np.zeros(0) if m == 0 else np.asarray(coef, dtype=float)
            c_fit = np.broadcast_to(given, (b, m))
        usable = np.all(np.isfinite(c_fit), axis=1)
        if m:  # the fitted regressors: one level and one free response each candidate
            c_safe = np.where(usable[:, None], c_fit, 0.0)
            if self.estimate_trim:  # (only the trim's regressor has a level)
                d += (c_safe[:, None] @ levels)[:, 0][:, :, None]
            joint = np.einsum("ba,bacn->bcn", c_safe, starts)[:, None]
            span = min(N, joint.shape[2] * loops.L)
            d[:, :, :span] += loops.free_of(joint, span)[:, 0]
        sse = np.einsum("bij,bij->bi", d, d)
        usable &= np.all(np.isfinite(sse), axis=1)  # finite only when every residual is
        for j, i in enumerate(keep):
            if usable[j]:
                cj = np.array(c_fit[j])
                x = x0s[j].copy()
                if order == 3:
                    x[0] += cj[0]
                if law_dir is not None:
                    x += cj[int(order == 3)] * law_dir
                out[i] = _Linear(measured[j], d[j], sse[j], cj, x)
        return out

    def _coefficients(self, loops: LoopBatch, D: Array, starts: Array, levels: Array) -> Array:
        """The weighted least-squares coefficients c (B x m; nan where singular) of the
        regressors R_a = levels[a] + the free response with chunk starts ``starts[a]`` that
        best cancel the base residual D (B x channels x padded samples, zero past the log):
        sum_j w2_j |D_j + sum_a c_a R_aj|^2 is least."""
        N = self.n
        span = min(N, starts.shape[2] * loops.L)  # where the free responses are not yet 0
        ff, fsum, Df = loops.free_products(starts, span, D)  # (B, p, m, m), (B, p, m) x 2
        RR = ff.transpose(0, 2, 3, 1).copy()  # (B, m, m, p)
        rR = Df.transpose(0, 2, 1).copy()  # (B, m, p)
        if self.estimate_trim:  # (only the trim's regressor has a level)
            fs = fsum.transpose(0, 2, 1)  # (B, m, p)
            RR += levels[:, :, None] * levels[:, None, :] * N
            RR += levels[:, :, None] * fs[:, None] + fs[:, :, None] * levels[:, None, :]
            rR += levels * D.sum(axis=2)[:, None, :]
        c = np.full(starts.shape[:2], np.nan)
        for j, cj in enumerate(_solve_each(RR @ self.w2, -(rR @ self.w2))):
            if cj is not None:
                c[j] = cj
        return c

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
        """Residuals of each candidate; on the linear loop the ones the least-squares fit
        formed (through :meth:`Cost.residuals_many` when the fin saturates)."""
        if self.saturable:
            return super().residuals_many(order, ps)
        self.nfev += len(ps)
        return [None if lin is None else lin.residual for lin in self._linear_batches(order, ps)]

    def residuals_for(
        self, owners: list[CostFunction], order: int, ps: list[Array]
    ) -> list[Array | None]:
        """Residuals of each candidate ``ps[i]`` against the data of ``owners[i]`` (costs of
        the same input on the same grid as this one, e.g. a bootstrap's resampled logs),
        simulated as one batch; one evaluation of each owner's."""
        for o in owners:
            o.nfev += 1
        lins = self._linear_batches(order, ps, owners)
        return [None if lin is None else lin.residual for lin in lins]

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
            and not self.saturable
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
        lim = self.ctl.fin_limit_rad if self.saturable else None
        for p, lin in zip(ps, lins, strict=True):
            y = None if lin is None else lin.outputs()
            if self.saturable and self.ctl.discrete:
                ss = model_matrices(order, p)
                x_init = lin.x0 if lin is not None else self.x0(order, p)
                trim = float(lin.coef[-1]) if lin is not None and self.estimate_trim else 0.0
                y = simulate_clamped(ss, self.ctl, self.u, x_init, self.h, trim)
            elif lim is not None and (y is None or np.max(np.abs(y[2])) > lim):
                # the nuisance (unmeasured state, trim) as fitted on the linear loop: exact
                # while the fin is free, and the saturated stretches follow from it
                ss = model_matrices(order, p)
                x_init = lin.x0 if lin is not None else self.x0(order, p)
                trim = float(lin.coef[-1]) if lin is not None and self.estimate_trim else 0.0
                y = simulate_saturated(ss, self.ctl, self.u, x_init, self.h, trim)
            out.append(y if y is not None and np.all(np.isfinite(y)) else None)
        return out

    def sse(self, order: int, p: Array) -> Array | None:
        """Sums of squared errors per output, rad^2."""
        if self.saturable:
            return super().sse(order, p)
        lin = self._linear(order, p)
        return None if lin is None else lin.sse


class JointCost(Cost):
    """J over several logs of one configuration: RMS errors pooled over all their samples
    (T in (33) is then the total duration). Each log keeps its own initial state."""

    def __init__(self, costs: list[CostFunction]) -> None:
        self.costs = costs
        longest = max(costs, key=lambda c: c.n)
        self.log = longest.log  # the equation-error starts use this one
        self.ctl_of_log = longest.ctl_of_log
        self.near_limits = any(c.near_limits for c in costs)
        self.n = sum(c.n for c in costs)
        self.measured = np.hstack([c.measured for c in costs])
        self.weights = costs[0].weights
        self.scales = costs[0].scales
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
        """Squared errors add up over the logs."""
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
