"""Atomic file writes: to a temporary file beside the target, then a rename.

A failed run never leaves half a report or half a log; an unwritable place is an AuvidError.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

from auvid.errors import AuvidError

__all__ = ["write_atomic", "write_bytes_atomic"]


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
        raise AuvidError(f"{p}: cannot write ({e.strerror}); choose another --out") from None
    return p


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    def write(f: IO[bytes]) -> None:
        f.write(data)

    return write_atomic(path, write)
