"""Each gain set in the loop as it will run: the law it flies in (the law that flew, with
the set's gains), its sampled margins, its pitch step and the logged theta_r flown, and the
assessment the recommendation reads (:mod:`~auvid.pipeline.designsteps` orders these).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from auvid.config import DesignSettings
from auvid.control import PID, Law
from auvid.errors import DesignError
from auvid.gains import RobustDesign
from auvid.gains.recommend import Assessment, Recommendation
from auvid.gains.response import (
    FlightMetrics,
    StepMetrics,
    flight_metrics,
    fly,
    fly_step,
    reference_at_samples,
    step_metrics,
)
from auvid.gains.sampled import ControlLoop, SampledMargins, SampledPlantMargins, sampled_margins
from auvid.models import SecondOrderModel, ThirdOrderModel
from auvid.pipeline.designresult import Responses
from auvid.pipeline.designsource import Context

__all__ = [
    "GainSets",
    "Flown",
    "Retune",
    "laws_of",
    "assessment",
    "fly_sets",
    "retune",
    "with_parameters",
]

PlantModel = SecondOrderModel | ThirdOrderModel


@dataclass(frozen=True)
class GainSets:
    """The gains designed and given: where the given ones came from, and whether they fly
    with anti-windup (the log's [controller] says)."""

    nominal: PID
    robust: RobustDesign | None
    given: PID | None
    given_source: str | None
    anti_windup: bool
    #: the law each set flies in the loop (:func:`laws_of`): the set's gains in the law that
    #: flew; a set the law cannot fly is left out, its reason in ``unflyable``
    laws: dict[str, Law] = field(default_factory=dict)
    unflyable: dict[str, str] = field(default_factory=dict)

    def sets(self) -> dict[str, PID]:
        """The gain sets, in table order."""
        out = {"nominal": self.nominal}
        if self.robust is not None and self.robust.gains is not None:
            out["robust"] = self.robust.gains
        if self.given is not None:
            out["given"] = self.given
        return out


@dataclass(frozen=True)
class Flown:
    """Each set in the loop as it will run: its sampled margins, its responses, its
    assessment for the recommendation, and what they warn."""

    sampled: dict[str, SampledPlantMargins] = field(default_factory=dict)
    responses: dict[str, Responses] = field(default_factory=dict)
    assessments: dict[str, Assessment] = field(default_factory=dict)
    notes: tuple[str, ...] = ()


def assessment(
    name: str,
    gains: PID,
    plant_model: PlantModel,
    loop: ControlLoop,
    step_deg: float,
    *,
    law: Law | None = None,
    feasible: bool | None = None,
    anti_windup: bool = False,
    margins_on: SampledMargins | None = None,
    fly_step_always: bool = True,
) -> tuple[Assessment, StepMetrics | None]:
    """A set's assessment: its margins, and its step flown, in the law ``law`` (default: the
    set's gains as the loop's digital PID)."""
    plant = plant_model.state_space()
    flies = law if law is not None else gains
    m = margins_on if margins_on is not None else sampled_margins(plant, flies, loop)
    step = None
    # a step checks the fin against a limit: the fin's, or the command's own clamp
    if fly_step_always or loop.law_in(flies).command_bound is not None:
        rad = math.radians(step_deg)
        fl = fly_step(plant, flies, loop, rad, anti_windup=anti_windup)
        step = step_metrics(fl, plant, flies, loop, rad)
    model = "third_order" if isinstance(plant_model, ThirdOrderModel) else "second_order"
    return Assessment(name, gains, model, m, step, feasible), step


def laws_of(gs: GainSets, flown: Law | None, given_flew: bool = False) -> GainSets:
    """Each set's law in the loop: the set's gains in the law that flew, every other part of
    it as it flew (a PID's integrator order; an autopilot law's filters, feed-forward and
    integrator, its outer gains set to the PD, :meth:`~auvid.control.law.Law.with_pd`); the
    given set, when it is the law that flew, as it flew. Without a law that flew (a model
    file), or under a continuous PID, each set is the loop's digital PID."""
    laws: dict[str, Law] = {}
    unflyable: dict[str, str] = {}
    for name, k in gs.sets().items():
        if (
            flown is None
            or not flown.closed_loop
            or (isinstance(flown, PID) and not flown.discrete)
        ):
            laws[name] = k
        elif isinstance(flown, PID):
            laws[name] = flown.unchecked(kp=k.kp, kd=k.kd, ki=k.ki)
        elif name == "given" and given_flew:
            laws[name] = flown
        else:
            try:
                laws[name] = flown.with_pd(k.kp, k.kd)
            except DesignError as e:
                unflyable[name] = str(e)
    return replace(gs, laws=laws, unflyable=unflyable)


def _saturation_notes(
    name: str,
    st: DesignSettings,
    step: StepMetrics,
    logged: FlightMetrics | None,
    command: bool = False,
) -> list[str]:
    """What the step and the logged theta_r ask beyond the limit flown: the fin's, or with
    ``command`` (delta the autopilot's command) the command's own clamp of +-1."""
    notes = []
    if step.fin.saturated:
        fin = step.fin
        if command:
            notes.append(
                f"{name} gains: a {st.step_deg:g} deg step asks a command of "
                f"{math.radians(fin.peak_fin_deg):.2f}, beyond the command's clamp (+-1) for "
                f"{fin.time_saturated_s:.2f} s"
            )
        else:
            limit = (
                f"the {fin.fin_limit_deg:g} deg limit"
                if fin.fin_limit_deg is not None
                else "the command's clamp"
            )
            notes.append(
                f"{name} gains: a {st.step_deg:g} deg step asks {fin.peak_fin_deg:.1f} "
                f"deg of fin, beyond {limit} for {fin.time_saturated_s:.2f} s"
            )
    if logged is not None and logged.saturated:
        notes.append(
            f"{name} gains: the logged theta_r drives the command into its clamp (+-1) for "
            f"{logged.time_saturated_s:.2f} s (peak demand {math.radians(logged.peak_fin_deg):.2f})"
            if command
            else f"{name} gains: the logged theta_r saturates the fin for "
            f"{logged.time_saturated_s:.2f} s (peak demand {logged.peak_fin_deg:.1f} deg)"
        )
    return notes


def fly_sets(
    ctx: Context, st: DesignSettings, loop: ControlLoop | None, gs: GainSets, why: str = ""
) -> Flown:
    """Each set in the loop as it will run: sampled margins on both models, a pitch step and
    the logged theta_r flown on the judged model (G3 when known); ``why``: a note first."""
    if loop is None:
        return Flown()
    g0, g3 = ctx.models.second_order, ctx.models.third_order
    judged: PlantModel = g3 if g3 is not None else g0
    jname = "third_order" if g3 is not None else "second_order"
    ref = None
    if ctx.reference is not None:
        ref = reference_at_samples(ctx.reference[0], ctx.reference[1], loop.rate_hz)
    sampled: dict[str, SampledPlantMargins] = {}
    responses: dict[str, Responses] = {}
    assessments: dict[str, Assessment] = {}
    notes: list[str] = [why] if why else []
    ctl = ctx.controller
    command_units = bool(ctl is not None and ctl.closed_loop and ctl.command_units)
    for name, k in gs.sets().items():
        if name in gs.unflyable:
            notes.append(f"{name} gains cannot be flown by the law that flew: {gs.unflyable[name]}")
            continue
        law = gs.laws.get(name, k)
        s0 = sampled_margins(g0.state_space(), law, loop)
        s3 = sampled_margins(g3.state_space(), law, loop) if g3 is not None else None
        sampled[name] = SampledPlantMargins(s0, s3)
        aw = gs.anti_windup if name == "given" else False
        rb = gs.robust
        feasible = rb.feasible if (name == "robust" and rb is not None) else None
        a, step = assessment(
            name,
            k,
            judged,
            loop,
            st.step_deg,
            law=law,
            feasible=feasible,
            anti_windup=aw,
            margins_on=s3 if s3 is not None else s0,
        )
        assessments[name] = a
        assert step is not None
        logged = None
        if ref is not None:
            plant = judged.state_space()
            logged = flight_metrics(fly(plant, law, loop, ref, anti_windup=aw), loop)
        responses[name] = Responses(jname, step, logged)
        if not (s3 or s0).stable:
            notes.append(f"{name} gains do not stabilise the sampled loop")
        notes += _saturation_notes(name, st, step, logged, command_units)
    if ctl is not None and command_units:
        given = st.fin_limit_deg
        notes.append(
            ("" if given is None else f"the fin limit given ({given:g} deg) is not used: ")
            + f"delta is the autopilot's normalised command (the {ctl.type} law has no "
            "fin_per_command_deg): a fin limit in degrees cannot be checked; the command's own "
            "clamp (+-1) is flown; give [controller] fin_per_command_deg to check the fin"
        )
    elif loop.fin_limit_rad is None:
        notes.append(
            "fin limit unknown: fin saturation is not checked; give fin_limit_deg "
            "(--fin-limit-deg) or set it in the log's [controller]"
        )
    return Flown(sampled, responses, assessments, tuple(notes))


@dataclass(frozen=True)
class Retune:
    """The settings to design again with (f0 searched), and why."""

    settings: DesignSettings
    note: str


def retune(
    st: DesignSettings, ctx: Context, loop: ControlLoop | None, rec: Recommendation
) -> Retune | None:
    """When an autopilot's law flew and it flies none of the designed sets within the
    thresholds at the f0 asked, the search for the fastest f0 whose designed set it does fly
    (f0 "auto", on the two gains the law's PD maps to); None otherwise, or without the loop's
    fin limit (the search needs it)."""
    law = ctx.controller
    if law is None or not law.closed_loop or isinstance(law, PID) or not law.outer_gains:
        return None
    if st.auto_f0 or loop is None or loop.fin_limit_rad is None:
        return None
    if rec.fly in ("nominal", "robust") or rec.blockers:
        return None
    note = (
        f"at f0 = {st.f0_hz:g} Hz the designed gains, flown in the {law.type} law as it flies "
        f"({rec.reason}), do not meet the thresholds: f0 searched for the fastest set the law "
        "flies within them"
    )
    return Retune(replace(st, f0_hz="auto"), note)


def with_parameters(rec: Recommendation, gs: GainSets) -> Recommendation:
    """The recommendation with the set to fly in the autopilot's own names, where it flies in
    an autopilot's law."""
    law = gs.laws.get(rec.fly) if rec.fly is not None else None
    if law is None or not law.outer_gains:
        return rec
    return replace(rec, parameters=dict(law.outer_gains))
