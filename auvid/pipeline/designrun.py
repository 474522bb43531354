"""``auvid.design``: identified models in, nominal and robust PD gains with the margins of
every gain set on both models out, checked in the loop as it will run, with a
recommendation, as one :class:`~auvid.pipeline.designresult.Design`::

    d = auvid.design(run, f0_hz=0.5)            # or auvid.design("model.json"), (g0, g3)
    d.nominal, d.robust, d.margins.nominal.third_order.phase_margin_deg
    d.recommendation.line()                      # which gains to fly, and why
    d.to_dict()                                  # the design report
    auvid.design(run, f0_hz="auto", fin_limit_deg=25, params_out="pitch.params",
                 fin_per_command_deg=25)         # and the gains for PX4, written

:func:`design` only orders the steps: its arguments are checked first, all of them before
any work (:mod:`~auvid.pipeline.designrules`, the rules the command line applies), then
the source is read (:mod:`~auvid.pipeline.designsource`) and the design computed
(:mod:`~auvid.pipeline.designsteps`); what it gives is :mod:`~auvid.pipeline.designresult`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from auvid.config import DesignSettings
from auvid.control.pid import PID
from auvid.errors import takes_keywords
from auvid.gains.response import event_budget
from auvid.models import ThirdOrderModel
from auvid.output import add_input, write_text
from auvid.pipeline.designresult import Design, FitTrust, Responses
from auvid.pipeline.designrules import (
    SETTINGS,
    Request,
    check_against_source,
    check_export_rate,
    check_request,
    exporting,
    settings_for,
)
from auvid.pipeline.designsource import Context, DesignSource, context, with_logged_flight
from auvid.pipeline.designsteps import (
    LoopAsRun,
    assemble,
    continuous_checks,
    f0_for,
    fly_sets,
    gain_sets,
    loop_for,
    model_distance,
    recommend,
    retune,
    robustness,
    trusted,
)
from auvid.progress import Progress
from auvid.threads import one_thread

__all__ = ["FitTrust", "Responses", "Design", "design"]


def _write_export(d: Design, req: Request) -> Design:
    """The export asked, written (inside a command, staged with its other outputs), and
    recorded in the design (its report and page show the parameters written)."""
    e = req.export
    if e is None:
        return d
    text = d.export(e.fmt, e.options, e.gains)
    write_text(e.path, text, "params_out")
    rec = d.recommendation
    name = e.gains or (rec.fly if rec is not None else None) or ""
    return replace(d, exported={"format": e.fmt, "file": str(e.path), "gains": name, "text": text})


@takes_keywords(*SETTINGS)
@one_thread
def design(
    source: DesignSource,
    third: ThirdOrderModel | None = None,
    *,
    f0_hz: float | str | None = None,
    damping: float | None = None,
    safety: float | None = None,
    given: PID | None = None,
    settings: DesignSettings | None = None,
    force: bool = False,
    progress: Progress | None = None,
    export: str | None = None,
    params_out: str | Path | None = None,
    export_gains: str | None = None,
    fin_per_command_deg: float | None = None,
    ros2_node: str | None = None,
    ros2_names: str | Sequence[str] | None = None,
    **options: Any,
) -> Design:
    """Nominal (19) and robust (21)-(23) PD gains, their margins on both models (Table 2)
    and on the loop as it will run, their flown responses, and which to fly.

    ``source``: a :class:`FitRun` (its config's ``[design]`` gives the default settings, its
    log the sample rate, theta_r and controller), a :class:`ModelPair`, a second-order model
    (with ``third``), or a model file / fit report. ``f0_hz`` may be "auto". ``given``: gains
    to assess beside the designed ones (default: the controller that flew the fit's log).
    ``options``: any other ``[design]`` key (``control_rate_hz``, ``fin_limit_deg``, ... see
    ``configs/README.md``). ``params_out``: write the recommended gains (or ``export_gains``)
    there as ``export`` ("ros2", "px4", "toml", "json"; default: the suffix's), with PX4's
    ``fin_per_command_deg`` and ROS 2's ``ros2_node``, ``ros2_names``. An untrustworthy fit
    is refused unless ``force``. ``progress`` watches the long steps (f0 auto, robustness).
    """
    over = {"f0_hz": f0_hz, "damping": damping, "safety": safety, **options}
    asked = exporting(export, params_out, export_gains, fin_per_command_deg, ros2_node, ros2_names)
    req = check_request(third, given, settings, force, progress, over, asked)
    ctx = context(source, third)
    check_against_source(req, ctx)
    add_input(*(p for p in ctx.inputs if Path(p).is_file()))  # a command's outputs, checked
    st = settings_for(ctx, settings, req.over)
    trust = trusted(ctx, force)
    ctx = with_logged_flight(ctx)
    lp = loop_for(st, ctx)
    check_export_rate(req, ctx, lp.loop)
    with event_budget():
        return _designed(req, st, ctx, trust, lp, progress, given)


def _designed(
    req: Request,
    st: DesignSettings,
    ctx: Context,
    trust: FitTrust | None,
    lp: LoopAsRun,
    progress: Progress | None,
    given: PID | None,
) -> Design:
    """:func:`design` from its loop on: the search, the sets, their flights and checks."""
    md = model_distance(ctx.models)
    st, search = f0_for(st, ctx.models, md, lp.loop, progress, ctx.controller)
    gs = gain_sets(st, ctx, md, given)
    flown = fly_sets(ctx, st, lp.loop, gs)
    rec = recommend(st, md, gs, flown, trust, lp.loop)
    again = retune(st, ctx, lp.loop, rec)
    if again is not None:  # the law that flew flies no designed set: the fastest it does
        st, search = f0_for(again.settings, ctx.models, md, lp.loop, progress, ctx.controller)
        gs = gain_sets(st, ctx, md, given)
        flown = fly_sets(ctx, st, lp.loop, gs, again.note)
        rec = recommend(st, md, gs, flown, trust, lp.loop)
    cont = continuous_checks(ctx.models, md, gs)
    rob = robustness(ctx, st, lp.loop, md, gs, rec, progress)
    d = assemble(st, ctx, trust, lp, md, search, gs, cont, flown, rec, rob)
    return _write_export(d, req)
