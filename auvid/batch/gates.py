"""Gates: what a configuration's design must reach, and which gains it would fly.

A batch's exit code from its gates is :func:`auvid.batch.result.exit_code`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from auvid.config.manifest import Gates
from auvid.errors import checked_init

if TYPE_CHECKING:
    from auvid.gains.recommend import Recommendation
    from auvid.pipeline import Design

__all__ = [
    "GateResult",
    "evaluate_gates",
    "fin_gate",
    "flown_gains",
    "flown_margin",
]


@checked_init
@dataclass(frozen=True)
class GateResult:
    """One gate on one configuration: the value reached against the limit."""

    gate: str
    limit: float | bool
    value: float | bool | None
    passed: bool
    detail: str
    seconds: float = field(default=0.0, compare=False)  # to evaluate it (a JUnit case's time)

    @property
    def message(self) -> str:
        """The outcome as a sentence with rounded numbers: what was reached, against what,
        on which gains and model (summaries, JUnit and the command line say this)."""
        return f"{self.gate} {'passes' if self.passed else 'FAILS'}: {self._reached()}"

    def _reached(self) -> str:
        v, lim = self.value, self.limit
        if self.gate == "min_phase_margin_deg":
            if v is None or isinstance(v, bool):
                return (
                    f"no phase margin (the loop is unstable); {lim:g} deg required; {self.detail}"
                )
            if not self.passed and v >= lim:  # enough margin, but the loop is unstable
                return f"the loop is unstable (PM {v:.1f} deg); {self.detail}"
            op = ">=" if v >= lim else "<"
            return f"PM {v:.1f} deg {op} {lim:g} deg, {self.detail}"
        if self.gate == "max_delta":
            if v is None or isinstance(v, bool):
                return f"{self.detail} is not finite (L2 distance, (40)); at most {lim:g} allowed"
            return (
                f"{self.detail} = {v:.3g} {'<=' if v <= lim else '>'} {lim:g} (L2 distance, (40))"
            )
        if self.gate == "require_robust_feasible":
            ok = "feasible" if v else "not feasible"
            return f"the robust design is {ok} ({self.detail})"
        return self.detail

    def to_dict(self) -> dict[str, Any]:
        return {
            "gate": self.gate,
            "limit": self.limit,
            "value": self.value,
            "passed": self.passed,
            "detail": self.detail,
            "message": self.message,
            "seconds": self.seconds,
        }


def flown_gains(design: Design, wanted: str) -> str:
    """The gain set that would be flown, by the recommendation ``auvid design`` gives
    (:meth:`auvid.pipeline.Design.recommend`) with the manifest's ``flown`` as the team's
    preference: ``wanted`` when it passes every check, else the next set that does (nominal,
    robust, then the gains that flew the log). When none does (auvid says "do not fly"),
    the preferred set is judged: ``wanted``, or nominal when there are no robust gains."""
    rec = design.recommend(wanted)
    if rec.fly is not None:
        return rec.fly
    if wanted == "robust" and (design.robust is None or design.robust.gains is None):
        return "nominal"
    return wanted


def flown_margin(design: Design, flown: str) -> tuple[float | None, bool, str]:
    """The phase margin of the ``flown`` set (deg; None: none), whether its loop is stable,
    and on what, in words: the loop as it will run (sampled, with the delay and servo) when
    the sample rate is known, on the third-order model when there is one; the continuous
    loop (Table 2) otherwise."""
    cont = dict(design.margins.items())[flown]
    model = "third-order" if cont.third_order is not None else "second-order"
    sampled = design.sampled.get(flown)
    if sampled is not None:
        sm = sampled.third_order or sampled.second_order
        return sm.phase_margin_deg, sm.stable, f"{model} model, sampled at {sm.rate_hz:g} Hz"
    m = cont.third_order or cont.second_order
    return m.phase_margin_deg, m.stable, f"{model} model, continuous loop"


def fin_gate(rec: Recommendation, flown: str) -> GateResult:
    """The fin check of the ``flown`` set (its step's fin demand against the fin limit, as
    :mod:`auvid.gains.recommend` checks it), as a gate: one that could not be checked (the
    fin limit unknown, no step flown) fails, saying what fin travel the gains need and how to
    give the limit; a pass here is only ever a checked pass."""
    cand = rec.candidate(flown)
    fin = next((x for x in cand.checks if x.name == "fin"), None) if cand is not None else None
    if fin is not None and fin.passed is not None:
        limit = fin.limit if isinstance(fin.limit, int | float) else True
        return GateResult("fin_check", limit, fin.value, fin.passed, f"{flown} gains: {fin.detail}")
    need = (
        f"the {flown} gains need {fin.value:.1f} deg of fin on the step"
        if fin is not None and isinstance(fin.value, int | float)
        else f"no step was flown with the {flown} gains"
    )
    return GateResult(
        "fin_check",
        True,
        fin.value if fin is not None else None,
        False,
        f"unchecked: the fin limit is unknown; {need}. Give it ([design] fin_limit_deg, "
        '--fin-limit-deg, the log\'s [controller] fin_limit_deg) or set [gates] fin_check = "skip"',
    )


def evaluate_gates(design: Design, gates: Gates) -> tuple[str, list[GateResult]]:
    """The flown gain set and each gate's result; the phase margin is :func:`flown_margin`'s."""
    t0 = time.perf_counter()
    flown = flown_gains(design, gates.flown)
    rec = design.recommend(gates.flown)
    out: list[GateResult] = []

    def timed(g: GateResult) -> None:
        nonlocal t0
        now = time.perf_counter()
        out.append(replace(g, seconds=now - t0))
        t0 = now

    if gates.min_phase_margin_deg is not None:
        pm, stable, on = flown_margin(design, flown)
        ok = pm is not None and pm >= gates.min_phase_margin_deg
        # context, not this gate's verdict: the recommendation may refuse for other checks
        note = "" if rec.fly is not None else f" (the recommendation is not to fly: {rec.reason})"
        timed(
            GateResult(
                "min_phase_margin_deg",
                gates.min_phase_margin_deg,
                pm,
                bool(ok and stable),
                f"{flown} gains on the {on}{note}",
            )
        )
    if gates.max_delta is not None:
        d = design.l2.delta if design.l2 is not None else None
        d = d if d is not None and math.isfinite(d) else None
        timed(
            GateResult(
                "max_delta",
                gates.max_delta,
                d,
                d is not None and d <= gates.max_delta,
                "Delta(G0, G3)",
            )
        )
    if gates.require_recommended:
        ok = rec.fly is not None
        # what the recommendation could not check (an unknown fin limit) stays in view: a
        # pass here is not a pass on saturation
        unchecked = [u.split(": ", 1)[1] for u in rec.unchecked if u.startswith(f"{rec.fly}: ")]
        timed(
            GateResult(
                "require_recommended",
                True,
                ok,
                ok,
                f"auvid recommends the {rec.fly} gains"
                + (f" (not checked: {'; '.join(unchecked)})" if unchecked else "")
                if ok
                else f"auvid recommends not flying: {rec.reason}",
            )
        )
    if gates.fin_check != "skip":
        timed(fin_gate(rec, flown))
    if gates.require_robust_feasible:
        f = bool(design.robust is not None and design.robust.feasible)
        timed(
            GateResult(
                "require_robust_feasible", True, f, f, "Proposition 6.1 assumptions and (22)"
            )
        )
    return flown, out
