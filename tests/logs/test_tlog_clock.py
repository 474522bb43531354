"""Telemetry timed by the autopilot's own clock (auvid.logs.readers.tlog.clock): logs whose
packets the link batches and delays by varying amounts read with theta, q and the fin at
the times the autopilot sent them (the sending period exactly, to float rounding of
microseconds: 1e-9 s), put on the record clock by the least-delayed packet (its delay
taken out to the microsecond); a packet received twice kept once; a reboot and a wrapped
microsecond counter continue the clock; a clock that does not keep time leaves the record
times, with a note; the real ArduSub telemetry (which stamps up to three ATTITUDEs alike)
reads with its fin mapped."""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from auvid.config.logconfig import ConfigTable
from auvid.logs import read_raw
from auvid.logs.readers.tlog.clock import BOOT_CLOCK

from .test_readers_autopilot import TLOG, real
from .test_tlog_packets import T0, _mavlink

SERVO = "SERVO_OUTPUT_RAW:servo3_raw"


def _write(path: Path, sent: list[tuple[float, bytes]], delays: np.ndarray) -> Path:
    """Packets sent at ``sent`` times (s), received after ``delays`` (s) and stamped in
    batches: a packet waits for the next one arriving within 60 ms, all stamped at the
    last one's arrival (a link's radio frame)."""
    arrive = np.array([t for t, _ in sent]) + delays
    arrive = np.maximum.accumulate(arrive)  # the link keeps the order
    stamps = arrive.copy()
    for i in range(len(stamps) - 2, -1, -1):
        if stamps[i + 1] - arrive[i] < 0.06:
            stamps[i] = stamps[i + 1]
    out = b"".join(
        struct.pack(">Q", T0 + round(1e6 * s)) + p for s, (_, p) in zip(stamps, sent, strict=True)
    )
    path.write_bytes(out)
    return path


def _flight(
    n: int = 200, boot_ms: int = 5000, usec: int | None = None, nav_every: int = 10
) -> list:
    """An ArduSub's telemetry, by send time: ATTITUDE at 10 Hz (its pitch the sample index
    times 1e-3 rad, to tell the samples apart), SERVO_OUTPUT_RAW at 5 Hz (servo 3, the
    elevator), HEARTBEAT and NAV_CONTROLLER_OUTPUT (no time of its own) at 1 Hz (armed,
    STABILIZE), SERVO3_FUNCTION 19 once."""
    mav = _mavlink()
    sent = [(0.0, mav.param_value_encode(b"SERVO3_FUNCTION", 19, 9, 1, 0).pack(mav))]
    us0 = boot_ms * 1000 if usec is None else usec
    for k in range(n):
        t = 0.1 * k
        ms = (boot_ms + 100 * k) % 2**32
        sent.append((t, mav.attitude_encode(ms, 0, k * 1e-3, 0, 0, 0, 0).pack(mav)))
        if k % 2 == 0:
            tu = (us0 + 100_000 * k) % 2**32
            pwm = [1500 + k % 400] + [1500] * 15
            sent.append(
                (t, mav.servo_output_raw_encode(tu, 0, *pwm[:2], 1500 + k, *pwm[3:]).pack(mav))
            )
        if k % nav_every == 0:
            nav = mav.nav_controller_output_encode(0, 0.1 * k, 0, 0, 0, 0, 0, 0)
            sent.append((t, nav.pack(mav)))
        if k % 10 == 0:
            sent.append((t, mav.heartbeat_encode(12, 3, 128 | 1, 0, 4, 3).pack(mav)))
    return sent


def _delays(n: int, seed: int = 0) -> np.ndarray:
    """Link delays: 20 ms at least, most within 80 ms, one in fifty a stall of up to 0.6 s."""
    rng = np.random.default_rng(seed)
    d = 0.02 + rng.exponential(0.02, n)
    d[rng.random(n) < 0.02] += rng.uniform(0.1, 0.6)
    d[0] = 0.02  # the least-delayed packet: the first
    return d


def _read(path: Path):
    mine = {"signals": {"delta": SERVO}, "controller": {"type": "none"}}
    raw, _, _ = read_raw(path, ConfigTable(mine, "mine"), partial=True)
    return raw


def test_batched_and_delayed_packets_read_at_the_autopilots_send_times(tmp_path):
    sent = _flight()
    path = _write(tmp_path / "link.tlog", sent, _delays(len(sent)))
    raw = _read(path)
    theta, delta = raw.signals["theta"], raw.signals["delta"]
    np.testing.assert_allclose(np.diff(theta.t), 0.1, atol=1e-9)
    np.testing.assert_allclose(np.diff(delta.t), 0.2, atol=1e-9)
    np.testing.assert_allclose(theta.values, np.arange(200) * 1e-3, rtol=1e-6)
    # theta and the fin sent together are read together: the clock is one
    np.testing.assert_allclose(delta.t, theta.t[::2], atol=1e-9)
    assert theta.t[0] >= 0
    assert not [n for n in raw.notes if "time" in n], raw.notes


def test_the_records_alone_would_repeat_times(tmp_path):
    """What the clock corrects: the same log's record times stamp ATTITUDEs alike (13 of
    200 share the one before's, measured with these delays)."""
    from auvid.logs.readers.tlog.read import _scan

    sent = _flight()
    path = _write(tmp_path / "link.tlog", sent, _delays(len(sent)))
    att = _scan(path).messages["ATTITUDE"]
    assert np.count_nonzero(np.diff(att.t_us.astype(np.int64)) == 0) >= 10


def test_a_packet_received_twice_is_kept_once(tmp_path):
    sent = _flight()
    att = [i for i, (_, p) in enumerate(sent) if p[7] == 30]  # ATTITUDE's id (MAVLink 2)
    dup = att[50]
    sent.insert(dup + 3, (sent[dup][0] + 0.05, sent[dup][1]))  # re-sent, later
    raw = _read(_write(tmp_path / "twice.tlog", sent, _delays(len(sent))))
    assert raw.signals["theta"].t.size == 200
    assert any(n.startswith("1 ATTITUDE messages were received twice") for n in raw.notes)


def test_a_reboot_starts_the_clock_again_and_the_times_go_on(tmp_path):
    first, second = _flight(100), _flight(100, boot_ms=800)
    sent = first + [(t + 30.0, p) for t, p in second]  # rebooted 20 s after the last packet
    raw = _read(_write(tmp_path / "reboot.tlog", sent, _delays(len(sent))))
    t = raw.signals["theta"].t
    assert t.size == 200 and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(np.diff(t[:100]), 0.1, atol=1e-9)
    np.testing.assert_allclose(np.diff(t[100:]), 0.1, atol=1e-9)
    assert 20.0 < t[100] - t[99] < 20.2  # the gap as the records saw it, within the delays
    assert any("starts again 1 times" in n for n in raw.notes), raw.notes


def test_a_wrapped_microsecond_counter_keeps_counting(tmp_path):
    """SERVO_OUTPUT_RAW.time_usec is 32 bits: it wraps 4294.97 s after boot."""
    sent = _flight(usec=2**32 - 5_000_000)  # wraps 5 s into the log
    raw = _read(_write(tmp_path / "wrap.tlog", sent, _delays(len(sent))))
    np.testing.assert_allclose(np.diff(raw.signals["delta"].t), 0.2, atol=1e-9)
    assert not [n for n in raw.notes if "starts again" in n], raw.notes


def test_a_clock_that_does_not_keep_time_leaves_the_record_times(tmp_path):
    mav = _mavlink()
    sent = [(t, p) for t, p in _flight() if p[7] != 30]
    sent += [
        (0.1 * k, mav.attitude_encode(0, 0, k * 1e-3, 0, 0, 0, 0).pack(mav)) for k in range(200)
    ]
    sent.sort(key=lambda x: x[0])
    path = _write(tmp_path / "zero.tlog", sent, np.full(len(sent), 0.02))
    raw = _read(path)
    assert any(
        "ATTITUDE.time_boot_ms spans 0 s" in n and "record times are used" in n for n in raw.notes
    )
    assert raw.signals["theta"].t.size == 200


def test_every_timed_type_has_its_clock_field():
    from auvid.logs.readers.tlog.packets import dialect

    dia = dialect()
    names = {k.name: k for k in dia.types.values()}
    for kind, (field, _, _) in BOOT_CLOCK.items():
        assert field in names[kind].fieldnames, kind


@real
def test_the_real_telemetry_reads_its_fin_on_the_autopilots_clock():
    """ArduSub telemetry over a tether: 12 ATTITUDEs share a record time with the one
    before (measured); on the autopilot's clock all 5245 are at least 43 ms apart (measured;
    40 asserted), never 0, and the 528 servo outputs read beside them without a note."""
    raw = _read(TLOG)
    t = raw.signals["theta"].t
    assert t.size == 5245 and np.all(np.diff(t) > 0.04)
    assert raw.signals["delta"].t.size == 528
    assert not [n for n in raw.notes if "keep time" in n or "twice" in n], raw.notes


@pytest.mark.parametrize("stamp", [0, 2**64 - 1])
def test_a_record_stamped_far_from_the_rest_is_skipped_not_taken_as_the_logs_span(tmp_path, stamp):
    """One HEARTBEAT's record time damaged to 0 or 2^64 - 1 us: it would stretch the
    flying time to 1.7e9 s before the log or 1.8e13 s after it; it is skipped, with a
    note, and the log's time is its 20 s."""
    sent = _flight()
    path = _write(tmp_path / "ok.tlog", sent, _delays(len(sent)))
    buf = bytearray(path.read_bytes())
    starts, i = [], 0
    while i < len(buf):  # MAVLink 2 records: stamp, then 12 bytes and the payload
        starts.append(i)
        i += 8 + buf[i + 9] + 12
    beats = [s for s in starts if buf[s + 15] == 0]  # HEARTBEAT: message id 0
    at = beats[len(beats) // 2]
    buf[at : at + 8] = struct.pack(">Q", stamp)
    path.write_bytes(bytes(buf))
    raw = _read(path)
    assert any(n.startswith("1 records stamped more than 7 days") for n in raw.notes)
    assert raw.timeline.start_s == 0.0 and raw.timeline.end_s < 25.0
    assert all(0.0 <= c.t_s < 25.0 for c in (*raw.timeline.arming, *raw.timeline.modes))
    assert 0.0 <= raw.signals["theta"].t[0] and raw.signals["theta"].t[-1] < 25.0


def test_two_vehicles_are_told_apart_and_the_choice_said(tmp_path):
    """A second vehicle (MAVLink system 2) on the link, its HEARTBEATs and ATTITUDEs (pitch
    -1 rad) among the first's: the first to send a HEARTBEAT is read, with a note naming
    both; without any vehicle HEARTBEAT, the source of the most ATTITUDEs, said so."""
    other = _mavlink((2, 1))
    sent = _flight()
    extra = [
        (0.05 + 0.5 * k, other.attitude_encode(7 + 500 * k, 0, -1, 0, 0, 0, 0).pack(other))
        for k in range(40)
    ]
    extra += [
        (0.06 + k, other.heartbeat_encode(12, 3, 128 | 1, 0, 4, 3).pack(other)) for k in range(20)
    ]
    both = sorted(sent + extra, key=lambda x: x[0])
    raw = _read(_write(tmp_path / "two.tlog", both, _delays(len(both))))
    assert raw.signals["theta"].t.size == 200 and raw.signals["theta"].values.min() >= 0
    assert any(
        "HEARTBEATs from 2 vehicles" in n and "(1, 1), the one that sent" in n for n in raw.notes
    )
    quiet = [x for x in both if x[1][7] != 0]  # no HEARTBEAT at all
    path = _write(tmp_path / "none.tlog", quiet, _delays(len(quiet)))
    mine = {"signals": {"delta": SERVO}, "controller": {"type": "none"}}
    raw, _, _ = read_raw(path, ConfigTable(mine, "mine"), partial=True)
    assert raw.signals["theta"].t.size == 200
    assert any("ATTITUDE from 2 sources" in n and "system 1, component 1" in n for n in raw.notes)


def test_an_autopilot_up_for_80_minutes_keeps_its_fin_beside_its_attitude(tmp_path):
    """80 minutes after boot, SERVO_OUTPUT_RAW's 32-bit microseconds have wrapped once
    (4295 s) and ATTITUDE's milliseconds have not: the two clocks are 4295 s apart, so each
    type is put on the record clock by its own packets, never by the other's."""
    sent = _flight(boot_ms=80 * 60_000)
    raw = _read(_write(tmp_path / "up.tlog", sent, _delays(len(sent))))
    theta, delta = raw.signals["theta"], raw.signals["delta"]
    np.testing.assert_allclose(delta.t, theta.t[::2], atol=0.03)  # each by its least delay
    assert not [n for n in raw.notes if "time" in n], raw.notes


def test_a_second_vehicles_parameters_are_not_the_first_ones(tmp_path):
    """System 2 on the link sends its own PARAM_VALUEs (SERVO3_FUNCTION 0, ATC_ANG_PIT_P 9):
    the vehicle read is system 1, and its parameters are system 1's alone."""
    other = _mavlink((2, 1))
    extra = [
        (0.06 + k, other.heartbeat_encode(12, 3, 128 | 1, 0, 4, 3).pack(other)) for k in range(20)
    ]
    extra += [
        (3.0, other.param_value_encode(b"SERVO3_FUNCTION", 0, 9, 2, 0).pack(other)),
        (3.1, other.param_value_encode(b"ATC_ANG_PIT_P", 9, 9, 2, 1).pack(other)),
    ]
    both = sorted(_flight() + extra, key=lambda x: x[0])
    raw = _read(_write(tmp_path / "two.tlog", both, _delays(len(both))))
    assert raw.parameters.initial == {"SERVO3_FUNCTION": 19.0}
    assert not raw.parameters.changes


def test_theta_r_without_a_clock_of_its_own_is_timed_by_its_neighbours(tmp_path):
    """NAV_CONTROLLER_OUTPUT (theta_r) carries no time: at 10 Hz, sent between the
    ATTITUDEs, its records repeat the batches' stamps and stall with them. The link keeps
    the order, so each was sent between the ATTITUDEs around it in the file: read, never
    refused for a repeated time, none further from when it was sent than the ATTITUDEs
    around it (0.05 s either side), and those between two ATTITUDEs (all but the last) at
    the time they were sent (midway, 1e-5 s), where the record times put 5 % more than
    0.1 s late (measured: up to 0.6 s)."""
    from auvid.logs.readers.tlog.read import _scan

    mav = _mavlink()
    sent = [x for x in _flight() if x[1][7] != 62]  # NAV_CONTROLLER_OUTPUT's id (MAVLink 2)
    for k in range(200):
        nav = mav.nav_controller_output_encode(0, 0.1 * k + 0.05, 0, 0, 0, 0, 0, 0)
        sent.append((0.1 * k + 0.05, nav.pack(mav)))
    sent.sort(key=lambda x: x[0])
    path = _write(tmp_path / "nav.tlog", sent, _delays(len(sent), seed=3))
    raw = _read(path)
    tr = raw.signals["theta_r"]
    assert tr.t.size == 200 and np.all(np.diff(tr.t) > 0)
    origin = raw.signals["theta"].t[0]  # the first ATTITUDE, sent at 0
    err = np.abs(tr.t - origin - np.degrees(tr.values))  # theta_r = t deg, sent at t s
    rec = _scan(path).messages["NAV_CONTROLLER_OUTPUT"].t_us.astype(np.int64) * 1e-6
    late = rec - 0.1 * np.arange(rec.size)
    late -= late.min()  # each record's lateness beyond the least-delayed one's
    assert np.max(err) <= 0.05 + 1e-5  # the records' whole microseconds
    assert np.percentile(err, 99) < 1e-5  # sent midway, read midway: regular, no false gaps
    assert np.percentile(late, 95) > 0.1 and np.max(late) > 0.3


def test_a_damaged_stamp_on_the_first_record_leaves_the_file_telemetry(tmp_path):
    sent = _flight()
    path = _write(tmp_path / "first.tlog", sent, _delays(len(sent)))
    buf = bytearray(path.read_bytes())
    buf[0:8] = struct.pack(">Q", 0)
    path.write_bytes(bytes(buf))
    raw = _read(path)
    assert raw.format == "tlog" and raw.signals["theta"].t.size == 200
    assert any(n.startswith("1 records stamped more than 7 days") for n in raw.notes)


@pytest.mark.parametrize("reversed_", [0, 1])
def test_the_elevator_servo_reads_as_the_autopilots_command(tmp_path, reversed_):
    """With SERVO3_FUNCTION 19 the zero config maps servo 3's PWM to the command: (PWM -
    SERVO3_TRIM) over half of SERVO3_MAX - SERVO3_MIN (1500, 1900, 1100 by default),
    negated when SERVO3_REVERSED."""
    mav = _mavlink()
    sent = _flight()
    sent.insert(1, (0.0, mav.param_value_encode(b"SERVO3_REVERSED", reversed_, 9, 3, 1).pack(mav)))
    path = _write(tmp_path / "elevator.tlog", sent, _delays(len(sent)))
    raw, _, _ = read_raw(path, ConfigTable({"controller": {"type": "none"}}, "mine"), partial=True)
    delta = raw.signals["delta"]
    k = np.arange(0, 200, 2)
    np.testing.assert_allclose(delta.values, (-1) ** reversed_ * k / 400.0, atol=1e-12)
    assert delta.unit == "command"


def test_the_millisecond_clock_wraps_without_a_reboot_and_a_step_back_is_a_reboot(tmp_path):
    wrap = _flight(boot_ms=2**32 - 5_000)  # 49.7 days up: wraps 5 s into the log
    raw = _read(_write(tmp_path / "wrap.tlog", wrap, _delays(len(wrap))))
    np.testing.assert_allclose(np.diff(raw.signals["theta"].t), 0.1, atol=1e-9)
    assert not [n for n in raw.notes if "starts again" in n], raw.notes
    first, again = _flight(100), _flight(100, boot_ms=5000 + 9_500)  # back 0.5 s at 10 s
    sent = first + [(t + 10.0, p) for t, p in again]
    raw = _read(_write(tmp_path / "back.tlog", sent, _delays(len(sent))))
    t = raw.signals["theta"].t
    assert t.size == 200 and np.all(np.diff(t[:100]) > 0.09) and np.all(np.diff(t[100:]) > 0.09)
    assert any("starts again 1 times" in n for n in raw.notes), raw.notes


def _restamp(path: Path, which: Callable[[bytes], bool], stamp: Callable[[int], int]) -> None:
    """Each MAVLink 2 record whose packet ``which`` picks gets ``stamp(old)`` as its time."""
    buf = bytearray(path.read_bytes())
    i = 0
    while i < len(buf):
        size = 8 + buf[i + 9] + 12
        if which(bytes(buf[i + 8 : i + size])):
            (old,) = struct.unpack(">Q", buf[i : i + 8])
            buf[i : i + 8] = struct.pack(">Q", stamp(old))
        i += size
    path.write_bytes(bytes(buf))


def test_telemetry_from_a_ground_station_whose_clock_was_never_set_reads(tmp_path):
    """Stamps 30 s after 1970 (a ground station without a clock): telemetry all the same."""
    sent = _flight()
    path = _write(tmp_path / "1970.tlog", sent, _delays(len(sent)))
    _restamp(path, lambda p: True, lambda t: t - T0 + 30_000_000)
    raw = _read(path)
    assert raw.format == "tlog" and raw.signals["theta"].t.size == 200
    np.testing.assert_allclose(np.diff(raw.signals["theta"].t), 0.1, atol=1e-9)


def test_one_stamp_damaged_early_moves_no_clock(tmp_path):
    """One ATTITUDE's record time 2 s early (a flipped bit): each boot's offset is its
    delays' 2nd percentile, not the single least, so theta and the fin stay together."""
    sent = _flight()
    path = _write(tmp_path / "early.tlog", sent, _delays(len(sent)))
    seen = [0]

    def attitude_100(p: bytes) -> bool:
        if p[7] != 30:
            return False
        seen[0] += 1
        return seen[0] == 100

    _restamp(path, attitude_100, lambda t: t - 2_097_152)
    raw = _read(path)
    np.testing.assert_allclose(raw.signals["delta"].t, raw.signals["theta"].t[::2], atol=0.03)


def test_a_parameter_with_a_damaged_stamp_is_kept(tmp_path):
    """SERVO3_FUNCTION's record stamped 2^64 - 1: skipped, it would leave the elevator
    unknown (a law parameter, its default): it is kept, at the time of the one before."""
    sent = _flight()
    path = _write(tmp_path / "param.tlog", sent, _delays(len(sent)))
    _restamp(path, lambda p: p[7] == 22, lambda t: 2**64 - 1)  # PARAM_VALUE's id
    raw = _read(path)
    assert raw.parameters.initial == {"SERVO3_FUNCTION": 19.0}
    assert "delta" in raw.signals


def test_the_vehicle_is_the_one_whose_attitude_the_log_holds(tmp_path):
    """A companion (1, 2) sends the first HEARTBEAT; the autopilot (1, 1) sends every
    ATTITUDE: the autopilot is read, the note says why."""
    comp = _mavlink((1, 2))
    sent = [(0.0, comp.heartbeat_encode(12, 3, 128 | 1, 0, 4, 3).pack(comp))] + _flight()
    raw = _read(_write(tmp_path / "companion.tlog", sent, _delays(len(sent))))
    assert raw.signals["theta"].t.size == 200
    assert any("(1, 1), the one that sent the most ATTITUDEs" in n for n in raw.notes)


@pytest.mark.parametrize(
    ("name", "value"), [("SERVO3_TRIM", 0.0), ("SERVO3_TRIM", 1000.0), ("SERVO3_MAX", 1e30)]
)
def test_an_elevator_range_that_is_no_servos_is_named(tmp_path, name, value):
    """SERVO3_TRIM 0 or below MIN, SERVO3_MAX 1e30: no PWM-to-command mapping is read from
    them (it gave "fin on its limit 100 %" or a scale of 2e-30); delta is missing, and the
    reason names the parameters and the mapping to give instead."""
    mav = _mavlink()
    sent = _flight()
    sent.insert(1, (0.0, mav.param_value_encode(name.encode(), value, 9, 3, 1).pack(mav)))
    path = _write(tmp_path / "servo.tlog", sent, _delays(len(sent)))
    raw, _, _ = read_raw(path, ConfigTable({"controller": {"type": "none"}}, "mine"), partial=True)
    assert "delta" not in raw.signals
    why = raw.missing["delta"]
    assert "SERVO3_MIN, SERVO3_TRIM, SERVO3_MAX" in why and "offset = -3.75" in why
