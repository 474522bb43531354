"""The packets of a MAVLink telemetry log, framed and decoded with numpy.

A .tlog is records of an 8-byte big-endian time (microseconds since 1970) and a MAVLink
packet: MAVLink 1 (``\\xfe``, a 6-byte header, the payload, a 2-byte checksum) or MAVLink 2
(``\\xfd``, a 10-byte header, the payload, the checksum and, when its incompat flags say it is
signed, a 13-byte signature). The records are framed as pymavlink's ``mavmmaplog`` indexes
them (``init_arrays``): a record whose marker is neither is resynchronised at the next
``\\xfe`` or ``\\xfd`` (found by a regex, not byte by byte), and a packet of an id the dialect
does not know is stepped over uncounted.

Every packet's X.25 (MCRF4XX) checksum, over its header after the marker, its payload as
sent and its type's ``crc_extra``, is checked in numpy across all packets at once (a loop
over byte positions); a packet that fails it, or whose MAVLink 2 incompat flags are not
ones pymavlink accepts, is counted as ``BAD_DATA``, as pymavlink's parser counts it. The
other packets are counted by type, and those of the wanted types decoded into columns: the
payloads (a MAVLink 2 payload's trailing zeros, trimmed when it was sent, padded back) as a
matrix viewed with a structured dtype built from the dialect's own message classes
(ardupilotmega's ``native_format``, ``ordered_fieldnames``, ``array_lengths``), so each
field comes out as pymavlink decodes it: numbers in their wire type, arrays as 2-D columns,
char arrays as text up to the first NUL.

Everything is O(the file's size): nothing is allocated from a length the file claims.
"""

from __future__ import annotations

import re
from array import array
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.logs.readers.common import STRUCT_NUMPY

__all__ = ["Messages", "Scan", "scan_tlog", "scan_bytes", "frame", "checksums", "dialect"]

MARKER_V1, MARKER_V2 = 0xFE, 0xFD
HEADER_V1, HEADER_V2 = 6, 10  # from the marker to the payload
SIGNATURE = 13  # a signed MAVLink 2 packet's trailer
IFLAG_SIGNED = 0x01
_MARKERS = re.compile(rb"[\xfd\xfe]")


def _crc_table() -> NDArray[np.uint16]:
    """MCRF4XX (X.25) by table: ``crc = (crc >> 8) ^ T[(crc ^ byte) & 0xff]`` is pymavlink's
    ``x25crc.accumulate`` for one byte."""
    x = np.arange(256, dtype=np.uint32)
    t = (x ^ (x << 4)) & 0xFF
    return ((t << 8) ^ (t << 3) ^ (t >> 4)).astype(np.uint16)


_CRC = _crc_table()


@dataclass(frozen=True)
class MessageType:
    """One message type of the dialect: its name, ``crc_extra``, the payload's size and the
    structured dtype of its wire layout, and its fields in the order pymavlink lists them
    (each a number, an array of ``length`` numbers, or text)."""

    msgid: int
    name: str
    crc_extra: int
    size: int
    dtype: np.dtype[Any]
    fieldnames: tuple[str, ...]
    text: frozenset[str]


@dataclass(frozen=True)
class Dialect:
    """The dialect's message types by id, the ids of its names, and a table of every
    ``crc_extra`` (-1 for an id it does not define) for the ids it uses."""

    types: dict[int, MessageType]
    ids: dict[str, int]
    crc_extra: dict[int, int]


def _message_type(cls: Any) -> MessageType:
    fmt = bytes(cls.native_format).decode("ascii")[1:]  # one character a field, after "<"
    names: list[str] = []
    formats: list[Any] = []
    text: set[str] = set()
    for name, ch, n in zip(cls.ordered_fieldnames, fmt, cls.array_lengths, strict=True):
        names.append(name)
        if ch == "c":
            formats.append(f"S{max(int(n), 1)}")
            text.add(name)
        else:
            formats.append((STRUCT_NUMPY[ch], (int(n),)) if n else STRUCT_NUMPY[ch])
    dtype = np.dtype({"names": names, "formats": formats})
    if dtype.itemsize != cls.unpacker.size:  # the dialect's layout, as its unpacker reads it
        raise RuntimeError(f"{cls.msgname}: {dtype.itemsize} bytes, not {cls.unpacker.size}")
    return MessageType(
        int(cls.id),
        str(cls.msgname),
        int(cls.crc_extra),
        int(cls.unpacker.size),
        dtype,
        tuple(cls.fieldnames),
        frozenset(text),
    )


@cache
def dialect() -> Dialect:
    """ardupilotmega (MAVLink 2, which reads MAVLink 1 packets too), from pymavlink's own
    generated module: the message types auvid can decode and their checksum seeds."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    types = {int(k): _message_type(c) for k, c in mavlink.mavlink_map.items()}
    return Dialect(
        types,
        {t.name: k for k, t in types.items()},
        {k: t.crc_extra for k, t in types.items()},
    )


@dataclass(frozen=True)
class Messages:
    """The decoded packets of one type, in file order: each record's time (us since 1970),
    each packet's source (system, component), and each field's column (a number's in its
    wire type, an array's 2-D, text as str objects); ``at``: where each record starts in
    the file (the order the link delivered them in, across types)."""

    name: str
    t_us: NDArray[np.uint64]
    system: NDArray[np.uint8]
    component: NDArray[np.uint8]
    fields: dict[str, NDArray[Any]]
    fieldnames: tuple[str, ...] = ()
    at: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))

    def __len__(self) -> int:
        return int(self.t_us.size)

    def take(self, keep: NDArray[Any]) -> Messages:
        """The messages ``keep`` (a mask or indices) selects."""
        return Messages(
            self.name,
            self.t_us[keep],
            self.system[keep],
            self.component[keep],
            {k: v[keep] for k, v in self.fields.items()},
            self.fieldnames,
            self.at[keep] if self.at.size == self.t_us.size else self.at,
        )

    def from_source(self, src: tuple[int, int]) -> Messages:
        """The messages the source (system, component) sent."""
        return self.take((self.system == src[0]) & (self.component == src[1]))

    def source(self, i: int) -> tuple[int, int]:
        return int(self.system[i]), int(self.component[i])

    def row(self, i: int) -> dict[str, Any]:
        """Message ``i`` as pymavlink's ``to_dict`` gives its fields: Python numbers, lists
        for arrays, str for text."""
        return {k: _python(self.fields[k][i]) for k in self.fieldnames}


def _python(v: Any) -> Any:
    return v.tolist() if isinstance(v, np.ndarray | np.generic) else v


@dataclass(frozen=True)
class Scan:
    """A telemetry log read: the wanted types' messages, every type's count (``BAD_DATA``:
    the packets that failed their checksum), where the last whole record ends, and the bytes
    before it that belong to no record (resynchronised over)."""

    messages: dict[str, Messages]
    counts: dict[str, int]
    end: int
    bad: int
    skipped: int


def frame(data: bytes) -> NDArray[np.int64]:
    """The offsets of the records, as ``mavmmaplog.init_arrays`` steps through them: a
    record's marker is 8 bytes in, its length follows from its header, and an unrecognised
    marker moves on to the next ``\\xfe``/``\\xfd``. One cheap step a record (a 10 MB file
    holds at most 625 000), none a byte. The last may run past the end of the file."""
    n = len(data)
    starts = array("q")
    add = starts.append
    find = _MARKERS.search
    ofs = 0
    while ofs + 14 < n:
        marker = data[ofs + 8]
        if marker == MARKER_V1:
            add(ofs)
            ofs += data[ofs + 9] + 8 + HEADER_V1 + 2
        elif marker == MARKER_V2:
            if ofs + 18 > n:
                break
            add(ofs)
            signed = SIGNATURE if data[ofs + 10] & IFLAG_SIGNED else 0
            ofs += data[ofs + 9] + 8 + HEADER_V2 + 2 + signed
        else:
            hit = find(data, ofs + 9)
            if hit is None:
                break
            ofs = hit.start() - 8
    return np.frombuffer(starts, dtype=np.int64) if starts else np.zeros(0, np.int64)


def checksums(
    data: NDArray[np.uint8], first: NDArray[np.int64], length: NDArray[np.int64], extra: Any
) -> NDArray[np.uint16]:
    """The X.25 checksum of each packet: ``length[i]`` bytes of ``data`` from ``first[i]``,
    then the byte ``extra[i]``. One numpy step per byte position, across every packet at
    least that long (sorted longest first, they are a prefix)."""
    n = int(first.size)
    crc = np.full(n, 0xFFFF, dtype=np.uint16)
    if not n:
        return crc
    order = np.argsort(-length, kind="stable")
    f, ln = first[order], length[order]
    e = np.asarray(extra, dtype=np.uint8)[order]
    c = crc.copy()
    active = np.searchsorted(-ln, -np.arange(int(ln[0]) + 1), side="right")  # ln >= j
    last = data.size - 1
    for j, k in enumerate(active.tolist()):
        b = np.where(j < ln[:k], data[np.minimum(f[:k] + j, last)], e[:k])
        c[:k] = (c[:k] >> 8) ^ _CRC[(c[:k] ^ b) & 0xFF]
    crc[order] = c
    return crc


def _gather(data: NDArray[np.uint8], at: NDArray[np.int64], width: int) -> NDArray[np.uint8]:
    """``width`` bytes from each offset ``at`` (within the data), a row each."""
    out = np.empty((at.size, width), dtype=np.uint8)
    for j in range(width):
        out[:, j] = data[at + j]
    return out


def _payloads(
    data: NDArray[np.uint8], at: NDArray[np.int64], sent: NDArray[np.int64], size: int
) -> NDArray[np.uint8]:
    """The payloads as a matrix of ``size`` columns: ``sent[i]`` bytes from ``at[i]``, the
    rest zeros (MAVLink 2 trims a payload's trailing zeros; a longer one is cut, as pymavlink
    cuts it). A loop over columns: its memory is the matrix's."""
    out = np.zeros((at.size, size), dtype=np.uint8)
    last = data.size - 1
    for j in range(size):
        has = sent > j
        out[:, j] = np.where(has, data[np.minimum(at + j, last)], 0)
    return out


def _text(column: NDArray[Any]) -> NDArray[Any]:
    """char arrays as pymavlink gives them: up to the first NUL, ASCII (other bytes
    replaced)."""
    out = np.empty(column.shape, dtype=object)
    out[...] = [b.split(b"\0", 1)[0].decode("ascii", errors="replace") for b in column.tolist()]
    return out


def _decode(
    kind: MessageType,
    data: NDArray[np.uint8],
    start: NDArray[np.int64],
    v2: NDArray[np.bool_],
    plen: NDArray[np.int64],
) -> Messages:
    """The packets at ``start`` (all of type ``kind``, checksums good) as columns."""
    t_us = _gather(data, start, 8).view(">u8").reshape(-1).astype(np.uint64)
    system = np.where(v2, data[start + 13], data[start + 11])
    component = np.where(v2, data[start + 14], data[start + 12])
    at = start + 8 + np.where(v2, HEADER_V2, HEADER_V1)
    rows = _payloads(data, at, plen, kind.size).view(kind.dtype).reshape(-1)
    fields: dict[str, NDArray[Any]] = {}
    for name in kind.fieldnames:
        col = rows[name]
        fields[name] = _text(col) if name in kind.text else np.ascontiguousarray(col)
    return Messages(kind.name, t_us, system, component, fields, kind.fieldnames, start)


def _msgids(
    data: NDArray[np.uint8], start: NDArray[np.int64], v2: NDArray[np.bool_]
) -> NDArray[np.int64]:
    """Each packet's message id: a byte in MAVLink 1, three (little-endian) in MAVLink 2."""
    last = data.size - 1
    b = [data[np.minimum(start + k, last)].astype(np.int64) for k in (13, 15, 16, 17)]
    return np.where(v2, b[1] | (b[2] << 8) | (b[3] << 16), b[0])


def scan_bytes(buf: bytes, wanted: Iterable[str], max_values: int | None = None) -> Scan:
    """The records of a telemetry log held in ``buf`` (module docstring): the ``wanted``
    types decoded (the first ``max_values`` of each), every type counted."""
    dia = dialect()
    data = np.frombuffer(buf, dtype=np.uint8)
    size = data.size
    start = frame(buf)
    v2 = data[start + 8] == MARKER_V2
    plen = data[start + 9].astype(np.int64)
    length = np.where(v2, 8 + HEADER_V2 + 2, 8 + HEADER_V1 + 2) + plen
    signed = v2 & ((data[np.minimum(start + 10, size - 1)] & IFLAG_SIGNED) != 0)
    length += np.where(signed, SIGNATURE, 0)
    whole = start + length <= size
    start, v2, plen, length = start[whole], v2[whole], plen[whole], length[whole]
    end = int(start[-1] + length[-1]) if start.size else 0
    skipped = end - int(length.sum())
    msgid = _msgids(data, start, v2)
    ids = np.fromiter(dia.types, dtype=np.int64, count=len(dia.types))
    ids.sort()
    known = np.isin(msgid, ids)
    start, v2, plen, msgid = start[known], v2[known], plen[known], msgid[known]
    extras = np.array([dia.crc_extra[int(k)] for k in ids], dtype=np.uint8)
    extra = extras[np.searchsorted(ids, msgid)]
    head = np.where(v2, HEADER_V2 - 1, HEADER_V1 - 1)  # the header after the marker
    crc = checksums(data, start + 9, head + plen, extra)
    at_crc = start + 8 + head + 1 + plen
    sent = data[at_crc].astype(np.uint16) | (data[at_crc + 1].astype(np.uint16) << 8)
    good = crc == sent
    good &= ~v2 | ((data[start + 10] & (0xFF ^ IFLAG_SIGNED)) == 0)  # others pymavlink refuses
    bad = int(np.count_nonzero(~good))
    start, v2, plen, msgid = start[good], v2[good], plen[good], msgid[good]
    found, n = np.unique(msgid, return_counts=True)
    counts = {dia.types[int(k)].name: int(c) for k, c in zip(found, n, strict=True)}
    if bad:
        counts["BAD_DATA"] = bad
    messages = {}
    for name in wanted:
        k = dia.ids[name]
        pick = np.flatnonzero(msgid == k)[:max_values]
        messages[name] = _decode(dia.types[k], data, start[pick], v2[pick], plen[pick])
    return Scan(messages, counts, end, bad, skipped)


def scan_tlog(path: Path, wanted: Iterable[str], max_values: int | None = None) -> Scan:
    """The telemetry log at ``path`` read (:func:`scan_bytes`)."""
    return scan_bytes(path.read_bytes(), wanted, max_values)
