"""What :func:`auvid.design` refuses, checked before any work: the same rules the command
line applies, each message naming the keyword (the command line rewrites it as its flag).

* :func:`check_request`, before the source is read: the types of the arguments, unknown
  keywords (naming the nearest), the settings given, the given gains, and the export
  (its format and file, the ROS 2 names, PX4's fin per command, the set to export);
* :func:`check_against_source`, once the source is read and before anything is computed:
  the export file against every file the design reads, the set to export against the gains
  the source can give;
* :func:`settings_for`: the settings given over the source's ``[design]``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from auvid.bounds import check
from auvid.config import DesignSettings
from auvid.control.pid import PID
from auvid.errors import AuvidError, DesignError, unknown_keyword
from auvid.gains.export import (
    ExportOptions,
    check_exportable,
    check_fin_sign,
    check_format,
    export_format,
)
from auvid.gains.sampled import ControlLoop
from auvid.models import ThirdOrderModel
from auvid.output import check_target, is_one_of
from auvid.pipeline.designsource import Context

__all__ = [
    "ExportRequest",
    "Request",
    "SETTINGS",
    "KEYWORDS",
    "GAIN_SETS",
    "exporting",
    "check_request",
    "check_against_source",
    "settings_for",
]

SETTINGS = tuple(f.name for f in fields(DesignSettings))
EXPORT_KEYWORDS = (
    "export",
    "params_out",
    "export_gains",
    "fin_per_command_deg",
    "ros2_node",
    "ros2_names",
)
# every keyword design() takes, for the nearest one to a misspelt keyword
KEYWORDS = ("given", "settings", "force", "progress", *EXPORT_KEYWORDS, *SETTINGS)
GAIN_SETS = ("nominal", "robust", "given")


@dataclass(frozen=True)
class ExportRequest:
    """An export asked of a design: the format, the file, the gain set (None: the
    recommended one) and the format's options."""

    fmt: str
    path: Path
    gains: str | None
    options: ExportOptions


@dataclass(frozen=True)
class Request:
    """A design's arguments, checked: the ``[design]`` settings given, the gains given to
    assess, the export asked (None: none)."""

    over: dict[str, Any]
    given: PID | None
    export: ExportRequest | None


def _ros2_names(names: str | Sequence[str]) -> tuple[str, ...]:
    if isinstance(names, str):
        split = tuple(n.strip() for n in names.split(","))
        if len(split) != 3 or not all(split):
            raise DesignError.bad_value("ros2_names", names, "give three names, e.g. kp,kd,ki")
        return split
    if not isinstance(names, Sequence):
        raise DesignError.bad_value("ros2_names", names, "give three names, e.g. kp,kd,ki")
    return tuple(names)


def exporting(
    export: str | None,
    params_out: str | Path | None,
    export_gains: str | None,
    fin_per_command_deg: float | None,
    ros2_node: str | None,
    ros2_names: str | Sequence[str] | None,
) -> ExportRequest | None:
    """The export asked, checked; None when none is (neither a format nor a file: the other
    options are then not used, and only the ROS 2 names are checked, as the command line
    checks them)."""
    names = None if ros2_names is None else _ros2_names(ros2_names)
    if export is None and params_out is None:
        if fin_per_command_deg is not None:
            raise _fin_per_command_unused(fin_per_command_deg)
        return None
    if export is not None:
        check_format(export)
    if params_out is None:
        raise DesignError.bad_value(
            "export", export, "give params_out (--params-out), the file to write it to"
        )
    if not isinstance(params_out, str | Path):
        raise DesignError.bad_value("params_out", params_out, "give the file's path")
    fmt = export_format(params_out, export)
    if fin_per_command_deg is not None and fmt != "px4":
        raise _fin_per_command_unused(fin_per_command_deg)
    opts: dict[str, Any] = {
        "fin_per_command_deg": fin_per_command_deg,
        "layout": "qgc" if Path(params_out).suffix.lower() == ".params" else "mission-planner",
    }
    if ros2_node is not None:
        opts["ros2_node"] = ros2_node
    if names is not None:
        opts["ros2_names"] = names
    options = ExportOptions(**opts)
    if export_gains is not None and export_gains not in GAIN_SETS:
        raise DesignError.bad_value("export_gains", export_gains, "use nominal, robust or given")
    check_exportable(fmt, options)
    path = check_target(params_out, "params_out")
    return ExportRequest(fmt, path, export_gains, options)


def _fin_per_command_unused(value: float) -> AuvidError:
    return DesignError.bad_value(
        "fin_per_command_deg",
        value,
        "it is the fin at PX4's pitch_u = +1 for a px4 export (export px4, --export px4) of "
        "auvid's PID, and is used nowhere else; a fit's law takes its fin per command in its "
        "config's [controller] fin_per_command_deg (then refit)",
    )


def _check_types(third: Any, given: Any, settings: Any, force: Any, progress: Any) -> None:
    if third is not None and not isinstance(third, ThirdOrderModel):
        raise DesignError(f"design: third must be a ThirdOrderModel, not {type(third).__name__}")
    if given is not None and not isinstance(given, PID):
        raise DesignError(
            "design: given must be auvid.Controller(kp=..., kd=...[, ki=...]), not "
            + type(given).__name__
        )
    if settings is not None and not isinstance(settings, DesignSettings):
        raise DesignError(
            f"design: settings must be a DesignSettings, not {type(settings).__name__}; "
            "or pass the [design] keys as keyword arguments"
        )
    if not isinstance(force, bool):
        raise DesignError(f"design: force = {force!r} must be True or False")
    if progress is not None and not callable(progress):
        raise DesignError("design: progress must be a function of one ProgressEvent")


def _check_given(given: PID | None) -> None:
    """Gains to assess: finite, and within what a pitch loop's gains can be."""
    if given is None:
        return
    for name in ("Kp", "Kd", "Ki"):
        v = getattr(given, name.lower())
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise DesignError.bad_value("given", given, f"{name} = {v!r} must be a finite number")
        check("gain", float(v), param=f"given {name}", error=DesignError)


def _settings_given(options: dict[str, Any]) -> dict[str, Any]:
    """The ``[design]`` settings given (None: not given), each checked on its own; an
    unknown keyword is refused naming the nearest."""
    over: dict[str, Any] = {
        k: int(v) if isinstance(v, np.integer) else v for k, v in options.items()
    }
    over = {k: v for k, v in over.items() if v is not None}
    unknown = [k for k in over if k not in SETTINGS]
    if unknown:
        raise unknown_keyword("design", unknown[0], KEYWORDS)
    DesignSettings(**over)  # each value as it would be taken, before any work
    return over


def check_request(
    third: Any,
    given: Any,
    settings: Any,
    force: Any,
    progress: Any,
    options: dict[str, Any],
    export: ExportRequest | None,
) -> Request:
    """Every argument of a design that can be checked before its source is read.
    ``options``: the ``[design]`` settings given as keywords (None: not given)."""
    _check_types(third, given, settings, force, progress)
    over = _settings_given(options)
    _check_given(given)
    if export is not None and export.gains == "given" and given is not None:
        check_exportable(export.fmt, export.options, given)
    return Request(over, given, export)


def check_export_rate(req: Request, ctx: Context, loop: ControlLoop | None) -> None:
    """An autopilot's export writes the loop rate designed at into the law's rate parameter
    (SCHED_LOOP_RATE, IMU_GYRO_RATEMAX): a rate other than the one the law flew must be one
    that parameter takes (its metadata's range, an integer), checked before any work."""
    e, law = req.export, ctx.controller
    if e is None or e.fmt not in ("ardupilot", "px4") or loop is None or law is None:
        return
    spec = law.RATE_PARAMETER if law.closed_loop else None
    if spec is None or (law.rate_hz is not None and loop.rate_hz == law.rate_hz):
        return
    name, lo, hi = spec
    rate = loop.rate_hz
    whole = abs(rate - round(rate)) <= 1e-9 * rate  # 100.00000000000001 is 100 as written
    if not (lo <= round(rate) <= hi and whole):
        own = f"at the law's own {law.rate_hz:g} Hz" if law.rate_hz is not None else "at its own"
        raise DesignError.bad_value(
            "control_rate_hz",
            rate,
            f"the {e.fmt} export writes the loop rate designed at as {name}, which takes "
            f"whole numbers from {lo:g} to {hi:g} Hz (the autopilot's parameter metadata): "
            f"design at a rate it runs, or leave control_rate_hz (--rate-hz) out to design {own}",
        )


def check_against_source(req: Request, ctx: Context) -> None:
    """What needs the source read, before anything is computed: the export file is none of
    the files the design reads, and the set to export is one the design will have."""
    e = req.export
    if e is None:
        return
    if is_one_of(e.path, ctx.inputs):
        raise DesignError.bad_value(
            "params_out",
            e.path,
            "is a file this design reads (its model, fit report, log or config); writing it "
            "would destroy it: choose another file",
        )
    check_exportable(e.fmt, e.options, None, ctx.controller)
    if e.fmt == "px4" and e.options.fin_per_command_deg is not None:
        law = ctx.controller
        if law is not None and law.type in ("px4-mc", "px4-uuv"):
            raise DesignError.bad_value(
                "fin_per_command_deg",
                e.options.fin_per_command_deg,
                (
                    f"the {law.type} law that flew gives the fin per command "
                    f"({getattr(law, 'fin_per_command_deg', None)} deg); drop it"
                    if getattr(law, "fin_per_command_deg", None) is not None
                    else f"the {law.type} law's parameters are exported as they flew, in its "
                    "own command units (the fit has no fin per command); drop it"
                ),
            )
        check_fin_sign(e.options.fin_per_command_deg, ctx.models.second_order.B31)
    if e.gains == "given":
        given = req.given or ctx.flown_gains()
        if given is None:
            raise DesignError.bad_value(
                "export_gains",
                e.gains,
                "this design has no given gains: give them (given=auvid.Controller(kp=..., "
                "kd=...), --gains), or design from a fit whose log's [controller] flew",
            )
        check_exportable(e.fmt, e.options, given, ctx.controller)
    g3 = ctx.models.third_order
    if e.gains == "robust" and (g3 is None or g3.b1 == 0):
        raise DesignError.bad_value(
            "export_gains",
            e.gains,
            "this design has no robust gains: the robust design (21) needs a third-order "
            "model with b1 != 0; export nominal",
        )


def settings_for(
    ctx: Context, settings: DesignSettings | None, over: dict[str, Any]
) -> DesignSettings:
    """The settings given (``settings``, then the keywords ``over``) over the source's
    ``[design]`` (a fit's), else the defaults."""
    base = settings or ctx.settings or DesignSettings()
    return replace(base, **over)
