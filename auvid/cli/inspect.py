"""``auvid inspect LOG``: what is in a log, and whether it is ready to fit."""

from __future__ import annotations

from pathlib import Path
from typing import Any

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
    as_json: JsonOpt = False,
) -> None:
    """What is in a log and whether it is ready to fit: topics or columns and every numeric
    field in them (to write a config from), rates, ranges with units, gaps bridged, fin
    saturation, the excitation.

    Exit codes: 0 ready to fit; 1 not ready to fit (the reasons are printed); 2 the log or
    config cannot be read (one line).

    \b
    Example: auvid inspect sample_logs/vt475-nominal.mcap
    Example: auvid inspect flight.mcap --json > flight.inspect.json
    """
    from auvid.report.text import inspect_summary

    report = _inspect_report(log, config, salvage)
    emit(report, None, as_json, inspect_summary(report))
    if not report["ready_to_fit"]:
        raise typer.Exit(code=NOT_READY)  # scripts can tell: 0 ready, 1 not ready, 2 unreadable


def _inspect_report(log: Path, config: Path | None, salvage: bool) -> dict[str, Any]:
    """The inspect report of ``log``: in full when its signals condition, else what could be
    read (the signals found, and what is missing or unusable)."""
    # The pipeline's to own (a read_log that stops short of failing); here until it does.
    from auvid.errors import LogError
    from auvid.logs import read_raw
    from auvid.logs.condition import condition
    from auvid.report.inspectreport import inspect_report, partial_inspect_report

    raw, cfg, used = read_raw(log, log_config(config), salvage, partial=True)
    if cfg is not None and not raw.missing:
        try:
            return inspect_report(condition(raw, cfg, used), cfg)
        except LogError as e:  # the signals are there but unusable: say so, with the rest
            return partial_inspect_report(raw, cfg, used, problem=str(e))
    return partial_inspect_report(raw, cfg, used)
