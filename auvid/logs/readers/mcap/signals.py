"""A signal from an MCAP log's messages: each message's field and its time, from the log
time, the message header's stamp or a field of the message.

ROS 2 (CDR) topics whose messages share one layout are read by the fast path of
:mod:`auvid.logs.readers.mcap.cdrfast` (numpy on the raw bytes, checked against the full
decoder); anything else is decoded message by message. Both give the same values.
"""

from __future__ import annotations

import difflib
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.config import SignalSpec
from auvid.config.logconfig import LOG_TIME
from auvid.errors import LogError
from auvid.logs.fields import parse_path, pitch_from_quaternion, resolve, to_float
from auvid.logs.rawlog import RawSignal
from auvid.logs.readers.mcap.decode import decode_one, decoded, decoder
from auvid.logs.readers.mcap.scan import McapScan

__all__ = ["read_signal", "MAX_STAMP_S"]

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


def read_signal(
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
    objs = decoded(scan, topic, where, cache)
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
    """Times and values of a ROS 2 signal by the fast path (:mod:`.cdrfast`), or None: then
    every message is decoded."""
    channel = scan.channels[msgs[0].channel_id]
    if channel.message_encoding != "cdr" or topic in cache:
        return None
    if any(m.channel_id != channel.id for m in msgs):
        return None  # several channels, maybe several layouts: decode each message
    from auvid.logs.readers.mcap.cdrfast import cdr_rows, fast_numeric_field

    decode = decoder(scan, channel, label)
    datas = [m.data for m in msgs]
    rows = cdr_rows(datas)  # once for all the fields read (a quaternion's four)
    if rows is None:
        return None

    def column(path: list[str | int]) -> NDArray[np.float64] | None:
        def value_of(i: int) -> Any:
            obj = decode_one(decode, datas[i], label, topic, i)
            try:
                return resolve(obj, path, label)
            except LogError:
                return None

        return fast_numeric_field(datas, value_of, rows)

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
