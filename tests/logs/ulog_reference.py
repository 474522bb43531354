"""pyulog as the reference for auvid's ULog reader: a comparison of everything the two give,
and a ULog crafted by the specification with every message type and field layout the
reader must decode (nested types, arrays, inner and trailing padding, instances, info,
parameters and their defaults, logging, dropouts, syncs, removals, types it skips)."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np

from auvid.logs.readers.ulog.scan import MAGIC, SYNC, ULogScan


def assert_same_as_pyulog(scan: ULogScan, ulog: Any) -> None:
    """Everything auvid's reader gives equals pyulog's: header, flags, info, parameters
    (initial, changed, defaults), formats, logged messages, dropouts, syncs, and every
    dataset's fields, dtypes, values and first values."""
    assert not ulog.file_corruption
    assert scan.file_version == ulog._file_version
    assert (scan.start_timestamp, scan.last_timestamp) == (
        ulog.start_timestamp,
        ulog.last_timestamp,
    )
    assert (scan.compat_flags, scan.incompat_flags) == (ulog._compat_flags, ulog._incompat_flags)
    assert scan.msg_info_dict == ulog.msg_info_dict
    assert scan.msg_info_dict_types == ulog._msg_info_dict_types
    assert scan.msg_info_multiple_dict == ulog.msg_info_multiple_dict
    assert scan.initial_parameters == ulog.initial_parameters
    for v, w in zip(
        scan.initial_parameters.values(), ulog.initial_parameters.values(), strict=True
    ):
        assert type(v) is type(w)
    assert scan.changed_parameters == ulog.changed_parameters
    assert scan.default_parameters == ulog._default_parameters
    assert {k: (f.name, f.fields) for k, f in scan.message_formats.items()} == {
        k: (f.name, f.fields) for k, f in ulog.message_formats.items()
    }
    assert [(m.log_level, m.timestamp, m.message) for m in scan.logged_messages] == [
        (m.log_level, m.timestamp, m.message) for m in ulog.logged_messages
    ]
    tagged = {
        tag: [(m.log_level, m.tag, m.timestamp, m.message) for m in ms]
        for tag, ms in scan.logged_messages_tagged.items()
    }
    assert tagged == {
        tag: [(m.log_level, m.tag, m.timestamp, m.message) for m in ms]
        for tag, ms in ulog.logged_messages_tagged.items()
    }
    assert [(d.duration, d.timestamp) for d in scan.dropouts] == [
        (d.duration, d.timestamp) for d in ulog.dropouts
    ]
    assert scan.sync_count == ulog._sync_seq_cnt
    assert [(d.name, d.multi_id, d.msg_id) for d in scan.data_list] == [
        (d.name, d.multi_id, d.msg_id) for d in ulog.data_list
    ]
    for mine, ref in zip(scan.data_list, ulog.data_list, strict=True):
        assert mine.timestamp_idx == ref.timestamp_idx
        assert [(f.field_name, f.type_str) for f in mine.field_data] == [
            (f.field_name, f.type_str) for f in ref.field_data
        ]
        assert list(mine.data) == list(ref.data)
        for name, want in ref.data.items():
            assert name in mine.data
            got = mine.data[name]
            assert got.dtype == want.dtype, (mine.name, name)
            assert np.array_equal(got, want, equal_nan=True), (mine.name, name)
            first = mine.data.first(name)
            assert first.dtype == want[0].dtype and np.array_equal(first, want[0], equal_nan=True)


# --- a ULog crafted by the specification ----------------------------------------------------


def _msg(kind: str, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), ord(kind)) + body


def _kv(type_and_name: str, value: bytes) -> bytes:
    key = type_and_name.encode()
    return bytes([len(key)]) + key + value


FORMATS = {
    "vec3": "float[3] v;",
    "inner": "uint64_t timestamp;uint16_t count;uint8_t[2] _padding0;vec3 a;",
    "topic": (
        "uint64_t timestamp;float x;uint8_t[3] _padding0;int16_t y;bool ok;char[4] tag;"
        "vec3[2] pts;inner in;double d;int8_t s8;uint32_t u32;int64_t i64;uint8_t[5] _padding1;"
    ),
    "other": "uint32_t count;uint64_t timestamp;int32_t[2] v;",
    "unused": "uint8_t x;",
}
_TOPIC = struct.Struct("<Qf3xh?4s3f3fQH2x3fdbIq")  # topic as logged: no trailing padding
_OTHER = struct.Struct("<IQ2i")


def crafted_ulog(path: Path, messages: int = 40) -> Path:
    """A ULog with every message type and layout (module docstring), its DATA stamps not in
    order (so that the latest stamp is a running maximum)."""
    out = bytearray(MAGIC + b"\x01" + struct.pack("<Q", 1_000_000))
    out += _msg("B", bytes([1] + [0] * 7) + bytes(8) + bytes(24))
    out += _msg("I", _kv("char[3] sys_name", b"PX4"))
    out += _msg("I", _kv("uint32_t ver_sw_release", struct.pack("<I", 0x010F00FF)))
    out += _msg("I", _kv("int8_t small", struct.pack("<b", -3)))
    out += _msg("I", _kv("bool flag", b"\x01"))
    out += _msg("I", _kv("double pi", struct.pack("<d", 3.14159)))
    out += _msg("I", _kv("float[3] vec", struct.pack("<3f", 1, 2, 3)))  # kept as bytes
    out += _msg("I", _kv("char[4] bad_utf8", b"ab\xffc"))
    for continued, text in ((0, b"first"), (1, b"second"), (0, b"again")):
        out += _msg("M", bytes([continued]) + _kv(f"char[{len(text)}] notes", text))
    for name, fields in FORMATS.items():
        out += _msg("F", f"{name}:{fields}".encode())
    out += _msg("P", _kv("int32_t SYS_AUTOSTART", struct.pack("<i", 4001)))
    out += _msg("P", _kv("float MC_PITCH_P", struct.pack("<f", 6.5)))
    out += _msg("P", _kv("float UUV_PITCH_P", struct.pack("<f", 0.15)))
    for bits, value in ((1, 6.0), (2, 5.5), (6, 4.0)):
        out += _msg("Q", bytes([bits]) + _kv("float MC_PITCH_P", struct.pack("<f", value)))
    out += _msg("L", struct.pack("<BQ", ord("6"), 1_000_100) + b"logging starts")
    for multi, msg_id, name in (
        (0, 0, "topic"),
        (1, 3, "topic"),
        (0, 7, "other"),
        (0, 9, "unused"),
    ):
        out += _msg("A", struct.pack("<BH", multi, msg_id) + name.encode())
    rng = np.random.default_rng(7)
    for k in range(messages):
        t = 1_000_000 + 10_000 * k + (30_000 if k % 7 == 3 else 0)
        v = rng.normal(size=16).astype(np.float32).tolist()
        for msg_id in (0, 3):
            body = _TOPIC.pack(
                t,
                v[0],
                -k,
                k % 2 == 0,
                b"ab\x00d",
                *v[1:7],
                t - 5,
                k,
                *v[7:10],
                v[10],
                -k,
                k,
                -(k**3),
            )
            out += _msg("D", struct.pack("<H", msg_id) + body)
        if k % 3 == 0:
            out += _msg("D", struct.pack("<H", 7) + _OTHER.pack(k, t + 1, k, -k))
        if k == 10:
            out += _msg("P", _kv("float MC_PITCH_P", struct.pack("<f", 7.25)))
            out += _msg("I", _kv("char[5] sys_name", b"PX4v2"))
            out += _msg("M", bytes([1]) + _kv("char[4] notes", b"more"))
            out += _msg("Q", bytes([1]) + _kv("float UUV_PITCH_P", struct.pack("<f", 0.2)))
            out += _msg("O", struct.pack("<H", 120))
            out += _msg("S", SYNC)
            out += _msg("C", struct.pack("<BHQ", ord("4"), 3, t) + b"tagged warning")
            out += _msg("R", struct.pack("<H", 9))
            out += _msg("X", b"abc")  # a type pyulog skips
            out += _msg("B", bytes(40))  # flag bits again: skipped in the data
        if k == 20:
            out += _msg("L", struct.pack("<BQ", ord("3"), t) + "ünïcode".encode())
            out += _msg("P", _kv("int32_t SYS_AUTOSTART", struct.pack("<i", 4002)))
    path.write_bytes(bytes(out))
    return path
