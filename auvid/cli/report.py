"""``auvid report REPORT``: one self-contained HTML page for any report auvid writes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from auvid.cli.app import command
from auvid.errors import AuvidError

__all__ = ["report"]

ReportArg = Annotated[
    Path,
    typer.Argument(
        metavar="REPORT",
        help="A fit, design, batch (summary.json), inspect, stability or identifiability "
        "report (JSON).",
    ),
]
HtmlOpt = Annotated[
    Path | None,
    typer.Option("--html", metavar="FILE", help="HTML file. Default: beside the report, .html."),
]


@command(short_help="One self-contained HTML page for any report.")
def report(report_file: ReportArg, html: HtmlOpt = None) -> None:
    """One self-contained HTML page (figures embedded, no network needed) for a report. A
    batch page opens with the overall result and a row per configuration (its verdict, the
    gains it would fly, pass or fail); figures the run wrote are embedded as they are.

    \b
    Example: auvid report reports/batch/summary.json --html reports/batch/index.html
    Example: auvid report reports/vt475-nominal.fit.json
    """
    from auvid.output import check_target, commit, write_text
    from auvid.schemas import load_report

    data = load_report(report_file)  # checked against its schema
    out = html if html is not None else report_file.with_name(report_file.stem + ".html")
    check_target(out, "--html")
    page = _render(data, report_file)
    write_text(out, page, "--html")
    commit()
    typer.echo(f"wrote {out} ({len(page) // 1024} KiB)")


def _render(data: dict[str, Any], report_file: Path) -> str:
    """The page of a loaded report; a report that passes its schema but holds what no auvid
    writes (the schemas do not pin every value) is refused like any other bad input."""
    # The renderer's to own (refusing what it cannot render); here until it does.
    from auvid.report.html import render

    try:
        return render(data, report_file.parent)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError) as e:
        raise AuvidError(
            f"{report_file}: holds values auvid cannot render ({type(e).__name__}: {e})"
        ) from None
