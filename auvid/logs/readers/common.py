"""What the autopilot and bag readers share: quiet library calls, a library's parse bounded
in a child process, the pitch of quaternion arrays, a signal from arrays by its spec, and
the notes and refusals for damaged logs."""

from __future__ import annotations

import contextlib
import io
import math
import os
import pickle
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from auvid.config import SignalSpec
from auvid.errors import LogError
from auvid.logs.rawlog import RawSignal

__all__ = [
    "quiet",
    "run_bounded",
    "limits_for",
    "MEMORY_LIMIT_BYTES",
    "pitch_wxyz",
    "signal_from_arrays",
    "truncation_note",
    "percent",
    "corrupt_refusal",
    "rate_hz",
    "STRUCT_NUMPY",
]

# struct's format letters as little-endian numpy dtypes (the numbers both autopilot formats pack)
STRUCT_NUMPY = {
    "b": "i1",
    "B": "u1",
    "h": "<i2",
    "H": "<u2",
    "i": "<i4",
    "I": "<u4",
    "q": "<i8",
    "Q": "<u8",
    "f": "<f4",
    "d": "<f8",
    "e": "<f2",
}

Array = NDArray[np.float64]
T = TypeVar("T")

MEMORY_LIMIT_BYTES = 1_000_000_000  # a bounded parse of a file up to 125 MB; 8x the file above
CPU_LIMIT_S = 3.0  # ... plus the file at 2.5 MB/s (a library that reads 4 MB/s finishes)
MEMORY_EXIT = 3  # the child's exit status when its parse ran out of memory
_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
_CHILD = "from auvid.logs.readers.common import _child_main; _child_main()"


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """The libraries print what they find (pyulog's "File corruption detected", DFReader's
    "Failed to parse"): keep it off the user's terminal; the reader says it in one line."""
    # (compiled parts, such as DFReader's indexer, write to the file descriptors themselves)
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no descriptors to quieten (a closed stdout): Python's own streams only
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def limits_for(size_bytes: int) -> tuple[int, float]:
    """The address space (bytes) and CPU time (s) a bounded parse of a file of
    ``size_bytes`` gets: 1 GB and 7 s for a file up to 10 MB, growing with larger files.
    CPU time, not the clock's, so that a busy machine does not stop an honest parse."""
    return max(MEMORY_LIMIT_BYTES, 8 * size_bytes), CPU_LIMIT_S + size_bytes / 2.5e6


def run_bounded(
    func: Callable[..., T], *args: Any, path: Path, kind: str, size_bytes: int | None = None
) -> T:
    """``func(*args)`` in a child Python under an address-space limit and a CPU-time limit
    (:func:`limits_for` the file at ``path``), for a library that cannot be made to refuse
    a hostile file in bounded memory or time: a parse that outgrows them is stopped, and its
    death is a LogError naming the file. ``func`` is a module-level function; it and its
    result travel by pickle. A LogError it raises is raised here as it is. ``size_bytes``:
    what the limits scale with, when not the size of ``path`` (a folder's files)."""
    memory, cpu_s = limits_for(path.stat().st_size if size_bytes is None else size_bytes)
    payload = pickle.dumps((func.__module__, func.__qualname__, args, memory, cpu_s))
    env = {**os.environ, **dict.fromkeys(_THREADS, "1")}
    slow = (
        f"{path}: not a usable {kind}: its parse did not finish in {cpu_s:.0f} s, as a "
        "damaged or hostile file's may not; auvid stopped it"
    )
    try:
        done = subprocess.run(
            [sys.executable, "-c", _CHILD],
            input=payload,
            capture_output=True,
            timeout=4 * cpu_s + 30,  # the clock's limit, for a child that waits
            env=env,
            check=False,
        )
    except subprocess.TimeoutExpired:
        raise LogError(slow) from None
    if done.returncode == -signal.SIGXCPU:
        raise LogError(slow)
    if done.returncode == MEMORY_EXIT or done.returncode < 0:
        raise LogError(
            f"{path}: not a usable {kind}: its parse needed more than {memory / 1e9:.1f} GB "
            "of memory, as a damaged or hostile file's may; auvid stopped it"
        )
    try:
        status, value = pickle.loads(done.stdout)
    except Exception:  # the child died before it could answer
        status, value = "failed", f"its parse stopped with exit status {done.returncode}"
    if status == "error":
        raise LogError(str(value))
    if status != "ok":
        raise LogError(f"{path}: not a readable {kind} ({value})"[:300])
    return value


def _child_main() -> None:
    """The child of :func:`run_bounded`: the call from stdin, its result to stdout (what the
    libraries print goes nowhere)."""
    import importlib
    import resource

    module, name, args, memory, cpu_s = pickle.loads(sys.stdin.buffer.read())
    for kind, want in ((resource.RLIMIT_AS, memory), (resource.RLIMIT_CPU, math.ceil(cpu_s))):
        _, hard = resource.getrlimit(kind)
        resource.setrlimit(
            kind, (want if hard == resource.RLIM_INFINITY else min(want, hard), hard)
        )
    out = os.fdopen(os.dup(1), "wb")
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    try:
        func = getattr(importlib.import_module(module), name)
        with quiet():
            answer = ("ok", func(*args))
        data = pickle.dumps(answer, protocol=pickle.HIGHEST_PROTOCOL)
    except LogError as e:
        data = pickle.dumps(("error", str(e)))
    except MemoryError:
        os._exit(MEMORY_EXIT)
    except RecursionError:
        data = pickle.dumps(("failed", "it nests too deeply"))
    except Exception as e:  # the library's own failure
        data = pickle.dumps(("failed", f"{type(e).__name__}: {e}"))
    out.write(data)
    out.flush()
    os._exit(0)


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
    """The mean rate of stamps (s); None with fewer than two, or all within a second (a
    burst, as a log's format records come at its start: a rate would read 400 000 Hz)."""
    n = int(t_s.size)
    if n < 2:
        return None
    span = float(t_s[-1] - t_s[0])
    return (n - 1) / span if span >= 1.0 and math.isfinite(span) else None


def truncation_note(kind: str, kept_bytes: int, size: int) -> str:
    """The warning for a log cut off mid-write: how much was lost."""
    lost = size - kept_bytes
    return (
        f"the {kind} log ends mid-message (cut off while it was written): read up to its last "
        f"whole message; {lost} of {size} bytes ({percent(lost, size)}) lost"
    )


def percent(part: int, whole: int) -> str:
    """``part`` of ``whole`` as a percentage in words: "0.012 %", "36 %", "99.8 %"."""
    pct = 100.0 * part / whole if whole else 0.0
    if pct >= 99.95 and part < whole:
        return "99.9 %"  # not "100 %" of a log read in part
    if pct >= 10:
        return f"{pct:.0f} %" if pct < 99.5 else f"{pct:.1f} %"
    return f"{pct:.2g} %" if pct >= 1e-3 else "under 0.001 %"


def corrupt_refusal(path: Path, kind: str, what: str) -> LogError:
    """The refusal of a log damaged inside, naming ``--salvage``."""
    return LogError(
        f"{path}: the {kind} log is corrupt inside ({what}); pass --salvage to use the "
        "intact records"
    )
