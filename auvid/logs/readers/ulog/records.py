"""What a ULog scan gives (pyulog's attribute names, :mod:`.scan`), and the specification's
constants: the message types, the field types and the limits auvid reads within."""

from __future__ import annotations

import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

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

TYPE_B, TYPE_F, TYPE_I, TYPE_M, TYPE_P, TYPE_Q = (ord(c) for c in "BFIMPQ")
TYPE_A, TYPE_D, TYPE_L, TYPE_C, TYPE_O, TYPE_S, TYPE_R = (ord(c) for c in "ADLCOSR")
DATA_START = (TYPE_A, TYPE_L, TYPE_C)  # the definitions end at the first of these
IN_BULK = (TYPE_D, TYPE_L, TYPE_C, TYPE_O, TYPE_S)  # the data section's messages checked with numpy


def utf8(data: bytes) -> str:
    """A ULog string as pyulog decodes it."""
    return str(data, "utf-8", "ignore")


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
            got = gather(self._buf, self._starts + offset, dtype)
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


def gather(buf: NDArray[np.uint8], at: NDArray[np.int64], dtype: np.dtype[Any]) -> NDArray[Any]:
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
class Subscription:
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
            out.append(LoggedMessage(level, stamp, utf8(body[9:])))
        return out

    @property
    def logged_messages_tagged(self) -> dict[int, list[LoggedMessage]]:
        """The tagged LOGGING messages by tag, in file order."""
        out: dict[int, list[LoggedMessage]] = {}
        for at in self._tagged.tolist():
            body = self._body(at)
            level, tag, stamp = struct.unpack("<BHQ", body[:11])
            out.setdefault(tag, []).append(LoggedMessage(level, stamp, utf8(body[11:]), tag))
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
