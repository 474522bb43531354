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
from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from auvid.errors import LogError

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

MAGIC = b"ULog\x01\x12\x35"
SYNC = b"\x2f\x73\x13\x20\x25\x0c\xbb\x12"
HEADER_BYTES = 16
#: the specification's types: (struct code, bytes, numpy dtype); bool and char as pyulog
#: gives them (int8)
TYPES: dict[str, tuple[str, int, str]] = {
    "int8_t": ("b", 1, "i1"),
    "uint8_t": ("B", 1, "u1"),
    "int16_t": ("h", 2, "<i2"),
    "uint16_t": ("H", 2, "<u2"),
    "int32_t": ("i", 4, "<i4"),
    "uint32_t": ("I", 4, "<u4"),
    "int64_t": ("q", 8, "<i8"),
    "uint64_t": ("Q", 8, "<u8"),
    "float": ("f", 4, "<f4"),
    "double": ("d", 8, "<f8"),
    "bool": ("?", 1, "i1"),
    "char": ("c", 1, "i1"),
}
MAX_FORMAT_DEPTH = 16
MAX_MESSAGE_BYTES = 0xFFFF  # a ULog message's size is a uint16
CORRUPT_SIZE = 10_000  # pyulog takes an unknown message longer than this for damage
WALK_CHUNK_BYTES = 1 << 22

_B, _F, _I, _M, _P, _Q = (ord(c) for c in "BFIMPQ")
_A, _D, _L, _C, _O, _S, _R = (ord(c) for c in "ADLCOSR")
_DATA_START = (_A, _L, _C)  # the definitions end at the first of these
_IN_BULK = (_D, _L, _C, _O, _S)  # the data section's messages checked with numpy


class Unhandled(Exception):
    """What the fast path leaves to pyulog, at byte ``offset``. ``corrupt``: pyulog is
    certain to flag the log as corrupt there."""

    def __init__(self, reason: str, offset: int, corrupt: bool) -> None:
        super().__init__(f"{reason} (at byte {offset})")
        self.reason = reason
        self.offset = offset
        self.corrupt = corrupt


@dataclass(frozen=True)
class MessageFormat:
    """A FORMAT definition: its name and fields as (type, array size, name); an array size
    of 0 is a single value."""

    name: str
    fields: list[tuple[str, int, str]]


@dataclass(frozen=True)
class FieldData:
    """One flattened field of a subscription: its name (``q[0]``, ``esc[2].esc_rpm``) and
    type."""

    field_name: str
    type_str: str


@dataclass(frozen=True)
class LoggedMessage:
    """A LOGGING message (``tag`` None) or a tagged one: level, stamp (us), text."""

    log_level: int
    timestamp: int
    message: str
    tag: int | None = None


@dataclass(frozen=True)
class Dropout:
    """A DROPOUT: its duration (ms) and the stamp (us) of the last data before it."""

    duration: int
    timestamp: int


class Columns(Mapping[str, NDArray[Any]]):
    """A subscription's fields by name, each decoded from the mapped file when first asked
    for (pyulog's ``Data.data``)."""

    def __init__(
        self,
        buf: NDArray[np.uint8],
        starts: NDArray[np.int64],
        layout: dict[str, tuple[int, np.dtype[Any]]],
        cached: dict[str, NDArray[Any]] | None = None,
    ) -> None:
        self._buf = buf
        self._starts = starts  # each message's payload, after its msg_id
        self._layout = layout
        self._cache: dict[str, NDArray[Any]] = dict(cached or {})

    def __getitem__(self, name: str) -> NDArray[Any]:
        got = self._cache.get(name)
        if got is None:
            offset, dtype = self._layout[name]
            got = _gather(self._buf, self._starts + offset, dtype)
            self._cache[name] = got
        return got

    def __contains__(self, name: object) -> bool:
        return name in self._layout

    def __iter__(self) -> Iterator[str]:
        return iter(self._layout)

    def __len__(self) -> int:
        return len(self._layout)

    def first(self, name: str) -> Any:
        """The field's first value (a numpy scalar), decoding no other."""
        offset, dtype = self._layout[name]
        at = int(self._starts[0]) + offset
        return self._buf[at : at + dtype.itemsize].copy().view(dtype)[0]


def _gather(buf: NDArray[np.uint8], at: NDArray[np.int64], dtype: np.dtype[Any]) -> NDArray[Any]:
    """The values of ``dtype`` at byte offsets ``at`` of ``buf``."""
    width = dtype.itemsize
    rows = sliding_window_view(buf, width)[at]  # (n, width) bytes, one copy
    return np.ascontiguousarray(rows).view(dtype).reshape(at.size)


@dataclass
class Dataset:
    """One subscription's messages (pyulog's ``ULog.Data``)."""

    name: str
    multi_id: int
    msg_id: int
    field_data: list[FieldData]
    timestamp_idx: int
    data: Columns


@dataclass
class _Subscription:
    name: str
    multi_id: int
    msg_id: int
    field_data: list[FieldData]
    timestamp_idx: int
    dtype: np.dtype[Any]
    timestamp_offset: int  # bytes before the field named timestamp


@dataclass
class ULogScan:
    """A ULog as pyulog gives it (its attribute names), from the mapped file."""

    file_version: int
    start_timestamp: int
    last_timestamp: int
    compat_flags: list[int]
    incompat_flags: list[int]
    msg_info_dict: dict[str, Any]
    msg_info_dict_types: dict[str, str]
    msg_info_multiple_dict: dict[str, list[list[Any]]]
    initial_parameters: dict[str, Any]
    default_parameters: dict[int, dict[str, Any]]
    changed_parameters: list[tuple[int, str, Any]]
    message_formats: dict[str, MessageFormat]
    data_list: list[Dataset]
    size: int  # bytes in the file
    kept_bytes: int | None  # where a message cut off at the end began (None: ends whole)
    sync_count: int = 0
    file_corruption: bool = False  # never: damage is left to pyulog
    _mm: Any = field(default=None, repr=False)
    _logging: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64), repr=False)
    _tagged: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64), repr=False)
    _dropouts: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64), repr=False)
    _dropout_stamps: list[int] = field(default_factory=list, repr=False)

    def get_default_parameters(self, default_type: int) -> dict[str, Any]:
        """The defaults of one kind (0: system, 1: current setup), as pyulog gives them."""
        return self.default_parameters.get(default_type, {})

    @property
    def logged_messages(self) -> list[LoggedMessage]:
        """The LOGGING messages, in file order."""
        out = []
        for at in self._logging.tolist():
            body = self._body(at)
            level, stamp = struct.unpack("<BQ", body[:9])
            out.append(LoggedMessage(level, stamp, _text(body[9:])))
        return out

    @property
    def logged_messages_tagged(self) -> dict[int, list[LoggedMessage]]:
        """The tagged LOGGING messages by tag, in file order."""
        out: dict[int, list[LoggedMessage]] = {}
        for at in self._tagged.tolist():
            body = self._body(at)
            level, tag, stamp = struct.unpack("<BHQ", body[:11])
            out.setdefault(tag, []).append(LoggedMessage(level, stamp, _text(body[11:]), tag))
        return out

    @property
    def dropouts(self) -> list[Dropout]:
        """The DROPOUT messages, each stamped with the last data before it."""
        return [
            Dropout(struct.unpack("<H", self._body(at))[0], stamp)
            for at, stamp in zip(self._dropouts.tolist(), self._dropout_stamps, strict=True)
        ]

    def _body(self, at: int) -> bytes:
        size = self._mm[at] | (self._mm[at + 1] << 8)
        return bytes(self._mm[at + 3 : at + 3 + size])


# --- the definitions, parsed as pyulog parses them (the same exceptions for the same bytes)


def _text(data: bytes) -> str:
    return str(data, "utf-8", "ignore")


def _parse_format(data: bytes) -> MessageFormat:
    parts = _text(data).split(":")
    name = parts[0]
    fields = [_field_type(t) for t in parts[1].split(";") if len(t) > 0]
    return MessageFormat(name, fields)


def _field_type(text: str) -> tuple[str, int, str]:
    words = text.split(" ")
    type_str, name = words[0], words[1]
    a = type_str.find("[")
    if a == -1:
        return type_str, 0, name
    b = type_str.find("]")
    size = int(type_str[a + 1 : b])
    if size < 0 or size > 0xFFFF:
        raise ValueError(f"invalid array size: {size}")
    return type_str[:a], size, name


def _info(data: bytes) -> tuple[str, str, Any]:
    """An INFO (or PARAMETER) body: (type, key, value)."""
    (key_len,) = struct.unpack("<B", data[0:1])
    words = _text(data[1 : 1 + key_len]).split(" ")
    type_str, key = words[0], words[1]
    rest = data[1 + key_len :]
    value: Any
    if type_str.startswith("char["):
        value = _text(rest)
    elif type_str in TYPES:
        (value,) = struct.unpack("<" + TYPES[type_str][0], rest)
    else:
        value = rest
    return type_str, key, value


@dataclass
class _State:
    """What the messages before the data say, and what the data section adds."""

    formats: dict[str, MessageFormat] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    info_types: dict[str, str] = field(default_factory=dict)
    multiple: dict[str, list[list[Any]]] = field(default_factory=dict)
    multiple_types: dict[str, str] = field(default_factory=dict)
    initial: dict[str, Any] = field(default_factory=dict)
    defaults: dict[int, dict[str, Any]] = field(default_factory=dict)
    compat: list[int] = field(default_factory=lambda: [0] * 8)
    incompat: list[int] = field(default_factory=lambda: [0] * 8)
    appended: list[int] = field(default_factory=list)

    def add_multiple(self, data: bytes) -> None:
        (continued,) = struct.unpack("<B", data[0:1])
        type_str, key, value = _info(data[1:])
        if key in self.multiple:
            if continued:
                self.multiple[key][-1].append(value)
            else:
                self.multiple[key].append([value])
        else:
            self.multiple[key] = [[value]]
            self.multiple_types[key] = type_str

    def add_default(self, data: bytes) -> None:
        (kinds,) = struct.unpack("<B", data[0:1])
        _, key, value = _info(data[1:])
        while kinds:  # each bit a kind of default, keyed as pyulog keys it (the bit's value - 1)
            bit = kinds & (~kinds + 1)
            kinds ^= bit
            self.defaults.setdefault(bit - 1, {})[key] = value


def _flag_bits(path: Path, data: bytes, state: _State) -> None:
    state.compat = list(struct.unpack("<" + "B" * 8, data[0:8]))
    state.incompat = list(struct.unpack("<" + "B" * 8, data[8:16]))
    offsets = list(struct.unpack("<" + "Q" * 3, data[16 : 16 + 3 * 8]))
    while offsets and offsets[-1] == 0:
        offsets.pop()
    state.appended = offsets
    if state.incompat[0] & ~1 or any(state.incompat[1:]):
        raise LogError(
            f"{path}: not a readable ULog file (ULogIncompatibleFlagException: Unknown "
            "incompatible flag set: cannot parse the log)"
        )


def _definitions(path: Path, mm: Any, offs: list[int], state: _State) -> None:
    """The messages before the first ADD_LOGGED_MSG or LOGGING message."""
    for at in offs:
        size = mm[at] | (mm[at + 1] << 8)
        kind = mm[at + 2]
        data = bytes(mm[at + 3 : at + 3 + size])
        try:
            if kind == _I:
                type_str, key, value = _info(data)
                state.info[key] = value
                state.info_types[key] = type_str
            elif kind == _M:
                state.add_multiple(data)
            elif kind == _F:
                fmt = _parse_format(data)
                state.formats[fmt.name] = fmt
            elif kind == _P:
                _, key, value = _info(data)
                state.initial[key] = value
            elif kind == _Q:
                state.add_default(data)
            elif kind == _B:
                _flag_bits(path, data, state)
            elif kind == 0 or size == 0 or size > CORRUPT_SIZE:
                raise Unhandled(f"a message of type {kind} and {size} bytes", at, True)
            # any other type is skipped, as pyulog does in the definitions
        except (IndexError, ValueError, KeyError, OverflowError, struct.error):
            raise Unhandled(f"a {chr(kind)!r} definition that does not parse", at, True) from None


def check_formats(path: Path, formats: Mapping[str, Any]) -> None:
    """Refuse formats that would make a parse unbounded: nested deeper than
    :data:`MAX_FORMAT_DEPTH`, recursive, larger than a message can be (counting each nested
    value as at least one byte, so that arrays of empty types cannot multiply without
    bound), or using a type that is not defined. ``formats``: name -> an object with
    ``fields`` (type, array size, name), pyulog's or :class:`MessageFormat`."""
    sizes: dict[str, int] = {}

    def size(name: str, depth: int) -> int:
        if name in sizes:
            return sizes[name]
        if depth > MAX_FORMAT_DEPTH:
            raise LogError(
                f"{path}: not a usable ULog file: message formats nested deeper than "
                f"{MAX_FORMAT_DEPTH} (or recursive) at {name!r}"
            )
        fmt = formats.get(name)
        if fmt is None:
            raise LogError(f"{path}: not a usable ULog file: format {name!r} is not defined")
        total = 0
        for type_name, array_size, _ in fmt.fields:
            n = max(int(array_size), 1)
            if type_name in TYPES:
                total += n * TYPES[type_name][1]
            else:
                total += n * max(size(type_name, depth + 1), 1)
            if total > MAX_MESSAGE_BYTES:
                raise LogError(
                    f"{path}: not a usable ULog file: format {name!r} would be larger than a "
                    f"ULog message can be ({MAX_MESSAGE_BYTES} bytes)"
                )
        sizes[name] = total
        return total

    for name in formats:
        size(name, 0)


# --- subscriptions ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Layout:
    """A format flattened as pyulog flattens it for a subscription."""

    field_data: list[FieldData]
    timestamp_idx: int
    dtype: np.dtype[Any]
    timestamp_offset: int  # bytes before the field named timestamp


def _layout(name: str, formats: dict[str, MessageFormat]) -> _Layout:
    fields: list[FieldData] = []
    stamp_idx = -1

    def nested(prefix: str, type_name: str) -> None:
        nonlocal stamp_idx
        for type_fmt, array_size, field_name in formats[type_name].fields:
            if type_fmt in TYPES:
                if array_size > 0:
                    fields.extend(
                        FieldData(f"{prefix}{field_name}[{i}]", type_fmt) for i in range(array_size)
                    )
                else:
                    fields.append(FieldData(prefix + field_name, type_fmt))
                if prefix + field_name == "timestamp":
                    stamp_idx = len(fields) - 1
            elif array_size > 0:
                for i in range(array_size):
                    nested(f"{prefix}{field_name}[{i}].", type_fmt)
            else:
                nested(prefix + field_name + ".", type_fmt)

    nested("", name)
    while fields and fields[-1].field_name.startswith("_padding"):
        fields.pop()  # a padding at the end is not logged
    offset = 0
    for f in fields:
        if f.field_name == "timestamp":
            break
        offset += TYPES[f.type_str][1]
    dtype = np.dtype([(f.field_name, TYPES[f.type_str][2]) for f in fields])
    return _Layout(fields, stamp_idx, dtype, offset)


def _subscription(
    data: bytes, formats: dict[str, MessageFormat], layouts: dict[str, _Layout]
) -> _Subscription:
    """An ADD_LOGGED_MSG body: its format flattened as pyulog flattens it (once per format,
    however many subscriptions share it)."""
    (multi_id,) = struct.unpack("<B", data[0:1])
    (msg_id,) = struct.unpack("<H", data[1:3])
    name = _text(data[3:])
    if name not in layouts:
        layouts[name] = _layout(name, formats)
    lay = layouts[name]
    return _Subscription(
        name, multi_id, msg_id, lay.field_data, lay.timestamp_idx, lay.dtype, lay.timestamp_offset
    )


def _has_stamp(sub: _Subscription) -> bool:
    return any(f.field_name == "timestamp" and f.type_str == "uint64_t" for f in sub.field_data)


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
    return _gather(buf, at, np.dtype("<u2")).astype(np.int64)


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


def scan_ulog(path: Path, topics: Collection[str] | None = None) -> ULogScan:
    """The ULog at ``path`` (module docstring): only the subscriptions named in ``topics``
    (all when None), as pyulog's message filter keeps them.

    Raises :class:`Unhandled` for what it leaves to pyulog, and a LogError naming the file
    for what pyulog refuses too (no ULog header, an unknown incompatible flag, formats that
    nest without bound or outgrow a message)."""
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
    buf = np.frombuffer(mm, dtype=np.uint8)
    offs, end = _walk(mm, HEADER_BYTES, n)
    kept_bytes = end if end < n else None
    types = buf[offs + 2]
    sizes = _u16(buf, offs)
    starts = np.flatnonzero(np.isin(types, _DATA_START))
    first = int(starts[0]) if starts.size else int(offs.size)
    if first == offs.size and kept_bytes is not None:
        raise Unhandled("the log ends inside its definitions", end, n - end < 3)

    state = _State()
    _definitions(path, mm, offs[:first].tolist(), state)
    check_formats(path, state.formats)
    # data appended: pyulog reads up to the first appended offset, then from there
    appended_at = state.appended[0] if state.incompat[0] & 1 and state.appended else None

    # the data section: the few messages parsed in order, the bulk checked with numpy
    earliest = _Earliest()
    wanted = None if topics is None else set(topics)
    subscribed: dict[int, tuple[int, _Subscription | None]] = {}  # msg_id -> (index, kept)
    named: set[tuple[str, int]] = set()
    layouts: dict[str, _Layout] = {}
    changes: list[tuple[int, str, Any]] = []  # (message index, name, value)
    rest = np.flatnonzero(~np.isin(types[first:], _IN_BULK)) + first
    for i in rest.tolist():
        at = int(offs[i])
        kind = int(types[i])
        size = int(sizes[i])
        data = mm[at + 3 : at + 3 + size]
        try:
            if kind == _I:
                type_str, key, value = _info(data)
                state.info[key] = value
                state.info_types[key] = type_str
            elif kind == _M:
                state.add_multiple(data)
            elif kind == _P:
                _, key, value = _info(data)
                changes.append((i, key, value))
            elif kind == _Q:
                state.add_default(data)
            elif kind == _A:
                sub = _subscription(data, state.formats, layouts)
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

    # LOGGING, tagged LOGGING and DROPOUT: sized as their types need
    idx_l = np.flatnonzero(types[first:] == _L) + first
    idx_c = np.flatnonzero(types[first:] == _C) + first
    idx_o = np.flatnonzero(types[first:] == _O) + first
    # (pyulog stops reading the log at one too short for its type)
    earliest.first_of(sizes[idx_l] < 9, idx_l, offs, "a LOGGING message too short", False)
    earliest.first_of(sizes[idx_c] < 11, idx_c, offs, "a tagged LOGGING message too short", False)
    earliest.first_of(sizes[idx_o] != 2, idx_o, offs, "a DROPOUT message of another size", False)
    idx_s = np.flatnonzero(types[first:] == _S)

    # DATA: indexed by msg_id
    idx_d = np.flatnonzero(types[first:] == _D) + first
    dsize = sizes[idx_d]
    earliest.first_of(dsize < 2, idx_d, offs, "a DATA message without its msg_id", False)
    ok = dsize >= 2
    ids = np.where(ok, _u16(buf, np.where(ok, offs[idx_d] + 3, 0)), 0)
    since = np.full(0x10000, np.iinfo(np.int64).max, dtype=np.int64)
    kept = np.zeros(0x10000, dtype=bool)
    itemsize = np.zeros(0x10000, dtype=np.int64)
    stamp_off = np.zeros(0x10000, dtype=np.int64)
    subs: dict[int, _Subscription] = {}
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
        if not _has_stamp(sub):
            earliest.first_of(
                mine & (ids == msg_id),
                idx_d,
                offs,
                f"subscription {sub.name!r} without a uint64_t timestamp",
                False,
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
    stamps = _gather(buf, body + stamp_off[kid], np.dtype("<u8"))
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
