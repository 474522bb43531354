"""``auvid report REPORT``: one self-contained HTML page for any report auvid writes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from auvid.cli.app import command
from auvid.errors import AuvidError

__all__ = ["report"]

ReportArg = Annotated[
    list[Path],
    typer.Argument(
        metavar="REPORT [DESIGN]",
        help="A fit, design, batch (summary.json), inspect, stability, identifiability or "
        "plan report (JSON); or a fit report and the design report made from it, for one page.",
    ),
]
HtmlOpt = Annotated[
    Path | None,
    typer.Option(
        "--html",
        metavar="FILE",
        help="HTML file. Default: beside the report, .html (a fit and a design: beside the "
        "fit report, <stem>.html).",
    ),
]


@command(short_help="One self-contained HTML page for any report.")
def report(report_files: ReportArg, html: HtmlOpt = None) -> None:
    """One self-contained HTML page (figures embedded, no network needed) for a report. A
    batch page opens with the overall result and a row per configuration (its verdict, the
    gains it would fly, pass or fail); figures the run wrote are embedded as they are. A fit
    report and a design report make one page of both.

    \b
    Example: auvid report reports/batch/summary.json --html reports/batch/index.html
    Example: auvid report reports/vt475-nominal.fit.json
    Example: auvid report out/x.fit.json out/x.design.json --html out/x.html
    """
    from auvid.output import check_target, commit, write_text
    from auvid.schemas import load_report

    if len(report_files) > 2:
        raise AuvidError(
            f"report: {len(report_files)} reports given; give one, or a fit report and its "
            "design report"
        )
    first = report_files[0]
    if html is None:  # one report: x.fit.html; a fit and a design: x.html
        stem = first.stem if len(report_files) == 1 else first.stem.removesuffix(".fit")
        html = first.with_name(stem + ".html")
    check_target(html, "--html")  # before any report is read: they are then inputs
    docs = [load_report(p) for p in report_files]  # each checked against its schema
    page = _render(docs[0], first) if len(docs) == 1 else _render_pair(docs, report_files)
    write_text(html, page, "--html")
    commit()
    typer.echo(f"wrote {html} ({len(page) // 1024} KiB)")


def _render_pair(docs: list[dict[str, Any]], files: list[Path]) -> str:
    """The page of a fit report and a design report, in either order."""
    from auvid.schemas import report_kind

    kinds = [report_kind(d) for d in docs]
    if sorted(kinds) != ["design", "fit"]:
        said = " and ".join(f"{p} (a {k} report)" for p, k in zip(files, kinds, strict=True))
        raise AuvidError(
            f"report: {said}: two reports make one page only as a fit report and a design "
            "report; give them so, or one report alone"
        )
    i, j = kinds.index("fit"), kinds.index("design")
    from auvid.report.fitdesignhtml import render_fit_and_design

    try:
        return render_fit_and_design(
            docs[i], docs[j], files[i].parent, files[j].parent, files[i].name
        )
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError) as e:
        raise AuvidError(
            f"{files[i]}, {files[j]}: hold values auvid cannot render ({type(e).__name__}: {e})"
        ) from None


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
