"""The linear scan of an MCAP file: its records, read as far as they are intact.

The file is read front to back with mcap's stream reader, CRCs checked, so a truncated or
corrupt file is read up to the damage and :class:`McapScan` says how far that was (the
reader then refuses it, or with ``salvage`` uses the intact part). Message records, nearly
all of a log, are unpacked here with one struct call each; only those of the topics asked
for are kept.

Compressed chunks are decompressed with a bound: a chunk that claims more than
:data:`MAX_RATIO` times its compressed size, or a file that would decompress to more than
that in all, is treated as damage (a decompression bomb cannot make a reader allocate
gigabytes from a few kilobytes).
"""

from __future__ import annotations

import io
import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

__all__ = ["McapScan", "scan_mcap", "indexed_metadata", "MAX_RATIO"]

# Real logs compress 1-10x (the samples: 4.6-7.9x); 256x leaves room and stops a bomb.
MAX_RATIO = 256
MAX_SLACK_BYTES = 1 << 20


class _Budget:
    """Bytes the chunks of one file may decompress to, in all."""

    def __init__(self, size: int) -> None:
        self.left = MAX_RATIO * size + 64 * MAX_SLACK_BYTES


def _decompress(chunk: Any, budget: _Budget) -> bytes:
    """A chunk's records, decompressed to at most what it declares and what is allowed."""
    declared = int(chunk.uncompressed_size)
    allowed = min(MAX_RATIO * len(chunk.data) + MAX_SLACK_BYTES, budget.left)
    if declared > allowed:
        raise ValueError(
            f"a chunk claims {declared} bytes uncompressed from {len(chunk.data)} bytes, more "
            f"than auvid reads ({MAX_RATIO}x, a decompression bomb or damage)"
        )
    if chunk.compression == "zstd":
        import zstandard

        reader = zstandard.ZstdDecompressor().stream_reader(
            io.BytesIO(chunk.data), read_across_frames=True
        )
        parts, got = [], 0
        while got <= declared:
            part = reader.read(min(declared + 1 - got, 1 << 20))
            if not part:
                break
            parts.append(part)
            got += len(part)
        data = b"".join(parts)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=declared + 1)
    elif chunk.compression == "":
        data = bytes(chunk.data)
    else:
        raise ValueError(f"chunk compression {chunk.compression!r} is not one MCAP defines")
    if len(data) != declared:
        raise ValueError(
            f"a chunk decompresses to {len(data)}{'+' if len(data) > declared else ''} bytes, "
            f"not the {declared} it declares"
        )
    budget.left -= declared
    return data


def _records(f: Any, size: int, intact: list[int] | None = None) -> Iterator[Any]:
    """The records of an MCAP stream, chunks opened with :func:`_decompress`; CRCs checked:
    damage inside a compressed chunk must not pass as data. ``intact[0]`` is kept at the
    offset where the record being read starts: everything before it was read whole."""
    from mcap.opcode import Opcode
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    where = intact if intact is not None else [0]

    class Reader(StreamReader):
        def _read_record(self, opcode: int, length: int) -> Any:
            where[0] = self._stream.count - _RECORD.size  # this record's opcode and length
            if opcode == Opcode.MESSAGE_INDEX:  # unused here, and most of a scan's parsing
                self._stream.read(length)  # read, so the data section's CRC still covers it
                return None
            return super()._read_record(opcode, length)

    budget = _Budget(size)
    reader = Reader(f, validate_crcs=True, emit_chunks=True, record_size_limit=max(size, 1 << 20))
    for rec in reader.records:
        if isinstance(rec, Chunk):
            yield from _chunk_records(rec, _decompress(rec, budget))
        else:
            yield rec


class _CutShort(Exception):
    pass


class _Exact(io.BytesIO):
    """A record's bytes that end where its fields say they do: a short read is damage (the
    mcap library's stream returns whatever there is)."""

    def read(self, n: int | None = -1) -> bytes:
        data = super().read(n)
        if n is not None and n >= 0 and len(data) != n:
            raise _CutShort
        return data


_RECORD = struct.Struct("<BQ")  # opcode, length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_MESSAGE_OP, _SCHEMA_OP, _CHANNEL_OP = 0x05, 0x03, 0x04


def _chunk_records(chunk: Any, data: bytes) -> Iterator[Any]:
    """The schemas, channels and messages inside a chunk's decompressed ``data``, its CRC
    checked. Message records, nearly all of a log, are unpacked here with one struct call
    each (the mcap library's reader takes about five times as long per record)."""
    import zlib

    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Message, Schema

    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError(
            f"crc validation failed in Chunk, expected: {chunk.uncompressed_crc}, "
            f"calculated: {zlib.crc32(data)}"
        )
    pos, end = 0, len(data)
    while pos < end:
        if pos + _RECORD.size > end:
            raise ValueError("a record inside a chunk is cut short")
        op, length = _RECORD.unpack_from(data, pos)
        body = pos + _RECORD.size
        pos = body + length
        if pos > end:
            raise ValueError("a record inside a chunk runs past the chunk's end")
        if op == _MESSAGE_OP:
            if length < _MESSAGE.size:
                raise ValueError("a message record inside a chunk is shorter than its header")
            ch, seq, log_time, publish_time = _MESSAGE.unpack_from(data, body)
            yield Message(
                channel_id=ch,
                log_time=log_time,
                data=data[body + _MESSAGE.size : pos],
                publish_time=publish_time,
                sequence=seq,
            )
        elif op in (_SCHEMA_OP, _CHANNEL_OP):
            stream = ReadDataStream(_Exact(data[body:pos]))
            what = "schema" if op == _SCHEMA_OP else "channel"
            try:
                yield Schema.read(stream) if op == _SCHEMA_OP else Channel.read(stream)
            except _CutShort:
                raise ValueError(f"a {what} record inside a chunk is cut short") from None


def _channel(ch: Any) -> str:
    return f"topic {ch.topic!r}, schema {ch.schema_id}, {ch.message_encoding}"


def _once(known: dict[int, Any], rec: Any, kind: str, describe: Callable[[Any], str]) -> None:
    """Record a channel or schema by its id; MCAP requires one repeated to be identical."""
    old = known.get(rec.id)
    if old is not None and old != rec:
        raise ValueError(
            f"{kind} {rec.id} is defined twice differently ({describe(old)}, then "
            f"{describe(rec)}); MCAP requires a {kind} record to repeat unchanged"
        )
    known[rec.id] = rec


class McapScan:
    """What a linear pass found: channels, schemas, per-topic messages, metadata, damage."""

    def __init__(self) -> None:
        self.schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self.messages: dict[str, list[Any]] = {}
        self.counts: dict[str, int] = {}
        self.first_last: dict[str, tuple[int, int]] = {}
        self.first: dict[str, Any] = {}  # topic -> its first Message record
        self.metadata: dict[str, dict[str, str]] = {}
        self.header: dict[str, str] = {}  # the profile and the library that wrote the file
        self.error: str | None = None
        self.bytes_read = 0
        self.size = 0

    def topic_type(self, topic: str) -> str:
        for ch in self.channels.values():
            if ch.topic == topic:
                sc = self.schemas.get(ch.schema_id)
                return f"{sc.name if sc else '?'} ({ch.message_encoding})"
        return "?"


def scan_mcap(path: Path, keep_topics: set[str] | None = None) -> McapScan:
    """Read records linearly; keep Message records of ``keep_topics`` (None: keep none)."""
    from mcap.records import Channel, Header, Message, Metadata, Schema

    scan = McapScan()
    scan.size = path.stat().st_size
    keep = keep_topics or set()
    intact = [0]  # where the record being read starts (all before it was read whole)
    # per channel: [count, first log time, last log time, the kept messages or None, topic]
    per: dict[int, list[Any]] = {}
    with path.open("rb") as f:
        try:
            for rec in _records(f, scan.size, intact):
                if type(rec) is Message:  # nearly every record: kept to a few operations
                    st = per.get(rec.channel_id)
                    if st is None:
                        ch = scan.channels.get(rec.channel_id)
                        if ch is None:
                            continue
                        kept = scan.messages.setdefault(ch.topic, []) if ch.topic in keep else None
                        st = per[rec.channel_id] = [0, rec.log_time, rec.log_time, kept, ch.topic]
                        scan.first.setdefault(ch.topic, rec)
                    st[0] += 1
                    t = rec.log_time
                    if t < st[1]:
                        st[1] = t
                    elif t > st[2]:
                        st[2] = t
                    if st[3] is not None:
                        st[3].append(rec)
                elif isinstance(rec, Channel):
                    _once(scan.channels, rec, "channel", _channel)
                    scan.counts.setdefault(rec.topic, 0)
                elif isinstance(rec, Schema):
                    _once(scan.schemas, rec, "schema", lambda sc: repr(sc.name))
                elif isinstance(rec, Metadata):
                    scan.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Header):
                    got = {"profile": rec.profile, "library": rec.library}
                    scan.header = {k: v[:200] for k, v in got.items() if v}  # shown as given
            scan.bytes_read = f.tell()
        except Exception as e:  # mcap raises several types for damaged files
            scan.error = f"{type(e).__name__}: {str(e)[:200]}".strip().rstrip(":")
            scan.bytes_read = min(intact[0], scan.size)
    for count, first, last, _, topic in per.values():
        scan.counts[topic] = scan.counts.get(topic, 0) + count
        a, b = scan.first_last.get(topic, (first, last))
        scan.first_last[topic] = (min(a, first), max(b, last))
    return scan


def indexed_metadata(path: Path) -> dict[str, dict[str, str]] | None:
    """Metadata through the summary section (a seek, no scan); None when there is no usable
    summary (damaged or unindexed files), and the caller scans instead."""
    from mcap.reader import make_reader

    try:
        with path.open("rb") as f:
            reader = make_reader(f)
            if reader.get_summary() is None:
                return None
            return {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except Exception:  # any damage: fall back to the linear scan, which reports it
        return None
