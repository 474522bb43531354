"""What auvid writes, and how: one discipline for every file, and the JSON form of values.

Every file is written to a temporary file beside its target and renamed into place, so no
reader ever sees half a report or half a log; an unwritable place is an AuvidError that
names the option it came from.

Inside a command (:func:`command`, which the command line opens around each command):

* the files the command reads are its inputs (:func:`add_input`; the readers register
  them), and a write that would replace one is refused, before anything is written: an
  output checked (:func:`check_target`) before an input is declared is refused as the
  input is declared, so before the work that reads it;
* writes are staged: each is written to its temporary file, and :func:`commit` renames them
  all into place once the command has succeeded; a command that fails leaves nothing behind,
  not even the folders made for its outputs;
* temporary files are removed on SIGINT, SIGTERM and SIGHUP as on any other failure.

Outside a command (the Python API), a write renames its file into place at once.
JSON has no infinity or NaN: they are written as null (the report schemas say where).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO, Any

from auvid.errors import AuvidError

__all__ = [
    "command",
    "add_input",
    "check_target",
    "is_one_of",
    "commit",
    "write_atomic",
    "make_dirs",
    "write_bytes",
    "write_text",
    "write_json",
    "to_json",
    "clean",
    "complex_pairs",
    "install_signal_cleanup",
    "read_input_json",
    "TEMP_SUFFIX",
]

TEMP_SUFFIX = ".auvid-tmp"
# Temporary files being written or staged, in any command of this process: what a signal
# handler removes before the process goes.
_LIVE: set[str] = set()


@dataclass
class _Command:
    """The inputs read and the outputs staged by one command."""

    inputs: list[tuple[str, tuple[int, int] | None]] = field(default_factory=list)
    staged: list[tuple[Path, Path]] = field(default_factory=list)  # (temporary, target)
    made_dirs: list[Path] = field(default_factory=list)
    probed: set[str] = field(default_factory=set)  # folders a write probe succeeded in
    # outputs checked before the work (check_target): an input declared later is checked
    # against them as it is declared, so a clash is refused before the work, not at the write
    planned: list[tuple[Path, str | None]] = field(default_factory=list)

    def is_input(self, target: Path) -> bool:
        real = os.path.realpath(target)
        ident = _identity(target)
        return any(real == r or (ident is not None and ident == i) for r, i in self.inputs)

    def discard(self) -> None:
        for tmp, _ in self.staged:
            _remove(tmp)
        self.staged.clear()
        for d in reversed(self.made_dirs):
            with contextlib.suppress(OSError):
                d.rmdir()  # only when still empty
        self.made_dirs.clear()


_current: ContextVar[_Command | None] = ContextVar("auvid_output_command", default=None)


def _identity(p: Path) -> tuple[int, int] | None:
    try:
        st = p.stat()
    except (OSError, ValueError):
        return None
    return (st.st_dev, st.st_ino)


def _remove(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        tmp.unlink()
    _LIVE.discard(str(tmp))


@contextlib.contextmanager
def command() -> Iterator[None]:
    """The scope of one command: inputs are guarded, outputs staged until :func:`commit`;
    whatever is still staged when the scope ends (a failure) is removed."""
    cmd = _Command()
    token = _current.set(cmd)
    try:
        yield
    finally:
        cmd.discard()
        _current.reset(token)


def add_input(*paths: str | Path) -> None:
    """Declare files the current command reads: no output of it may replace them."""
    cmd = _current.get()
    if cmd is None:
        return
    for p in paths:
        path = Path(p)
        with contextlib.suppress(OSError, ValueError):
            cmd.inputs.append((os.path.realpath(path), _identity(path)))
    for target, option in cmd.planned:
        if cmd.is_input(target):
            raise AuvidError(_clobbers(_label(target, option)))


def _clobbers(label: str) -> str:
    return f"{label}: is an input of this command; writing it would destroy it. Choose another file"


def read_input_json(path: Path, max_bytes: int, error: type[AuvidError], hint: str) -> Any:
    """A small JSON input read whole and parsed, every failure one line of ``error`` naming
    the file and ending in ``hint`` (what to give instead): not there, not a file, too big
    for what it should be, unreadable, not UTF-8, not JSON, nested or sized beyond reason."""
    try:
        if not path.exists():
            raise error(f"{path}: no such file; {hint}")
        if not path.is_file():
            raise error(f"{path}: is not a file; {hint}")
        add_input(path)
        size = path.stat().st_size
        if size > max_bytes:
            raise error(f"{path}: {size} bytes is more than it can be; {hint}")
        text = path.read_text(encoding="utf-8")
    except (OSError, ValueError) as e:  # unreadable, not UTF-8, a NUL in the path
        raise error(f"{path}: cannot be read ({e})") from None

    def no_constant(name: str) -> Any:
        # NaN and Infinity are not JSON, and auvid never writes them: a file that holds one
        # was edited or made elsewhere, and its number would be rendered as if it meant one
        raise error(f"{path}: holds {name}, which is not a JSON number; {hint}")

    try:
        return json.loads(text, parse_constant=no_constant)
    except json.JSONDecodeError as e:
        raise error(f"{path}: not valid JSON (line {e.lineno}: {e.msg}); {hint}") from None
    except (ValueError, RecursionError) as e:  # a 5000-digit integer; nesting beyond reason
        raise error(
            f"{path}: not valid JSON ({type(e).__name__}: nested or sized beyond reason); {hint}"
        ) from None


def is_one_of(target: str | Path, paths: Iterable[str | Path]) -> bool:
    """Whether ``target`` is one of the files among ``paths`` (names that are not a file,
    such as a config's "defaults", never match): the same real path, or the same file by
    device and inode (a hard link). What a library call reads outside a command, where
    :func:`add_input` keeps no list, is checked against its outputs with this."""
    t = Path(target)
    real, ident = os.path.realpath(t), _identity(t)
    for p in paths:
        q = Path(p)
        try:
            if not q.is_file():
                continue
        except (OSError, ValueError):
            continue
        if os.path.realpath(q) == real or (ident is not None and _identity(q) == ident):
            return True
    return False


def _label(p: Path, option: str | None) -> str:
    return f"{option} {p}" if option else str(p)


def check_target(path: str | Path, option: str | None = None) -> Path:
    """Refuse, before any work, an output that cannot or must not be written: an input of
    the command, a folder, a device, a place that is not a writable folder, a name too long.
    ``option`` names the flag the path came from, for the message."""
    p = Path(path)
    label = _label(p, option)
    if "\x00" in str(p):
        raise AuvidError(f"{label!r}: the path holds a NUL byte")
    if not p.name or str(path).endswith(os.sep):
        raise AuvidError(f"{label}: give a file name, not a folder")
    for name in p.parts:
        # the temporary file adds a prefix and a suffix to the name
        if len(os.fsencode(name)) > NAME_MAX:
            raise AuvidError(
                f"{label}: a name of {len(os.fsencode(name))} bytes ({name[:24]!r}...); auvid "
                f"writes names of up to {NAME_MAX} bytes"
            )
    try:
        _check_place(p, label)
    except OSError as e:
        raise AuvidError(f"{label}: cannot write there ({e.strerror})") from None
    cmd = _current.get()
    if cmd is not None and all(t != p for t, _ in cmd.planned):
        cmd.planned.append((p, option))
    return p


# Longest output name: 255 bytes (most file systems) less what a temporary file adds.
NAME_MAX = 255 - len(TEMP_SUFFIX) - 10


def _check_place(p: Path, label: str) -> None:
    cmd = _current.get()
    if cmd is not None and cmd.is_input(p):
        raise AuvidError(_clobbers(label))
    if p.is_dir():
        raise AuvidError(f"{label}: is a folder; give a file name")
    if p.exists() and not p.is_file():
        raise AuvidError(
            f"{label}: is not a regular file (a device or a pipe); auvid replaces the files "
            "it writes, give a file name"
        )
    ancestor = p.parent
    while not ancestor.exists():
        if ancestor.is_symlink():
            raise AuvidError(f"{label}: {ancestor} is a broken link")
        if ancestor.parent == ancestor:
            break
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise AuvidError(f"{label}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise AuvidError(f"{label}: cannot write in {ancestor} (permission denied)")
    # Permission bits do not tell everything (root, read-only mounts, /proc): write and
    # remove a probe file where the first new file or folder will go, once per folder and
    # command (a batch checks dozens of outputs in one folder).
    where = os.path.realpath(ancestor)
    if cmd is not None and where in cmd.probed:
        return
    try:
        fd, probe = tempfile.mkstemp(prefix=".auvid-probe-", dir=ancestor)
    except OSError as e:
        raise AuvidError(f"{label}: cannot write in {ancestor} ({e.strerror})") from None
    os.close(fd)
    os.unlink(probe)
    if cmd is not None:
        cmd.probed.add(where)


def _mkdirs(d: Path, cmd: _Command | None) -> None:
    missing = []
    a = d
    while not a.exists() and a.parent != a:
        missing.append(a)
        a = a.parent
    for m in reversed(missing):
        m.mkdir()
        if cmd is not None:
            cmd.made_dirs.append(m)


def make_dirs(path: str | Path) -> Path:
    """Make folder ``path`` (and its missing parents) for what a command writes outside its
    staged outputs (a batch's kept configurations); a command that fails removes those it
    made, when they are still empty."""
    p = Path(path)
    _mkdirs(p, _current.get())
    return p


def write_atomic(
    path: str | Path, write: Callable[[IO[bytes]], None], option: str | None = None
) -> Path:
    """Call ``write`` on a temporary file beside ``path``, then rename it to ``path``: at
    once outside a command, at :func:`commit` inside one."""
    p = Path(path)
    cmd = _current.get()
    if cmd is not None:
        check_target(p, option)
        if any(os.path.realpath(t) == os.path.realpath(p) for _, t in cmd.staged):
            raise AuvidError(f"{_label(p, option)}: this command writes that file twice")
    tmp: Path | None = None
    try:
        _mkdirs(p.parent, cmd)
        prefix = f".{p.name[:100]}.{os.getpid()}."  # whose it is, for whoever cleans up
        fd, name = tempfile.mkstemp(prefix=prefix, suffix=TEMP_SUFFIX, dir=p.parent)
        tmp = Path(name)
        _LIVE.add(name)
        os.chmod(tmp, 0o644)
        with os.fdopen(fd, "wb") as f:
            write(f)
        if cmd is not None:
            cmd.staged.append((tmp, p))
        else:
            os.replace(tmp, p)
            _LIVE.discard(name)
    except BaseException as e:
        if tmp is not None:
            _remove(tmp)
        if isinstance(e, OSError):
            reason = e.strerror or type(e).__name__
            raise AuvidError(f"{_label(p, option)}: cannot write ({reason})") from None
        raise
    return p


def commit() -> list[Path]:
    """Rename every file the current command staged into place; returns their paths."""
    cmd = _current.get()
    if cmd is None:
        return []
    done: list[Path] = []
    while cmd.staged:
        tmp, target = cmd.staged[0]
        try:
            os.replace(tmp, target)
        except OSError as e:
            raise AuvidError(f"{target}: cannot write ({e.strerror})") from None
        _LIVE.discard(str(tmp))
        cmd.staged.pop(0)
        done.append(target)
    cmd.made_dirs.clear()  # they hold the outputs now
    return done


def install_signal_cleanup() -> None:
    """On SIGTERM and SIGHUP (a CI job cancelled, a terminal closed), remove the temporary
    files being written and exit with 128 + the signal; SIGINT raises KeyboardInterrupt,
    whose unwinding removes them the same way."""

    def handler(signum: int, frame: FrameType | None) -> None:
        for name in list(_LIVE):
            _remove(Path(name))
        with contextlib.suppress(OSError):
            os.write(2, f"auvid: terminated ({signal.Signals(signum).name})\n".encode())
        raise SystemExit(128 + signum)

    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None:
            with contextlib.suppress(ValueError, OSError):  # not the main thread
                signal.signal(sig, handler)


def write_bytes(path: str | Path, data: bytes, option: str | None = None) -> Path:
    def write(f: IO[bytes]) -> None:
        f.write(data)

    return write_atomic(path, write, option)


def write_text(path: str | Path, text: str, option: str | None = None) -> Path:
    return write_bytes(path, text.encode("utf-8"), option)


def write_json(path: str | Path, report: dict[str, Any], option: str | None = None) -> Path:
    return write_text(path, to_json(report), option)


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
