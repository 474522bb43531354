"""``auvid fit LOG``: second- and third-order pitch models from a log."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from auvid.cli.app import command
from auvid.cli.exits import emit
from auvid.cli.figures import check_figures, write_figures
from auvid.cli.options import (
    ConfigOpt,
    JsonOpt,
    LogArg,
    PlotsOpt,
    QuietOpt,
    SalvageOpt,
    force_option,
    out_option,
)
from auvid.cli.parse import flag_number, log_config

if TYPE_CHECKING:
    from auvid.pipeline import FitRun

__all__ = ["fit"]

WindowsOpt = Annotated[
    str | None,
    typer.Option(
        "--windows",
        metavar="SPANS",
        help="The windows to fit, s from the log's first sample: 300:420,780:900; "
        '"all": all the flying time as one; "auto" (default): found in the log.',
    ),
]
ForceOpt = Annotated[
    bool,
    force_option(
        "Fit flying time without pitch excitation anyway: flagged not_excited, never a model "
        "to design on."
    ),
]


LAW_HELP = """\
\b
The law that flew, the config's [controller] (README: "The law that flew"):
  type = "pid": kp, kd, ki (rad/rad, s, 1/s); sampled = true, delay_samples = N for a
    digital autopilot (rate_hz: its own loop rate, a whole multiple of the log's)
  preset = "ardupilot" | "px4-mc" | "px4-uuv": params = "vehicle.param" (the autopilot's
    parameter file, relative to the config), fin_per_command_deg (SIGNED: the fin in the
    log's delta sign at command +1; none: delta is the command), delay_samples (ticks),
    rate_hz (overrides SCHED_LOOP_RATE or IMU_GYRO_RATEMAX)
  type = "statespace": rate_hz, delay_samples, A (n x n), B (n x 3), C (1 x n), D (1 x 3)
    on w = [theta_r, theta, q] (rad, rad/s), output the fin in rad
  type = "none": an open-loop log (the logged fin drives the model)
"""


@command(short_help="Identify second- and third-order pitch models from a log.", epilog=LAW_HELP)
def fit(
    log: LogArg,
    config: ConfigOpt = None,
    out: Annotated[
        Path | None, out_option("JSON report. Default: reports/<log stem>.fit.json.")
    ] = None,
    plots: PlotsOpt = None,
    validate: Annotated[
        float | None,
        typer.Option(
            "--validate",
            metavar="FRACTION",
            parser=flag_number,
            help="Hold out this final fraction, e.g. 0.3.",
        ),
    ] = None,
    windows: WindowsOpt = None,
    salvage: SalvageOpt = False,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Identify second- and third-order pitch models by closed-loop simulation (J of (32)):
    Table 1 in the terminal, the JSON report to --out. A fit that takes more than a second
    shows its progress on stderr when that is a terminal.

    An autopilot's log (PX4 ULog, ArduPilot DataFlash, MAVLink telemetry) needs no --config:
    its messages and parameters give the signals and the law, and a --config over it may be
    partial (merged key by key). Only its flying time is fitted (armed, in a mode that
    closes the attitude loop); a log that never flies the loop, or flies it without pitch
    excitation, exits 2 saying why. A long log is cut to its windows worth fitting
    (README: "Mission logs").

    \b
    Example: auvid fit sample_logs/vt475-nominal.mcap --plots reports/plots
    Example: auvid fit flight.csv --config configs/vt475-nominal.toml --validate 0.3
    Example: auvid fit mission.mcap --windows 300:420,780:900
    """
    from auvid.config.settings import windows_option
    from auvid.output import check_target
    from auvid.pipeline import fit as run_fit
    from auvid.report.progressline import ProgressLine
    from auvid.report.text import fit_summary

    out = out if out is not None else Path("reports") / f"{log.stem}.fit.json"
    check_figures(plots, f"{log.stem}.fit", out)
    check_target(out, "--out")
    with ProgressLine(quiet) as progress:
        run = run_fit(
            log,
            log_config(config),
            salvage=salvage,
            force=force,
            validate=validate,
            windows=None if windows is None else windows_option(windows),
            progress=progress,
        )
    report = run.to_dict()
    files = _figures(plots, log.stem, run, report, out) if plots is not None else []
    emit(report, out, as_json, fit_summary(report), files)


def _figures(plots: Path, stem: str, run: FitRun, report: dict[str, Any], out: Path) -> list[Path]:
    """The fit's figures staged in ``plots``, and their drawing time in the report's timing:
    the total printed is the command's, figures included."""
    import time

    from auvid.pipeline.fitrun import run_fit_figures

    t0 = time.perf_counter()
    files = write_figures(plots, stem, run_fit_figures(run), report, out)
    drawn = time.perf_counter() - t0
    tm = report["timing"]
    report["timing"] = {**tm, "plots_s": drawn, "total_s": tm["total_s"] + drawn}
    return files
