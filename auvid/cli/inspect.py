"""``auvid inspect LOG``: what is in a log, and whether it is ready to fit."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from auvid.cli.app import command
from auvid.cli.exits import NOT_READY, emit
from auvid.cli.options import ConfigOpt, JsonOpt, LogArg, SalvageOpt
from auvid.cli.parse import log_config

__all__ = ["inspect"]


@command(short_help="What is in a log, and whether it is ready to fit.")
def inspect(
    log: LogArg,
    config: ConfigOpt = None,
    salvage: SalvageOpt = False,
    write_config: Annotated[
        Path | None,
        typer.Option(
            "--write-config",
            metavar="FILE",
            help="Write the config the log was read with (its own, or --config merged over it) "
            "as TOML to edit and pass back as --config.",
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """What is in a log and whether it is ready to fit: topics or columns and every numeric
    field in them (to write a config from), rates, ranges with units, gaps bridged, fin
    saturation, the excitation. For an autopilot's log also who wrote it (autopilot,
    firmware, vehicle), the law chosen from its parameters and where each value came from,
    its flying spans (armed, attitude loop closed) and what its slowest signal's rate allows.

    Exit codes: 0 ready to fit; 1 not ready to fit (the reason in one line, the others
    printed); 2 the log or config cannot be read (one line).

    \b
    Example: auvid inspect sample_logs/vt475-nominal.mcap
    Example: auvid inspect flight.mcap --json > flight.inspect.json
    Example: auvid inspect sample_logs/vt475-ardusub.bin --write-config ardusub.toml
    """
    from auvid.output import check_target, write_text
    from auvid.pipeline.inspectrun import inspect_log
    from auvid.report.text import inspect_summary

    if write_config is not None:
        check_target(write_config, "--write-config")
    found = inspect_log(log, log_config(config), salvage)
    if write_config is not None:
        write_text(write_config, found.config_toml(), "--write-config")
    emit(found.report, None, as_json, inspect_summary(found.report))
    if write_config is not None and not as_json:
        typer.echo(f"wrote {write_config}")
    if not found.ready:
        raise typer.Exit(code=NOT_READY)  # scripts can tell: 0 ready, 1 not ready, 2 unreadable
