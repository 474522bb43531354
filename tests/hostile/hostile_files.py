"""Hostile files for the robustness tests: broken CSVs, crafted MCAPs, absurd configs.

Each builder writes one file and returns its path; the tests (tests/hostile/, with
tests/hostile/test_fuzz.py) feed them to the commands as a user would.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

from ..conftest import ROOT, sample_copy

S = ROOT / "sample_logs"
CONFIGS = ROOT / "configs"
MODEL = sample_copy("vt475-nominal.model.json")  # design writes beside it
NOMINAL_CFG = CONFIGS / "vt475-nominal.toml"
VEHICLE = CONFIGS / "vt475-vehicle.toml"

CONTROLLER = "[controller]\nkp = -1.0\nkd = -0.5\n"


def csv_rows(n: int = 1500, sep: str = ",", f: Any = None, **edit: Any) -> str:
    """A fittable CSV log: the first ``n`` rows (30 s) of the nominal sample; ``f(k)`` gives
    whole rows instead, ``column=g`` replaces a column's cell by ``g(k, cell)``."""
    lines = (S / "vt475-nominal.csv").read_text().splitlines()
    head = lines[0].split(",")
    rows = [sep.join(head)]
    for k in range(n):
        cells = f(k) if f else lines[k + 1].split(",")
        cells = [edit[c](k, x) if c in edit else x for c, x in zip(head, cells, strict=True)]
        rows.append(sep.join(str(x) for x in cells))
    return "\n".join(rows) + "\n"


def write(path: Path, content: str | bytes) -> Path:
    if isinstance(content, str):
        content = content.encode("utf-8")
    path.write_bytes(content)
    return path


def config(path: Path, extra: str = "", signals: str = "", controller: str = CONTROLLER) -> Path:
    """A log config for the CSV logs of :func:`csv_rows`, with ``extra`` tables appended
    (or, when ``extra`` sets top-level keys, prepended)."""
    top, tail = (extra, "") if not extra.lstrip().startswith("[") else ("", extra)
    return write(path, f'{top}\n[signals]\nunit = "deg"\n{signals}\n{controller}\n{tail}\n')


# --- MCAP --------------------------------------------------------------------------------


def mcap_json(
    path: Path,
    body: Any,
    n: int = 600,
    metadata: dict[str, str] | None = None,
    topic: str = "/p",
) -> Path:
    """A JSON-message MCAP: message k is ``body(k)`` (a dict) on ``topic`` at 50 Hz."""
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="hostile")
        sid = w.register_schema(name="p", encoding="jsonschema", data=b"{}")
        ch = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        for k in range(n):
            t = 1_000_000_000 + k * 20_000_000
            data = body(k)
            raw = data if isinstance(data, bytes) else json.dumps(data).encode()
            w.add_message(channel_id=ch, log_time=t, publish_time=t, data=raw, sequence=k)
        if metadata is not None:
            w.add_metadata("auvid", metadata)
        w.finish()
    return path


def json_topic_config(path: Path, topic: str = "/p", extra: str = "") -> Path:
    sig = "".join(f'{s} = "{topic}:{s}"\n' for s in ("theta", "q", "delta", "theta_r"))
    return write(path, f'[signals]\nunit = "deg"\n{sig}{extra}\n{CONTROLLER}')


def step_body(k: int) -> dict[str, Any]:
    r = 5.0 if (k // 150) % 2 else -5.0
    return {"theta": r * 0.9, "q": 0.1, "delta": 0.2, "theta_r": r}


def mcap_cdr(
    path: Path, msgdef: str, datas: list[bytes], name: str = "std_msgs/msg/Float64"
) -> Path:
    """A ROS 2 (cdr) MCAP with one topic /x of ``msgdef``, messages as given bytes."""
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="hostile")
        sid = w.register_schema(name=name, encoding="ros2msg", data=msgdef.encode())
        ch = w.register_channel(topic="/x", message_encoding="cdr", schema_id=sid)
        for k, d in enumerate(datas):
            t = 1_000_000_000 + k * 20_000_000
            w.add_message(channel_id=ch, log_time=t, publish_time=t, data=d, sequence=k)
        w.finish()
    return path


def float64_cdr(values: list[float]) -> list[bytes]:
    return [b"\x00\x01\x00\x00" + struct.pack("<d", v) for v in values]


def cdr_config(path: Path) -> Path:
    sig = "".join(f'{s} = "/x:data"\n' for s in ("theta", "q", "delta", "theta_r"))
    return write(path, f'[signals]\nunit = "deg"\n{sig}\n{CONTROLLER}')


def mcap_protobuf_corrupt(path: Path) -> Path:
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="hostile")
        sid = w.register_schema(name="pb.Msg", encoding="protobuf", data=b"\xff\x00garbage\x12")
        ch = w.register_channel(topic="/x", message_encoding="protobuf", schema_id=sid)
        for k in range(40):
            t = 1_000_000_000 + k * 20_000_000
            w.add_message(channel_id=ch, log_time=t, publish_time=t, data=b"\x09" + b"\0" * 8)
        w.finish()
    return path


def mcap_bomb(path: Path, expands_to: int = 256 * 2**20) -> Path:
    """A small MCAP whose one zstd chunk truly decompresses to ``expands_to`` bytes."""
    import io

    import zstandard
    from mcap.data_stream import RecordBuilder
    from mcap.records import Chunk, DataEnd, Footer, Header

    buf = io.BytesIO()
    cctx = zstandard.ZstdCompressor(level=3)
    with cctx.stream_writer(buf, closefd=False, size=expands_to) as zw:
        block = b"\0" * 2**20
        for _ in range(expands_to // len(block)):
            zw.write(block)
    rb = RecordBuilder()
    Header(profile="", library="bomb").write(rb)
    Chunk(
        compression="zstd",
        data=buf.getvalue(),
        message_end_time=0,
        message_start_time=0,
        uncompressed_crc=0,
        uncompressed_size=expands_to,
    ).write(rb)
    DataEnd(data_section_crc=0).write(rb)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(rb)
    magic = b"\x89MCAP0\r\n"
    return write(path, magic + rb.end() + magic)


def flip_embedded_kp(src: Path, dst: Path) -> Path:
    """A copy of an auvid MCAP whose embedded config says kp = -7.0 instead of -1.0."""
    data = src.read_bytes()
    old = b'"kp": -1.0'
    assert data.count(old) == 1, "the sample's embedded config holds kp once"
    return write(dst, data.replace(old, b'"kp": -7.0'))


def deep_json(depth: int = 100_000) -> str:
    return '{"a": ' * depth + "1" + "}" * depth


# --- logs that would exhaust the machine (issue 24 item 18) ----------------------------------
#
# Each is at most 10 MB and, read naively, would take more than 1 GB or 10 s: a header
# claiming a huge message, array or string, a compressed chunk that expands without bound,
# or message definitions nested deeply or recursively. The hostile suite reads each with
# `auvid inspect` in a child under a 1 GB address-space limit and a 10 s CPU limit.

BAG_CONFIG = (
    '[signals]\nunit = "rad"\n'
    + "".join(f'{s} = "/x:{f}"\n' for s, f in (("theta", "a"), ("q", "a"), ("delta", "a")))
    + 'theta_r = "/x:a"\n'
    + CONTROLLER
)


def _ros1_bag(path: Path, msgdef: str, datas: list[bytes], lz4: bool = False) -> Path:
    """A ROS 1 bag of topic /x of type ``hostile/X`` defined by ``msgdef``, its messages the
    bytes given (not serialised by rosbags: they claim what they like)."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    try:  # the definition's own hash, as rosbags checks it; none for one that recurses
        ts = get_typestore(Stores.ROS1_NOETIC)
        ts.register(get_types_from_msg(msgdef, "hostile/msg/X"))
        md5 = ts.generate_msgdef("hostile/msg/X")[1]
    except RecursionError:
        md5 = "0" * 32
    w = Writer(path)
    if lz4:
        w.set_compression(Writer.CompressionFormat.LZ4)
    with w:
        c = w.add_connection("/x", "hostile/msg/X", msgdef=msgdef, md5sum=md5)
        for k, d in enumerate(datas):
            w.write(c, 1_000_000_000 + k * 20_000_000, d)
    return path


def bag_empty_elements(path: Path) -> Path:
    """A ROS 1 message of no fields takes no bytes: an array of 2^32 - 1 of them in 4 bytes."""
    msgdef = "hostile/E[] items\nfloat64 a\n" + "=" * 80 + "\nMSG: hostile/E\n"
    return _ros1_bag(path, msgdef, [struct.pack("<I", 0xFFFFFFFF) + bytes(8)] * 3)


def bag_huge_claims(path: Path) -> Path:
    """An array of float64 and a string that claim 4 GB each, in a few bytes."""
    msgdef = "float64[] v\nstring s\nfloat64 a\n"
    return _ros1_bag(path, msgdef, [struct.pack("<I", 0xFFFFFFFF) + bytes(8)] * 3)


def bag_deep_definitions(path: Path, depth: int = 5000) -> Path:
    """Message definitions nested ``depth`` types deep."""
    parts = ["hostile/T0 t\nfloat64 a\n"]
    for i in range(depth):
        inner = f"hostile/T{i + 1} t\n" if i < depth - 1 else "float64 a\n"
        parts.append("=" * 80 + f"\nMSG: hostile/T{i}\n{inner}")
    return _ros1_bag(path, "".join(parts), [bytes(16)] * 3)


def bag_recursive_definitions(path: Path) -> Path:
    """Message definitions that contain themselves (A holds B, B holds A)."""
    msgdef = (
        "hostile/A x\nfloat64 a\n"
        + "=" * 80
        + "\nMSG: hostile/A\nhostile/B y\n"
        + "=" * 80
        + "\nMSG: hostile/B\nhostile/A z\n"
    )
    return _ros1_bag(path, msgdef, [bytes(16)] * 3)


def _ros1_records(data: bytes, at: int) -> list[tuple[int, dict[str, bytes], int, int]]:
    """The records of a ROS 1 bag from byte ``at``: (start, header fields, data start, end)."""
    out = []
    while at + 4 <= len(data):
        (hlen,) = struct.unpack_from("<I", data, at)
        fields, p = {}, at + 4
        while p < at + 4 + hlen:
            (flen,) = struct.unpack_from("<I", data, p)
            name, _, value = data[p + 4 : p + 4 + flen].partition(b"=")
            fields[name.decode()] = value
            p += 4 + flen
        (dlen,) = struct.unpack_from("<I", data, p)
        out.append((at, fields, p + 4, p + 4 + dlen))
        at = p + 4 + dlen
    return out


def _ros1_record(fields: dict[str, bytes], body: bytes) -> bytes:
    head = b"".join(
        struct.pack("<I", len(k) + 1 + len(v)) + k.encode() + b"=" + v for k, v in fields.items()
    )
    return struct.pack("<I", len(head)) + head + struct.pack("<I", len(body)) + body


def bag_lz4_bomb(path: Path, expands_to: int = 1536 * 2**20) -> Path:
    """A ROS 1 bag whose one LZ4 chunk truly expands to ``expands_to`` bytes (its message
    record, then zeros), in a few MB."""
    import lz4.frame

    small = _ros1_bag(path, "float64 a\n", [bytes(8)], lz4=True).read_bytes()
    magic = len(b"#ROSBAG V2.0\n")
    records = _ros1_records(small, magic)
    (h_at, h_fields, h_data, h_end) = records[0]
    out = bytearray(small[:h_end])
    delta = 0
    for at, fields, data_at, end in records[1:]:
        if fields.get("op") == b"\x05":  # the chunk
            plain = lz4.frame.decompress(small[data_at:end])
            comp = lz4.frame.LZ4FrameCompressor()
            parts = [comp.begin(), comp.compress(plain)]
            block, left = bytes(16 * 2**20), expands_to - len(plain)
            while left > 0:
                parts.append(comp.compress(block[: min(left, len(block))]))
                left -= len(block)
            parts.append(comp.flush())
            fields = {**fields, "size": struct.pack("<I", expands_to)}
            rec = _ros1_record(fields, b"".join(parts))
            delta = len(rec) - (end - at)
            out += rec
        else:
            out += small[at:end]
    # the bag header's index_pos moves by what the chunk grew (its record keeps its padding)
    (index_pos,) = struct.unpack("<Q", h_fields["index_pos"])
    old = b"index_pos=" + h_fields["index_pos"]
    new = b"index_pos=" + struct.pack("<Q", index_pos + delta)
    out[:h_end] = bytes(out[:h_end]).replace(old, new, 1)
    return write(path, bytes(out))


def mcap_cdr_claims(path: Path, msgdef: str) -> Path:
    """A ROS 2 MCAP of topic /x defined by ``msgdef`` whose messages claim a sequence of
    2^32 - 16 elements in a few bytes."""
    body = b"\x00\x01\x00\x00" + struct.pack("<I", 0xFFFFFFF0) + bytes(8)
    return mcap_cdr(path, msgdef, [body] * 50, "hostile/msg/X")


def nested_msgdef(names: list[str], last: str = "float64 a\n") -> str:
    """ROS message definitions in which each type of ``names`` holds the next (the first is
    the message's own), the last holding ``last``: deep, or recursive if a name repeats."""
    text = f"{names[0]} t\n"
    for i, name in enumerate(names[:-1]):
        inner = f"{names[i + 1]} t\n" if i < len(names) - 2 else last
        text += "=" * 80 + f"\nMSG: {name}\n{inner}"
    return text


def ulog(path: Path, formats: list[str], body: bytes, n: int = 100) -> Path:
    """A ULog whose topic vehicle_attitude has the ``formats`` given (its own first), with
    ``n`` DATA messages of ``body``."""
    from ..logs.ulog_reference import _kv, _msg

    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 1_000_000))
    out += _msg("B", bytes(8) + bytes(8) + bytes(24))
    out += _msg("I", _kv("char[3] sys_name", b"PX4"))
    for f in formats:
        out += _msg("F", f.encode())
    out += _msg("A", struct.pack("<BH", 0, 0) + b"vehicle_attitude")
    for k in range(n):
        out += _msg("D", struct.pack("<HQ", 0, 1_000_000 + 10_000 * k) + body)
    return write(path, bytes(out))


def dataflash_tiny_records(path: Path, size: int = 10_000_000) -> Path:
    """The ArduSub sample's first format records, then ``size`` bytes of 3-byte records of
    a type with no fields (3.3 million records to index)."""
    head = (S / "vt475-ardusub.bin").read_bytes()[:20_000].split(b"\xa3\x95\x1e")[0]
    fmt = b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", 200, 3, b"EMPT", b"", b"")
    return write(path, head + fmt + b"\xa3\x95\xc8" * (size // 3))


def tlog_claims(path: Path, size: int = 10_000_000, seed: int = 0) -> Path:
    """A telemetry log of ``size`` bytes of records that each claim a full MAVLink 2 packet
    (a 255-byte ATTITUDE payload, far beyond its 28 bytes) with a random body and checksum."""
    import random

    rng = random.Random(seed)
    t0 = 1_700_000_000_000_000  # us since the epoch: November 2023
    records = []
    for k in range(size // (8 + 12 + 255)):
        head = struct.pack(">Q", t0 + 20_000 * k) + bytes([0xFD, 255, 0, 0, k % 256, 1, 1])
        records.append(head + b"\x1e\x00\x00" + rng.randbytes(255 + 2))
    return write(path, b"".join(records))


def x25(data: bytes) -> int:
    """MAVLink's X.25 (MCRF4XX) checksum, byte by byte as the specification gives it."""
    crc = 0xFFFF
    for b in data:
        tmp = (b ^ crc) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def mavlink1(
    msgid: int, payload: bytes, crc_extra: int, seq: int = 0, src: bytes = b"\1\1"
) -> bytes:
    """A MAVLink 1 packet, its checksum right."""
    head = bytes([len(payload), seq]) + src + bytes([msgid])
    return b"\xfe" + head + payload + struct.pack("<H", x25(head + payload + bytes([crc_extra])))


def tlog_tiny_wanted(path: Path, size: int = 10_000_000) -> Path:
    """A telemetry log of ``size`` bytes of nearly the smallest valid records there are:
    ATTITUDE packets of no payload (read as all zeros; a record of 8 + 8 bytes), every tenth
    record an armed ArduSub's HEARTBEAT in STABILIZE instead: 590 000 records, every one
    decoded, the most a 10 MB log holds but for 5 %."""
    t0 = 1_700_000_000_000_000
    armed = mavlink1(0, struct.pack("<IBBBBB", 0, 12, 3, 128 | 1, 4, 3), 50)  # crc_extra 50
    attitude = mavlink1(30, b"", 39)
    records = []
    k = at = 0
    while at < size - 8 - len(armed):
        packet = armed if k % 10 == 0 else attitude
        records.append(struct.pack(">Q", t0 + 20_000 * k) + packet)
        at += 8 + len(packet)
        k += 1
    return write(path, b"".join(records))


def tlog_dense_markers(path: Path, size: int = 10_000_000, seed: int = 0) -> Path:
    """Three HEARTBEAT records (so that the file is claimed as telemetry by its content),
    then random bytes to ``size``, one in eight a MAVLink marker (``\\xfe`` or ``\\xfd``):
    every few bytes a packet to frame, of a random length and id, its checksum wrong."""
    import random

    rng = random.Random(seed)
    beat = mavlink1(0, struct.pack("<IBBBBB", 19, 12, 3, 0, 0, 3), 50)  # ArduSub
    head = b"".join(struct.pack(">Q", 1_700_000_000_000_000 + k) + beat for k in range(3))
    body = bytearray(rng.randbytes(size - len(head)))
    for i in range(0, len(body) - 8, 8):
        body[i + rng.randrange(8)] = rng.choice((0xFD, 0xFE))
    return write(path, head + bytes(body))


def tlog_mode_flood(path: Path, size: int = 10_000_000) -> Path:
    """A telemetry log of ``size`` bytes of an ArduSub's HEARTBEATs whose mode changes in
    every one and whose arming in every third: 400 000 records, as many timeline changes."""
    t0 = 1_700_000_000_000_000
    records = []
    k = at = 0
    while at < size - 40:
        base = (128 | 1) if (k // 3) % 2 else 1
        beat = struct.pack("<IBBBBB", (0, 2, 19, 4)[k % 4], 12, 3, base, 4, 3)
        packet = mavlink1(0, beat, 50, seq=k % 256)
        records.append(struct.pack(">Q", t0 + 1000 * k) + packet)
        at += 8 + len(packet)
        k += 1
    return write(path, b"".join(records))


def dataflash_mode_flood(path: Path, size: int = 10_000_000) -> Path:
    """The ArduSub sample's first format records, then ``size`` bytes of MODE records (its
    own format, type 66: TimeUS, Mode, ModeNum, Rsn) that each change the mode: 590 000."""
    head = (S / "vt475-ardusub.bin").read_bytes()[:20_000].split(b"\xa3\x95\x1e")[0]
    assert b"MODE" in head, "the sample's MODE format is among its first records"
    body = b"".join(
        b"\xa3\x95\x42" + struct.pack("<QBBB", 1_000_000 + 1000 * k, k % 4, k % 4, 1)
        for k in range(size // 14)
    )
    return write(path, head + body)


def ulog_mode_flood(path: Path, n: int = 400_000) -> Path:
    """A ULog of ``n`` vehicle_status messages whose nav_state changes in every one and
    whose arming in every third (10 MB)."""
    from ..logs.ulog_reference import _kv, _msg

    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 1_000_000))
    out += _msg("B", bytes(8) + bytes(8) + bytes(24))
    out += _msg("I", _kv("char[3] sys_name", b"PX4"))
    out += _msg("F", b"vehicle_status:uint64_t timestamp;uint8_t arming_state;uint8_t nav_state;")
    out += _msg("A", struct.pack("<BH", 0, 0) + b"vehicle_status")
    for k in range(n):
        body = struct.pack("<QBB", 1_000_000 + 1000 * k, 2 if (k // 3) % 2 else 1, k % 4)
        out += _msg("D", struct.pack("<H", 0) + body)
    return write(path, bytes(out))


def tlog_parameter_flood(path: Path, size: int = 10_000_000) -> Path:
    """A telemetry log of ``size`` bytes of PARAM_VALUE records: 120 000 distinct names, each
    sent twice with different values (as many parameter changes as names), after an
    ArduSub's HEARTBEAT."""
    t0 = 1_700_000_000_000_000
    n = size // (2 * (8 + 8 + 25)) - 1
    beat = mavlink1(0, struct.pack("<IBBBBB", 19, 12, 3, 1, 4, 3), 50)
    records = [struct.pack(">Q", t0 - 1000) + beat]
    for k in range(2 * n):
        name = f"P{k % n:07d}".encode()
        value = struct.pack("<fHH16sB", float(k // n), n % 65536, k % n % 65536, name, 9)
        packet = mavlink1(22, value, 220, seq=k % 256)
        records.append(struct.pack(">Q", t0 + 1000 * k) + packet)
    return write(path, b"".join(records))
