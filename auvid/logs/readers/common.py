"""What the autopilot and bag readers share: quiet library calls, the pitch of quaternion
arrays, a signal from arrays by its spec, and the notes and refusals for damaged logs."""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from auvid.config import SignalSpec
from auvid.errors import LogError
from auvid.logs.rawlog import RawSignal

__all__ = [
    "quiet",
    "pitch_wxyz",
    "signal_from_arrays",
    "truncation_note",
    "corrupt_refusal",
    "rate_hz",
]

Array = NDArray[np.float64]


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """The libraries print what they find (pyulog's "File corruption detected", DFReader's
    "Failed to parse"): keep it off the user's terminal; the reader says it in one line."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        yield


def pitch_wxyz(w: Array, x: Array, y: Array, z: Array) -> Array:
    """ZYX Euler pitch (rad) of quaternions given element by element: asin(2 (w y - z x) /
    |q|^2); NaN where a quaternion is zero or not finite."""
    w, x, y, z = (np.asarray(a, dtype=np.float64) for a in (w, x, y, z))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        m = np.maximum.reduce([np.abs(w), np.abs(x), np.abs(y), np.abs(z)])
        m = np.where(m > 0, m, np.nan)
        w, x, y, z = w / m, x / m, y / m, z / m
        s = 2.0 * (w * y - z * x) / (w * w + x * x + y * y + z * z)
        out = np.arcsin(np.clip(s, -1.0, 1.0))
    out[~np.isfinite(s)] = np.nan
    return np.asarray(out, dtype=np.float64)


def signal_from_arrays(name: str, spec: SignalSpec, t_s: Array, raw: Array, unit: str) -> RawSignal:
    """A signal from its stamps (s) and raw values (the log's unit), scaled as ``spec``
    says (``scale * raw + offset``)."""
    values = np.asarray(raw, dtype=np.float64) * spec.scale + spec.offset
    return RawSignal(name, spec.source, np.asarray(t_s, dtype=np.float64), values, unit)


def rate_hz(t_s: Array) -> float | None:
    """The mean rate of stamps (s), None with fewer than two distinct ones."""
    n = int(t_s.size)
    if n < 2:
        return None
    span = float(t_s[-1] - t_s[0])
    return (n - 1) / span if span > 0 and math.isfinite(span) else None


def truncation_note(kind: str, kept_bytes: int, size: int) -> str:
    """The warning for a log cut off mid-write: how much was lost."""
    lost = size - kept_bytes
    pct = 100.0 * lost / size if size else 0.0
    return (
        f"the {kind} log ends mid-message (cut off while it was written): read up to its last "
        f"whole message; {lost} of {size} bytes ({pct:.2g} %) lost"
    )


def corrupt_refusal(path: Path, kind: str, what: str) -> LogError:
    """The refusal of a log damaged inside, naming ``--salvage``."""
    return LogError(
        f"{path}: the {kind} log is corrupt inside ({what}); pass --salvage to use the "
        "intact records"
    )
