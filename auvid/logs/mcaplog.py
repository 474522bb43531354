"""MCAP flight logs: ROS 2 (``cdr`` with embedded ``ros2msg`` schemas) and JSON messages.

The file is read linearly with mcap's stream reader, so a truncated or corrupt file is read
as far as it is intact: by default that is an error saying how far it got; with
``salvage=True`` the intact part is used and the report says so. A metadata record named
``auvid`` may carry the log config as JSON under the key ``config``; auvid's writers add its
SHA-256 under ``config_sha256``, and a config that does not match it is refused (records
written by other tools, without a checksum, are read as they are).

Compressed chunks are decompressed with a bound: a chunk that claims more than
:data:`MAX_RATIO` times its compressed size, or a file that would decompress to more than
that in all, is treated as damage (a decompression bomb cannot make a reader allocate
gigabytes from a few kilobytes).
"""

from __future__ import annotations

import difflib
import hashlib
import io
import json
import math
import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.config import SIGNALS, LogConfig, SignalSpec
from auvid.config.logconfig import LOG_TIME
from auvid.errors import LogError
from auvid.logs.fields import parse_path, pitch_from_quaternion, resolve, to_float
from auvid.logs.flightlog import RawLog, RawSignal, SourceInfo
from auvid.logs.listing import FieldInfo

__all__ = [
    "read_mcap",
    "scan_mcap",
    "McapScan",
    "METADATA_NAME",
    "CHECKSUM_KEY",
    "config_checksum",
    "MAX_RATIO",
]

METADATA_NAME = "auvid"
CHECKSUM_KEY = "config_sha256"
# Real logs compress 1-10x (the samples: 4.6-7.9x); 256x leaves room and stops a bomb.
MAX_RATIO = 256
MAX_SLACK_BYTES = 1 << 20


def config_checksum(config_json: str) -> str:
    """The SHA-256 of the embedded config's JSON text, as auvid's writers record it."""
    return hashlib.sha256(config_json.encode("utf-8")).hexdigest()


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
    from mcap.records import Channel, Message, Metadata, Schema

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
            scan.bytes_read = f.tell()
        except Exception as e:  # mcap raises several types for damaged files
            scan.error = f"{type(e).__name__}: {str(e)[:200]}".strip().rstrip(":")
            scan.bytes_read = min(intact[0], scan.size)
    for count, first, last, _, topic in per.values():
        scan.counts[topic] = scan.counts.get(topic, 0) + count
        a, b = scan.first_last.get(topic, (first, last))
        scan.first_last[topic] = (min(a, first), max(b, last))
    return scan


def _decoder(scan: McapScan, channel: Any, where: str) -> Callable[[bytes], Any]:
    enc = channel.message_encoding
    if enc == "json":
        return lambda data: json.loads(data)
    schema = scan.schemas.get(channel.schema_id)
    if enc == "cdr":
        from mcap_ros2.decoder import DecoderFactory

        try:
            dec = DecoderFactory().decoder_for(enc, schema)
        except Exception as e:  # the ROS 2 message parser rejects the schema text
            raise LogError(
                f"{where}: topic {channel.topic!r}: its ros2msg schema "
                f"{getattr(schema, 'name', '?')!r} cannot be parsed ({_short(e)})"
            ) from None
        if dec is None:
            raise LogError(f"{where}: topic {channel.topic!r} has no ros2msg schema to decode it")
        return dec
    if enc == "protobuf":
        try:
            from mcap_protobuf.decoder import DecoderFactory as PbFactory
        except ImportError:
            raise LogError(
                f"{where}: topic {channel.topic!r} is protobuf; install mcap-protobuf-support"
            ) from None
        try:
            pb = PbFactory().decoder_for(enc, schema)
        except Exception as e:  # a corrupt FileDescriptorSet
            raise LogError(
                f"{where}: topic {channel.topic!r}: its protobuf schema cannot be read "
                f"({_short(e)})"
            ) from None
        if pb is None:
            raise LogError(f"{where}: cannot decode protobuf topic {channel.topic!r}")
        return pb
    raise LogError(
        f"{where}: topic {channel.topic!r} uses message encoding {enc!r}; auvid reads cdr "
        "(ROS 2), json and protobuf"
    )


def _short(e: BaseException) -> str:
    text = " ".join(str(e).split()) or type(e).__name__
    return text if len(text) <= 160 else text[:157] + "..."


# header.stamp.sec as ROS 2 writes it: an int32 (or uint32), seconds since the epoch.
MAX_STAMP_S = 2**32


def _stamp(obj: Any, where: str, t_ref_ns: int) -> float:
    st = resolve(obj, ["header", "stamp"], where)
    if isinstance(st, int | float) and not isinstance(st, bool):
        sec_f = to_float(st, f"{where}: header.stamp")
        if not (math.isfinite(sec_f) and abs(sec_f) <= MAX_STAMP_S):
            raise LogError(f"{where}: header.stamp = {sec_f!r} is not a time in seconds")
        return sec_f - t_ref_ns * 1e-9
    sec = _whole(resolve(st, ["sec"], where), f"{where}: header.stamp.sec", MAX_STAMP_S)
    ns = 0
    if _has(st, "nanosec"):
        ns = _whole(resolve(st, ["nanosec"], where), f"{where}: header.stamp.nanosec", 10**9)
    return (sec * 10**9 + ns - t_ref_ns) * 1e-9


def _whole(value: Any, where: str, limit: int) -> int:
    """A whole number of seconds or nanoseconds within ``limit``, else a LogError."""
    v = to_float(value, where)
    if not math.isfinite(v) or v != int(v) or abs(v) > limit:
        raise LogError(
            f"{where} = {value!r:.40} is not a whole number within {limit}; the stamps are "
            'damaged: use [signals] time = "t" (log time) instead'
        )
    return int(value) if isinstance(value, int) else int(v)


def _has(obj: Any, name: str) -> bool:
    return name in obj if isinstance(obj, dict) else hasattr(obj, name)


def _decoded(scan: McapScan, topic: str, where: str, cache: dict[str, list[Any]]) -> list[Any]:
    """Every message of ``topic`` decoded, once per read even when several signals share it."""
    if topic not in cache:
        decoders: dict[int, Callable[[bytes], Any]] = {}
        out = []
        for i, m in enumerate(scan.messages.get(topic, [])):
            if m.channel_id not in decoders:  # a topic may be recorded on several channels
                decoders[m.channel_id] = _decoder(scan, scan.channels[m.channel_id], where)
            out.append(_decode_one(decoders[m.channel_id], m.data, where, topic, i))
        cache[topic] = out
    return cache[topic]


def _decode_one(decode: Callable[[bytes], Any], data: bytes, where: str, topic: str, i: int) -> Any:
    try:
        return decode(data)
    except Exception as e:  # each decoder raises its own types for bad bytes
        raise LogError(
            f"{where}: topic {topic!r} message {i} cannot be decoded ({_short(e)})"
        ) from None


def _signal(
    scan: McapScan,
    name: str,
    spec: SignalSpec,
    time_mode: str,
    where: str,
    t_ref_ns: int,
    cache: dict[str, list[Any]],
    time_scale: float = 1.0,
) -> RawSignal:
    """Times are seconds after ``t_ref_ns``, taken in integer nanoseconds first: float seconds
    since the epoch would lose the sub-microsecond resolution that the grid relies on. A
    ``time_mode`` other than log time and ``header.stamp`` is a numeric field of each
    message, times ``time_scale`` seconds."""
    topic = spec.topic
    if topic not in scan.counts:
        topics = sorted(scan.counts)
        # topics share their namespace ("/cub1/..."): compare the last parts, strictly
        last = {t.rsplit("/", 1)[-1]: t for t in topics}
        near = difflib.get_close_matches(topic.rsplit("/", 1)[-1], list(last), n=1, cutoff=0.7)
        hint = f"; did you mean {last[near[0]]!r}?" if near else ""
        raise LogError(
            f"{where}: [signals] {name}: no topic {topic!r} in the log{hint}; its topics: "
            f"{', '.join(topics) if topics else '(none)'}"
        )
    msgs = scan.messages.get(topic, [])
    if not msgs:
        raise LogError(f"{where}: [signals] {name}: topic {topic!r} has no messages")
    if ":" not in spec.source:
        raise LogError(
            f"{where}: [signals] {name} = {spec.source!r}: MCAP sources are 'topic:field.path', "
            f"e.g. '{topic}:data'"
        )
    tokens = parse_path(spec.field_path) if spec.field_path else []
    label = f"{where}: [signals] {name} = {spec.source!r}"
    tfield = None if time_mode in ("header.stamp", *LOG_TIME) else parse_path(time_mode)
    tlabel = f"{where}: [signals] time = {time_mode!r} in {topic!r}"
    fast = _fast_signal(
        scan, topic, msgs, tokens, spec, time_mode, label, t_ref_ns, cache, tfield, time_scale
    )
    if fast is not None:
        t_fast, v_fast = fast
        return RawSignal(name, spec.source, t_fast, spec.scale * v_fast + spec.offset)
    objs = _decoded(scan, topic, where, cache)
    t = np.empty(len(msgs))
    v = np.empty(len(msgs))
    for i, (m, obj) in enumerate(zip(msgs, objs, strict=True)):
        raw = resolve(obj, tokens, label)
        if spec.transform == "pitch_from_quaternion":
            val = pitch_from_quaternion(raw, label)
        else:
            val = to_float(raw, label)
        v[i] = val
        if tfield is not None:
            t[i] = to_float(resolve(obj, tfield, tlabel), tlabel) * time_scale
        elif time_mode == "header.stamp":
            t[i] = _stamp(obj, label, t_ref_ns)
        else:
            t[i] = (m.log_time - t_ref_ns) * 1e-9
    return RawSignal(name, spec.source, t, spec.scale * v + spec.offset)


def _fast_signal(
    scan: McapScan,
    topic: str,
    msgs: list[Any],
    tokens: list[str | int],
    spec: SignalSpec,
    time_mode: str,
    label: str,
    t_ref_ns: int,
    cache: dict[str, list[Any]],
    tfield: list[str | int] | None = None,
    time_scale: float = 1.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Times and values of a ROS 2 signal by :mod:`auvid.logs.cdrfast`, or None (decode all)."""
    channel = scan.channels[msgs[0].channel_id]
    if channel.message_encoding != "cdr" or topic in cache:
        return None
    if any(m.channel_id != channel.id for m in msgs):
        return None  # several channels, maybe several layouts: decode each message
    from auvid.logs.cdrfast import fast_numeric_field

    decode = _decoder(scan, channel, label)
    datas = [m.data for m in msgs]

    def column(path: list[str | int]) -> NDArray[np.float64] | None:
        def value_of(i: int) -> Any:
            obj = _decode_one(decode, datas[i], label, topic, i)
            try:
                return resolve(obj, path, label)
            except LogError:
                return None

        return fast_numeric_field(datas, value_of)

    if spec.transform == "pitch_from_quaternion":
        q = [column([*tokens, c]) for c in ("x", "y", "z", "w")]
        if any(c is None for c in q):
            return None
        x, y, z, w = (np.asarray(c, dtype=float) for c in q)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            # as pitch_from_quaternion: scaled, so any finite magnitude gives its direction
            m = np.max(np.abs(np.stack([x, y, z, w])), axis=0)
            x, y, z, w = x / m, y / m, z / m, w / m
            n2 = x * x + y * y + z * z + w * w
            v = np.asarray(np.arcsin(np.clip(2.0 * (w * y - z * x) / n2, -1.0, 1.0)), dtype=float)
        v[~np.isfinite(n2) | (m == 0)] = np.nan
    else:
        col = column(tokens)
        if col is None:
            return None
        v = col
    if tfield is not None:
        tcol = column(tfield)
        if tcol is None:
            return None  # the full decoder names what is wrong with the field
        return np.asarray(tcol, dtype=float) * time_scale, v
    if time_mode == "header.stamp":
        sec, nsec = column(["header", "stamp", "sec"]), column(["header", "stamp", "nanosec"])
        if sec is None or nsec is None:
            return None
        if not (
            np.all(np.abs(sec) <= MAX_STAMP_S) and np.all((nsec >= 0) & (nsec <= 10**9))
        ) or not (np.all(sec == np.round(sec)) and np.all(nsec == np.round(nsec))):
            return None  # the full decoder names the damaged stamp
        t_ns = sec.astype(np.int64) * 10**9 + nsec.astype(np.int64) - t_ref_ns
    else:
        # differences in Python integers: a damaged time near 2^64 is a large number here,
        # which the stamps' checks then name, not an overflow
        t_ns = np.array([m.log_time - t_ref_ns for m in msgs], dtype=float)
    return np.asarray(t_ns * 1e-9, dtype=float), v


def _indexed_metadata(path: Path) -> dict[str, dict[str, str]] | None:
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


def embedded_config(
    metadata: dict[str, dict[str, str]], path: Path | str = "the log"
) -> dict[str, Any] | None:
    """The config in the ``auvid`` metadata record, checked against its checksum when it
    has one; None when there is no such record."""
    md = metadata.get(METADATA_NAME)
    if md is None or "config" not in md:
        return None
    text = md["config"]
    expected = md.get(CHECKSUM_KEY)
    if expected is not None and expected != config_checksum(text):
        raise LogError(
            f"{path}: the '{METADATA_NAME}' metadata record's config does not match its "
            f"checksum ({CHECKSUM_KEY}): it was changed or damaged after it was written; pass "
            "--config with the log's config instead"
        )
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise LogError(
            f"{path}: the '{METADATA_NAME}' metadata record holds invalid JSON ({e})"
        ) from None
    except RecursionError:
        raise LogError(
            f"{path}: the '{METADATA_NAME}' metadata record's config is nested too deeply to be "
            "a config"
        ) from None
    if not isinstance(data, dict):
        raise LogError(
            f"{path}: the '{METADATA_NAME}' metadata record's config is not a JSON object of "
            "tables; pass --config"
        )
    return data


def _embedded(
    metadata: dict[str, dict[str, str]], path: Path, needed: bool
) -> dict[str, Any] | None:
    """The embedded config; a damaged one is an error only when no --config replaces it."""
    try:
        return embedded_config(metadata, path)
    except LogError:
        if needed:
            raise
        return None


def _check_damage(path: Path, scan: McapScan, salvage: bool) -> tuple[str, ...]:
    if scan.error is None:
        return ()
    total = sum(scan.counts.values())
    pct = 100.0 * scan.bytes_read / scan.size if scan.size else 0.0
    where = f"read {total} messages, {scan.bytes_read} of {scan.size} bytes ({pct:.0f} %)"
    if total == 0 and not scan.channels:
        raise LogError(f"{path}: not a readable MCAP file ({scan.error}); check the file")
    if not salvage:
        raise LogError(
            f"{path}: the MCAP file is truncated or corrupt ({scan.error}); {where} before the "
            "damage. Pass --salvage to use the intact part"
        )
    return (f"damaged MCAP: used the intact part only ({where}); {scan.error}",)


def read_mcap(
    path: Path, config: LogConfig | None, salvage: bool = False, partial: bool = False
) -> tuple[RawLog, LogConfig | None, str]:
    """Read the four signals of ``config`` or, when None, of the embedded config; returns the
    raw log, the config used and which config that was.

    ``partial``: for inspection, a signal that cannot be read is recorded in ``missing``
    instead of raising, and a log with no config at all still lists its topics (the config
    returned is then None).
    """
    from auvid.config import parse_log_config

    label = f"{path} (embedded config)"
    indexed = _indexed_metadata(path)
    embedded = _embedded(indexed, path, config is None) if indexed is not None else None
    cfg = config
    if cfg is None and embedded is not None:
        cfg = parse_log_config(embedded, label)
    scan = scan_mcap(path, keep_topics=None if cfg is None else _topics(cfg))
    notes = _check_damage(path, scan, salvage)
    if indexed is None:  # no summary section: the metadata came with the linear scan
        embedded = _embedded(scan.metadata, path, config is None)
        if cfg is None and embedded is not None:
            cfg = parse_log_config(embedded, label)
            scan = scan_mcap(path, keep_topics=_topics(cfg))
    if cfg is None:
        if not partial:
            raise LogError(
                f"{path}: no --config given and the log has no '{METADATA_NAME}' metadata "
                "record; pass --config configs/<vehicle>.toml"
            )
        missing = {s: "no config: pass --config to map the signals" for s in SIGNALS}
        sources = _sources(scan, str(path), partial)
        return RawLog(str(path), "mcap", {}, sources, notes, None, missing), None, "none"
    if config is None:
        used = f"embedded in {path.name}"
    else:
        used = config.source
        if embedded is not None:
            used += f" (overrides the config embedded in {path.name})"
    t_ref = min((a for a, _ in scan.first_last.values()), default=0)
    cache: dict[str, list[Any]] = {}
    signals = {}
    missing = {}
    for s, spec in cfg.signals.mapped().items():
        try:
            signals[s] = _signal(
                scan, s, spec, cfg.signals.time, str(path), t_ref, cache, cfg.signals.time_scale
            )
        except LogError as e:
            if not partial:
                raise
            missing[s] = str(e)
    raw = RawLog(
        str(path),
        "mcap",
        signals,
        _sources(scan, str(path), partial),
        notes,
        embedded,
        missing,
        stamps_in_seconds=cfg.signals.time in (*LOG_TIME, "header.stamp"),
    )
    return raw, cfg, used


def _sources(scan: McapScan, where: str, with_fields: bool) -> tuple[SourceInfo, ...]:
    """Each topic with its type, count and rate; ``with_fields`` (inspection): and the
    numeric fields of its first message."""
    out = []
    for topic, count in sorted(scan.counts.items()):
        a, b = scan.first_last.get(topic, (0, 0))
        rate = (count - 1) / ((b - a) * 1e-9) if count > 1 and b > a else None
        fields, cut = _fields(scan, topic, where) if with_fields else (None, False)
        out.append(SourceInfo(topic, scan.topic_type(topic), count, rate, fields, cut))
    return tuple(out)


def _fields(scan: McapScan, topic: str, where: str) -> tuple[tuple[FieldInfo, ...] | None, bool]:
    """The numeric fields of ``topic``'s first message (None: no message, or it cannot be
    decoded; the listing is a help, never a reason to fail)."""
    from auvid.logs.listing import numeric_fields, ros2_field_types

    msg = scan.first.get(topic)
    if msg is None:
        return None, False
    channel = scan.channels.get(msg.channel_id)
    if channel is None:
        return None, False
    try:
        obj = _decoder(scan, channel, where)(msg.data)
    except Exception:  # any decoder's own failure: listed without fields
        return None, False
    schema = scan.schemas.get(channel.schema_id)
    types, root = None, None
    if schema is not None and schema.encoding == "ros2msg":
        root = schema.name
        try:
            types = ros2_field_types(schema.name, schema.data.decode("utf-8", "replace"))
        except Exception:  # an odd schema text: types from the values instead
            types = None
    fields, cut = numeric_fields(obj, topic, types, root)
    return tuple(fields), cut


def _topics(cfg: LogConfig) -> set[str]:
    return {spec.topic for spec in cfg.signals.mapped().values()}
