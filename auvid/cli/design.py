"""``auvid design [MODEL]``: PD pitch gains, checked in the loop as it will run, and which
to fly.

The rules on export (the file's suffix, the ROS 2 names) are checked here before the design
runs; they move into :mod:`auvid.pipeline.designrun` so that the API applies them too.
"""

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
from auvid.errors import DesignError

if TYPE_CHECKING:
    from auvid.gains import Gains
    from auvid.gains.export import ExportOptions

__all__ = ["design", "EXPORT_SUFFIXES"]

EXPORT_SUFFIXES = {
    ".yaml": "ros2",
    ".yml": "ros2",
    ".params": "px4",
    ".toml": "toml",
    ".json": "json",
}

FinLimitDegOpt = Annotated[
    float | None, fin_limit_deg_option("fin_limit_deg of the log's [controller]")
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
        help="Also assess these gains (rad/rad, s, 1/s); write negative ones as "
        "--gains=-5.22,-1.91. Default: the controller that flew the log.",
    ),
]
ActuatorBandwidthHzOpt = Annotated[
    float | None,
    typer.Option(
        "--actuator-bandwidth-hz",
        metavar="HZ",
        help="First-order fin servo bandwidth, Hz. Default: none (the fin follows at once).",
    ),
]
ActuatorRateLimitDegSOpt = Annotated[
    float | None,
    typer.Option(
        "--actuator-rate-limit-deg-s",
        metavar="DEG_S",
        help="Fin servo rate limit, deg/s. Default: none.",
    ),
]
StepDegOpt = Annotated[
    float | None,
    typer.Option("--step-deg", metavar="DEG", help="Pitch step flown, deg. Default 10."),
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
        metavar="ros2|px4|toml|json",
        help="Write the recommended gains for the autopilot (with --params-out).",
    ),
]
ParamsOutOpt = Annotated[
    Path | None,
    typer.Option(
        "--params-out",
        metavar="FILE",
        help="File for --export; its suffix (.yaml, .params, .toml, .json) may say which.",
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
        "--fin-per-command-deg", metavar="DEG", help="PX4: the fin deflection at pitch_u = 1, deg."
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
    Path | None, out_option("JSON report. Default: reports/<model stem>.design.json.")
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
               --fin-per-command-deg 25
    """
    from auvid.pipeline import design as run_design
    from auvid.report.progressline import ProgressLine
    from auvid.report.text import design_summary

    given = _gains(gains) if gains is not None else None
    request = _export_request(export, params_out, fin_per_command_deg, ros2_node, ros2_names)
    model, stem, out = _model_and_outputs(model, out, params_out, plots)
    with ProgressLine(quiet) as progress:
        d = run_design(model, given=given, force=force, progress=progress, **_settings(ctx))
    report = d.to_dict()
    text = d.export(*request, export_gains) if request is not None else None
    files = []
    if plots is not None:
        from auvid.report.figureset import design_figures

        files = write_figures(plots, f"{stem}.design", design_figures(report), report, out)
    _stage_params(params_out, text)
    emit(report, out, as_json, design_summary(report), files)
    if request is not None and not as_json:
        typer.echo(f"wrote {params_out} ({request[0]})")


def _settings(ctx: typer.Context) -> dict[str, Any]:
    """The design settings given on the command line: each parameter of the command named as
    a ``[design]`` key (:class:`auvid.DesignSettings`) goes to the library under that key."""
    from dataclasses import fields

    from auvid.config import DesignSettings

    keys = {f.name for f in fields(DesignSettings)}
    given = {k: v for k, v in ctx.params.items() if k in keys and v is not None}
    if "f0_hz" in given:
        given["f0_hz"] = parse_f0(given["f0_hz"])
    return given


def _gains(text: str) -> Gains:
    """``--gains KP,KD[,KI]``: two or three finite numbers, each within the gain bound."""
    import math

    from auvid.bounds import check
    from auvid.gains import Gains

    try:
        values = [float(p) for p in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (2, 3):
        raise DesignError.bad_value(
            "gains", text, "give Kp,Kd or Kp,Kd,Ki as numbers, e.g. --gains=-5.22,-1.91"
        )
    if not all(math.isfinite(v) for v in values):
        raise DesignError.bad_value("gains", text, "gains must be finite")
    for k in values:
        check("gain", k, param="gains", error=DesignError)
    return Gains(*values)


def _export_format(export: str | None, params_out: Path | None) -> str | None:
    """The export format: ``--export``, or what the suffix of ``--params-out`` says; refused
    when neither says, when it is not one auvid writes, or when the two disagree."""
    from auvid.gains.export import FORMATS

    implied = EXPORT_SUFFIXES.get(params_out.suffix.lower()) if params_out is not None else None
    if export is None and params_out is not None:
        export = implied
        if export is None:
            raise DesignError(
                f"--params-out {params_out}: give --export ({', '.join(FORMATS)}); the suffix "
                "does not say which"
            )
    if export is not None and export not in FORMATS:
        raise DesignError.bad_value("export", export, f"use one of {', '.join(FORMATS)}")
    if export is not None and params_out is None:
        raise DesignError(f"--export {export}: give --params-out FILE to write it to")
    if export is not None and params_out is not None and implied not in (None, export):
        want = [k for k, v in EXPORT_SUFFIXES.items() if v == export][0]
        raise DesignError(
            f"--params-out {params_out}: a {params_out.suffix} file reads as {implied}, "
            f"not {export}; name it *{want} (or choose --export {implied})"
        )
    return export


def _export_request(
    export: str | None,
    params_out: Path | None,
    fin_per_command_deg: float | None,
    ros2_node: str,
    ros2_names: str,
) -> tuple[str, ExportOptions] | None:
    """The export asked for, checked before the design runs: its format and what it needs
    beyond the gains (PX4's fin per command, the ROS 2 names); None without one."""
    from auvid.gains.export import ExportOptions

    export = _export_format(export, params_out)
    names = tuple(n.strip() for n in ros2_names.split(","))
    if len(names) != 3 or not all(names):
        raise DesignError(f"--ros2-names {ros2_names!r}: give three names, e.g. kp,kd,ki")
    if export is None:
        return None
    opts = ExportOptions(
        fin_per_command_deg=fin_per_command_deg, ros2_node=ros2_node, ros2_names=names
    )
    return export, opts


def _model_and_outputs(
    model: Path | None, out: Path | None, params_out: Path | None, plots: Path | None
) -> tuple[Path, str, Path]:
    """The model (default: the newest fit report, said on stderr), the stem its outputs are
    named by, and the report's path (default ``reports/<stem>.design.json``), after refusing,
    before any work, every output that cannot be written."""
    from auvid.modelfile import newest_fit_report
    from auvid.output import check_target

    if model is None:
        model = newest_fit_report()
        typer.echo(f"using the newest fit report: {model}", err=True)
    stem = model.name.removesuffix(".json").removesuffix(".fit")
    out = out if out is not None else Path("reports") / f"{stem}.design.json"
    for target, flag in ((out, "--out"), (params_out, "--params-out")):
        if target is not None:
            check_target(target, flag)
    check_figures(plots, f"{stem}.design.step")
    return model, stem, out


def _stage_params(params_out: Path | None, text: str | None) -> None:
    """Stage the exported parameters: written with the report, all or none."""
    from auvid.output import write_text

    if text is not None and params_out is not None:
        write_text(params_out, text, "--params-out")
