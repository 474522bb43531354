"""What :func:`auvid.design` gives: a :class:`Design`, and the design report built from it
(schema ``auvid.design/1``, :func:`design_report`), which :mod:`auvid.report` renders.

The paper's continuous analysis (Table 2, ``d.margins``) is kept exactly. Beside it, the
loop as it will run (``d.loop``: sample rate, delay, servo, fin limit) gives the sampled
margins (``d.sampled``), the flown responses (``d.responses``: a pitch step and the logged
theta_r), the recommendation, and the robustness over the fit's uncertainty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from auvid.analysis.decomposition import ErrorModel
from auvid.analysis.l2 import L2Distance
from auvid.config import DesignSettings
from auvid.control.law import Law
from auvid.control.pid import PID
from auvid.errors import DesignError, checked_init
from auvid.gains import MarginTable, RobustDesign, Verification
from auvid.gains.autof0 import F0Search
from auvid.gains.export import Exported, ExportOptions, export_gains
from auvid.gains.recommend import (
    Assessment,
    Recommendation,
    Thresholds,
    preference_order,
    recommend_gains,
)
from auvid.gains.response import FlightMetrics, StepMetrics, fly_step
from auvid.gains.robustness import Robustness
from auvid.gains.sampled import ControlLoop, SampledPlantMargins
from auvid.identify.result import REL_DELTA_SUFFICES, Flag
from auvid.models import ModelPair, SecondOrderModel, ThirdOrderModel
from auvid.output import clean
from auvid.schemas import envelope

__all__ = ["FitTrust", "Responses", "Design", "design_report", "rel_delta", "UNITS"]


@dataclass(frozen=True)
class FitTrust:
    """What the fit said of its models: its verdict and flags, and whether the design was
    forced past flags that make the models untrustworthy."""

    verdict: str | None
    flags: tuple[Flag, ...]
    forced: bool = False

    @property
    def untrustworthy(self) -> tuple[Flag, ...]:
        return tuple(f for f in self.flags if f.untrustworthy)

    def to_dict(self) -> dict[str, Any]:
        return {
            "verdict": self.verdict,
            "flags": [f.to_dict() for f in self.flags],
            "untrustworthy": bool(self.untrustworthy),
            "forced": self.forced,
        }


@dataclass(frozen=True)
class Responses:
    """One gain set flown on the judged model: the pitch step, and the logged theta_r when
    the design came from a fit."""

    model: str
    step: StepMetrics
    logged: FlightMetrics | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "step": self.step.to_dict(),
            "logged": self.logged.to_dict() if self.logged is not None else None,
        }


@checked_init
@dataclass(frozen=True)
class Design:
    """Everything ``auvid design`` reports for one model pair.

    ``margins``: Table 2, one row per gain set (``margins.nominal``, ``.robust``, ``.given``),
    each on ``second_order`` and ``third_order``. ``verification``: each gain set on the
    third-order plant, by Routh (26) and by its closed-loop poles. ``loop``: the loop as it
    will run (None when no sample rate is known); ``sampled``: each gain set's margins in it;
    ``responses``: each flown on the judged model (G3 when known); ``recommendation``: what
    to fly; ``f0_search``: how f0 was found when asked for "auto"; ``robustness``: the
    recommended gains over the fit's uncertainty.
    """

    settings: DesignSettings
    models: ModelPair
    nominal: PID
    robust: RobustDesign | None
    given: PID | None
    error_model: ErrorModel | None
    l2: L2Distance | None
    margins: MarginTable
    verification: dict[str, Verification]
    warnings: tuple[str, ...] = ()
    loop: ControlLoop | None = None
    loop_sources: dict[str, str] = field(default_factory=dict)
    sampled: dict[str, SampledPlantMargins] = field(default_factory=dict)
    responses: dict[str, Responses] = field(default_factory=dict)
    recommendation: Recommendation | None = None
    f0_search: F0Search | None = None
    robustness: Robustness | None = None
    given_source: str | None = None
    fit: FitTrust | None = None
    assessments: dict[str, Assessment] = field(default_factory=dict)
    given_anti_windup: bool = False
    #: the law each set flies in the loop (a set the law that flew cannot fly is absent)
    laws: dict[str, Law] = field(default_factory=dict)
    #: why the law that flew cannot fly a set, by set
    unflyable: dict[str, str] = field(default_factory=dict)
    #: the export written with this design (format, file, gain set, the file's text);
    #: None: none asked
    exported: dict[str, str] | None = None

    def recommend(self, prefer: str | None) -> Recommendation:
        """The recommendation with ``prefer`` ("robust", "nominal" or None: from the fit)
        tried first: the same checks as :attr:`recommendation`, in another order."""
        rec = self.recommendation
        order, why = preference_order(
            list(self.gain_sets()), rel_delta(self.l2), prefer, REL_DELTA_SUFFICES
        )
        blockers = rec.blockers if rec is not None else ()
        th = rec.thresholds if rec is not None else Thresholds()
        new = recommend_gains(self.assessments, order, why, th, blockers)
        law = self.laws.get(new.fly) if new.fly is not None else None
        if law is not None and law.outer_gains:
            new = replace(new, parameters=dict(law.outer_gains))
        return new

    @property
    def second_order(self) -> SecondOrderModel:
        return self.models.second_order

    @property
    def third_order(self) -> ThirdOrderModel | None:
        return self.models.third_order

    @property
    def judged_model(self) -> str:
        """The model the loop is judged on: the third order when known."""
        return "third_order" if self.third_order is not None else "second_order"

    def gain_sets(self) -> dict[str, PID]:
        """The gain sets designed or given, in table order."""
        out = {"nominal": self.nominal}
        if self.robust is not None and self.robust.gains is not None:
            out["robust"] = self.robust.gains
        if self.given is not None:
            out["given"] = self.given
        return out

    def flight(self, gains: str = "recommended", step_deg: float | None = None) -> Any:
        """The step flight of a gain set (default: the recommended one, else nominal) on the
        judged model, as a :class:`auvid.gains.response.Flight` (traces for a plot)."""
        if self.loop is None:
            raise DesignError("no sample rate: give control_rate_hz to fly the sampled loop")
        name = gains
        if gains == "recommended":
            rec = self.recommendation
            name = rec.fly if rec is not None and rec.fly is not None else "nominal"
        sets = self.gain_sets()
        if name not in sets:
            raise DesignError(f"no {name!r} gains in this design; have {', '.join(sets)}")
        plant = (self.third_order or self.second_order).state_space()
        step = math.radians(step_deg if step_deg is not None else self.settings.step_deg)
        aw = self.given_anti_windup and name == "given"
        law = self.laws.get(name, sets[name])
        return fly_step(plant, law, self.loop, step, anti_windup=aw)

    def export(
        self, fmt: str, options: ExportOptions | None = None, gains: str | None = None
    ) -> str:
        """The recommended gains (or the set named ``gains``) as a file for an autopilot:
        ``fmt`` "ros2", "px4", "toml" or "json" (:mod:`auvid.gains.export`)."""
        rec = self.recommendation
        name = gains
        sets = self.gain_sets()
        autopilot = any(k.type != "pid" for k in self.laws.values())
        can = [n for n in sets if n in self.laws or not autopilot]
        if name is None:
            if rec is None or rec.fly is None:
                why = rec.reason if rec is not None else "no recommendation"
                raise DesignError(
                    f"auvid recommends not flying ({why}): nothing exported. To export anyway, "
                    f"name the set: --export-gains {' or '.join(can)} (export_gains in Python)"
                    + ("" if self.f0_search else '; or design with --f0-hz auto (f0_hz="auto")')
                )
            name = rec.fly
        if name not in sets:
            raise DesignError.bad_value(
                "export_gains", name, f"this design has {', '.join(sets)} gains"
            )
        from auvid import __version__

        head = [
            f"auvid {__version__}: {name} gains, f0 = {self.f0_hz:.4g} Hz, "
            f"D = {self.settings.damping:.4f}; models: {self.models.source}",
        ]
        summary: dict[str, Any] = {"f0_hz": self.f0_hz, "damping": self.settings.damping}
        if self.loop is not None:
            head.append(f"loop: {self.loop.rate_hz:g} Hz, delay {1e3 * self.loop.delay_s:.1f} ms")
            summary["loop"] = self.loop.to_dict()
            row = self.sampled.get(name)
            m = None if row is None else (row.third_order or row.second_order)
            if m is not None:
                pm = "-" if m.phase_margin_deg is None else f"{m.phase_margin_deg:.1f}"
                gm = "inf" if m.gain_margin_db is None else f"{m.gain_margin_db:.1f}"
                head.append(f"sampled margins: PM {pm} deg, GM {gm} dB")
                summary["sampled_margins"] = m.to_dict()
        if rec is not None:
            head.append(f"recommendation: {rec.line()}")
            # the design's decision, and whether it is these gains: exporting a set by name
            # never makes it the recommended one
            summary["recommendation"] = rec.decision
            summary["recommended_gains"] = rec.fly
            summary["these_gains_recommended"] = rec.fly == name
            if rec.fly != name:
                head.append(
                    f"warning: these {name} gains are not the ones auvid recommends"
                    + ("" if rec.fly is None else f" (it recommends the {rec.fly} gains)")
                )
        law = self.laws.get(name)
        if law is None and autopilot:
            why = self.unflyable.get(name, "")
            raise DesignError.bad_value(
                "export_gains",
                name,
                f"the law that flew cannot fly the {name} gains"
                + (f" ({why.split(': ', 1)[-1]})" if why else "")
                + f": export the {' or '.join(can)} gains, or design at a lower f0",
            )
        flown_rate = None if law is None else law.rate_hz
        if law is not None and self.loop is not None:
            law = self.loop.law_in(law)
        e = Exported(
            flown_rate_hz=flown_rate,
            name=name,
            gains=sets[name],
            B31=self.second_order.B31,
            fin_limit_deg=None if self.loop is None else self.loop.fin_limit_deg,
            header=tuple(head),
            summary=summary,
            law=law,
        )
        return export_gains(e, fmt, options)

    @property
    def f0_hz(self) -> float:
        """The f0 designed at (found by the search when f0 was "auto")."""
        f = self.settings.f0_hz
        assert isinstance(f, int | float)
        return float(f)

    def to_dict(self) -> dict[str, Any]:
        """The design report (schema ``auvid.design/1``)."""
        return design_report(self)

    def __repr__(self) -> str:
        rb = self.robust.gains if self.robust is not None else None
        robust = f", robust Kp = {rb.kp:.3f}, Kd = {rb.kd:.3f}" if rb else ""
        rec = self.recommendation
        fly_ = "" if rec is None else f"; {rec.fly or 'do not fly'}"
        return (
            f"<Design f0 = {self.settings.f0_hz:g} Hz, D = {self.settings.damping:.4f}: nominal "
            f"Kp = {self.nominal.kp:.3f}, Kd = {self.nominal.kd:.3f}{robust}{fly_}>"
        )

    def _repr_markdown_(self) -> str:
        from auvid.report.notebook import design_markdown

        return design_markdown(self.to_dict())

    def _repr_html_(self) -> str:
        from auvid.report.notebook import design_html

        return design_html(self.to_dict())


def _units(d: Design) -> dict[str, str]:
    """The report's units; a law whose delta is the autopilot's command counts the fin in
    commands (57.3 "deg" a unit)."""
    law = next(iter(d.laws.values()), None)
    if law is None or not (law.closed_loop and law.command_units):
        return UNITS
    return {
        **UNITS,
        "peak_fin_deg, fin_*": "the autopilot's command x 57.3 (delta is the command: the law "
        "has no fin per command); the clamp is +-1 command",
        "Kp, gamma_p": "command per rad",
        "Kd, gamma_d": "command per rad/s",
    }


UNITS = {
    "Kp, gamma_p": "rad/rad",
    "Kd, gamma_d": "s",
    "Ki": "1/s",
    "*_deg": "deg",
    "*_hz": "Hz",
    "*_s": "s",
    "*_db": "dB",
    "*_pct": "% of the final value",
    "*_samples": "sample periods",
    "A33, dA33, pe, ze": "1/s",
    "A34, B31, dA34, dB31": "1/s^2",
    "num, den": "G3 (3): b1 1/s^2, b0 1/s^3; a2 1/s, a1 1/s^2, a0 1/s^3",
    "closed_loop_poles, closed_loop_poles_s": "[re, im], 1/s",
    "closed_loop_poles_z": "[re, im], z-plane",
    "peak_sensitivity, stable_share": "dimensionless",
}


def design_report(d: Design) -> dict[str, Any]:
    """Settings, models, gains, error model, L2, Table 2 and the third-order verification;
    the loop as it will run, its margins, the flown responses, the recommendation, the f0
    search and the robustness over the fit's uncertainty."""
    g3 = d.third_order
    body = {
        "model": d.models.to_dict(),
        "settings": d.settings.to_dict(),
        "second_order": d.second_order.to_dict(),
        "third_order": g3.to_dict() if g3 else None,
        "nominal": d.nominal.gains_dict(),
        "robust": d.robust.to_dict() if d.robust else None,
        "given": d.given.gains_dict() if d.given else None,
        "error_model": d.error_model.to_dict() if d.error_model else None,
        "l2": d.l2.to_dict() if d.l2 else None,
        "margins": d.margins.to_dict(),
        "verification": {g: v.to_dict() for g, v in d.verification.items()},
        "given_source": d.given_source,
        "given_anti_windup": d.given_anti_windup,
        "laws": (
            {name: d.loop.law_in(law).to_dict() for name, law in d.laws.items()}
            if d.loop is not None
            else {}
        ),
        "fit": d.fit.to_dict() if d.fit is not None else None,
        "loop": (
            {**d.loop.to_dict(), "sources": dict(d.loop_sources)}
            if d.loop is not None
            else {"rate_hz": None, "sources": dict(d.loop_sources)}
        ),
        "sampled_margins": {g: row.to_dict() for g, row in d.sampled.items()},
        "responses": {g: r.to_dict() for g, r in d.responses.items()},
        "recommended": d.recommendation.to_dict() if d.recommendation is not None else None,
        "f0_search": d.f0_search.to_dict() if d.f0_search is not None else None,
        "robustness": d.robustness.to_dict() if d.robustness is not None else None,
        "warnings": list(d.warnings),
        "units": _units(d),
    }
    if d.exported is not None:
        body["exported"] = dict(d.exported)
    return clean(envelope("design", body))


def rel_delta(l2: L2Distance | None) -> float | None:
    """Delta(G0, G3) / ||G0||, the share of the response the second-order model leaves out
    (None without a finite L2 distance)."""
    if l2 is None or not l2.G0 or not math.isfinite(l2.delta):
        return None
    return float(l2.delta / l2.G0)
