"""What a batch run writes to its output folder, and the check of every place beforehand.

Each configuration's reports are ``<name>.fit.json`` and ``<name>.design.json`` in ``--out``
(names are checked to be plain file names, see :func:`auvid.config.manifest.check_name`),
beside ``summary.json``, ``summary.csv`` and ``summary.md``; JUnit XML goes where ``--junit``
says. Inside a command the files are staged and appear together (:mod:`auvid.output`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from auvid.batch.result import JobResult
from auvid.batch.summary import junit_xml, summary_csv, summary_document
from auvid.config.manifest import Manifest
from auvid.errors import AuvidError
from auvid.output import check_target, write_bytes, write_json, write_text
from auvid.report.batchsummary import batch_markdown
from auvid.report.figureset import list_plots

__all__ = ["write_outputs", "plan_outputs", "SUMMARIES"]

SUMMARIES = ("summary.json", "summary.csv", "summary.md")
# each configuration's figures, when drawn (the design's sampled ones need a sample rate)
FIGURE_FILES = (
    "fit.png",
    "bode-pz.png",
    "design.open-loop.png",
    "design.sensitivity.png",
    "design.step.png",
    "design.sampled-bode.png",
    "design.sampled-sensitivity.png",
)


def _report_paths(name: str, out_dir: Path) -> tuple[Path, Path]:
    fit, design = out_dir / f"{name}.fit.json", out_dir / f"{name}.design.json"
    for p in (fit, design):
        # names are plain file names; this keeps any other way of making a Job honest too
        if os.path.realpath(p.parent) != os.path.realpath(out_dir) or p.name.startswith("."):
            raise AuvidError(f"configuration name {name!r} would write outside --out {out_dir}")
    return fit, design


def plan_outputs(manifest: Manifest, out_dir: Path, junit: Path | None) -> list[Path]:
    """Check every file a batch will write before any configuration runs: --out must be a
    folder (or become one) where files can be written, no output may replace an input or
    another output, every name must fit the file system."""
    if out_dir.exists() and not out_dir.is_dir():
        raise AuvidError(f"--out {out_dir}: is a file; give a folder for the batch's reports")
    paths = [p for j in manifest.jobs for p in _report_paths(j.name, out_dir)]
    paths += [out_dir / f"{j.name}.{suffix}" for j in manifest.jobs for suffix in FIGURE_FILES]
    paths += [out_dir / name for name in SUMMARIES]
    for p in paths:
        check_target(p, "--out")
    if junit is not None:
        check_target(junit, "--junit")
        # the folder --out will become, or one inside it that a report's path passes through
        real = os.path.realpath(junit)
        if any(os.path.realpath(p.parent) == real for p in paths):
            raise AuvidError(
                f"--junit {junit}: is the folder --out writes the reports into; give a file "
                "name, e.g. junit.xml"
            )
        if any(os.path.realpath(junit) == os.path.realpath(p) for p in paths):
            raise AuvidError(
                f"--junit {junit}: is also one of the reports the batch writes to --out; "
                "choose another file"
            )
        paths.append(junit)
    return paths


def write_outputs(
    results: Sequence[JobResult], manifest: Manifest, out_dir: Path, junit: Path | None
) -> list[Path]:
    """Each configuration's fit and design report, summary.json/.csv/.md, JUnit XML."""
    written = []
    for r in results:
        if r.ok and r.run is not None and r.design is not None:
            fit, design = _report_paths(r.name, out_dir)
            fit_report, design_report = r.run.to_dict(), r.design.to_dict()
            for suffix, png in (r.figures or {}).items():
                path = write_bytes(out_dir / f"{r.name}.{suffix}", png, "--out")
                written.append(path)
                # listed relative to the reports' folder, --out itself
                which = design_report if suffix.startswith("design.") else fit_report
                list_plots(which, [path.name], [png])
            written.append(write_json(fit, fit_report, "--out"))
            written.append(write_json(design, design_report, "--out"))
    doc = summary_document(results, manifest)
    written.append(write_json(out_dir / "summary.json", doc, "--out"))
    written.append(write_text(out_dir / "summary.csv", summary_csv(results), "--out"))
    written.append(write_text(out_dir / "summary.md", batch_markdown(doc), "--out"))
    if junit is not None:
        written.append(write_text(junit, junit_xml(results), "--junit"))
    return written
