"""JSON reports: the envelope every report carries and atomic writing.

JSON has no infinity or NaN: they are written as null (the schemas say where).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from auvid.files import write_bytes_atomic

__all__ = [
    "envelope",
    "to_json",
    "write_json_atomic",
    "write_text_atomic",
    "write_bytes_atomic",
    "clean",
]


def clean(obj: Any) -> Any:
    """Recursively replace inf/NaN floats by None and numpy scalars by Python numbers."""
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str | bytes):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def envelope(kind: str, body: dict[str, Any]) -> dict[str, Any]:
    """Add ``schema`` and ``auvid_version`` to a report body."""
    from auvid import __version__

    return {"schema": f"auvid.{kind}/1", "auvid_version": __version__, **body}


def to_json(report: dict[str, Any]) -> str:
    return json.dumps(clean(report), indent=2, allow_nan=False) + "\n"


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write text atomically: never a half-written file."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | Path, report: dict[str, Any]) -> Path:
    """A JSON report, written atomically."""
    return write_text_atomic(path, to_json(report))
