"""An MCAP log read: its config (given, or embedded in the file), one scan keeping the
messages of the configured topics, the four signals from them, and the topics listed.

A truncated or corrupt file is read as far as it is intact: by default that is an error
saying how far it got; with ``salvage`` the intact part is used and the notes say so.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from auvid.config import SIGNALS, LogConfig
from auvid.config.logconfig import LOG_TIME
from auvid.errors import LogError
from auvid.logs.listing import FieldInfo, numeric_fields
from auvid.logs.rawlog import RawLog, RawSignal, SourceInfo
from auvid.logs.readers.base import ReadResult
from auvid.logs.readers.mcap.decode import decoder
from auvid.logs.readers.mcap.embedded import METADATA_NAME, schema_types, try_embedded_config
from auvid.logs.readers.mcap.scan import McapScan, indexed_metadata, scan_mcap
from auvid.logs.readers.mcap.signals import read_signal

__all__ = ["read_mcap"]

# Time modes whose stamps the reader makes seconds itself (the rest are message fields).
SECONDS = (*LOG_TIME, "header.stamp")


def read_mcap(
    path: Path, config: LogConfig | None, salvage: bool = False, partial: bool = False
) -> ReadResult:
    """Read the four signals of ``config`` or, when None, of the embedded config; returns the
    raw log, the config used and which config that was.

    ``partial``: for inspection, a signal that cannot be read is recorded in ``missing``
    instead of raising, and a log with no config at all still lists its topics (the config
    returned is then None).
    """
    from auvid.config import parse_log_config

    label = f"{path} (embedded config)"
    indexed = indexed_metadata(path)
    embedded = try_embedded_config(indexed, path, config is None) if indexed is not None else None
    cfg = config
    if cfg is None and embedded is not None:
        cfg = parse_log_config(embedded, label)
    scan = scan_mcap(path, keep_topics=None if cfg is None else _topics(cfg))
    notes = _check_damage(path, scan, salvage)
    if indexed is None:  # no summary section: the metadata came with the linear scan
        embedded = try_embedded_config(scan.metadata, path, config is None)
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
        raw = RawLog(str(path), "mcap", {}, sources, notes, None, missing, about=scan.header)
        return ReadResult(raw, None, "none")
    if config is None:
        used = f"embedded in {path.name}"
    else:
        used = config.source
        if embedded is not None:
            used += f" (overrides the config embedded in {path.name})"
    signals, missing = _signals(scan, cfg, str(path), partial)
    raw = RawLog(
        str(path),
        "mcap",
        signals,
        _sources(scan, str(path), partial),
        notes,
        embedded,
        missing,
        stamps_in_seconds=cfg.signals.time in SECONDS,
        about=scan.header,
    )
    return ReadResult(raw, cfg, used)


def _signals(
    scan: McapScan, cfg: LogConfig, where: str, partial: bool
) -> tuple[dict[str, RawSignal], dict[str, str]]:
    """The signals ``cfg`` maps, times in s from the log's first message; and, for a partial
    read, why each that could not be read was not."""
    t_ref = min((a for a, _ in scan.first_last.values()), default=0)
    cache: dict[str, list[Any]] = {}
    signals = {}
    missing = {}
    for s, spec in cfg.signals.mapped().items():
        try:
            signals[s] = read_signal(
                scan, s, spec, cfg.signals.time, where, t_ref, cache, cfg.signals.time_scale
            )
        except LogError as e:
            if not partial:
                raise
            missing[s] = str(e)
    return signals, missing


def _check_damage(path: Path, scan: McapScan, salvage: bool) -> tuple[str, ...]:
    """Nothing for an intact file; for a damaged one, the note that says what was used
    (``salvage``), or the LogError that says how far it was read."""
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
    msg = scan.first.get(topic)
    if msg is None:
        return None, False
    channel = scan.channels.get(msg.channel_id)
    if channel is None:
        return None, False
    try:
        obj = decoder(scan, channel, where)(msg.data)
    except Exception:  # any decoder's own failure: listed without fields
        return None, False
    types, root = schema_types(scan, channel)
    fields, cut = numeric_fields(obj, topic, types, root)
    return tuple(fields), cut


def _topics(cfg: LogConfig) -> set[str]:
    return {spec.topic for spec in cfg.signals.mapped().values()}
