"""What auvid writes: atomic files and the JSON form of values.

Every file is written to a temporary file beside its target and renamed into place, so a
failed run never leaves half a report or half a log; an unwritable place is an AuvidError.
JSON has no infinity or NaN: they are written as null (the report schemas say where).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any

from auvid.errors import AuvidError

__all__ = [
    "write_atomic",
    "write_bytes",
    "write_text",
    "write_json",
    "to_json",
    "clean",
    "complex_pairs",
]


def write_atomic(path: str | Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Call ``write`` on a temporary file beside ``path``, then rename it to ``path``."""
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=p.parent)
        os.chmod(tmp, 0o644)
        try:
            with os.fdopen(fd, "wb") as f:
                write(f)
            os.replace(tmp, p)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as e:
        raise AuvidError(f"{p}: cannot write ({e.strerror}); choose another place") from None
    return p


def write_bytes(path: str | Path, data: bytes) -> Path:
    def write(f: IO[bytes]) -> None:
        f.write(data)

    return write_atomic(path, write)


def write_text(path: str | Path, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, report: dict[str, Any]) -> Path:
    return write_text(path, to_json(report))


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


def to_json(report: dict[str, Any]) -> str:
    return json.dumps(clean(report), indent=2, allow_nan=False) + "\n"


def complex_pairs(values: Iterable[complex]) -> list[list[float]]:
    """Complex numbers as [re, im] pairs (poles and zeros in reports)."""
    return [[float(complex(v).real), float(complex(v).imag)] for v in values]
