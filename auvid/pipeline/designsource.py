"""What a design source says beyond its models (:class:`Context`): a :class:`FitRun`, a
fit report, a model file, or models given as they are.

A fit's run or report gives the default ``[design]`` settings, the log's rate, the controller
that flew, the logged theta_r, the covariances and flags of the fit; a model file or bare
models give the models alone. :func:`context` reads a source; a fit report's log is re-read
for its theta_r only by :func:`with_logged_flight`, once the design's arguments have passed
their checks.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.config import DesignSettings
from auvid.control import PID, Law
from auvid.errors import AuvidError, DesignError, ModelError
from auvid.identify.result import Flag
from auvid.models import ModelPair, SecondOrderModel, ThirdOrderModel
from auvid.pipeline.designresult import FitTrust
from auvid.pipeline.fitrun import FitRun

__all__ = ["DesignSource", "Context", "context", "with_logged_flight"]

DesignSource = FitRun | ModelPair | SecondOrderModel | str | Path
Array = NDArray[np.float64]
UNCERTAINTY = "fit covariance (Jacobian at the optimum)"


@dataclass(frozen=True)
class ReportLog:
    """Where a fit report says its log is (``log``: its ``log`` block) and the config it was
    read with (``config``), to re-read it for the logged theta_r."""

    where: str
    log: dict[str, Any]
    config: dict[str, Any]


@dataclass(frozen=True)
class Context:
    """What a design source says beyond its models: its [design] settings, the log's rate,
    the controller that flew, the logged theta_r, the fit's covariances and flags, and the
    files it was read from (``inputs``: no output of the design may replace them)."""

    models: ModelPair
    settings: DesignSettings | None = None
    rate_hz: float | None = None
    controller: Law | None = None
    reference: tuple[Array, Array] | None = None  # t (s), theta_r (rad)
    covariances: dict[str, Any] = field(default_factory=dict)
    uncertainty: str = ""
    trust: FitTrust | None = None
    notes: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    report_log: ReportLog | None = None

    def flown_gains(self) -> PID | None:
        """The gains of the law that flew the fit's log, as a continuous gain set: a PID's
        own, an autopilot law's low-frequency PD equivalent (None: no law that has them, or
        all its gains 0)."""
        c = self.controller
        if c is None or not c.closed_loop:
            return None
        if isinstance(c, PID):
            return PID.gain_set(c.kp, c.kd, c.ki) if (c.kp or c.kd or c.ki) else None
        try:
            return PID.gain_set(*c.pd_equivalent())
        except DesignError:  # a state-space law: no PD equivalent auvid knows
            return None


def _run_context(run: FitRun) -> Context:
    # a joint fit's logs may differ in rate: the design flies the longest one (the order the
    # logs were given in must not change the design)
    log = max(run.logs, key=lambda lg: (lg.duration_s, lg.rate_hz, lg.path))
    ref = None if log.theta_r is None else (log.t, log.theta_r)
    cov = {"second_order": run.second.covariance, "third_order": run.third.covariance}
    return Context(
        models=run.models,
        settings=run.config.design,
        rate_hz=log.rate_hz,
        controller=run.controller if run.controller.closed_loop else None,
        reference=ref,
        covariances={k: v for k, v in cov.items() if v is not None},
        uncertainty=UNCERTAINTY,
        trust=FitTrust(run.verdict, run.flags),
        inputs=(*(str(lg.path) for lg in run.logs), run.config.source),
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


def _covariances(data: dict[str, Any], where: str) -> dict[str, Any]:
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
    return cov


def _report_context(data: dict[str, Any], path: Path, models: ModelPair) -> Context:
    """A fit report: its [design], log rate, [controller], flags and covariances; where its
    log is, to re-read it (:func:`with_logged_flight`)."""
    from auvid.config.logconfig import parse_controller, parse_design_settings

    where = str(path)
    cfg_data = data.get("config") or {}
    settings = parse_design_settings(f"{where} [design]", cfg_data.get("design", {}) or {})
    ctl_data = {k: v for k, v in (data.get("controller") or {}).items() if v is not None}
    controller = parse_controller(f"{where} [controller]", ctl_data) if ctl_data else None
    if controller is not None and not controller.closed_loop:
        controller = None
    lg = data.get("log") or {}
    cov = _covariances(data, where)
    flags = tuple(
        Flag(str(f["code"]), str(f["message"]), bool(f.get("untrustworthy", False)))
        for f in data.get("flag_details", []) or []
    )
    # the files the fit read: the log, its config (a partial one merged over an autopilot's
    # log is named first in the source, "X over the config chosen from LOG")
    source = lg.get("config_source")
    given = source.split(" over the config chosen from ")[0] if isinstance(source, str) else None
    read = (lg.get("file_resolved"), source, given)
    return Context(
        models=models,
        settings=settings,
        rate_hz=lg.get("rate_hz"),
        controller=controller,
        covariances=cov,
        uncertainty=UNCERTAINTY,
        trust=FitTrust(data.get("verdict"), flags),
        inputs=(where, *(str(p) for p in read if isinstance(p, str))),
        report_log=ReportLog(where, lg, cfg_data),
    )


def with_logged_flight(ctx: Context) -> Context:
    """A fit report's context with its log re-read (when it is still where the report says)
    for the logged theta_r; a log that cannot be read is a note, not a failure."""
    rl = ctx.report_log
    if rl is None:
        return ctx
    from auvid.config import parse_log_config
    from auvid.logs import read_log

    ref = None
    notes: list[str] = []
    try:
        cfg = parse_log_config(rl.config, str(rl.log.get("config_source", rl.where)))
        log = read_log(rl.log["file_resolved"], cfg)
        if log.theta_r is not None:
            ref = (log.t, log.theta_r)
    except (AuvidError, KeyError, OSError) as e:
        notes.append(f"the fit's log could not be re-read, no logged flight ({e})")
    return replace(ctx, reference=ref, notes=(*ctx.notes, *notes), report_log=None)


def context(source: DesignSource, third: ThirdOrderModel | None) -> Context:
    """What ``source`` says; a file is read and, when it says it is an auvid report, checked
    against its schema."""
    if isinstance(source, FitRun):
        return _run_context(source)
    if isinstance(source, ModelPair):
        return Context(source)
    if isinstance(source, SecondOrderModel):
        return Context(ModelPair(source, third, "arguments"))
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
        return Context(models, inputs=(str(p),))
    raise DesignError(
        f"cannot design from {type(source).__name__}: give a FitRun, a ModelPair, a "
        "SecondOrderModel (and ThirdOrderModel) or a model file"
    )
