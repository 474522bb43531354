"""MCAP flight logs: ROS 2 (``cdr`` with embedded ``ros2msg`` schemas) and JSON messages.

The file is read linearly with mcap's stream reader, so a truncated or corrupt file is read
as far as it is intact: by default that is an error saying how far it got; with
``salvage=True`` the intact part is used and the report says so. A metadata record named
``auvid`` may carry the log config as JSON under the key ``config``.
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.config import SIGNALS, LogConfig, SignalSpec
from auvid.errors import LogError
from auvid.logs.fields import parse_path, pitch_from_quaternion, resolve, to_float
from auvid.logs.flightlog import RawLog, RawSignal, SourceInfo

__all__ = ["read_mcap", "scan_mcap", "McapScan", "METADATA_NAME"]

METADATA_NAME = "auvid"


class McapScan:
    """What a linear pass found: channels, schemas, per-topic messages, metadata, damage."""

    def __init__(self) -> None:
        self.schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self.messages: dict[str, list[Any]] = {}
        self.counts: dict[str, int] = {}
        self.first_last: dict[str, tuple[int, int]] = {}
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
    from mcap.stream_reader import StreamReader

    scan = McapScan()
    scan.size = path.stat().st_size
    keep = keep_topics or set()
    with path.open("rb") as f:
        try:
            # CRCs checked: damage inside a compressed chunk must not pass as data.
            reader = StreamReader(f, validate_crcs=True, record_size_limit=max(scan.size, 1 << 20))
            for rec in reader.records:
                if isinstance(rec, Message):
                    ch = scan.channels.get(rec.channel_id)
                    if ch is None:
                        continue
                    topic = ch.topic
                    scan.counts[topic] = scan.counts.get(topic, 0) + 1
                    a, b = scan.first_last.get(topic, (rec.log_time, rec.log_time))
                    scan.first_last[topic] = (min(a, rec.log_time), max(b, rec.log_time))
                    if topic in keep:
                        scan.messages.setdefault(topic, []).append(rec)
                elif isinstance(rec, Channel):
                    scan.channels[rec.id] = rec
                    scan.counts.setdefault(rec.topic, 0)
                elif isinstance(rec, Schema):
                    scan.schemas[rec.id] = rec
                elif isinstance(rec, Metadata):
                    scan.metadata[rec.name] = dict(rec.metadata)
                scan.bytes_read = f.tell()
        except Exception as e:  # mcap raises several types for damaged files
            scan.error = f"{type(e).__name__}: {e}".strip().rstrip(":")
            scan.bytes_read = min(f.tell(), scan.size)
    return scan


def _decoder(scan: McapScan, channel: Any, where: str) -> Callable[[bytes], Any]:
    enc = channel.message_encoding
    if enc == "json":
        return lambda data: json.loads(data)
    if enc == "cdr":
        from mcap_ros2.decoder import DecoderFactory

        schema = scan.schemas.get(channel.schema_id)
        dec = DecoderFactory().decoder_for(enc, schema)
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
        pb = PbFactory().decoder_for(enc, scan.schemas.get(channel.schema_id))
        if pb is None:
            raise LogError(f"{where}: cannot decode protobuf topic {channel.topic!r}")
        return pb
    raise LogError(
        f"{where}: topic {channel.topic!r} uses message encoding {enc!r}; auvid reads cdr "
        "(ROS 2), json and protobuf"
    )


def _stamp(obj: Any, where: str, t_ref_ns: int) -> float:
    st = resolve(obj, ["header", "stamp"], where)
    if isinstance(st, int | float):
        return float(st) - t_ref_ns * 1e-9
    sec = int(resolve(st, ["sec"], where))
    ns = int(resolve(st, ["nanosec"], where)) if _has(st, "nanosec") else 0
    return (sec * 10**9 + ns - t_ref_ns) * 1e-9


def _has(obj: Any, name: str) -> bool:
    return name in obj if isinstance(obj, dict) else hasattr(obj, name)


def _decoded(scan: McapScan, topic: str, where: str, cache: dict[str, list[Any]]) -> list[Any]:
    """Every message of ``topic`` decoded, once per read even when several signals share it."""
    if topic not in cache:
        channel = next(c for c in scan.channels.values() if c.topic == topic)
        decode = _decoder(scan, channel, where)
        out = []
        for i, m in enumerate(scan.messages.get(topic, [])):
            try:
                out.append(decode(m.data))
            except Exception as e:
                raise LogError(
                    f"{where}: topic {topic!r} message {i} cannot be decoded ({e})"
                ) from None
        cache[topic] = out
    return cache[topic]


def _signal(
    scan: McapScan,
    name: str,
    spec: SignalSpec,
    time_mode: str,
    where: str,
    t_ref_ns: int,
    cache: dict[str, list[Any]],
) -> RawSignal:
    """Times are seconds after ``t_ref_ns``, taken in integer nanoseconds first: float seconds
    since the epoch would lose the sub-microsecond resolution that the grid relies on."""
    topic = spec.topic
    if topic not in scan.counts:
        topics = sorted(scan.counts)
        near = difflib.get_close_matches(topic, topics, n=1, cutoff=0.4)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise LogError(
            f"{where}: [signals] {name}: no topic {topic!r} in the log{hint} Topics: "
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
    fast = _fast_signal(scan, topic, msgs, tokens, spec, time_mode, label, t_ref_ns, cache)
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
        if time_mode == "header.stamp":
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
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Times and values of a ROS 2 signal by :mod:`auvid.logs.cdrfast`, or None (decode all)."""
    channel = next(c for c in scan.channels.values() if c.topic == topic)
    if channel.message_encoding != "cdr" or topic in cache:
        return None
    from auvid.logs.cdrfast import fast_numeric_field

    decode = _decoder(scan, channel, label)
    datas = [m.data for m in msgs]

    def column(path: list[str | int]) -> NDArray[np.float64] | None:
        def value_of(i: int) -> Any:
            try:
                return resolve(decode(datas[i]), path, label)
            except LogError:
                return None

        return fast_numeric_field(datas, value_of)

    if spec.transform == "pitch_from_quaternion":
        q = [column([*tokens, c]) for c in ("x", "y", "z", "w")]
        if any(c is None for c in q):
            return None
        x, y, z, w = (np.asarray(c, dtype=float) for c in q)
        n2 = x * x + y * y + z * z + w * w
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.asarray(np.arcsin(np.clip(2.0 * (w * y - z * x) / n2, -1.0, 1.0)), dtype=float)
    else:
        col = column(tokens)
        if col is None:
            return None
        v = col
    if time_mode == "header.stamp":
        sec, nsec = column(["header", "stamp", "sec"]), column(["header", "stamp", "nanosec"])
        if sec is None or nsec is None:
            return None
        t_ns = sec.astype(np.int64) * 10**9 + nsec.astype(np.int64) - t_ref_ns
    else:
        t_ns = np.array([m.log_time for m in msgs], dtype=np.int64) - t_ref_ns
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


def embedded_config(metadata: dict[str, dict[str, str]]) -> dict[str, Any] | None:
    md = metadata.get(METADATA_NAME)
    if md is None or "config" not in md:
        return None
    try:
        data = json.loads(md["config"])
    except json.JSONDecodeError as e:
        raise LogError(f"the '{METADATA_NAME}' metadata record holds invalid JSON ({e})") from None
    return data if isinstance(data, dict) else None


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
    embedded = embedded_config(indexed) if indexed is not None else None
    cfg = config
    if cfg is None and embedded is not None:
        cfg = parse_log_config(embedded, label)
    scan = scan_mcap(path, keep_topics=None if cfg is None else _topics(cfg))
    notes = _check_damage(path, scan, salvage)
    if indexed is None:  # no summary section: the metadata came with the linear scan
        embedded = embedded_config(scan.metadata)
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
        return RawLog(str(path), "mcap", {}, _sources(scan), notes, None, missing), None, "none"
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
            signals[s] = _signal(scan, s, spec, cfg.signals.time, str(path), t_ref, cache)
        except LogError as e:
            if not partial:
                raise
            missing[s] = str(e)
    raw = RawLog(str(path), "mcap", signals, _sources(scan), notes, embedded, missing)
    return raw, cfg, used


def _sources(scan: McapScan) -> tuple[SourceInfo, ...]:
    out = []
    for topic, count in sorted(scan.counts.items()):
        a, b = scan.first_last.get(topic, (0, 0))
        rate = (count - 1) / ((b - a) * 1e-9) if count > 1 and b > a else None
        out.append(SourceInfo(topic, scan.topic_type(topic), count, rate))
    return tuple(out)


def _topics(cfg: LogConfig) -> set[str]:
    return {spec.topic for spec in cfg.signals.mapped().values()}
