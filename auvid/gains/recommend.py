"""Which gains to fly, and why; or "do not fly", and why.

Every gain set is checked on the loop as it will run (sampled, delayed, through the servo),
on the third-order model when there is one (the second-order model otherwise):

* ``stable``: the sampled closed loop is stable;
* ``phase_margin``: PM >= ``min_phase_margin_deg`` (default 45 deg);
* ``gain_margin``: GM >= ``min_gain_margin_db`` (default 6 dB), and a conditionally stable
  loop may also lose no more than that much gain;
* ``fin``: the pitch step (default 10 deg) does not drive the demand past the fin limit
  (not checked, and said so, when the limit is unknown);
* ``tracking``: that step settles (within 2 %, in the time flown) to at least half of the
  step (``MIN_TRACKING``): gains designed for an f0 below the vehicle's own pitch frequency
  barely control it, whatever their margins;
* robust gains only, ``proposition_6_1``: its assumptions and (22) hold.

The candidates are tried in an order of preference: the team's (``prefer``, a batch
manifest's ``flown``), else from the fit: nominal first when G0 is close to G3
(Delta / ||G0|| <= 0.25, the fit verdict's threshold), robust first otherwise; given gains
come last. The first candidate that passes every check is recommended; a preference never
makes a failing set recommended. Reasons that forbid flying anything (a fit forced past its
untrustworthy flags, a loop whose sample rate is unknown) give "do not fly" whatever the
checks say.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from auvid.control.pid import PID
from auvid.errors import DesignError, checked_init, checked_keywords
from auvid.gains.response import StepMetrics
from auvid.gains.sampled import SampledMargins

__all__ = [
    "PREFERENCES",
    "Thresholds",
    "Check",
    "Assessment",
    "Candidate",
    "Recommendation",
    "preference_order",
    "assess",
    "recommend_gains",
]

PREFERENCES = ("robust", "nominal")
MIN_TRACKING = 0.5  # the step's final value must be at least this share of the step
DESIGNED = ("nominal", "robust")


@checked_init
@dataclass(frozen=True)
class Thresholds:
    """What a gain set must reach on the sampled loop."""

    min_phase_margin_deg: float = 45.0
    min_gain_margin_db: float = 6.0

    def to_dict(self) -> dict[str, float]:
        return {
            "min_phase_margin_deg": self.min_phase_margin_deg,
            "min_gain_margin_db": self.min_gain_margin_db,
        }


@dataclass(frozen=True)
class Check:
    """One check of one gain set. ``passed`` None: could not be checked (``detail`` says
    why); it does not block a recommendation but is listed with it."""

    name: str
    passed: bool | None
    value: float | bool | None
    limit: float | bool | None
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "check": self.name,
            "passed": self.passed,
            "value": self.value,
            "limit": self.limit,
            "detail": self.detail,
        }


@dataclass(frozen=True)
class Assessment:
    """What is known of one gain set for the checks: its sampled margins and step on the
    judged model, and for robust gains whether Proposition 6.1 holds."""

    name: str
    gains: PID
    model: str  # "third_order" or "second_order"
    margins: SampledMargins
    step: StepMetrics | None
    robust_feasible: bool | None = None


@dataclass(frozen=True)
class Candidate:
    """One gain set's checks, in the order of preference."""

    name: str
    gains: PID
    model: str
    checks: tuple[Check, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed is not False for c in self.checks)

    @property
    def failures(self) -> list[Check]:
        return [c for c in self.checks if c.passed is False]

    def to_dict(self) -> dict[str, Any]:
        return {
            "gains": self.name,
            **self.gains.gains_dict(),
            "model": self.model,
            "passed": self.passed,
            "checks": [c.to_dict() for c in self.checks],
        }


def _vs(value: float, limit: float) -> str:
    """``value`` with enough decimals to differ from ``limit`` when it does (44.98, not 45.0)."""
    for d in (1, 2, 3, 4):
        if f"{value:.{d}f}" != f"{limit:.{d}f}" or value == limit:
            return f"{value:.{d}f}"
    return f"{value:.6g}"


def _model_text(model: str) -> str:
    return "G3" if model == "third_order" else "G0"


def assess(a: Assessment, th: Thresholds) -> Candidate:
    """The checks of one gain set (module docstring)."""
    m, on = a.margins, _model_text(a.model)
    checks = [
        Check(
            "stable",
            m.stable,
            m.stable,
            True,
            f"sampled closed loop on {on} {'stable' if m.stable else 'UNSTABLE'}",
        )
    ]
    pm = m.phase_margin_deg
    if pm is None:
        checks.append(
            Check(
                "phase_margin",
                m.stable,
                None,
                th.min_phase_margin_deg,
                f"no gain crossover on {on} up to Nyquist",
            )
        )
    else:
        ok = m.stable and pm >= th.min_phase_margin_deg
        checks.append(
            Check(
                "phase_margin",
                ok,
                pm,
                th.min_phase_margin_deg,
                f"PM {_vs(pm, th.min_phase_margin_deg)} deg {'>=' if ok else '<'} "
                f"{th.min_phase_margin_deg:g} on {on}",
            )
        )
    gm, down = m.gain_margin_db, m.gain_reduction_margin_db
    up_ok = gm is None or gm >= th.min_gain_margin_db
    down_ok = down is None or down <= -th.min_gain_margin_db
    gm_text = "inf" if gm is None else _vs(gm, th.min_gain_margin_db)
    detail = f"GM {gm_text} dB {'>=' if up_ok else '<'} {th.min_gain_margin_db:g} on {on}"
    if down is not None:
        detail += f"; gain may drop {-down:.1f} dB"
    checks.append(
        Check(
            "gain_margin", bool(m.stable and up_ok and down_ok), gm, th.min_gain_margin_db, detail
        )
    )
    st = a.step
    checks.append(_fin_check(st))
    if st is not None:
        checks.append(_tracking(st))
    if a.name == "robust":
        f = bool(a.robust_feasible)
        checks.append(
            Check(
                "proposition_6_1",
                f,
                f,
                True,
                "Proposition 6.1 and (22) hold"
                if f
                else "Proposition 6.1 or (22) fails: no guarantee from the error model",
            )
        )
    return Candidate(a.name, a.gains, a.model, tuple(checks))


def _fin_check(st: StepMetrics | None) -> Check:
    """The step's fin demand against the limit flown: the fin's in degrees, or the command's
    own clamp where delta is the autopilot's command; unchecked where no limit is known."""
    if st is None:
        return Check("fin", None, None, None, "no step flown")
    fin = st.fin
    if fin.fin_limit_deg is None and fin.checked:  # delta is the autopilot's command
        cmd_peak = math.radians(fin.peak_fin_deg)
        return Check(
            "fin",
            not fin.saturated and not fin.diverged,
            cmd_peak,
            1.0,
            f"peak command {cmd_peak:.3f} on a {st.step_deg:g} deg step, "
            f"{'beyond' if fin.saturated else 'within'} the command's clamp (+-1); the fin "
            "limit in degrees is not checked (no fin per command)",
        )
    if fin.fin_limit_deg is None:
        return Check(
            "fin",
            None,
            fin.peak_fin_deg,
            None,
            f"peak fin {fin.peak_fin_deg:.1f} deg on a {st.step_deg:g} deg "
            "step; fin limit unknown, saturation not checked",
        )
    ok = not fin.saturated and not fin.diverged
    # the limit the demand met: the fin's, or the command's clamp where it binds first (an
    # autopilot's +-1 times a fin per command smaller than the fin limit)
    limit = fin.fin_limit_deg if fin.clamp_deg is None else fin.clamp_deg
    where = (
        f"{limit:g} deg"
        if fin.clamp_deg is None
        else f"the command's clamp (+-1, {_vs(limit, fin.fin_limit_deg)} deg of fin, inside the "
        f"{fin.fin_limit_deg:g} deg fin limit)"
    )
    peak = _vs(fin.peak_fin_deg, limit)
    if fin.saturated:
        said = (
            f"beyond {where} on a {st.step_deg:g} deg step, saturated {fin.time_saturated_s:.2f} s"
        )
    else:  # within the limit: a loop that diverges fails on its own account
        said = f"within {where} on a {st.step_deg:g} deg step" + (
            ", but the loop diverges" if fin.diverged else ""
        )
    return Check("fin", ok, fin.peak_fin_deg, limit, f"peak fin {peak} deg {said}")


def _tracking(st: StepMetrics) -> Check:
    share = None if st.final_deg is None else st.final_deg / st.step_deg
    if share is None:
        return Check("tracking", False, None, MIN_TRACKING, "the step has no final value")
    if share < MIN_TRACKING:
        return Check(
            "tracking",
            False,
            share,
            MIN_TRACKING,
            f"the step settles to {st.final_deg:.2f} of {st.step_deg:g} deg: the loop "
            "barely controls pitch",
        )
    if st.settling_time_s is None:
        return Check(
            "tracking",
            False,
            share,
            MIN_TRACKING,
            f"the step does not settle within the {st.fin.duration_s:.0f} s flown",
        )
    return Check(
        "tracking",
        True,
        share,
        MIN_TRACKING,
        f"the step settles to {st.final_deg:.2f} of {st.step_deg:g} deg in "
        f"{st.settling_time_s:.1f} s",
    )


def preference_order(
    available: Sequence[str], rel_delta: float | None, prefer: str | None, threshold: float
) -> tuple[tuple[str, ...], str]:
    """The candidates in order of preference and why. ``available``: the gain sets there are
    (nominal, robust, given); ``rel_delta``: Delta(G0, G3) / ||G0|| (None without G3)."""
    if prefer is not None and prefer not in PREFERENCES:
        raise DesignError.bad_value("prefer", prefer, 'use "robust" or "nominal"')
    designed = [g for g in DESIGNED if g in available]
    if prefer is not None:
        why = f"{prefer} preferred (as asked)"
        first = [prefer] if prefer in designed else []
        if prefer not in designed:
            why += f"; there are no {prefer} gains"
    elif "robust" not in designed:
        first, why = [], "nominal only: no robust gains (no third-order model or no error model)"
    elif rel_delta is not None and rel_delta <= threshold:
        first = ["nominal"]
        why = (
            f"nominal preferred: G0 is close to G3 (Delta/||G0|| = {rel_delta:.2f} <= "
            f"{threshold:g}), so the second-order design holds"
        )
    else:
        first = ["robust"]
        rd = "" if rel_delta is None else f" (Delta/||G0|| = {rel_delta:.2f} > {threshold:g})"
        why = f"robust preferred: G0 leaves out part of G3{rd}; the robust gains cover it"
    order = first + [g for g in designed if g not in first]
    if "given" in available:
        order.append("given")
    return tuple(order), why


@checked_init
@dataclass(frozen=True)
class Recommendation:
    """The gain set to fly (``fly``; None: do not fly), why, and every candidate's checks."""

    fly: str | None
    gains: PID | None
    reason: str
    order: tuple[str, ...]
    order_reason: str
    candidates: tuple[Candidate, ...]
    blockers: tuple[str, ...]
    thresholds: Thresholds
    unchecked: tuple[str, ...] = field(default=())
    #: the gains to fly in the autopilot's own names (an autopilot law's outer gains)
    parameters: dict[str, float] | None = None
    #: the fin travel, deg, the set to fly needs on the step when the fin limit is unknown
    #: (its fin demand unchecked); None: checked, or nothing to fly
    fin_needed_deg: float | None = None

    @property
    def decision(self) -> str:
        return "fly" if self.fly is not None else "do_not_fly"

    def candidate(self, name: str) -> Candidate | None:
        return next((c for c in self.candidates if c.name == name), None)

    def line(self) -> str:
        """One line for the terminal."""
        if self.fly is None or self.gains is None:
            return f"do not fly: {self.reason}"
        g = self.gains
        ki = f", Ki = {g.ki:.3f}" if g.has_integral else ""
        named = "".join(f"{k} = {v:.4g}, " for k, v in (self.parameters or {}).items())
        what = f"fly the {self.fly} gains ({named}Kp = {g.kp:.3f}, Kd = {g.kd:.3f}{ki})"
        if self.fin_needed_deg is not None:
            # never a plain "fly" on a fin demand nobody checked: say what it needs
            what += (
                f" ONLY IF the fin can travel {self.fin_needed_deg:.1f} deg (fin limit "
                "unknown, saturation not checked: give the fin limit)"
            )
        return f"{what}: {self.reason}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "decision": self.decision,
            "gains": self.fly,
            **({} if self.gains is None else self.gains.gains_dict()),
            "parameters": self.parameters,
            "fin_needed_deg": self.fin_needed_deg,
            "reason": self.reason,
            "line": self.line(),
            "order": list(self.order),
            "order_reason": self.order_reason,
            "blockers": list(self.blockers),
            "unchecked": list(self.unchecked),
            "thresholds": self.thresholds.to_dict(),
            "candidates": [c.to_dict() for c in self.candidates],
        }


def _fails(c: Candidate) -> str:
    """What fails, said once: an unstable loop's margins and step say nothing more."""
    fails = c.failures
    if any(x.name == "stable" for x in fails):
        fails = [x for x in fails if x.name == "stable"]
    return f"{c.name} fails: " + "; ".join(x.detail for x in fails)


@checked_keywords
def recommend_gains(
    assessments: Mapping[str, Assessment],
    order: Sequence[str],
    order_reason: str,
    thresholds: Thresholds,
    blockers: Sequence[str] = (),
) -> Recommendation:
    """The first candidate in ``order`` that passes every check, unless a blocker forbids
    flying; see the module docstring."""
    cands = tuple(assess(assessments[n], thresholds) for n in order if n in assessments)
    unchecked = tuple(f"{c.name}: {x.detail}" for c in cands for x in c.checks if x.passed is None)
    chosen = next((c for c in cands if c.passed), None)
    skipped = [c for c in cands if chosen is None or cands.index(c) < cands.index(chosen)]
    if blockers:
        reason = "; ".join(blockers)
        return Recommendation(
            None,
            None,
            reason,
            tuple(order),
            order_reason,
            cands,
            tuple(blockers),
            thresholds,
            unchecked,
        )
    if chosen is None:
        reason = "; ".join(_fails(c) for c in cands) or "no gain set to check"
        return Recommendation(
            None, None, reason, tuple(order), order_reason, cands, (), thresholds, unchecked
        )
    passed = "; ".join(x.detail for x in chosen.checks if x.passed and x.name not in ("stable",))
    parts = (
        [order_reason]
        if not skipped
        else [f"{order_reason}, but " + "; ".join(_fails(c) for c in skipped)]
    )
    parts.append(f"{chosen.name} passes: {passed}")
    notes = [x.detail for x in chosen.checks if x.passed is None]
    if notes:
        parts.append("not checked: " + "; ".join(notes))
    fin = next((x for x in chosen.checks if x.name == "fin"), None)
    needed = (
        float(fin.value)
        if fin is not None and fin.passed is None and isinstance(fin.value, int | float)
        else None
    )
    return Recommendation(
        chosen.name,
        chosen.gains,
        ". ".join(parts),
        tuple(order),
        order_reason,
        cands,
        (),
        thresholds,
        unchecked,
        fin_needed_deg=needed,
    )
