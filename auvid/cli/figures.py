"""``--plots DIR``: a command's figures written beside its report, and listed in it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["check_figures", "write_figures"]


def check_figures(plots: Path | None, stem: str) -> None:
    """Refuse, before any work, a ``--plots`` folder the figures ``<stem>.*`` cannot go to."""
    from auvid.output import check_target

    if plots is not None:
        check_target(plots / f"{stem}.png", "--plots")


def write_figures(
    plots: Path, stem: str, figures: dict[str, bytes], report: dict[str, Any], out: Path | None
) -> list[Path]:
    """Stage each figure as ``plots/<stem>.<name>`` and list them in ``report`` (relative to
    the report ``out``); the files, in order."""
    from auvid.output import write_bytes
    from auvid.report.figureset import list_plots, plot_paths

    files = [write_bytes(plots / f"{stem}.{name}", png, "--plots") for name, png in figures.items()]
    list_plots(report, plot_paths(files, out), list(figures.values()))
    return files
