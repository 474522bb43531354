"""``auvid plan FIT``: the theta_r to fly next, the one that teaches the most about the
fitted third-order model inside the fin and pitch limits (:func:`auvid.plan`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from auvid.cli.app import command
from auvid.cli.options import (
    DurationSOpt,
    JsonOpt,
    QuietOpt,
    fin_limit_deg_option,
    law_option,
    out_option,
)
from auvid.cli.parse import flag_number

__all__ = ["plan"]

FitArg = Annotated[
    Path | None,
    typer.Argument(
        metavar="FIT", help="Fit report (closed loop). Default: the newest reports/*.fit.json."
    ),
]
LawOpt = Annotated[Path | None, law_option("the fit's law")]
FinLimitDegOpt = Annotated[float | None, fin_limit_deg_option("the law's own fin_limit_deg")]
PitchLimitDegOpt = Annotated[
    float | None,
    typer.Option(
        "--pitch-limit-deg", metavar="DEG", parser=flag_number, help="Pitch limit, deg (absolute)."
    ),
]
RateLimitOpt = Annotated[
    float | None,
    typer.Option(
        "--rate-limit-deg-s",
        metavar="DEG_S",
        parser=flag_number,
        help="Rate limit on theta_r, deg/s. Default: none.",
    ),
]
PitchTrimOpt = Annotated[
    float,
    typer.Option(
        "--pitch-trim-deg",
        metavar="DEG",
        parser=flag_number,
        help="Pitch the vehicle is trimmed at, deg, added to theta_r.",
    ),
]
DesignOpt = Annotated[
    Path | None,
    typer.Option(
        "--design", metavar="DESIGN.json", help="Plan for this design's recommended law instead."
    ),
]
DrawnModelsOpt = Annotated[
    int,
    typer.Option(
        "--drawn-models",
        metavar="N",
        help="Models drawn from the fit's covariance to keep the limits on.",
    ),
]
SeedOpt = Annotated[
    int, typer.Option("--seed", metavar="N", help="Seed of those draws and of the random steps.")
]
FormatOpt = Annotated[
    str | None,
    typer.Option(
        "--format",
        metavar="csv|mcap",
        help="csv (t s, theta_r deg) or mcap (ROS 2 std_msgs/Float64 on the fit's theta_r "
        "topic). Default: from --out's suffix, else csv.",
    ),
]
OutOpt = Annotated[
    Path | None,
    out_option("theta_r to fly. Default: reports/<fit stem>.plan.csv (.mcap with --format mcap)."),
]
ReportOpt = Annotated[
    Path | None,
    typer.Option("--report", metavar="FILE", help="Plan report. Default: --out with .json."),
]


@command(short_help="Plan the test input that teaches the most, inside the limits.")
def plan(
    ctx: typer.Context,
    model: FitArg = None,
    fin_limit_deg: FinLimitDegOpt = None,
    pitch_limit_deg: PitchLimitDegOpt = None,
    duration_s: DurationSOpt = 120.0,
    rate_limit_deg_s: RateLimitOpt = None,
    pitch_trim_deg: PitchTrimOpt = 0.0,
    law: LawOpt = None,
    design: DesignOpt = None,
    drawn_models: DrawnModelsOpt = 64,
    seed: SeedOpt = 0,
    format: FormatOpt = None,
    out: OutOpt = None,
    report: ReportOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Plan the theta_r sequence that teaches the most about the fitted third-order model
    (D-optimal), flown under the fit's law, keeping the fin and the pitch inside their limits
    on the fitted model and on models drawn from the fit's covariance. Writes theta_r (CSV
    or MCAP) and plan.json beside it: the predicted standard errors, the expected peaks, the
    D-efficiency against steps, a 3-2-1-1 and a Schroeder multisine.

    \b
    Example: auvid plan reports/vt475-nominal.fit.json --fin-limit-deg 20 \\
               --pitch-limit-deg 15 --duration-s 120 --out plan.csv
    """
    from auvid.errors import AuvidError
    from auvid.output import add_input, commit, to_json
    from auvid.pipeline import plan as run_plan
    from auvid.report.progressline import ProgressLine

    if pitch_limit_deg is None:
        raise AuvidError("--pitch-limit-deg: give the pitch limit, deg (e.g. 15)")
    model, out = _fit_and_out(model, out, ctx.params.get("format"))
    for p in (law, design):
        if p is not None:
            add_input(p)
    with ProgressLine(quiet) as progress:
        # every option named as auvid.plan's keyword goes to it under that keyword
        given = {k: v for k, v in ctx.params.items() if k not in ("model", "as_json", "quiet")}
        result = run_plan(model, **{**given, "out": out}, progress=progress)
    written = commit()
    if as_json:
        sys.stdout.write(to_json(result.report()))
        return
    for line in result.lines():
        typer.echo(line)
    typer.echo(f"wrote {', '.join(map(str, written))}")


def _fit_and_out(model: Path | None, out: Path | None, fmt: str | None) -> tuple[Path, Path]:
    """The fit report (default: the newest, said on stderr) and theta_r's file (default
    ``reports/<stem>.plan.csv``, or ``.mcap`` with ``--format mcap``)."""
    from auvid.modelfile import newest_fit_report

    if model is None:
        model = newest_fit_report()
        typer.echo(f"using the newest fit report: {model}", err=True)
    stem = model.name.removesuffix(".json").removesuffix(".fit")
    suffix = ".mcap" if fmt == "mcap" else ".csv"
    return model, out if out is not None else Path("reports") / f"{stem}.plan{suffix}"
