"""``auvid design [MODEL]``: PD pitch gains, checked in the loop as it will run, and which
to fly (:func:`auvid.design`, which also applies every rule on the export)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from auvid.cli.app import command
from auvid.cli.exits import emit
from auvid.cli.figures import check_figures, write_figures
from auvid.cli.options import (
    DampingOpt,
    DelaySOpt,
    F0HzOpt,
    JsonOpt,
    PlotsOpt,
    QuietOpt,
    RateHzOpt,
    SafetyOpt,
    fin_limit_deg_option,
    min_phase_margin_deg_option,
    names,
    out_option,
)
from auvid.cli.parse import f0_hz as parse_f0
from auvid.cli.parse import flag_number
from auvid.errors import DesignError

if TYPE_CHECKING:
    from auvid.control.pid import PID

__all__ = ["design"]

FinLimitDegOpt = Annotated[
    float | None,
    fin_limit_deg_option(
        "fin_limit_deg of the log's [controller]; not used for a fit in the autopilot's "
        "command units (no fin per command)"
    ),
]
ModelArg = Annotated[
    Path | None,
    typer.Argument(
        metavar="MODEL", help="Model JSON or fit report. Default: the newest reports/*.fit.json."
    ),
]
GainsOpt = Annotated[
    str | None,
    typer.Option(
        "--gains",
        metavar="KP,KD[,KI]",
        help="Also assess these gains (rad/rad, s, 1/s; per unit command for a fit in the "
        "autopilot's command units); write negative ones as --gains=-5.22,-1.91. Default: "
        "the controller that flew the log.",
    ),
]
ActuatorBandwidthHzOpt = Annotated[
    float | None,
    typer.Option(
        "--actuator-bandwidth-hz",
        metavar="HZ",
        parser=flag_number,
        help="First-order fin servo bandwidth, Hz. Default: none (the fin follows at once).",
    ),
]
ActuatorRateLimitDegSOpt = Annotated[
    float | None,
    typer.Option(
        "--actuator-rate-limit-deg-s",
        metavar="DEG_S",
        parser=flag_number,
        help="Fin servo rate limit, deg/s. Default: none.",
    ),
]
StepDegOpt = Annotated[
    float | None,
    typer.Option(
        "--step-deg", metavar="DEG", parser=flag_number, help="Pitch step flown, deg. Default 10."
    ),
]
MinPhaseMarginDegOpt = Annotated[
    float | None,
    min_phase_margin_deg_option(
        "Least sampled phase margin on G3 to recommend a set, deg. Default 45."
    ),
]
MinGainMarginDbOpt = Annotated[
    float | None,
    typer.Option(
        *names("--min-gain-margin-db"),
        metavar="DB",
        parser=flag_number,
        help="Least sampled gain margin on G3 to recommend a set, dB. Default 6.",
    ),
]
PreferOpt = Annotated[
    str | None,
    typer.Option(
        "--prefer",
        metavar="robust|nominal",
        help="Gain set tried first. Default: from the fit's verdict.",
    ),
]
SamplesOpt = Annotated[
    int | None,
    typer.Option(
        "--samples",
        metavar="N",
        help="Models drawn from the fit's uncertainty for the robustness check. Default 200.",
    ),
]
SeedOpt = Annotated[
    int | None, typer.Option("--seed", metavar="N", help="Seed of those draws. Default 0.")
]
ForceOpt = Annotated[
    bool, typer.Option("--force", help="Design even on a fit flagged untrustworthy.")
]
ExportOpt = Annotated[
    str | None,
    typer.Option(
        "--export",
        metavar="ros2|px4|ardupilot|toml|json",
        help="Write the recommended gains for the autopilot (with --params-out).",
    ),
]
ParamsOutOpt = Annotated[
    Path | None,
    typer.Option(
        "--params-out",
        metavar="FILE",
        help="File for --export; its suffix may say which: .yaml (ros2), .params (px4), "
        ".param (ardupilot), .toml, .json.",
    ),
]
ExportGainsOpt = Annotated[
    str | None,
    typer.Option(
        "--export-gains", metavar="SET", help="Export this set instead: nominal, robust or given."
    ),
]
FinPerCommandDegOpt = Annotated[
    float | None,
    typer.Option(
        "--fin-per-command-deg",
        metavar="DEG",
        parser=flag_number,
        help="For --export px4 of auvid's PID: the fin at PX4's pitch_u = +1, deg, signed in "
        "the logged fin's sign (e.g. -25 when full nose-up command is full fin and B31 < 0).",
    ),
]
Ros2NodeOpt = Annotated[
    str, typer.Option("--ros2-node", metavar="NAME", help="ROS 2: the node of the parameters.")
]
Ros2NamesOpt = Annotated[
    str,
    typer.Option("--ros2-names", metavar="KP,KD,KI", help="ROS 2: names of the parameters."),
]
OutOpt = Annotated[
    Path | None,
    out_option(
        "JSON report. Default: <model stem>.design.json beside MODEL (formerly in ./reports)."
    ),
]


@command(short_help="Design PD pitch gains, check them, and say which to fly.")
def design(
    ctx: typer.Context,
    model: ModelArg = None,
    f0_hz: F0HzOpt = None,
    damping: DampingOpt = None,
    gains: GainsOpt = None,
    safety: SafetyOpt = None,
    control_rate_hz: RateHzOpt = None,
    delay_s: DelaySOpt = None,
    actuator_bandwidth_hz: ActuatorBandwidthHzOpt = None,
    actuator_rate_limit_deg_s: ActuatorRateLimitDegSOpt = None,
    fin_limit_deg: FinLimitDegOpt = None,
    step_deg: StepDegOpt = None,
    min_phase_margin_deg: MinPhaseMarginDegOpt = None,
    min_gain_margin_db: MinGainMarginDbOpt = None,
    prefer: PreferOpt = None,
    robustness_samples: SamplesOpt = None,
    seed: SeedOpt = None,
    force: ForceOpt = False,
    export: ExportOpt = None,
    params_out: ParamsOutOpt = None,
    export_gains: ExportGainsOpt = None,
    fin_per_command_deg: FinPerCommandDegOpt = None,
    ros2_node: Ros2NodeOpt = "pitch_controller",
    ros2_names: Ros2NamesOpt = "kp,kd,ki",
    plots: PlotsOpt = None,
    out: OutOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Design nominal (19) and robust (21) PD pitch gains, their margins on both models
    (Table 2), check them in the loop as it will run (sample rate, delay, fin servo and
    limit), and say which to fly. The last line says what to fly and why.

    \b
    Example: auvid design reports/vt475-nominal.fit.json --fin-limit-deg 25 --f0-hz auto
    Example: auvid design --f0-hz auto --fin-limit-deg 25 --params-out reports/pitch.params \\
               --fin-per-command-deg=-25
    """
    from auvid.pipeline import design as run_design
    from auvid.report.progressline import ProgressLine
    from auvid.report.text import design_summary

    given = _gains(gains) if gains is not None else None
    model, stem, out = _model_and_outputs(model, out, params_out, plots)
    with ProgressLine(quiet) as progress:
        d = run_design(model, given=given, force=force, progress=progress, **_settings(ctx))
    report = d.to_dict()  # the export, if asked, is staged: written with the report
    files = []
    if plots is not None:
        from auvid.report.figureset import design_figures

        files = write_figures(plots, f"{stem}.design", design_figures(report), report, out)
    emit(report, out, as_json, design_summary(report), files)
    if params_out is not None and not as_json:
        from auvid.gains.export import export_format

        typer.echo(f"wrote {params_out} ({export_format(params_out, export)})")


def _settings(ctx: typer.Context) -> dict[str, Any]:
    """The design settings and the export given on the command line: each parameter of the
    command named as a keyword of :func:`auvid.design` (a ``[design]`` key, an export's)
    goes to the library under that keyword."""
    from auvid.pipeline.designrules import EXPORT_KEYWORDS, SETTINGS

    keys = {*SETTINGS, *EXPORT_KEYWORDS}
    given = {k: v for k, v in ctx.params.items() if k in keys and v is not None}
    if "f0_hz" in given:
        given["f0_hz"] = parse_f0(given["f0_hz"])
    return given


def _gains(text: str) -> PID:
    """``--gains KP,KD[,KI]``: two or three numbers, each within the gain bound; a bad one
    is named (Kp, Kd or Ki) with its text as typed."""
    from auvid.cli.parse import number
    from auvid.control.pid import PID
    from auvid.errors import Typed

    example = "--gains=-5.22,-1.91"
    parts = text.split(",")
    if len(parts) not in (2, 3):
        raise DesignError.bad_value(
            "gains", Typed(text), f"give Kp,Kd or Kp,Kd,Ki as numbers, e.g. {example}"
        )
    values = []
    for name, part in zip(("Kp", "Kd", "Ki"), parts, strict=False):
        try:
            values.append(number(part, "gains", example, "gain"))
        except DesignError as e:
            raise DesignError.bad_value(
                "gains", Typed(text), f"{name} = {e.value}: {e.reason}"
            ) from None
    return PID.gain_set(*values)


def _model_and_outputs(
    model: Path | None, out: Path | None, params_out: Path | None, plots: Path | None
) -> tuple[Path, str, Path]:
    """The model (default: the newest fit report, said on stderr), the stem its outputs are
    named by, and the report's path (default ``<stem>.design.json`` beside the model), after
    refusing, before any work, every output that cannot be written."""
    from auvid.modelfile import newest_fit_report
    from auvid.output import check_target

    if model is None:
        model = newest_fit_report()
        typer.echo(f"using the newest fit report: {model}", err=True)
    stem = model.name.removesuffix(".json").removesuffix(".fit")
    out = out if out is not None else model.parent / f"{stem}.design.json"
    check_figures(plots, f"{stem}.design.step", out)
    for target, flag in ((out, "--out"), (params_out, "--params-out")):
        if target is not None:
            check_target(target, flag)
    return model, stem, out
