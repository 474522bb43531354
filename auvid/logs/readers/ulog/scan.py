"""A ULog read by its published specification (PX4's "ULog File Format"), with numpy.

The file is mapped, not read: one walk over the 3-byte message headers (``uint16 msg_size,
uint8 msg_type``) gives every message's offset; the definitions section (``B`` flag bits,
``F`` FORMAT, ``I`` INFO, ``M`` INFO_MULTIPLE, ``P`` PARAMETER, ``Q`` PARAMETER_DEFAULT)
and the few other messages of the data section (``A`` ADD_LOGGED_MSG, ``P`` changed
parameters, ``I``, ``M``, ``Q``) are parsed one by one, and the DATA messages (``D``, the
bulk of a log) are indexed by msg_id with numpy and never touched in Python. A field is
decoded only when it is asked for, from the fixed-size payloads at the offset its FORMAT
gives (nested types flattened as ``outer.inner``, arrays as ``name[i]``, a ``_padding``
field at the end not logged, as the specification says). ``L`` LOGGING, ``C`` tagged
LOGGING, ``O`` DROPOUT, ``S`` SYNC and ``R`` REMOVE_LOGGED_MSG are checked in bulk and
parsed only when asked for. A one-hour log (200 MB, 4 million messages) is indexed in
about 2 s.

pyulog is the reference, and the result has its attribute names (``data_list``,
``msg_info_dict``, ``initial_parameters``, ``changed_parameters``, ``start_timestamp``,
``last_timestamp``, ...): on every log this path reads, values, dtypes, stamps, parameters,
info and logged messages are pyulog's exactly, its conventions included (a message
filter narrows ``last_timestamp`` and the stamps of changed parameters to the subscriptions
kept; a subscription's data holds its inner ``_padding`` fields).

What this path does not read, it leaves to pyulog, by raising :class:`Unhandled` at the
first such message (the reader then parses the file with pyulog, bounded in memory and
time):

- damage: a message of unknown type whose header cannot be one (type 0, size 0 or over
  10000 bytes), a DATA message of an id not subscribed, or of a size its format does not
  give, a definition that does not parse, a SYNC marker inside a message of unknown type.
  pyulog is certain to flag these as corruption (``Unhandled.corrupt``): without
  ``--salvage`` the log is refused as it is, and with it pyulog's byte-by-byte
  resynchronisation reads what it can;
- a log with appended data (flag bits: incompat bit 0 with appended offsets), read by
  pyulog in two passes;
- what pyulog reads in a way of its own: a subscription added twice for one msg_id, or
  twice under one name and instance; a kept subscription without a ``uint64_t timestamp``
  field; a record too short for its type (pyulog stops reading the log there); a log cut
  off inside its definitions.
"""

from __future__ import annotations

import mmap
import os
import struct
from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.errors import LogError
from auvid.logs.readers.ulog.formats import (
    DefinitionState,
    Layout,
    check_formats,
    has_stamp,
    parse_info,
    parse_subscription,
    read_definitions,
)
from auvid.logs.readers.ulog.records import (
    CORRUPT_SIZE,
    DATA_START,
    HEADER_BYTES,
    IN_BULK,
    MAGIC,
    MAX_FORMAT_DEPTH,
    MAX_MESSAGE_BYTES,
    SYNC,
    TYPE_A,
    TYPE_C,
    TYPE_D,
    TYPE_I,
    TYPE_L,
    TYPE_M,
    TYPE_O,
    TYPE_P,
    TYPE_Q,
    TYPE_S,
    TYPES,
    WALK_CHUNK_BYTES,
    Columns,
    Dataset,
    Dropout,
    FieldData,
    LoggedMessage,
    MessageFormat,
    Subscription,
    ULogScan,
    Unhandled,
    gather,
)

__all__ = [
    "scan_ulog",
    "check_formats",
    "ULogScan",
    "Dataset",
    "Columns",
    "FieldData",
    "MessageFormat",
    "LoggedMessage",
    "Dropout",
    "Unhandled",
    "TYPES",
    "MAGIC",
    "SYNC",
    "MAX_FORMAT_DEPTH",
    "MAX_MESSAGE_BYTES",
]

# --- the walk --------------------------------------------------------------------------------


def _walk(mm: Any, start: int, n: int) -> tuple[NDArray[np.int64], int]:
    """Every whole message's offset from ``start``, and where the walk ended (``n`` when
    the last message ends the file). The one loop in Python over every message: a list
    append per message (the cheapest store Python has), made an array every few MB."""
    parts = []
    offs: list[int] = []
    append = offs.append
    pos = start
    end = n - 3
    while pos <= end:
        stop = min(end, pos + WALK_CHUNK_BYTES)
        while pos <= stop:
            append(pos)
            pos += 3 + (mm[pos] | (mm[pos + 1] << 8))
        parts.append(np.array(offs, dtype=np.int64))
        offs.clear()
    out = np.concatenate(parts) if parts else np.zeros(0, np.int64)
    if pos > n:  # the last message is cut off: the log is whole up to where it began
        pos = int(out[-1])
        out = out[:-1]
    return out, pos


def _u16(buf: NDArray[np.uint8], at: NDArray[np.int64]) -> NDArray[np.int64]:
    return gather(buf, at, np.dtype("<u2")).astype(np.int64)


class _Earliest:
    """The first message, in file order, that the fast path leaves to pyulog."""

    def __init__(self) -> None:
        self.index = np.iinfo(np.int64).max
        self.what: tuple[str, int, bool] | None = None

    def add(self, index: int, reason: str, offset: int, corrupt: bool) -> None:
        if index < self.index:
            self.index = index
            self.what = (reason, offset, corrupt)

    def first_of(
        self,
        bad: NDArray[np.bool_],
        idx: NDArray[np.int64],
        offs: NDArray[np.int64],
        reason: str,
        corrupt: bool,
    ) -> None:
        """The first of the messages ``idx`` where ``bad``."""
        hit = np.flatnonzero(bad)
        if hit.size:
            i = int(idx[hit[0]])
            self.add(i, reason, int(offs[i]), corrupt)

    def raise_if_any(self) -> None:
        if self.what is not None:
            raise Unhandled(*self.what)


def _mapped(path: Path) -> tuple[mmap.mmap, int, int, int]:
    """The file mapped, its size, ULog version and start (us), refused as pyulog refuses a
    file without a ULog header."""
    with path.open("rb") as f:
        n = os.fstat(f.fileno()).st_size
        if n < HEADER_BYTES:
            raise LogError(
                f"{path}: not a readable ULog file (ULogException: Invalid file format "
                "(Header too short))"
            )
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    head = mm[:HEADER_BYTES]
    if head[:7] != MAGIC:
        raise LogError(
            f"{path}: not a readable ULog file (ULogException: Invalid file format (Failed to "
            "parse header))"
        )
    version = head[7]
    (start_us,) = struct.unpack("<Q", head[8:16])
    return mm, n, version, start_us


def _section(
    mm: mmap.mmap,
    types: NDArray[Any],
    sizes: NDArray[np.int64],
    offs: NDArray[np.int64],
    first: int,
    state: DefinitionState,
    earliest: _Earliest,
    wanted: set[str] | None,
) -> tuple[dict[int, tuple[int, Subscription | None]], list[tuple[int, str, Any]]]:
    """The data section's few messages other than the bulk, parsed in order: INFO,
    INFO_MULTIPLE, PARAMETER changes, defaults and subscriptions (msg_id -> (message index,
    the subscription if kept)); what pyulog reads its own way, or as damage, noted in
    ``earliest``."""
    subscribed: dict[int, tuple[int, Subscription | None]] = {}  # msg_id -> (index, kept)
    named: set[tuple[str, int]] = set()
    layouts: dict[str, Layout] = {}
    changes: list[tuple[int, str, Any]] = []  # (message index, name, value)
    rest = np.flatnonzero(~np.isin(types[first:], IN_BULK)) + first
    for i in rest.tolist():
        at = int(offs[i])
        kind = int(types[i])
        size = int(sizes[i])
        data = mm[at + 3 : at + 3 + size]
        try:
            if kind == TYPE_I:
                type_str, key, value = parse_info(data)
                state.info[key] = value
                state.info_types[key] = type_str
            elif kind == TYPE_M:
                state.add_multiple(data)
            elif kind == TYPE_P:
                _, key, value = parse_info(data)
                changes.append((i, key, value))
            elif kind == TYPE_Q:
                state.add_default(data)
            elif kind == TYPE_A:
                sub = parse_subscription(data, state.formats, layouts)
                if sub.msg_id in subscribed or (sub.name, sub.multi_id) in named:
                    earliest.add(i, "a subscription added twice", at, False)
                    break
                keep = wanted is None or sub.name in wanted
                subscribed[sub.msg_id] = (i, sub if keep else None)
                if keep:
                    named.add((sub.name, sub.multi_id))
            elif kind == 0 or size == 0 or size > CORRUPT_SIZE:
                earliest.add(i, f"a message of type {kind} and {size} bytes", at, True)
                break
            elif size >= len(SYNC) and mm.find(SYNC, at + 3, at + 3 + size) >= 0:
                earliest.add(i, "a sync marker inside an unknown message", at, True)
                break
            # R (REMOVE_LOGGED_MSG) and other types pyulog does not read: skipped
        except (IndexError, ValueError, KeyError, OverflowError):
            earliest.add(i, f"a {chr(kind)!r} message that does not parse", at, True)
            break
        except struct.error:  # pyulog stops reading the log at such a record
            earliest.add(i, f"a {chr(kind)!r} message too short for its type", at, False)
            break

    return subscribed, changes


def _data_index(
    buf: NDArray[np.uint8],
    offs: NDArray[np.int64],
    sizes: NDArray[np.int64],
    types: NDArray[Any],
    first: int,
    subscribed: dict[int, tuple[int, Subscription | None]],
    earliest: _Earliest,
) -> tuple[
    NDArray[np.int64],
    NDArray[np.int64],
    NDArray[np.bool_],
    dict[int, Subscription],
    NDArray[np.int64],
]:
    """The DATA messages (their indices, msg_ids and whether each is of a kept
    subscription), the kept subscriptions by msg_id and each msg_id's stamp offset; DATA
    of no subscription, of the wrong size or without a stamp noted in ``earliest``."""
    idx_d = np.flatnonzero(types[first:] == TYPE_D) + first
    dsize = sizes[idx_d]
    earliest.first_of(dsize < 2, idx_d, offs, "a DATA message without its msg_id", False)
    ok = dsize >= 2
    ids = np.where(ok, _u16(buf, np.where(ok, offs[idx_d] + 3, 0)), 0)
    since = np.full(0x10000, np.iinfo(np.int64).max, dtype=np.int64)
    kept = np.zeros(0x10000, dtype=bool)
    itemsize = np.zeros(0x10000, dtype=np.int64)
    stamp_off = np.zeros(0x10000, dtype=np.int64)
    subs: dict[int, Subscription] = {}
    for msg_id, (i, keep_sub) in subscribed.items():
        since[msg_id] = i
        if keep_sub is not None:
            kept[msg_id] = True
            itemsize[msg_id] = keep_sub.dtype.itemsize
            stamp_off[msg_id] = keep_sub.timestamp_offset
            subs[msg_id] = keep_sub
    orphan = ok & (since[ids] > idx_d)
    earliest.first_of(orphan, idx_d, offs, "a DATA message of no subscription", True)
    mine = ok & kept[ids]
    wrong = mine & (dsize - 2 != itemsize[ids])
    earliest.first_of(wrong, idx_d, offs, "a DATA message of a size its format does not give", True)
    for msg_id, sub in subs.items():
        if not has_stamp(sub):
            earliest.first_of(
                mine & (ids == msg_id),
                idx_d,
                offs,
                f"subscription {sub.name!r} without a uint64_t timestamp",
                False,
            )
    return idx_d, ids, mine, subs, stamp_off


def _datasets(
    buf: NDArray[np.uint8],
    kid: NDArray[np.int64],
    body: NDArray[np.int64],
    stamps: NDArray[Any],
    subs: dict[int, Subscription],
) -> list[Dataset]:
    """Each kept subscription's DATA as a Dataset, its columns decoded when asked for,
    in pyulog's order (by name, then instance)."""
    data_list = []
    order = np.argsort(kid.astype(np.uint16), kind="stable")  # a radix sort
    bounds = np.flatnonzero(np.diff(kid[order])) + 1
    for group in np.split(order, bounds) if order.size else []:
        msg_id = int(kid[group[0]])
        sub = subs[msg_id]
        layout = {name: (int(f[1]), f[0]) for name, f in (sub.dtype.fields or {}).items()}
        cached = {"timestamp": stamps[group]} if "timestamp" in layout else None
        cols = Columns(buf, body[group], layout, cached)
        data_list.append(
            Dataset(sub.name, sub.multi_id, msg_id, sub.field_data, sub.timestamp_idx, cols)
        )
    data_list.sort(key=lambda d: (d.name, d.multi_id))
    return data_list


def scan_ulog(path: Path, topics: Collection[str] | None = None) -> ULogScan:
    """The ULog at ``path`` (module docstring): only the subscriptions named in ``topics``
    (all when None), as pyulog's message filter keeps them.

    Raises :class:`Unhandled` for what it leaves to pyulog, and a LogError naming the file
    for what pyulog refuses too (no ULog header, an unknown incompatible flag, formats that
    nest without bound or outgrow a message)."""
    mm, n, version, start_us = _mapped(path)
    buf = np.frombuffer(mm, dtype=np.uint8)
    offs, end = _walk(mm, HEADER_BYTES, n)
    kept_bytes = end if end < n else None
    types = buf[offs + 2]
    sizes = _u16(buf, offs)
    starts = np.flatnonzero(np.isin(types, DATA_START))
    first = int(starts[0]) if starts.size else int(offs.size)
    if first == offs.size and kept_bytes is not None:
        raise Unhandled("the log ends inside its definitions", end, n - end < 3)

    state = DefinitionState()
    read_definitions(path, mm, offs[:first].tolist(), state)
    check_formats(path, state.formats)
    # data appended: pyulog reads up to the first appended offset, then from there
    appended_at = state.appended[0] if state.incompat[0] & 1 and state.appended else None

    # the data section: the few messages parsed in order, the bulk checked with numpy
    earliest = _Earliest()
    wanted = None if topics is None else set(topics)
    subscribed, changes = _section(mm, types, sizes, offs, first, state, earliest, wanted)

    # LOGGING, tagged LOGGING and DROPOUT: sized as their types need
    idx_l = np.flatnonzero(types[first:] == TYPE_L) + first
    idx_c = np.flatnonzero(types[first:] == TYPE_C) + first
    idx_o = np.flatnonzero(types[first:] == TYPE_O) + first
    # (pyulog stops reading the log at one too short for its type)
    earliest.first_of(sizes[idx_l] < 9, idx_l, offs, "a LOGGING message too short", False)
    earliest.first_of(sizes[idx_c] < 11, idx_c, offs, "a tagged LOGGING message too short", False)
    earliest.first_of(sizes[idx_o] != 2, idx_o, offs, "a DROPOUT message of another size", False)
    idx_s = np.flatnonzero(types[first:] == TYPE_S)

    # DATA: indexed by msg_id
    idx_d, ids, mine, subs, stamp_off = _data_index(
        buf, offs, sizes, types, first, subscribed, earliest
    )
    if appended_at is not None:
        what = earliest.what
        i = earliest.index
        if what is None or not what[2] or int(offs[i]) + 3 + int(sizes[i]) > appended_at:
            raise Unhandled("the log has data appended", HEADER_BYTES, False)
    earliest.raise_if_any()  # (damage before the appended data: pyulog finds it too)

    # the stamps: each kept DATA message's, and the latest before each message
    kd = idx_d[mine]
    kid = ids[mine]
    body = offs[kd] + 5
    stamps = gather(buf, body + stamp_off[kid], np.dtype("<u8"))
    latest = np.maximum.accumulate(stamps) if stamps.size else stamps

    def latest_before(i: NDArray[np.int64]) -> list[int]:
        """pyulog's last timestamp when it reads messages ``i``: the latest stamp of the
        kept DATA before each, or the log's start."""
        if not latest.size:
            return [start_us] * int(i.size)
        j = np.searchsorted(kd, i) - 1
        got = np.where(j >= 0, latest[np.maximum(j, 0)], 0)
        return [max(int(v), start_us) for v in got.tolist()]

    last_us = max(int(latest[-1]), start_us) if latest.size else start_us
    at_change = latest_before(np.asarray([c[0] for c in changes], dtype=np.int64))
    changed = [(t, key, value) for t, (_, key, value) in zip(at_change, changes, strict=True)]
    data_list = _datasets(buf, kid, body, stamps, subs)
    return ULogScan(
        file_version=version,
        start_timestamp=start_us,
        last_timestamp=last_us,
        compat_flags=state.compat,
        incompat_flags=state.incompat,
        msg_info_dict=state.info,
        msg_info_dict_types=state.info_types,
        msg_info_multiple_dict=state.multiple,
        initial_parameters=state.initial,
        default_parameters=state.defaults,
        changed_parameters=changed,
        message_formats=state.formats,
        data_list=data_list,
        size=n,
        kept_bytes=kept_bytes,
        sync_count=int(idx_s.size),
        _mm=mm,
        _logging=offs[idx_l],
        _tagged=offs[idx_c],
        _dropouts=offs[idx_o],
        _dropout_stamps=latest_before(idx_o),
    )
