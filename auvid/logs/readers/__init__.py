"""The log readers, one module per format, and the registry that picks one by content.

Every reader (:class:`~auvid.logs.readers.base.Reader`) claims a file by what it holds:
its magic bytes, its structure, or for a folder the files that define it
(:class:`~auvid.logs.readers.base.Claim`). Magic bytes are proof: the readers are asked in
:data:`READERS` order and the first to claim them takes the file (so reading an MCAP file
imports no other reader). Otherwise the strongest claim wins; the suffix only breaks a tie,
and decides between readers that merely cannot rule a file out (text is possibly CSV). So
an ``.mcap`` file that holds a CSV is read as CSV, and a ``.csv`` that holds MCAP as MCAP.
A file that no reader claims is refused in one line naming the formats auvid reads.

To add a format:

1. Write ``auvid/logs/readers/<format>.py`` (a package, like ``mcap/``, when it has several
   jobs) with a subclass of :class:`~auvid.logs.readers.base.Reader` and ``READER``, an
   instance of it. Set its ``name`` (the ``format`` of the logs it reads), ``title``,
   ``suffixes`` and ``signature``; ``folders = True`` when the format is a folder (a ROS 2
   bag: metadata.yaml beside .db3 or .mcap files), ``needs_config = False`` when the log can
   give its own config (embedded, or from an autopilot's parameters: the reader then
   returns the config it used), and ``merges_config = True`` when a user's config is
   merged over the log's own key by key (:mod:`auvid.config.merge`; the autopilot
   readers build theirs with :mod:`~auvid.logs.readers.zeroconfig`). ``claim`` looks only
   at the :class:`Probe` (the first
   :data:`~auvid.logs.readers.base.HEAD_BYTES` bytes, or the folder's names) and never
   raises; ``read`` returns a :class:`ReadResult` and honours ``salvage`` (the intact part of
   a damaged log, with a note) and ``partial`` (inspection: every source listed with its
   fields, unreadable signals in ``missing``). Import heavy libraries inside the methods.
2. Add its module to :data:`READERS`: readers of magic bytes first, then those of
   structure. Keep the module that defines ``READER`` light (the reader class, its
   claim): the registry imports it to ask, and the work can live in modules beside it
   that ``read`` imports, as ``mcap/`` does.
3. Test it beside the others in ``tests/logs/test_readers.py`` (claimed by content whatever its
   suffix; damage refused in one line) and add it to the hostile and fuzz inputs.
"""

from __future__ import annotations

import functools
import importlib
from pathlib import Path
from typing import cast

from auvid.config import LogConfig
from auvid.config.logconfig import ConfigTable
from auvid.errors import LogError
from auvid.logs.readers.base import HEAD_BYTES, MAX_NAMES, Claim, Probe, Reader, ReadResult

__all__ = [
    "READERS",
    "Claim",
    "Probe",
    "Reader",
    "ReadResult",
    "readers",
    "formats",
    "probe",
    "choose",
    "reader_for",
    "read_raw",
]

# One line per format, strongest claims first (ties go to the earlier one).
READERS: tuple[str, ...] = (
    "auvid.logs.readers.mcap",  # MCAP: ROS 2 (CDR), JSON and protobuf messages
    "auvid.logs.readers.ulog",  # PX4 ULog
    "auvid.logs.readers.dataflash",  # ArduPilot DataFlash (.bin)
    "auvid.logs.readers.rosbag1",  # ROS 1 bags
    "auvid.logs.readers.tlog",  # MAVLink telemetry (.tlog): by its packets' structure
    "auvid.logs.readers.csv",  # CSV: any common delimiter; text it cannot rule out
    "auvid.logs.readers.rosbag2",  # ROS 2 bag folders (metadata.yaml with .db3 or .mcap)
)


@functools.cache
def _load(module: str) -> Reader:
    reader = getattr(importlib.import_module(module), "READER", None)
    if not isinstance(reader, Reader):
        raise TypeError(f"{module}: a reader module defines READER, an instance of Reader")
    return reader


def readers() -> tuple[Reader, ...]:
    """The registered readers, in :data:`READERS` order (each imported when first asked)."""
    return tuple(_load(m) for m in READERS)


def formats(among: tuple[Reader, ...] | None = None) -> str:
    """The formats auvid reads, in words: ``MCAP (.mcap) and CSV (.csv)``."""
    names = [r.describe() for r in (readers() if among is None else among)]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def probe(path: Path) -> Probe:
    """What the readers' claims look at; a path that is not there, not readable, or neither
    a file nor a folder, and an empty file, are LogErrors. The path becomes an input of the
    current command (never overwritten)."""
    from auvid.output import add_input

    try:
        if not path.exists():
            raise LogError(f"{path}: no such log file; check the path")
        if path.is_dir():
            add_input(path)
            names = sorted(p.name for p in path.iterdir())[:MAX_NAMES]
            return Probe(path, is_folder=True, names=tuple(names))
        if not path.is_file():
            raise LogError(f"{path}: is not a file (a device or a pipe); give a log file")
        add_input(path)
        with path.open("rb") as f:
            head = f.read(HEAD_BYTES)
            size = path.stat().st_size
    except OSError as e:
        raise LogError(f"{path}: cannot be read ({e.strerror})") from None
    except ValueError as e:  # a NUL in the path
        raise LogError(f"{str(path)!r}: not a usable path ({e})") from None
    if not head:
        raise LogError(f"{path}: the file is empty")
    return Probe(path, head=head, size=max(size, len(head)))


def choose(found: Probe, among: tuple[Reader, ...] | None = None) -> Reader:
    """The reader for ``found`` (of ``among``, by default the registered ones): the first
    to claim its magic bytes, asked in order; else the strongest claim by content, the
    suffix breaking ties. A LogError naming the formats auvid reads when none claims it."""
    pool = (_load(m) for m in READERS) if among is None else iter(among)
    claims = []
    for reader in pool:  # in order, so that a magic claim spares importing the rest
        if reader.folders != found.is_folder:
            continue
        claim = reader.claim(found)
        if claim == Claim.MAGIC:
            return reader
        claims.append((claim, reader))
    candidates = readers() if among is None else among
    named = [r for r in candidates if found.suffix and found.suffix in r.suffixes]
    best = max((c for c, _ in claims), default=Claim.NO)
    top = [r for c, r in claims if c == best]
    if best == Claim.STRUCTURE:
        return next((r for r in top if r in named), top[0])
    if best == Claim.POSSIBLE:
        hinted = [r for r in top if r in named]
        if hinted or not named:
            return (hinted or top)[0]
    raise LogError(f"{_refusal(found, named, bool(claims))}; auvid reads {formats(candidates)}")


def _refusal(found: Probe, named: list[Reader], any_of_its_kind: bool) -> str:
    """Why no reader took ``found``: the format its suffix names and how that is told, or
    what the content is."""
    where = found.path
    if found.is_folder:
        if not any_of_its_kind:
            return f"{where}: is a folder, not a log file"
        return f"{where}: a folder that no reader claims"
    content = "binary" if found.binary else "text"
    if named:
        r = named[0]
        return (
            f"{where}: named {found.suffix}, but its content ({content}) is not {r.title}: "
            f"{r.signature}"
        )
    return f"{where}: not a log auvid reads ({content} content that no reader claims)"


def reader_for(path: Path) -> Reader:
    """The reader that claims the file or folder at ``path`` (see :func:`choose`)."""
    return choose(probe(path))


def read_raw(
    path: str | Path,
    config: LogConfig | ConfigTable | None,
    salvage: bool = False,
    partial: bool = False,
) -> ReadResult:
    """Read a log by the reader that claims it; returns the raw signals, the config used and
    which config that was (unpacks as ``raw, config, used``).

    ``config`` may be partial (a :class:`~auvid.config.logconfig.ConfigTable`, or a
    LogConfig parsed from a file) for a reader that gives its own config
    (``merges_config``): it is merged over the log's key by key
    (:mod:`auvid.config.merge`). Other readers take it as the whole config.

    ``partial`` (for inspection) records unreadable signals in ``RawLog.missing`` instead of
    raising; the config is then None when the log has none and none was given.
    """
    p = Path(path)
    reader = reader_for(p)
    if isinstance(config, ConfigTable) and not reader.merges_config:
        config = config.parse()
    if config is None and reader.needs_config and not partial:
        raise LogError(
            f"{p}: a {reader.title} log needs --config configs/<vehicle>.toml to map its "
            f"{reader.maps}"
        )
    return reader.read(p, cast(LogConfig | None, config), salvage=salvage, partial=partial)
