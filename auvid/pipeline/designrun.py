"""``auvid.design``: identified models in, nominal and robust PD gains with the margins of
every gain set on both models out, checked in the loop as it will run, with a
recommendation, as one :class:`Design`::

    d = auvid.design(run, f0_hz=0.5)            # or auvid.design("model.json"), (g0, g3)
    d.nominal, d.robust, d.margins.nominal.third_order.phase_margin_deg
    d.recommendation.line()                      # which gains to fly, and why
    d.to_dict()                                  # the design report

The paper's continuous analysis (Table 2, ``d.margins``) is kept exactly. Beside it, the
loop as it will run (``d.loop``: sample rate, delay, servo, fin limit) gives the sampled
margins (``d.sampled``), the flown responses (``d.responses``: a pitch step and the logged
theta_r), the recommendation, and the robustness over the fit's uncertainty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.analysis.decomposition import ErrorModel, error_model
from auvid.analysis.l2 import L2Distance, l2_report
from auvid.config import DesignSettings
from auvid.control import PID, Law
from auvid.errors import AuvidError, DesignError, ModelError
from auvid.gains import (
    Gains,
    MarginTable,
    PlantMargins,
    RobustDesign,
    Verification,
    margins,
    nominal_gains,
    robust_gains,
    routh_check,
)
from auvid.gains.autof0 import F0Search, f0_range, search_f0
from auvid.gains.export import Exported, ExportOptions, export_gains
from auvid.gains.recommend import (
    Assessment,
    Recommendation,
    Thresholds,
    preference_order,
    recommend_gains,
)
from auvid.gains.response import (
    FlightMetrics,
    StepMetrics,
    flight_metrics,
    fly,
    fly_step,
    reference_at_samples,
    step_metrics,
)
from auvid.gains.robustness import Robustness, assess_robustness, gaussian_models
from auvid.gains.sampled import ControlLoop, SampledMargins, SampledPlantMargins, sampled_margins
from auvid.identify.result import REL_DELTA_SUFFICES, Flag
from auvid.models import ModelPair, SecondOrderModel, ThirdOrderModel
from auvid.pipeline.fitrun import FitRun
from auvid.progress import Progress, ProgressEvent
from auvid.threads import one_thread

__all__ = ["FitTrust", "Responses", "Design", "design"]

DesignSource = FitRun | ModelPair | SecondOrderModel | str | Path
PlantModel = SecondOrderModel | ThirdOrderModel
Array = NDArray[np.float64]
OPTIONS = tuple(f.name for f in fields(DesignSettings))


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
    nominal: Gains
    robust: RobustDesign | None
    given: Gains | None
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

    def recommend(self, prefer: str | None) -> Recommendation:
        """The recommendation with ``prefer`` ("robust", "nominal" or None: from the fit)
        tried first: the same checks as :attr:`recommendation`, in another order."""
        rec = self.recommendation
        order, why = preference_order(
            list(self.gain_sets()), _rel_delta(self.l2), prefer, REL_DELTA_SUFFICES
        )
        blockers = rec.blockers if rec is not None else ()
        th = rec.thresholds if rec is not None else Thresholds()
        return recommend_gains(self.assessments, order, why, th, blockers)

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

    def gain_sets(self) -> dict[str, Gains]:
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
        return fly_step(plant, sets[name], self.loop, step, anti_windup=aw)

    def export(
        self, fmt: str, options: ExportOptions | None = None, gains: str | None = None
    ) -> str:
        """The recommended gains (or the set named ``gains``) as a file for an autopilot:
        ``fmt`` "ros2", "px4", "toml" or "json" (:mod:`auvid.gains.export`)."""
        rec = self.recommendation
        name = gains
        if name is None:
            if rec is None or rec.fly is None:
                why = rec.reason if rec is not None else "no recommendation"
                raise DesignError(
                    f"auvid recommends not flying ({why}): nothing exported; name the gain "
                    "set to export anyway (export_gains nominal|robust|given)"
                )
            name = rec.fly
        sets = self.gain_sets()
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
        e = Exported(
            name=name,
            gains=sets[name],
            B31=self.second_order.B31,
            fin_limit_deg=None if self.loop is None else self.loop.fin_limit_deg,
            header=tuple(head),
            summary=summary,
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
        from auvid.report.designreport import design_report

        return design_report(self)

    def __repr__(self) -> str:
        rb = self.robust.gains if self.robust is not None else None
        robust = f", robust Kp = {rb.Kp:.3f}, Kd = {rb.Kd:.3f}" if rb else ""
        rec = self.recommendation
        fly_ = "" if rec is None else f"; {rec.fly or 'do not fly'}"
        return (
            f"<Design f0 = {self.settings.f0_hz:g} Hz, D = {self.settings.damping:.4f}: nominal "
            f"Kp = {self.nominal.Kp:.3f}, Kd = {self.nominal.Kd:.3f}{robust}{fly_}>"
        )

    def _repr_markdown_(self) -> str:
        from auvid.report.notebook import design_markdown

        return design_markdown(self.to_dict())

    def _repr_html_(self) -> str:
        from auvid.report.notebook import design_html

        return design_html(self.to_dict())


@dataclass(frozen=True)
class _Context:
    """What a design source says beyond its models: its [design] settings, the log's rate,
    the controller that flew, the logged theta_r, the fit's covariances and flags."""

    models: ModelPair
    settings: DesignSettings | None = None
    rate_hz: float | None = None
    controller: Law | None = None
    reference: tuple[Array, Array] | None = None  # t (s), theta_r (rad)
    covariances: dict[str, Any] = field(default_factory=dict)
    uncertainty: str = ""
    trust: FitTrust | None = None
    notes: tuple[str, ...] = ()


def _run_context(run: FitRun) -> _Context:
    # a joint fit's logs may differ in rate: the design flies the longest one (the order the
    # logs were given in must not change the design)
    log = max(run.logs, key=lambda lg: (lg.duration_s, lg.rate_hz, lg.path))
    ref = None if log.theta_r is None else (log.t, log.theta_r)
    cov = {"second_order": run.second.covariance, "third_order": run.third.covariance}
    return _Context(
        models=run.models,
        settings=run.config.design,
        rate_hz=log.rate_hz,
        controller=run.controller if run.controller.closed_loop else None,
        reference=ref,
        covariances={k: v for k, v in cov.items() if v is not None},
        uncertainty="fit covariance (Jacobian at the optimum)",
        trust=FitTrust(run.verdict, run.flags),
    )


def _matrix_problem(value: Any, size: int) -> str | None:
    """What keeps a JSON value from being a size x size matrix of finite numbers, for a
    message; None when it is one."""
    try:
        C = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return "a table of rows of unequal length or of non-numbers"
    if C.shape != (size, size):
        return " x ".join(map(str, C.shape)) or "a number"
    return None if np.all(np.isfinite(C)) else "with values that are not finite"


def _report_context(data: dict[str, Any], path: Path, models: ModelPair) -> _Context:
    """A fit report: its [design], log rate, [controller], flags and covariances; its log is
    re-read (when it is still where the report says) for the logged theta_r."""
    from auvid.config import parse_log_config
    from auvid.config.logconfig import parse_controller, parse_design_settings

    where = str(path)
    notes: list[str] = []
    cfg_data = data.get("config") or {}
    settings = parse_design_settings(f"{where} [design]", cfg_data.get("design", {}) or {})
    ctl_data = {k: v for k, v in (data.get("controller") or {}).items() if v is not None}
    controller = parse_controller(f"{where} [controller]", ctl_data) if ctl_data else None
    if controller is not None and not controller.closed_loop:
        controller = None
    lg = data.get("log") or {}
    ref = None
    try:
        from auvid.logs import read_log

        cfg = parse_log_config(cfg_data, str(lg.get("config_source", where)))
        log = read_log(lg["file_resolved"], cfg)
        if log.theta_r is not None:
            ref = (log.t, log.theta_r)
    except (AuvidError, KeyError, OSError) as e:
        notes.append(f"the fit's log could not be re-read, no logged flight ({e})")
    cov = {}
    for k, size in (("second_order", 3), ("third_order", 5)):
        c = ((data.get(k) or {}).get("uncertainty") or {}).get("covariance")
        if c is not None:
            problem = _matrix_problem(c, size)
            if problem is not None:
                raise ModelError(
                    f"{where}: {k}.uncertainty.covariance must be {size} x {size} finite "
                    f"numbers (one row per coefficient), not {problem}; re-run auvid fit"
                )
            cov[k] = c
    flags = tuple(
        Flag(str(f["code"]), str(f["message"]), bool(f.get("untrustworthy", False)))
        for f in data.get("flag_details", []) or []
    )
    return _Context(
        models=models,
        settings=settings,
        rate_hz=lg.get("rate_hz"),
        controller=controller,
        reference=ref,
        covariances=cov,
        uncertainty="fit covariance (Jacobian at the optimum)",
        trust=FitTrust(data.get("verdict"), flags),
        notes=tuple(notes),
    )


def _context(source: DesignSource, third: ThirdOrderModel | None) -> _Context:
    if isinstance(source, FitRun):
        return _run_context(source)
    if isinstance(source, ModelPair):
        return _Context(source)
    if isinstance(source, SecondOrderModel):
        return _Context(ModelPair(source, third, "arguments"))
    if isinstance(source, str | Path):
        from auvid.modelfile import MAX_MODEL_BYTES, parse_models
        from auvid.output import read_input_json
        from auvid.schemas import validate_report

        p = Path(source)
        data = read_input_json(p, MAX_MODEL_BYTES, ModelError, "give a model JSON or a fit report")
        # A document that says it is an auvid report is checked against its schema first: a
        # damaged fit report is refused by name, never half-used.
        tag = str(data.get("schema", "")) if isinstance(data, dict) else ""
        if tag.startswith("auvid."):
            validate_report(data, str(p))
        models = parse_models(data, str(p))
        if tag.startswith("auvid.fit/"):
            return _report_context(data, p, models)
        return _Context(models)
    raise DesignError(
        f"cannot design from {type(source).__name__}: give a FitRun, a ModelPair, a "
        "SecondOrderModel (and ThirdOrderModel) or a model file"
    )


def _loop(st: DesignSettings, ctx: _Context) -> tuple[ControlLoop | None, dict[str, str]]:
    """The loop as it will run, and where each part of it came from."""
    src: dict[str, str] = {}
    rate = st.control_rate_hz
    if rate is not None:
        src["rate_hz"] = "settings"
    elif ctx.rate_hz is not None:
        rate, src["rate_hz"] = float(ctx.rate_hz), "the log's rate"
    lim_deg = st.fin_limit_deg
    if lim_deg is not None:
        src["fin_limit_deg"] = "settings"
    elif ctx.controller is not None and ctx.controller.fin_limit_deg is not None:
        lim_deg, src["fin_limit_deg"] = ctx.controller.fin_limit_deg, "the log's [controller]"
    else:
        src["fin_limit_deg"] = "unknown"
    if rate is None:
        src["rate_hz"] = "unknown"
        return None, src
    delay = st.delay_s
    ctl = ctx.controller
    if delay is not None:
        src["delay_s"] = "settings"
    elif ctl is not None and ctl.discrete and ctx.rate_hz is not None:
        # the digital autopilot the fit identified under: its own delay, in seconds
        delay = ctl.delay_samples / float(ctx.rate_hz)
        src["delay_s"] = f"the log's [controller] delay_samples = {ctl.delay_samples}"
    else:
        src["delay_s"] = "one sample period, the default"
    rl = st.actuator_rate_limit_deg_s
    try:
        loop = ControlLoop(
            rate_hz=rate,
            delay_s=delay if delay is not None else 1.0 / rate,
            actuator_bandwidth_hz=st.actuator_bandwidth_hz,
            actuator_rate_limit_rad_s=None if rl is None else math.radians(rl),
            fin_limit_rad=None if lim_deg is None else math.radians(lim_deg),
        )
    except DesignError as e:
        if getattr(e, "param", None) != "delay_s" or src["delay_s"] == "settings":
            raise
        # the delay was not given: say where it came from, not a flag nobody passed
        raise DesignError(
            f"the loop delay {delay:g} s ({src['delay_s']}) at {rate:g} Hz: "
            f"{getattr(e, 'reason', e)}; give delay_s (--delay-s) or another rate"
        ) from None
    return loop, src


def _settings(
    ctx: _Context, settings: DesignSettings | None, over: dict[str, Any]
) -> DesignSettings:
    base = settings or ctx.settings or DesignSettings()
    unknown = [k for k in over if k not in OPTIONS]
    if unknown:
        import difflib

        near = difflib.get_close_matches(unknown[0], OPTIONS, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else f"; valid: {', '.join(OPTIONS)}"
        raise DesignError(f"unknown design setting {unknown[0]!r}{hint}")
    return replace(base, **over)


def _assessment(
    name: str,
    gains: Gains,
    plant_model: PlantModel,
    loop: ControlLoop,
    step_deg: float,
    *,
    feasible: bool | None = None,
    anti_windup: bool = False,
    margins_on: SampledMargins | None = None,
    fly_step_always: bool = True,
) -> tuple[Assessment, StepMetrics | None]:
    plant = plant_model.state_space()
    m = margins_on if margins_on is not None else sampled_margins(plant, gains, loop)
    step = None
    if fly_step_always or loop.fin_limit_rad is not None:
        rad = math.radians(step_deg)
        fl = fly_step(plant, gains, loop, rad, anti_windup=anti_windup)
        step = step_metrics(fl, plant, gains, loop, rad)
    model = "third_order" if isinstance(plant_model, ThirdOrderModel) else "second_order"
    return Assessment(name, gains, model, m, step, feasible), step


def _rel_delta(l2: L2Distance | None) -> float | None:
    if l2 is None or not l2.G0 or not math.isfinite(l2.delta):
        return None
    return float(l2.delta / l2.G0)


def _blockers(trust: FitTrust | None, loop: ControlLoop | None) -> list[str]:
    out = []
    if trust is not None and trust.untrustworthy:
        codes = ", ".join(f.code for f in trust.untrustworthy)
        out.append(f"the fit is untrustworthy ({codes}); this design was forced, do not fly it")
    if loop is None:
        out.append(
            "the controller's sample rate is unknown (a model file carries none): give "
            "control_rate_hz (--rate-hz) to judge the loop as it will run"
        )
    return out


def _search(
    g0: SecondOrderModel,
    g3: ThirdOrderModel | None,
    em: ErrorModel | None,
    st: DesignSettings,
    loop: ControlLoop,
    rel_delta: float | None,
    thresholds: Thresholds,
    progress: Progress | None = None,
) -> F0Search:
    """f0 "auto" (:mod:`auvid.gains.autof0`): a recommendation among the designed sets at
    each f0 tried."""
    judged: PlantModel = g3 if g3 is not None else g0
    tried = [0]

    def watched(f0: float) -> Recommendation:
        rec = evaluate(f0)
        tried[0] += 1
        if progress is not None:
            verdict = f"{rec.fly} passes" if rec.fly is not None else "fails"
            progress(ProgressEvent("f0 auto", tried[0], detail=f"{f0:.4g} Hz: {verdict}"))
        return rec

    def evaluate(f0: float) -> Recommendation:
        sets = {"nominal": nominal_gains(g0, f0, st.damping)}
        feasible = None
        if em is not None:
            rb = robust_gains(em, f0, st.damping, st.safety)
            if rb.gains is not None:
                sets["robust"] = rb.gains
                feasible = rb.feasible
        order, why = preference_order(list(sets), rel_delta, st.prefer, REL_DELTA_SUFFICES)
        found = {
            name: _assessment(
                name,
                k,
                judged,
                loop,
                st.step_deg,
                feasible=feasible if name == "robust" else None,
                fly_step_always=False,
            )[0]
            for name, k in sets.items()
        }
        return recommend_gains(found, order, why, thresholds)

    lo, hi = f0_range(loop.rate_hz)
    return search_f0(watched, lo, hi)


@one_thread
def design(
    source: DesignSource,
    third: ThirdOrderModel | None = None,
    *,
    f0_hz: float | str | None = None,
    damping: float | None = None,
    safety: float | None = None,
    given: Gains | None = None,
    settings: DesignSettings | None = None,
    force: bool = False,
    progress: Progress | None = None,
    **options: Any,
) -> Design:
    """Nominal (19) and robust (21)-(23) PD gains, their margins on both models (Table 2)
    and on the loop as it will run, their flown responses, and which to fly.

    ``source``: a :class:`FitRun` (its config's ``[design]`` gives the default settings, its
    log the sample rate, theta_r and controller), a :class:`ModelPair`, a second-order model
    (with ``third``), or a model file / fit report. ``f0_hz`` may be "auto". ``given``: gains
    to assess beside the designed ones (default: the controller that flew the fit's log).
    ``options``: any other ``[design]`` key (``control_rate_hz``, ``delay_s``,
    ``fin_limit_deg``, ``min_phase_margin_deg``, ... see ``configs/README.md``). A fit whose
    flags make its models untrustworthy is refused unless ``force``. ``progress`` is called
    during the long steps (f0 auto, robustness) with a :class:`auvid.progress.ProgressEvent`.
    """
    if third is not None and not isinstance(third, ThirdOrderModel):
        raise DesignError(f"design: third must be a ThirdOrderModel, not {type(third).__name__}")
    if given is not None and not isinstance(given, Gains):
        raise DesignError(
            f"design: given must be auvid.Gains(Kp, Kd[, Ki]), not {type(given).__name__}"
        )
    if settings is not None and not isinstance(settings, DesignSettings):
        raise DesignError(
            f"design: settings must be a DesignSettings, not {type(settings).__name__}; "
            "or pass the [design] keys as keyword arguments"
        )
    if not isinstance(force, bool):
        raise DesignError(f"design: force = {force!r} must be True or False")
    options = {k: int(v) if isinstance(v, np.integer) else v for k, v in options.items()}
    ctx = _context(source, third)
    over = {
        k: v
        for k, v in (("f0_hz", f0_hz), ("damping", damping), ("safety", safety), *options.items())
        if v is not None
    }
    st = _settings(ctx, settings, over)
    trust = ctx.trust
    if trust is not None and trust.untrustworthy:
        if not force:
            why = "; ".join(f.message for f in trust.untrustworthy)
            raise DesignError(
                f"{ctx.models.source}: the fit's models are untrustworthy ({why}); fix the fit, "
                "or design anyway (--force on the command line, force=True in Python)"
            )
        trust = replace(trust, forced=True)
    models = ctx.models
    g0, g3 = models.second_order, models.third_order
    loop, loop_src = _loop(st, ctx)
    em = error_model(g3, g0) if g3 is not None and g3.b1 != 0 else None  # b1 = 0: no (7)
    l2 = l2_report(g0, g3) if g3 is not None else None
    rel_delta = _rel_delta(l2)
    thresholds = Thresholds(st.min_phase_margin_deg, st.min_gain_margin_db)
    search = None
    if st.auto_f0:
        if loop is None:
            raise DesignError(
                'f0_hz = "auto" needs the loop as it will run: give control_rate_hz '
                "(--rate-hz), or design from a fit report"
            )
        if loop.fin_limit_rad is None:
            raise DesignError(
                'f0_hz = "auto" needs the fin limit, or the fastest f0 would be bounded by the '
                "margins alone, with any fin demand: give fin_limit_deg (--fin-limit-deg) or "
                "set fin_limit_deg in the log's [controller]"
            )
        search = _search(g0, g3, em, st, loop, rel_delta, thresholds, progress)
        st = replace(st, f0_hz=search.f0_hz)
    assert isinstance(st.f0_hz, int | float)
    f0 = float(st.f0_hz)
    nominal = nominal_gains(g0, f0, st.damping)
    robust = robust_gains(em, f0, st.damping, st.safety) if em is not None else None
    given_source = "given" if given is not None else None
    anti_windup = False
    if given is None and ctx.controller is not None:
        c = ctx.controller
        if isinstance(c, PID) and (c.kp or c.kd or c.ki):
            given, given_source = Gains(c.kp, c.kd, c.ki), "the log's [controller]"
            anti_windup = c.anti_windup
    sets: dict[str, Gains] = {"nominal": nominal}
    if robust is not None and robust.gains is not None:
        sets["robust"] = robust.gains
    if given is not None:
        sets["given"] = given
    rows = {
        name: PlantMargins(margins(g0, k), margins(g3, k) if g3 is not None else None)
        for name, k in sets.items()
    }
    table = MarginTable(rows["nominal"], rows.get("robust"), rows.get("given"))
    verification: dict[str, Verification] = {}
    notes: list[str] = list(ctx.notes)
    if em is not None and g3 is not None:
        for name, k in sets.items():
            m3 = rows[name].third_order
            assert m3 is not None
            routh = routh_check(em, k) if not k.is_pid else None
            verification[name] = Verification(routh, m3.closed_loop_poles)
            if not verification[name].agrees:
                by_routh = "stable" if routh is not None and routh.stable else "unstable"
                by_poles = "stable" if verification[name].stable else "unstable"
                notes.append(
                    f"{name} gains: Routh (26) says {by_routh} but the closed-loop poles say "
                    f"{by_poles}: the models are numerically degenerate (see the fit's flags); "
                    "do not fly these gains"
                )
            elif not verification[name].stable:
                notes.append(f"{name} gains do not stabilise the third-order model")
        if g0.is_stable() and not g3.is_stable():
            notes.append("the second-order model is stable but the third-order model is not")
    for name, row in rows.items():
        if not row.second_order.stable:
            notes.append(f"{name} gains do not stabilise the second-order model")

    sampled: dict[str, SampledPlantMargins] = {}
    responses: dict[str, Responses] = {}
    assessments: dict[str, Assessment] = {}
    judged: PlantModel = g3 if g3 is not None else g0
    jname = "third_order" if g3 is not None else "second_order"
    if loop is not None:
        ref = None
        if ctx.reference is not None:
            ref = reference_at_samples(ctx.reference[0], ctx.reference[1], loop.rate_hz)
        for name, k in sets.items():
            s0 = sampled_margins(g0.state_space(), k, loop)
            s3 = sampled_margins(g3.state_space(), k, loop) if g3 is not None else None
            sampled[name] = SampledPlantMargins(s0, s3)
            aw = anti_windup if name == "given" else False
            feasible = robust.feasible if (name == "robust" and robust is not None) else None
            a, step = _assessment(
                name,
                k,
                judged,
                loop,
                st.step_deg,
                feasible=feasible,
                anti_windup=aw,
                margins_on=s3 if s3 is not None else s0,
            )
            assessments[name] = a
            assert step is not None
            logged = None
            if ref is not None:
                plant = judged.state_space()
                logged = flight_metrics(fly(plant, k, loop, ref, anti_windup=aw), loop)
            responses[name] = Responses(jname, step, logged)
            if not (s3 or s0).stable:
                notes.append(f"{name} gains do not stabilise the sampled loop")
            if step.fin.saturated:
                notes.append(
                    f"{name} gains: a {st.step_deg:g} deg step asks {step.fin.peak_fin_deg:.1f} "
                    f"deg of fin, beyond the {step.fin.fin_limit_deg:g} deg limit for "
                    f"{step.fin.time_saturated_s:.2f} s"
                )
            if logged is not None and logged.saturated:
                notes.append(
                    f"{name} gains: the logged theta_r saturates the fin for "
                    f"{logged.time_saturated_s:.2f} s (peak demand {logged.peak_fin_deg:.1f} deg)"
                )
        if loop.fin_limit_rad is None:
            notes.append(
                "fin limit unknown: fin saturation is not checked; give fin_limit_deg "
                "(--fin-limit-deg) or set it in the log's [controller]"
            )
    order, why = preference_order(list(sets), rel_delta, st.prefer, REL_DELTA_SUFFICES)
    rec = recommend_gains(assessments, order, why, thresholds, _blockers(trust, loop))
    rob = None
    if loop is not None and st.robustness_samples > 0:
        target = rec.fly or next((n for n in order if n in sets), "nominal")
        cov = ctx.covariances.get(jname)
        draws: list[Any] = []
        if cov is None:
            if ctx.trust is not None:
                notes.append(f"no covariance of the {jname.replace('_', '-')} fit: no robustness")
        else:
            try:
                draws = gaussian_models(judged, cov, st.robustness_samples, st.seed)
            except ModelError as e:  # a covariance that is not one (a degenerate fit's)
                notes.append(f"the {jname.replace('_', '-')} fit's {e}: no robustness")
        if draws:
            rob = assess_robustness(
                draws,
                sets[target],
                loop,
                name=target,
                source=ctx.uncertainty,
                seed=st.seed,
                progress=progress,
            )
    return Design(
        settings=st,
        models=models,
        nominal=nominal,
        robust=robust,
        given=given,
        error_model=em,
        l2=l2,
        margins=table,
        verification=verification,
        warnings=tuple(notes),
        loop=loop,
        loop_sources=loop_src,
        sampled=sampled,
        responses=responses,
        recommendation=rec,
        f0_search=search,
        robustness=rob,
        given_source=given_source,
        fit=trust,
        assessments=assessments,
        given_anti_windup=anti_windup,
    )
