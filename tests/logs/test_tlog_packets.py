"""auvid's numpy decoder of MAVLink telemetry (auvid.logs.readers.tlog.packets) held to
pymavlink's: on the real log, every field of every wanted message equal to what pymavlink's
own parse gives (numbers exactly, floats bit for bit), the same counts of every type and of
packets that failed their checksum; every message type of the dialect laid out as
pymavlink unpacks it; and synthetic logs written by pymavlink's own packer (MAVLink 1 and
2, payloads MAVLink 2 trimmed, a signed packet, a damaged checksum, garbage between records,
a record cut off) framed at pymavlink's index's offsets and decoded as its parser decodes
them."""

from __future__ import annotations

import random
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from auvid.logs import read_raw
from auvid.logs.readers.tlog.packets import checksums, dialect, frame, scan_bytes
from auvid.logs.readers.tlog.read import WANTED

from ..hostile.hostile_files import x25
from .test_readers_autopilot import TLOG, real

T0 = 1_700_000_000_000_000  # us since 1970


def _mavlink(src: tuple[int, int] = (1, 1)) -> Any:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    return mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1])


def _same(ours: Any, ref: Any) -> bool:
    """Values equal as pymavlink gives them: floats by their bits (NaN too), lists element by
    element, everything else by ==, and of the same Python type."""
    if isinstance(ref, list):
        return (
            isinstance(ours, list)
            and len(ours) == len(ref)
            and all(_same(a, b) for a, b in zip(ours, ref, strict=True))
        )
    if isinstance(ref, float):
        return isinstance(ours, float) and struct.pack("<d", ours) == struct.pack("<d", ref)
    return type(ours) is type(ref) and ours == ref


def _fields(m: Any) -> dict[str, Any]:
    return {k: v for k, v in m.to_dict().items() if k != "mavpackettype"}


def _assert_same(scan: Any, ref: dict[str, list[tuple[int, tuple[int, int], Any]]]) -> None:
    """Every wanted type's every message: the record time, the source, every field."""
    for kind in WANTED:
        ours, theirs = scan.messages[kind], ref.get(kind, [])
        assert len(ours) == len(theirs), kind
        for i, (t_us, src, m) in enumerate(theirs):
            assert int(ours.t_us[i]) == t_us, (kind, i)
            assert ours.source(i) == src, (kind, i)
            row, want = ours.row(i), _fields(m)
            assert list(row) == list(want), kind
            bad = {k: (row[k], v) for k, v in want.items() if not _same(row[k], v)}
            assert not bad, (kind, i, bad)


def _index(buf: bytes) -> list[int]:
    """The record offsets pymavlink's index (``mavmmaplog.init_arrays``) finds in ``buf``,
    with the dialect auvid reads (ardupilotmega, MAVLink 2). The index parses the first
    packet of each type it meets (for its instance fields) with ``recv_msg``, which after a
    BAD_DATA hunts forward for a plausible time and can run off the end with None: the
    index then fails on None; a BAD_DATA stands in for it (the framing is untouched)."""
    import os
    import tempfile

    from pymavlink import mavutil

    os.environ["MAVLINK20"] = "1"  # as pymavlink sets it on its first MAVLink 2 packet
    mavutil.set_dialect("ardupilotmega")
    recv = mavutil.mavmmaplog.recv_msg

    def recv_msg(self: Any) -> Any:
        m = recv(self)
        return m if m is not None else mavutil.mavlink.MAVLink_bad_data(b"", "none")

    with tempfile.TemporaryDirectory() as d, pytest.MonkeyPatch.context() as mp:
        mp.setattr(mavutil.mavmmaplog, "recv_msg", recv_msg)
        path = Path(d) / "ref.tlog"
        path.write_bytes(buf)
        log = mavutil.mavmmaplog(str(path))
        offsets = sorted(o for offs in log.offsets.values() for o in offs)
        log.close()
    return offsets


def _reference(buf: bytes, types: Any = WANTED) -> tuple[dict[str, int], dict[str, list[Any]]]:
    """pymavlink's reading of a telemetry log: the record offsets its index
    (``mavmmaplog.init_arrays``) finds, each whole record's packet given to its parser;
    every type's count (``BAD_DATA`` for those it refuses) and the messages of ``types``."""
    offsets = _index(buf)
    parser = _mavlink()
    parser.robust_parsing = True
    counts: dict[str, int] = {}
    wanted: dict[str, list[Any]] = {}
    for at in offsets:
        plen, v2 = buf[at + 9], buf[at + 8] == 0xFD
        size = plen + (12 + (13 if buf[at + 10] & 1 else 0) if v2 else 8)
        if at + 8 + size > len(buf):  # the record cut off at the end: no message
            continue
        (m,) = parser.parse_buffer(bytearray(buf[at + 8 : at + 8 + size]))
        kind = m.get_type()
        counts[kind] = counts.get(kind, 0) + 1
        if kind in types:
            t_us = struct.unpack(">Q", buf[at : at + 8])[0]
            wanted.setdefault(kind, []).append((t_us, (m.get_srcSystem(), m.get_srcComponent()), m))
    return counts, wanted


def _record(packet: bytes, k: int) -> bytes:
    return struct.pack(">Q", T0 + 50_000 * k) + packet


def _flight(mav: Any, n: int = 40, v1: bool = False) -> list[bytes]:
    """Packets pymavlink packs (MAVLink 2, or 1 with ``v1``): a vehicle's
    HEARTBEAT, ATTITUDE (some with trailing zero fields, trimmed), NAV_CONTROLLER_OUTPUT,
    SERVO_OUTPUT_RAW, ATTITUDE_TARGET, PARAM_VALUE, STATUSTEXT and a ground station's
    HEARTBEAT, with a type auvid does not want among them."""
    rng = random.Random(1)
    out = []
    for k in range(n):
        f = [rng.uniform(-1, 1) for _ in range(6)]
        if k % 3 == 0:
            f[3:] = [0.0, 0.0, 0.0]  # the payload's last 12 bytes zero: MAVLink 2 trims them
        out.append(mav.attitude_encode(20 * k, *f).pack(mav, force_mavlink1=v1))
        if k % 5 == 0:
            out.append(
                mav.heartbeat_encode(12, 3, 128 | 1, k % 2 * 19, 4, 3).pack(mav, force_mavlink1=v1)
            )
            out.append(
                mav.nav_controller_output_encode(*f[:2], -3, 4, 5, *f[2:5]).pack(
                    mav, force_mavlink1=v1
                )
            )
            out.append(
                mav.servo_output_raw_encode(k, 0, *range(1100, 1116)).pack(mav, force_mavlink1=v1)
            )
            q = [1.0, 0.0, rng.uniform(-0.3, 0.3), 0.0]
            out.append(
                mav.attitude_target_encode(k, 7, q, 0.1, 0.2, 0.3, 0.5).pack(mav, force_mavlink1=v1)
            )
            out.append(mav.vfr_hud_encode(1.0, 2.0, 90, 50, -3.0, 0.5).pack(mav, force_mavlink1=v1))
        if k % 7 == 0:
            name = [b"ATC_ANG_PIT_P", b"SERVO3_FUNCTION", b"A" * 16][k % 3]
            out.append(
                mav.param_value_encode(name, 0.1 * k, 9, 3, k % 3).pack(mav, force_mavlink1=v1)
            )
            out.append(
                mav.statustext_encode(6, b"ArduSub V4.1.1 (abc) \xff\0after the NUL").pack(
                    mav, force_mavlink1=v1
                )
            )
    gcs = _mavlink((255, 190))
    out.insert(3, gcs.heartbeat_encode(6, 8, 192, 0, 4, 3).pack(gcs, force_mavlink1=v1))
    return out


def _log(packets: list[bytes], between: Any = None) -> bytes:
    return b"".join(_record(p, k) + (between(k) if between else b"") for k, p in enumerate(packets))


def _check(buf: bytes) -> Any:
    """auvid's scan of ``buf`` against pymavlink's reading of it; the scan."""
    counts, wanted = _reference(buf)
    scan = scan_bytes(buf, WANTED)
    assert scan.counts == counts
    assert scan.bad == counts.get("BAD_DATA", 0)
    _assert_same(scan, wanted)
    return scan


# --- the real log ------------------------------------------------------------------------


@real
def test_real_tlog_decodes_as_pymavlink_parses_it():
    """The reader as auvid had it (mavmmaplog read message by message) is the reference."""
    from pymavlink import mavutil

    log = mavutil.mavmmaplog(str(TLOG))
    counts: dict[str, int] = {}
    ref: dict[str, list[Any]] = {}
    while (m := log.recv_match()) is not None:
        kind = m.get_type()
        counts[kind] = counts.get(kind, 0) + 1
        if kind in WANTED:
            t_us = round(m._timestamp * 1e6)  # the record's time, as pymavlink read it
            ref.setdefault(kind, []).append((t_us, (m.get_srcSystem(), m.get_srcComponent()), m))
    log.close()
    scan = scan_bytes(TLOG.read_bytes(), WANTED)
    assert scan.counts == counts
    assert scan.bad == counts["BAD_DATA"] == 4  # four camera messages of another dialect
    assert sum(len(v) for v in ref.values()) > 8000
    _assert_same(scan, ref)
    assert scan.end == TLOG.stat().st_size and scan.skipped == 0


@real
def test_real_tlog_is_framed_at_pymavlinks_offsets():
    buf = TLOG.read_bytes()
    counts, wanted = _reference(buf)
    assert scan_bytes(buf, WANTED).counts == counts


# --- the dialect's layouts -----------------------------------------------------------------


def test_every_message_type_is_laid_out_as_pymavlink_unpacks_it():
    """A packet of every type the dialect defines, its payload random bytes (NaN floats,
    text with bytes beyond ASCII), decoded as pymavlink decodes it."""
    rng = random.Random(7)
    dia = dialect()
    packets = []
    for k, kind in sorted(dia.types.items()):
        for _ in range(2):
            body = rng.randbytes(kind.size)
            head = bytes([len(body), 0, 0, 0, 1, 1]) + struct.pack("<I", k)[:3]
            crc = x25(head + body + bytes([kind.crc_extra]))
            packets.append(b"\xfd" + head + body + struct.pack("<H", crc))
    buf = _log(packets)
    counts, wanted = _reference(buf, dia.ids)
    assert len(counts) == len(dia.types) and "BAD_DATA" not in counts
    scan = scan_bytes(buf, list(dia.ids))
    assert scan.counts == counts
    for name, ours in scan.messages.items():
        (first, second) = wanted[name]
        for i, (_, _, m) in enumerate((first, second)):
            row, want = ours.row(i), _fields(m)
            assert all(_same(row[f], v) for f, v in want.items()), (name, row, want)


def test_checksums_are_pymavlinks_x25():
    rng = random.Random(3)
    data = np.frombuffer(rng.randbytes(5000), dtype=np.uint8)
    first = np.array([rng.randrange(4000) for _ in range(300)], dtype=np.int64)
    length = np.array([rng.randrange(0, 270) for _ in range(300)], dtype=np.int64)
    extra = np.array([rng.randrange(256) for _ in range(300)], dtype=np.uint8)
    got = checksums(data, first, length, extra)
    want = [
        x25(data[f : f + n].tobytes() + bytes([e]))
        for f, n, e in zip(first, length, extra, strict=True)
    ]
    assert got.tolist() == want


# --- synthetic logs -------------------------------------------------------------------------


@pytest.mark.parametrize("version", [1, 2])
def test_a_flight_reads_as_pymavlink_reads_it(version):
    packets = _flight(_mavlink(), v1=version == 1)
    assert {p[0] for p in packets} == {0xFE if version == 1 else 0xFD}
    buf = _log(packets)
    scan = _check(buf)
    assert len(scan.messages["ATTITUDE"]) == 40 and len(scan.messages["PARAM_VALUE"]) == 6
    assert scan.messages["ATTITUDE_TARGET"].fields["q"].shape == (8, 4)
    assert scan.messages["STATUSTEXT"].row(0)["text"] == "ArduSub V4.1.1 (abc) \ufffd"
    assert scan.end == len(buf) and scan.skipped == 0 and scan.bad == 0


def test_mavlink2_payloads_trimmed_of_their_zeros_are_padded_back():
    mav = _mavlink()
    packets = [mav.attitude_encode(5, 0.5, 0, 0, 0, 0, 0).pack(mav)]  # 8 of 28 bytes sent
    packets.append(mav.attitude_encode(0, 0, 0, 0, 0, 0, 0).pack(mav))  # 1 byte sent
    packets.append(mav.heartbeat_encode(12, 3, 0, 0, 0, 0).pack(mav))
    assert [p[1] for p in packets] == [8, 1, 6]
    scan = _check(_log(packets))
    att = scan.messages["ATTITUDE"]
    assert att.row(0) == dict.fromkeys(att.fieldnames, 0.0) | {"time_boot_ms": 5, "roll": 0.5}


def test_a_packet_with_a_bad_checksum_is_counted_and_skipped():
    mav = _mavlink()
    packets = _flight(mav, 10)
    damaged = bytearray(packets[0])
    damaged[12] ^= 0x40  # a bit of the first ATTITUDE's payload
    packets[0] = bytes(damaged)
    scan = _check(_log(packets))
    assert scan.bad == 1 and scan.counts["BAD_DATA"] == 1
    assert len(scan.messages["ATTITUDE"]) == 9


def test_a_mavlink2_packet_with_flags_pymavlink_refuses_is_bad_data():
    """incompat flags other than "signed": pymavlink's parser refuses the packet, its
    checksum right or not."""
    mav = _mavlink()
    packets = _flight(mav, 10)
    odd = bytearray(packets[0])
    odd[2] = 0x02
    odd[-2:] = struct.pack("<H", x25(bytes(odd[1:-2]) + bytes([39])))  # ATTITUDE's crc_extra
    packets[0] = bytes(odd)
    scan = _check(_log(packets))
    assert scan.bad == 1 and len(scan.messages["ATTITUDE"]) == 9


def test_garbage_between_records_is_stepped_over_as_pymavlinks_index_steps():
    """Bytes between records, markers among them: resynchronised as init_arrays does it byte
    by byte, the records after them read."""
    rng = random.Random(5)
    packets = _flight(_mavlink(), 30)

    def junk(k: int) -> bytes:
        if k % 4:
            return b""
        body = bytearray(rng.randbytes(rng.randrange(1, 60)))
        for _ in range(rng.randrange(3)):
            body[rng.randrange(len(body))] = rng.choice((0xFD, 0xFE))
        return bytes(body)

    buf = _log(packets, junk)
    scan = _check(buf)
    assert scan.skipped > 0
    assert len(scan.messages["ATTITUDE"]) > 0


def test_dense_markers_are_framed_as_pymavlinks_index_frames_them(tmp_path):
    """Random bytes, one in eight a marker: every record start pymavlink's index finds
    (stepping a byte at a time) is one auvid's framing finds (jumping to the next marker),
    the last (cut off) too."""
    from ..hostile.hostile_files import tlog_dense_markers

    buf = tlog_dense_markers(tmp_path / "dense.tlog", size=100_000, seed=2).read_bytes()
    theirs = _index(buf)
    ours = frame(buf).tolist()
    assert len(theirs) > 200 and len(ours) > 500
    ids = [
        buf[s + 13] if buf[s + 8] == 0xFE else int.from_bytes(buf[s + 15 : s + 18], "little")
        for s in ours
    ]
    assert [s for s, k in zip(ours, ids, strict=True) if k in dialect().types] == theirs
    _check(buf)


def test_a_signed_mavlink2_packet_is_read_and_framed_past_its_signature():
    mav = _mavlink()
    packets = _flight(mav, 6)
    mav.signing.secret_key = bytes(range(32))
    mav.signing.link_id = 1
    mav.signing.timestamp = 1
    mav.signing.sign_outgoing = True
    signed = mav.attitude_encode(999, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6).pack(mav)
    assert signed[2] & 1 and len(signed) == 12 + 28 + 13
    buf = _log(packets[:3] + [signed] + packets[3:])
    scan = _check(buf)
    att = scan.messages["ATTITUDE"]
    assert len(att) == 7 and 999 in att.fields["time_boot_ms"].tolist()
    assert scan.end == len(buf) and scan.skipped == 0


def test_a_record_cut_off_at_the_end_is_dropped_and_noted(tmp_path):
    packets = _flight(_mavlink(), 20)
    whole = _log(packets)
    buf = whole[:-7]
    scan = _check(buf)
    last = len(_record(packets[-1], len(packets) - 1))
    assert scan.end == len(whole) - last
    assert sum(scan.counts.values()) == len(packets) - 1
    path = tmp_path / "cut.tlog"
    path.write_bytes(buf)
    raw, _, _ = read_raw(path, None, partial=True)
    assert any(f"{last - 7} of {len(buf)} bytes" in n for n in raw.notes), raw.notes


def test_the_notes_say_what_was_skipped(tmp_path):
    packets = _flight(_mavlink(), 20)
    damaged = bytearray(packets[0])
    damaged[12] ^= 1
    packets[0] = bytes(damaged)
    path = tmp_path / "damaged.tlog"
    path.write_bytes(_log(packets, lambda k: b"\x00" * 5 if k == 4 else b""))
    raw, _, _ = read_raw(path, None, partial=True)
    assert any(n.startswith("1 packets failed their checksum") for n in raw.notes), raw.notes
    assert any(n.startswith("5 bytes between records") for n in raw.notes), raw.notes
    assert {s.name: s.count for s in raw.sources}["BAD_DATA"] == 1
    assert raw.autopilot.autopilot == "ArduSub" and raw.autopilot.firmware.startswith("V4.1.1")
    assert raw.parameters.initial["ATC_ANG_PIT_P"] == 0.0  # the first PARAM_VALUE's value
