"""The steps of :func:`auvid.design`, in the order it takes them.

* :func:`trusted`: a fit flagged untrustworthy is refused unless forced;
* :func:`loop_for`: the loop as it will run, and where each part of it came from;
* :func:`model_distance`: the error model (7) and Delta(G0, G3) (40);
* :func:`f0_for`: f0, searched for when "auto" (:mod:`auvid.gains.autof0`);
* :func:`gain_sets`: nominal (19), robust (21)-(23), and the gains given or flown;
* :func:`continuous_checks`: Table 2 on both models, verified on the third order by
  Routh (26) and by its closed-loop poles;
* :func:`fly_sets`: each set's sampled margins, its pitch step and the logged theta_r flown
  on the judged model (G3 when known);
* :func:`recommend`: which set to fly, and why;
* :func:`robustness`: the recommended set over models drawn from the fit's uncertainty;
* :func:`assemble`: the :class:`~auvid.pipeline.designresult.Design`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from auvid.analysis.decomposition import ErrorModel, error_model
from auvid.analysis.l2 import L2Distance, l2_report
from auvid.config import DesignSettings
from auvid.control import PID, Law
from auvid.errors import DesignError, ModelError
from auvid.gains import (
    MarginTable,
    PlantMargins,
    Verification,
    margins,
    nominal_gains,
    robust_gains,
    routh_check,
)
from auvid.gains.autof0 import F0Search, f0_range, search_f0
from auvid.gains.recommend import (
    Recommendation,
    Thresholds,
    preference_order,
    recommend_gains,
)
from auvid.gains.response import first_demand_saturates
from auvid.gains.robustness import Robustness, assess_robustness, gaussian_models
from auvid.gains.sampled import ControlLoop
from auvid.identify.result import REL_DELTA_SUFFICES
from auvid.models import ModelPair, SecondOrderModel, ThirdOrderModel
from auvid.pipeline.designflight import (
    Flown,
    GainSets,
    assessment,
    fly_sets,
    laws_of,
    retune,
    with_parameters,
)
from auvid.pipeline.designresult import Design, FitTrust, rel_delta
from auvid.pipeline.designsource import Context
from auvid.progress import Progress, ProgressEvent

__all__ = [
    "LoopAsRun",
    "ModelDistance",
    "GainSets",
    "Continuous",
    "Flown",
    "RobustnessCheck",
    "trusted",
    "loop_for",
    "model_distance",
    "f0_for",
    "gain_sets",
    "continuous_checks",
    "fly_sets",
    "recommend",
    "retune",
    "robustness",
    "assemble",
]

PlantModel = SecondOrderModel | ThirdOrderModel


@dataclass(frozen=True)
class LoopAsRun:
    """The loop as it will run (None: no sample rate known) and where each part came from."""

    loop: ControlLoop | None
    sources: dict[str, str]


@dataclass(frozen=True)
class ModelDistance:
    """The error model (7) (None without a third-order model, or with b1 = 0) and the L2
    distance (40) (None without a third-order model)."""

    error_model: ErrorModel | None
    l2: L2Distance | None


@dataclass(frozen=True)
class Continuous:
    """Table 2 (``table``), each set's verification on the third order, and what they warn."""

    table: MarginTable
    verification: dict[str, Verification]
    notes: tuple[str, ...]


@dataclass(frozen=True)
class RobustnessCheck:
    """The robustness over the fit's uncertainty (None: not assessed), and why not."""

    result: Robustness | None
    notes: tuple[str, ...]


def trusted(ctx: Context, force: bool) -> FitTrust | None:
    """The fit's trust, marked forced; a fit whose flags make its models untrustworthy is
    refused unless ``force``."""
    trust = ctx.trust
    if trust is None or not trust.untrustworthy:
        return trust
    if not force:
        why = "; ".join(f.message for f in trust.untrustworthy)
        raise DesignError(
            f"{ctx.models.source}: the fit's models are untrustworthy ({why}); fix the fit, "
            "or design anyway (--force on the command line, force=True in Python)"
        )
    return replace(trust, forced=True)


def loop_for(st: DesignSettings, ctx: Context) -> LoopAsRun:
    """The loop as it will run, and where each part of it came from."""
    src: dict[str, str] = {}
    rate = st.control_rate_hz
    ctl = ctx.controller
    own = ctl.rate_hz if ctl is not None and ctl.closed_loop and ctl.discrete else None
    if rate is not None:
        src["rate_hz"] = "settings"
    elif own is not None:
        assert ctl is not None
        rate, src["rate_hz"] = float(own), f"the {ctl.type} law's own loop rate"
    elif ctx.rate_hz is not None:
        rate, src["rate_hz"] = float(ctx.rate_hz), "the log's rate"
    lim_deg = st.fin_limit_deg
    rl = st.actuator_rate_limit_deg_s
    command = ctl is not None and ctl.closed_loop and ctl.command_units
    if command and rl is not None:
        raise DesignError.bad_value(
            "actuator_rate_limit_deg_s",
            rl,
            "the fit is in the autopilot's command units (its log holds no fin per command), "
            "so a fin rate in deg/s cannot be applied to the command; refit with [controller] "
            "fin_per_command_deg, or design without the rate limit",
        )
    if command:
        lim_deg = None  # delta is a command: a limit in degrees says nothing of it
        src["fin_limit_deg"] = "not checkable: delta is the autopilot's command"
    elif lim_deg is not None:
        src["fin_limit_deg"] = "settings"
    elif ctx.controller is not None and ctx.controller.fin_limit_deg is not None:
        lim_deg, src["fin_limit_deg"] = ctx.controller.fin_limit_deg, "the log's [controller]"
    else:
        src["fin_limit_deg"] = "unknown"
    if rate is None:
        src["rate_hz"] = "unknown"
        return LoopAsRun(None, src)
    delay = st.delay_s
    if delay is not None:
        src["delay_s"] = "settings"
    elif ctl is not None and ctl.closed_loop and ctl.discrete and (own or ctx.rate_hz):
        # the digital autopilot the fit identified under: its own delay, in seconds
        delay = ctl.delay_samples / float(own or ctx.rate_hz or 1.0)
        src["delay_s"] = f"the fit's {ctl.type} law: delay_samples = {ctl.delay_samples:g}"
    else:
        src["delay_s"] = "one sample period, the default"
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
    return LoopAsRun(loop, src)


def model_distance(models: ModelPair) -> ModelDistance:
    """The error model (7) and Delta(G0, G3) (40) of the pair."""
    g0, g3 = models.second_order, models.third_order
    em = error_model(g3, g0) if g3 is not None and g3.b1 != 0 else None  # b1 = 0: no (7)
    return ModelDistance(em, l2_report(g0, g3) if g3 is not None else None)


def _thresholds(st: DesignSettings) -> Thresholds:
    return Thresholds(st.min_phase_margin_deg, st.min_gain_margin_db)


def _order(st: DesignSettings, md: ModelDistance, names: list[str]) -> tuple[tuple[str, ...], str]:
    """The order the sets are tried in, and why (:func:`preference_order`)."""
    return preference_order(names, rel_delta(md.l2), st.prefer, REL_DELTA_SUFFICES)


def _search(
    models: ModelPair,
    md: ModelDistance,
    st: DesignSettings,
    loop: ControlLoop,
    progress: Progress | None = None,
    flown: Law | None = None,
) -> F0Search:
    """f0 "auto" (:mod:`auvid.gains.autof0`): a recommendation among the designed sets at
    each f0 tried."""
    g0, em = models.second_order, md.error_model
    judged: PlantModel = models.third_order if models.third_order is not None else g0
    thresholds = _thresholds(st)
    tried = [0]

    def watched(f0: float, full: bool = False) -> Recommendation:
        rec = evaluate(f0, full)
        tried[0] += 1
        if progress is not None:
            verdict = f"{rec.fly} passes" if rec.fly is not None else "fails"
            progress(ProgressEvent("f0 auto", tried[0], detail=f"{f0:.4g} Hz: {verdict}"))
        return rec

    def evaluate(f0: float, full: bool = False) -> Recommendation:
        rb = robust_gains(em, f0, st.damping, st.safety) if em is not None else None
        gs = laws_of(GainSets(nominal_gains(g0, f0, st.damping), rb, None, None, False), flown)
        sets = {n: k for n, k in gs.sets().items() if n not in gs.unflyable}
        order, why = _order(st, md, list(sets))
        kept = sets
        if not full:  # a set whose first command saturates fails: not flown (module doc)
            rad = math.radians(st.step_deg)
            kept = {
                n: k
                for n, k in sets.items()
                if not first_demand_saturates(gs.laws.get(n, k), loop, rad)
            }
        if not kept:  # nothing to fly: say why, not "no gain set to check"
            why_not = [f"{n} gains cannot be flown: {r}" for n, r in gs.unflyable.items()]
            first = f"the {st.step_deg:g} deg step's first command saturates"
            why_not += [f"{n}: {first}" for n in sets]
            return recommend_gains({}, order, why, thresholds, tuple(why_not))
        sets = kept
        found = {
            name: assessment(
                name,
                k,
                judged,
                loop,
                st.step_deg,
                law=gs.laws.get(name),
                feasible=rb.feasible if name == "robust" and rb is not None else None,
                fly_step_always=False,
            )[0]
            for name, k in sets.items()
        }
        return recommend_gains(found, order, why, thresholds)

    lo, hi = f0_range(loop.rate_hz)
    return search_f0(watched, lo, hi, explain=lambda f0: watched(f0, full=True))


def f0_for(
    st: DesignSettings,
    models: ModelPair,
    md: ModelDistance,
    loop: ControlLoop | None,
    progress: Progress | None,
    flown: Law | None = None,
) -> tuple[DesignSettings, F0Search | None]:
    """The settings with f0 found when it was "auto" (and how it was found); as they are
    otherwise."""
    if not st.auto_f0:
        return st, None
    if loop is None:
        raise DesignError(
            'f0_hz = "auto" needs the loop as it will run: give control_rate_hz '
            "(--rate-hz), or design from a fit report"
        )
    clamped = flown is not None and flown.closed_loop and flown.command_units
    if clamped and flown is not None and flown.output_limit is None:
        raise DesignError(
            f'f0_hz = "auto" needs a limit on the fin: the fit is in the autopilot\'s command '
            f"units (its log holds no fin per command) and the {flown.type} law has no output "
            "clamp, so a fin limit in degrees cannot be kept; give f0_hz (--f0-hz), or refit "
            "with [controller] fin_per_command_deg"
        )
    if loop.fin_limit_rad is None and not clamped:  # in command units: the command's clamp
        raise DesignError(
            'f0_hz = "auto" needs the fin limit, or the fastest f0 would be bounded by the '
            "margins alone, with any fin demand: give fin_limit_deg (--fin-limit-deg) or "
            "set fin_limit_deg in the log's [controller]"
        )
    search = _search(models, md, st, loop, progress, flown)
    return replace(st, f0_hz=search.f0_hz), search


def gain_sets(st: DesignSettings, ctx: Context, md: ModelDistance, given: PID | None) -> GainSets:
    """Nominal (19) and robust (21)-(23) gains at the settings' f0; the gains ``given``, or
    else the controller that flew the fit's log."""
    assert isinstance(st.f0_hz, int | float)
    f0 = float(st.f0_hz)
    nominal = nominal_gains(ctx.models.second_order, f0, st.damping)
    em = md.error_model
    robust = robust_gains(em, f0, st.damping, st.safety) if em is not None else None
    if given is not None:
        return laws_of(GainSets(nominal, robust, given, "given", False), ctx.controller)
    flown = ctx.flown_gains()
    if flown is None:
        return laws_of(GainSets(nominal, robust, None, None, False), ctx.controller)
    c = ctx.controller
    assert c is not None
    aw = isinstance(c, PID) and c.anti_windup
    source = "the log's [controller]" if isinstance(c, PID) else f"the {c.type} law that flew"
    return laws_of(GainSets(nominal, robust, flown, source, aw), c, given_flew=True)


def continuous_checks(models: ModelPair, md: ModelDistance, gs: GainSets) -> Continuous:
    """Table 2: every set's margins on both models; on the third order, each verified by
    Routh (26) (PD gains) and by its closed-loop poles."""
    g0, g3, em = models.second_order, models.third_order, md.error_model
    sets = gs.sets()
    rows = {
        name: PlantMargins(margins(g0, k), margins(g3, k) if g3 is not None else None)
        for name, k in sets.items()
    }
    verification: dict[str, Verification] = {}
    notes: list[str] = []
    if em is not None and g3 is not None:
        for name, k in sets.items():
            m3 = rows[name].third_order
            assert m3 is not None
            routh = routh_check(em, k) if not k.has_integral else None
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
    table = MarginTable(rows["nominal"], rows.get("robust"), rows.get("given"))
    return Continuous(table, verification, tuple(notes))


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


def recommend(
    st: DesignSettings,
    md: ModelDistance,
    gs: GainSets,
    flown: Flown,
    trust: FitTrust | None,
    loop: ControlLoop | None,
) -> Recommendation:
    """Which set to fly, by the preference order and every check of the loop as it will run;
    none when the fit was forced past its flags or the loop is unknown."""
    order, why = _order(st, md, list(gs.sets()))
    rec = recommend_gains(flown.assessments, order, why, _thresholds(st), _blockers(trust, loop))
    return with_parameters(rec, gs)


def robustness(
    ctx: Context,
    st: DesignSettings,
    loop: ControlLoop | None,
    md: ModelDistance,
    gs: GainSets,
    rec: Recommendation,
    progress: Progress | None,
) -> RobustnessCheck:
    """The recommended set (else the first preferred) flown on models drawn from the fit's
    covariance of the judged model; none without a loop, samples or a covariance."""
    if loop is None or st.robustness_samples <= 0:
        return RobustnessCheck(None, ())
    sets = gs.sets()
    order, _ = _order(st, md, list(sets))
    target = rec.fly or next((n for n in order if n in sets), "nominal")
    g0, g3 = ctx.models.second_order, ctx.models.third_order
    judged: PlantModel = g3 if g3 is not None else g0
    jname = "third_order" if g3 is not None else "second_order"
    cov = ctx.covariances.get(jname)
    if cov is None:
        missing = f"no covariance of the {jname.replace('_', '-')} fit: no robustness"
        return RobustnessCheck(None, (missing,) if ctx.trust is not None else ())
    try:
        draws = gaussian_models(judged, cov, st.robustness_samples, st.seed)
    except ModelError as e:  # a covariance that is not one (a degenerate fit's)
        return RobustnessCheck(None, (f"the {jname.replace('_', '-')} fit's {e}: no robustness",))
    if not draws:
        return RobustnessCheck(None, ())
    if target in gs.unflyable:
        return RobustnessCheck(None, ())
    rob = assess_robustness(
        draws,
        gs.laws.get(target, sets[target]),
        loop,
        name=target,
        source=ctx.uncertainty,
        seed=st.seed,
        progress=progress,
    )
    return RobustnessCheck(rob, ())


def _f0_against_22(gs: GainSets, search: F0Search | None) -> list[str]:
    """Proposition 6.1's (22) eases as f0 rises (D^2 > (1 + 2 gp / w0^2) / (4 Ke)), so its
    advice is "raise f0"; when f0 auto found the f0 it asks beyond what the loop can fly,
    say so, and what is left: the damping."""
    rb = gs.robust
    if search is None or search.f0_above_hz is None or rb is None or rb.condition_22:
        return []
    if rb.min_f0_hz is None or rb.min_damping is None or rb.min_f0_hz <= search.f0_hz:
        return []
    return [
        f"robust gains: (22) asks f0 > {rb.min_f0_hz:.4g} Hz (Proposition 6.1: a higher f0 "
        f"eases it), but f0 auto found nothing flies above {search.f0_hz:.4g} Hz ("
        + "; ".join(search.binding)
        + f"): raising f0 is not open here; raise the damping to D > {rb.min_damping:.4f} "
        "for the guarantee, or fly the set the recommendation names"
    ]


def assemble(
    st: DesignSettings,
    ctx: Context,
    trust: FitTrust | None,
    lp: LoopAsRun,
    md: ModelDistance,
    search: F0Search | None,
    gs: GainSets,
    cont: Continuous,
    flown: Flown,
    rec: Recommendation,
    rob: RobustnessCheck,
) -> Design:
    """The design, its warnings in the order the steps found them."""
    return Design(
        settings=st,
        models=ctx.models,
        nominal=gs.nominal,
        robust=gs.robust,
        given=gs.given,
        error_model=md.error_model,
        l2=md.l2,
        margins=cont.table,
        verification=cont.verification,
        warnings=(*ctx.notes, *cont.notes, *flown.notes, *rob.notes, *_f0_against_22(gs, search)),
        loop=lp.loop,
        loop_sources=lp.sources,
        sampled=flown.sampled,
        responses=flown.responses,
        recommendation=rec,
        f0_search=search,
        robustness=rob.result,
        given_source=gs.given_source,
        fit=trust,
        assessments=flown.assessments,
        given_anti_windup=gs.anti_windup,
        laws=gs.laws,
        unflyable=gs.unflyable,
    )
