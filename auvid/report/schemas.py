"""Report documents: the envelope every report carries, and reading one back.

Every report is a JSON object with ``schema`` (``auvid.<kind>/1``) and ``auvid_version``;
the shipped JSON Schemas (``report/schema/<kind>.schema.json``) describe each kind.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from auvid.errors import AuvidError

__all__ = ["envelope", "report_kind", "load_report"]


def envelope(kind: str, body: dict[str, Any]) -> dict[str, Any]:
    """Add ``schema`` and ``auvid_version`` to a report body."""
    from auvid import __version__

    return {"schema": f"auvid.{kind}/1", "auvid_version": __version__, **body}


def report_kind(report: dict[str, Any]) -> str:
    """``fit``, ``design``, ``batch``, ... from a report's ``schema``."""
    return str(report["schema"]).split("/")[0].removeprefix("auvid.")


def load_report(path: Path) -> dict[str, Any]:
    """A report read back from its JSON file."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise AuvidError(
            f"{path}: no such report; give a *.fit.json, *.design.json, "
            "summary.json or stability report"
        ) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise AuvidError(f"{path}: not a JSON report ({e})") from None
    if not isinstance(data, dict) or not str(data.get("schema", "")).startswith("auvid."):
        raise AuvidError(f"{path}: not an auvid report (no 'schema' key starting with 'auvid.')")
    return data
