"""The time a fit flies: a log's flying spans cut out of it, each flown by the law in force
then, and why a log has none, too little, or no pitch excitation in it.

An autopilot's log says when the vehicle was armed and in which mode
(:attr:`FlightLog.flying <auvid.logs.flightlog.FlightLog.flying>`, from the mode tables of
:mod:`auvid.logs.flying`). :func:`gate` turns it into the pieces a joint fit takes
(:func:`auvid.identify.estimate.fit_logs`: each piece its own initial state and trim):

- a log that records no arming or mode (MCAP, CSV, arrays) is one piece, as it is;
- ``[fit] gating = false`` makes the whole log one piece too;
- otherwise each flying span inside the grid (``[conditioning] start_s`` and ``end_s`` crop
  first) is a piece, and spans shorter than :data:`~auvid.identify.readiness.MIN_LOG_S` are
  left out, each with why. Where the law's parameters changed in flight, each piece flies
  the law of the parameters in force during it (:func:`law_in_force`).

The refusals (:meth:`Gated.refusal`), each one line naming the file: a log that never flies
the loop (``never armed (ARM.ArmState); auvid needs a flight with the pitch loop closed``),
too little flying time, and flying time without pitch excitation (:class:`Excitation`:
the commanded pitch moving less than :data:`MIN_EXCITATION_DEG` within a span). The last
one a fit can be forced past (``--force``); it is then flagged ``not_excited``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from auvid.config import FitSettings
from auvid.control.law import Law
from auvid.errors import ConfigError
from auvid.identify.cost import loop_input
from auvid.identify.readiness import MIN_DURATION_S, MIN_LOG_S, fit_problems
from auvid.logs.flightlog import FlightLog
from auvid.logs.flying import NEEDS, Flying, FlyingSpan, law_parameter_names

__all__ = [
    "MIN_EXCITATION_DEG",
    "NEEDS",
    "Piece",
    "Span",
    "not_flying",
    "Excitation",
    "Gated",
    "gate",
    "law_in_force",
    "excitation_of",
    "fit_refusals",
]

#: The least peak-to-peak motion of the commanded pitch within one flying span, deg, for
#: the flying time to identify a pitch model from: ten times the 0.1-0.3 deg noise of an
#: autopilot's attitude estimate, and a fifth of the paper's +-5 deg steps. Below it the
#: response is mostly noise and trim, and a fit comes out confident and wrong.
MIN_EXCITATION_DEG = 2.0
LOOP_OFF = "loop off or law mismatch"
NOT_FLYING = "not armed, or in a mode that does not close the pitch loop"


@dataclass(frozen=True)
class Piece:
    """One stretch a fit flies: its samples (a log of their own), the law that flew them,
    and the mode it was flown in ("" for a log without modes)."""

    log: FlightLog
    law: Law
    mode: str = ""


@dataclass(frozen=True)
class Span:
    """A stretch of a log, s from its first sample (as ``window_s``), and why it was fitted
    or left out; ``file`` names the log when a fit has several."""

    start_s: float
    end_s: float
    reason: str
    file: str = ""

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"start_s": self.start_s, "end_s": self.end_s}
        if self.file:
            out["file"] = self.file
        out["reason"] = self.reason
        return out


@dataclass(frozen=True)
class Excitation:
    """The pitch excitation of the flying time: the largest peak-to-peak of the loop's input
    (``signal``: theta_r closed loop, delta open loop) within one piece, deg, and of theta,
    over ``flying_s`` seconds; excited when the input moves by ``needed_deg`` or more."""

    signal: str
    range_deg: float
    theta_range_deg: float
    flying_s: float
    needed_deg: float = MIN_EXCITATION_DEG

    @property
    def excited(self) -> bool:
        return self.range_deg >= self.needed_deg

    def text(self) -> str:
        """What was measured, in words."""
        return (
            f"{self.signal} moved at most {self.range_deg:.2g} deg peak to peak within a span "
            f"(theta {self.theta_range_deg:.2g} deg) in {self.flying_s:.1f} s of flying time; "
            f"a fit needs {self.needed_deg:g} deg of commanded pitch motion"
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "signal": self.signal,
            "range_deg": self.range_deg,
            "theta_range_deg": self.theta_range_deg,
            "flying_s": self.flying_s,
            "needed_deg": self.needed_deg,
            "excited": self.excited,
        }


@dataclass(frozen=True)
class Gated:
    """A log as a fit takes it: the log as read, the ``pieces`` to fit, whether they are
    its flying spans (``gated``), the spans ``left_out`` (each with why), the pitch
    ``excitation`` of the flying time (autopilot logs only) and ``problem``: why no fit can
    run on it, one line naming the file (None when one can)."""

    log: FlightLog
    pieces: tuple[Piece, ...]
    gated: bool
    left_out: tuple[str, ...] = ()
    excitation: Excitation | None = None
    problem: str | None = None
    windows: tuple[Span, ...] = ()
    excluded: tuple[Span, ...] = ()

    @property
    def not_excited(self) -> bool:
        return self.excitation is not None and not self.excitation.excited

    @property
    def fitted_s(self) -> float:
        return sum(p.log.duration_s for p in self.pieces)

    def refusal(self, force: bool = False) -> str | None:
        """Why a fit refuses this log, one line; with ``force``, flying time without
        pitch excitation is fitted anyway (and flagged), the other refusals stand."""
        if self.problem is not None:
            return self.problem
        if self.not_excited and not force:
            assert self.excitation is not None
            return (
                f"{self.log.path}: closed-loop time without pitch excitation: "
                f"{self.excitation.text()}; fly steps or a doublet in commanded pitch "
                "(--force fits it anyway, flagged not_excited)"
            )
        return None

    def spans(self) -> list[dict[str, Any]]:
        """The pieces as ``[{start_s, end_s, mode}]``, s from the log's first sample."""
        out = []
        for p in self.pieces:
            w = p.log.window_s or [0.0, p.log.duration_s]
            out.append({"start_s": w[0], "end_s": w[1], "mode": p.mode})
        return out


def not_flying(flying: Flying) -> str:
    """Why a log has no flying span, and what auvid needs (or, where the log cannot tell
    when the loop flies, how to fit it whole)."""
    if not flying.told:
        return (
            f"{flying.why}, so auvid cannot tell when the pitch loop flies; [fit] gating = "
            "false fits the whole log"
        )
    return f"{flying.why}; {NEEDS}"


def law_in_force(law: Law, log: FlightLog, span: FlyingSpan, first: FlyingSpan) -> Law:
    """The law that flew ``span`` of ``log``: ``law`` with the log's parameters in force then,
    where ``law`` flies the log's own parameters (its values are the log's during the
    ``first`` flying span; a law given otherwise, a params file with other values or a PID,
    flies every span as it is)."""
    names = law_parameter_names(law)
    logged, flying = log.parameters, log.flying
    if not names or logged is None or flying is None:
        return law
    own: dict[str, float] = getattr(law, "parameters")()  # noqa: B009 (a preset's, by name)

    def values_at(s: FlyingSpan) -> dict[str, float]:
        # mid-span: a span starts where a change falls, and never holds another
        return logged.at(flying.origin_s + 0.5 * (s.start_s + s.end_s))

    start = values_at(first)
    if any(k in start and start[k] != own[k] for k in names):
        return law  # not the log's parameters
    t_mid = flying.origin_s + 0.5 * (span.start_s + span.end_s)
    bad = logged.nonfinite_at(names, t_mid)
    if bad is not None:  # the law in force cannot be flown, and must not be dropped silently
        raise ConfigError(
            f"{log.path}: {bad.name} is set to {bad.value:g} in flight ({logged.source} at "
            f"{bad.t_s:.1f} s on the log's clock): not a value the {law.type} law can fly, so "
            f"the span from {span.start_s:.1f} s cannot be fitted; fit the time before it "
            "([conditioning] end_s), or give the value that flew in [controller] params"
        )
    now = values_at(span)
    changed = {k: now[k] for k in names if k in now and now[k] != own[k]}
    if not changed:
        return law
    from auvid.control.presets import preset_law

    values = {**own, **changed}

    def need(name: str, why: str) -> float:
        return values[name]

    rate = next((changed[k] for k in ("SCHED_LOOP_RATE", "IMU_GYRO_RATEMAX") if k in changed), None)
    timing = {
        "rate_hz": rate if rate is not None else law.rate_hz,
        "delay_samples": law.delay_samples,
        "fin_per_command_deg": getattr(law, "fin_per_command_deg", None),
        "fin_limit_rad": law.fin_limit_rad,
        "params_file": getattr(law, "params_file", None),
        "params_sha256": getattr(law, "params_sha256", None),
    }
    try:
        return preset_law(law.type, values, need, **timing)
    except ConfigError as e:
        raise ConfigError(
            f"{log.path}: the parameters in force from {span.start_s:.1f} s (set in flight): {e}"
        ) from None


def excitation_of(pieces: tuple[Piece, ...]) -> Excitation:
    """The pitch excitation of ``pieces`` (:class:`Excitation`)."""
    closed = all(p.law.closed_loop and p.log.theta_r is not None for p in pieces)
    rng = max((float(np.ptp(loop_input(p.log, p.law))) for p in pieces), default=0.0)
    th = max((float(np.ptp(p.log.theta)) for p in pieces), default=0.0)
    return Excitation(
        "theta_r" if closed else "delta",
        math.degrees(rng),
        math.degrees(th),
        sum(p.log.duration_s for p in pieces),
    )


def _span_text(s: FlyingSpan) -> str:
    return f"{s.mode} {s.start_s:.1f}-{s.end_s:.1f} s"


def gate(log: FlightLog, law: Law, settings: FitSettings | None = None) -> Gated:
    """The pieces of ``log`` a fit flies under ``law`` (module docstring)."""
    st = settings or FitSettings()
    flying = log.flying
    if flying is None:
        return Gated(log, (Piece(log, law),), gated=False)
    if not st.gating:
        whole = (Piece(log, law),)
        return Gated(log, whole, gated=False, excitation=excitation_of(whole))
    if not flying.spans:
        return Gated(log, (), gated=True, problem=f"{log.path}: {not_flying(flying)}")
    pieces: list[Piece] = []
    left_out: list[str] = []
    off = _not_flying_spans(log, flying)
    for span in flying.spans:
        part = log.between(span.start_s, span.end_s)
        if part is None:
            left_out.append(f"{_span_text(span)}: outside the time conditioned")
        elif part.duration_s < MIN_LOG_S:
            left_out.append(
                f"{_span_text(span)}: {part.duration_s:.1f} s within the time conditioned, "
                f"shorter than the {MIN_LOG_S:g} s a span needs"
            )
            off.append(
                Span(span.start_s, span.end_s, f"{LOOP_OFF}: flies {part.duration_s:.1f} s only")
            )
        else:
            part = replace(part, flying=Flying((span,), origin_s=flying.origin_s))
            pieces.append(Piece(part, law_in_force(law, log, span, flying.spans[0]), span.mode))
    spans = ", ".join(_span_text(s) for s in flying.spans)
    if not pieces:
        return Gated(
            log,
            (),
            gated=True,
            left_out=tuple(left_out),
            problem=(
                f"{log.path}: no flying span to fit ({spans}): each is outside [conditioning] "
                f"start_s..end_s or shorter than {MIN_LOG_S:g} s; {NEEDS} for longer"
            ),
        )
    found = tuple(pieces)
    total = sum(p.log.duration_s for p in found)
    problem = None
    if total < MIN_DURATION_S:
        problem = (
            f"{log.path}: {total:.1f} s of flying time ({spans}); a fit needs at least "
            f"{MIN_DURATION_S:g} s of it: {NEEDS} for longer"
        )
    excluded = tuple(sorted(off, key=lambda s: s.start_s))
    return Gated(
        log, found, True, tuple(left_out), excitation_of(found), problem, excluded=excluded
    )


def _not_flying_spans(log: FlightLog, flying: Flying) -> list[Span]:
    """The time of ``log`` (its grid) outside the flying spans, as spans left out."""
    w = log.window_s or [0.0, log.duration_s]
    edges = [(s.start_s, s.end_s) for s in flying.spans]
    out, t = [], w[0]
    for a, b in edges:
        if a > t + 0.5 * log.dt and a > w[0]:
            out.append(Span(t, min(a, w[1]), f"{LOOP_OFF}: {NOT_FLYING}"))
        t = max(t, b)
    if t < w[1] - 0.5 * log.dt:
        out.append(Span(t, w[1], f"{LOOP_OFF}: {NOT_FLYING}"))
    return [s for s in out if s.end_s > s.start_s]


def fit_refusals(g: Gated, settings: FitSettings | None = None) -> list[str]:
    """Every reason a fit would refuse the log ``g`` was cut from, each one line naming the
    file: the gating's refusal (:meth:`Gated.refusal`), else what
    :func:`~auvid.identify.readiness.fit_problems` finds in each piece (what ``auvid
    inspect`` calls not ready to fit). Empty when a fit can run."""
    why = g.refusal()
    if why is not None:
        return [why]
    minimum = MIN_DURATION_S if len(g.pieces) == 1 else MIN_LOG_S
    out: list[str] = []
    for p in g.pieces:
        for problem in fit_problems(p.log, p.law, settings, minimum):
            line = f"{g.log.path}: {problem}"
            if line not in out:
                out.append(line)
    return out
