"""What a batch run writes to its output folder."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from auvid.batch.runner import JobResult
from auvid.config.manifest import Manifest
from auvid.output import write_json, write_text
from auvid.report.batchsummary import (
    junit_xml,
    summary_csv,
    summary_document,
    summary_markdown,
)

__all__ = ["write_outputs"]


def write_outputs(
    results: Sequence[JobResult], manifest: Manifest, out_dir: Path, junit: Path | None
) -> list[Path]:
    """Each configuration's fit and design report, summary.json/.csv/.md, JUnit XML."""
    written = []
    for r in results:
        if r.ok and r.run is not None and r.design is not None:
            written.append(write_json(out_dir / f"{r.name}.fit.json", r.run.to_dict()))
            written.append(write_json(out_dir / f"{r.name}.design.json", r.design.to_dict()))
    written.append(write_json(out_dir / "summary.json", summary_document(results, manifest)))
    written.append(write_text(out_dir / "summary.csv", summary_csv(results)))
    written.append(write_text(out_dir / "summary.md", summary_markdown(results, manifest)))
    if junit is not None:
        written.append(write_text(junit, junit_xml(results)))
    return written
