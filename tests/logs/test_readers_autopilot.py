"""The autopilot and bag readers: real PX4 and ArduSub logs read in place against their
README's figures; logs auvid writes by the formats' specifications read back by pyulog and
pymavlink as real ones are; auvid's own ULog reader against pyulog, value for value; the
log's own config (signals, law, gains, rate) and a partial --config merged over it key by
key; the flying spans; damage (cut off, corrupt inside); content over suffix; and no
autopilot library imported for --help or a CSV/MCAP read."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auvid.config.logconfig import ConfigTable
from auvid.config.merge import merge_config
from auvid.errors import LogError
from auvid.logs import read_log, read_raw
from auvid.logs.flying import flying_spans
from auvid.logs.readers import choose, probe
from auvid.logs.writers_autopilot import write_dataflash, write_ulog
from auvid.synth import simulate_flight

from ..conftest import ROOT, ardusub_params
from .ulog_reference import _msg, assert_same_as_pyulog, crafted_ulog

AUTOPILOT = ROOT.parent / "shared" / "data" / "real" / "autopilot"
ULG = AUTOPILOT / "px4-mc-sitl-events.ulg"
BIN = AUTOPILOT / "ardusub-bench-small.bin"
TLOG = AUTOPILOT / "ardusub-surface-small.tlog"
real = pytest.mark.skipif(
    not AUTOPILOT.is_dir(), reason=f"no real autopilot logs at {AUTOPILOT} (../shared/data/real)"
)

UUV = {"UUV_PITCH_P": 4.0, "UUV_PITCH_D": 1.5}


def _rate(raw, name):
    return next(s.rate_hz for s in raw.sources if s.name == name)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """An ArduSub .bin (MANUAL, then STABILIZE; ATC_RAT_PIT_P changed at 40 s) and a PX4
    UUV .ulg (MANUAL, then AUTO_MISSION), both armed from 10 s."""
    d = tmp_path_factory.mktemp("autopilot")
    sub = simulate_flight(
        "ardupilot",
        ardusub_params(),
        duration_s=60,
        rate_hz=25,
        modes=((0.0, 19), (12.0, 0)),
        changes=((40.0, "ATC_RAT_PIT_P", 0.9),),
        firmware="ArduSub V4.5.1 (abcdef12)",
    )
    uuv = simulate_flight("px4-uuv", UUV, duration_s=60, rate_hz=50, modes=((0.0, 0), (12.0, 3)))
    uuv_changes = simulate_flight(
        "px4-uuv",
        UUV,
        duration_s=30,
        rate_hz=50,
        modes=((0.0, 0), (5.0, 3)),
        changes=((12.0, "UUV_PITCH_P", 3.5), (20.0, "UUV_PITCH_D", 1.25)),
    )
    return {
        "bin": write_dataflash(d / "sub.bin", sub),
        "bin45": write_dataflash(d / "sub45.bin", sub, att_floats=True),
        "ulg": write_ulog(d / "uuv.ulg", uuv),
        "old.ulg": write_ulog(d / "old.ulg", uuv, legacy_names=True),
        "busy.ulg": write_ulog(d / "busy.ulg", uuv_changes, filler_bytes_per_s=20_000),
        "flights": {"bin": sub, "ulg": uuv},
    }


# --- real logs, read in place ---------------------------------------------------------------


@real
def test_real_px4_ulog_reads_as_its_readme_says():
    raw, cfg, used = read_raw(ULG, None)
    assert raw.format == "ulog" and used == f"chosen from {ULG.name}"
    ap = raw.autopilot
    assert ap.autopilot == "PX4" and ap.mav_type == 2 and ap.firmware.startswith("v1.")
    p = raw.parameters.initial
    want = {"MC_PITCH_P": 6.5, "MC_PITCHRATE_P": 0.15, "MC_PITCHRATE_I": 0.2}
    want |= {"MC_PITCHRATE_D": 0.003, "MC_PITCHRATE_FF": 0.0, "MC_PITCHRATE_K": 1.0}
    want |= {"IMU_GYRO_CUTOFF": 40.0, "IMU_GYRO_RATEMAX": 800.0, "SYS_AUTOSTART": 10017.0}
    assert {k: p[k] for k in want} == want
    for name, hz in (
        ("vehicle_attitude", 20),
        ("vehicle_angular_velocity", 50),
        ("vehicle_attitude_setpoint", 20),
        ("vehicle_torque_setpoint", 50),
    ):
        assert _rate(raw, name) == pytest.approx(hz, rel=0.02), name
    units = {s: raw.signals[s].unit for s in raw.signals}
    assert units == {"theta": "rad", "q": "rad/s", "theta_r": "rad", "delta": "normalised"}
    assert np.degrees(raw.signals["theta"].values).min() > -0.3
    assert np.degrees(raw.signals["theta"].values).max() < 0.6  # no excitation
    # the law from the parameters
    assert cfg.controller.type == "px4-mc" and cfg.controller.rate_hz == 800.0
    assert cfg.controller.pitch_p == 6.5 and cfg.controller.fin_per_command_deg is None
    assert raw.config_choices["controller.rate_hz"] == "ULog parameters IMU_GYRO_RATEMAX"
    # arming and modes: takeoff, loiter, return
    tl = raw.timeline
    assert [m.number for m in tl.modes if tl.arming[1].t_s <= m.t_s] == [17, 4, 5, 4]
    assert [a.armed for a in tl.arming] == [False, True, False]
    spans = flying_spans(raw, ("MC_PITCH_P",)).spans
    assert [s.mode for s in spans] == ["AUTO_TAKEOFF", "AUTO_RTL"]  # loiter < 1 s left out
    assert 14 < spans[0].start_s < 16 and 29 < spans[-1].end_s < 31


@real
def test_real_ardusub_bench_bin_reads_and_never_flies():
    raw, cfg, _ = read_raw(BIN, None)
    ap = raw.autopilot
    assert (ap.autopilot, ap.firmware, ap.mav_type) == ("ArduSub", "V4.1.0 (89639005)", 12)
    assert "FRAME_CONFIG 1" in ap.vehicle_type
    p = raw.parameters.initial
    want = {"ATC_ANG_PIT_P": 6.0, "ATC_RAT_PIT_P": 0.135, "ATC_RAT_PIT_I": 0.09}
    want |= {"ATC_RAT_PIT_D": 0.0036, "ATC_RAT_PIT_FF": 0.0, "ATC_RAT_PIT_IMAX": 0.444}
    want |= {"ATC_RAT_PIT_FLTT": 30.0, "ATC_RAT_PIT_FLTD": 30.0, "SCHED_LOOP_RATE": 200.0}
    assert {k: p[k] for k in want} == want
    for name, hz in (("ATT", 10), ("RATE", 10), ("IMU", 25)):
        assert _rate(raw, name) == pytest.approx(hz, rel=0.02), name
    theta = raw.signals["theta"]
    assert theta.unit == "deg" and theta.t[-1] - theta.t[0] == pytest.approx(23.6, abs=0.1)
    assert raw.signals["q"].unit == "deg/s" and raw.signals["delta"].unit == "normalised"
    assert np.all(raw.signals["delta"].values == 0)  # the pitch command is constant 0
    assert cfg.controller.type == "ardupilot" and cfg.controller.rate_hz == 200.0
    assert [m.number for m in raw.timeline.modes] == [19]  # MANUAL
    flying = flying_spans(raw, ("ATC_RAT_PIT_P",))
    assert flying.spans == () and flying.why == "never armed (ARM.ArmState)"


@real
def test_real_bin_columns_agree_with_dfreader():
    """The numpy decode at the indexer's offsets against DFReader's own parse."""
    from pymavlink import DFReader

    raw, _, _ = read_raw(BIN, None, partial=True)
    ref = DFReader.DFReader_binary(str(BIN))
    rows: dict[str, list] = {"ATT": [], "RATE": []}
    while (m := ref.recv_match(type=["ATT", "RATE"])) is not None:
        rows[m.get_type()].append(m)
    pitch = np.radians([m.Pitch for m in rows["ATT"]])
    assert np.array_equal(raw.signals["theta"].values, pitch)
    assert np.array_equal(raw.signals["delta"].values, [m.POut for m in rows["RATE"]])
    t_ref = np.array([m.TimeUS for m in rows["ATT"]]) * 1e-6
    np.testing.assert_allclose(np.diff(raw.signals["theta"].t), np.diff(t_ref), atol=1e-9)


@real
def test_real_ardusub_tlog_reads_its_telemetry():
    raw, cfg, _ = read_raw(TLOG, None, partial=True)
    ap = raw.autopilot
    assert ap.autopilot == "ArduSub" and ap.firmware.startswith("V4.1.1")
    assert _rate(raw, "ATTITUDE") == pytest.approx(20, rel=0.02)
    assert _rate(raw, "SERVO_OUTPUT_RAW") == pytest.approx(2, rel=0.05)
    assert "ATTITUDE_TARGET" not in {s.name for s in raw.sources}
    p = raw.parameters.initial
    assert p["ATC_ANG_PIT_P"] == 10.0 and p["ATC_RAT_PIT_D"] == 0.01
    armed = [a for a in raw.timeline.arming if a.armed]
    assert len(armed) == 1 and 205 < armed[0].t_s < 208
    assert [m.mode for m in raw.timeline.modes] == ["MANUAL"]
    assert "delta" in raw.missing and "elevator" in raw.missing["delta"]
    why = flying_spans(raw).why
    assert why == "armed only in modes where the pitch loop is open (MANUAL; HEARTBEAT.custom_mode)"
    # a fit's read refuses for the flight first: no signal mapped would make it fly
    with pytest.raises(LogError, match="armed only in modes where the pitch loop is open"):
        read_raw(TLOG, None)


@real
@pytest.mark.parametrize("src", [ULG, BIN, TLOG], ids=lambda p: p.suffix)
def test_real_logs_are_claimed_by_content_whatever_their_name(tmp_path, src):
    kind = {".ulg": "ulog", ".bin": "dataflash", ".tlog": "tlog"}[src.suffix]
    for name in ("flight.csv", "flight", "flight.mcap", "flight.ulg", "flight.bin"):
        dst = tmp_path / name
        dst.write_bytes(src.read_bytes()[:8192])
        assert choose(probe(dst)).name == kind, name


# --- logs auvid writes, read back as real ones are --------------------------------------------


def test_written_ulog_reads_in_pyulog_as_px4_writes_it(written):
    from pyulog import ULog

    u = ULog(str(written["ulg"]))
    att = u.get_dataset("vehicle_attitude").data
    fl = written["flights"]["ulg"]
    pitch = 2 * np.arcsin(att["q[2]"].astype(float))  # q = (cos, 0, sin, 0) of theta / 2
    np.testing.assert_allclose(pitch, fl.theta, atol=1e-6)
    assert u.initial_parameters["UUV_PITCH_P"] == pytest.approx(4.0)
    assert u.initial_parameters["MAV_TYPE"] == 12
    assert u.msg_info_dict["sys_name"] == "PX4"
    nav = u.get_dataset("vehicle_status").data["nav_state"]
    assert set(np.unique(nav)) == {0, 3}
    assert not u.file_corruption


# --- auvid's ULog reader, with pyulog as the reference ---------------------------------------

FIT_TOPICS = [
    "actuator_controls_0",
    "vehicle_angular_velocity",
    "vehicle_attitude",
    "vehicle_attitude_setpoint",
    "vehicle_control_mode",
    "vehicle_status",
    "vehicle_torque_setpoint",
]


def _both(path, topics):
    from pyulog import ULog

    from auvid.logs.readers.ulog.scan import scan_ulog

    return scan_ulog(path, topics), ULog(str(path), topics)


@real
@pytest.mark.parametrize("topics", [None, FIT_TOPICS], ids=["every topic", "the fit's"])
def test_the_ulog_reader_gives_pyulogs_values_on_the_real_log(topics):
    scan, ulog = _both(ULG, topics)
    assert_same_as_pyulog(scan, ulog)
    assert len(scan.data_list) == (69 if topics is None else 6)
    assert len(scan.logged_messages) == 18 and scan.sync_count == 62
    assert scan.kept_bytes is None


@pytest.mark.parametrize("key", ["ulg", "old.ulg", "busy.ulg"])
@pytest.mark.parametrize("topics", [None, FIT_TOPICS], ids=["every topic", "the fit's"])
def test_the_ulog_reader_gives_pyulogs_values_on_written_logs(written, key, topics):
    scan, ulog = _both(written[key], topics)
    assert_same_as_pyulog(scan, ulog)
    if key == "busy.ulg":  # in-flight changes, stamped as pyulog stamps them
        assert [c[1:] for c in scan.changed_parameters] == [
            ("UUV_PITCH_P", 3.5),
            ("UUV_PITCH_D", 1.25),
        ]


@pytest.mark.parametrize("topics", [None, ["topic"], ["other"], ["none of them"]])
def test_the_ulog_reader_decodes_every_message_type_and_layout_as_pyulog(tmp_path, topics):
    """Nested types, arrays, inner and trailing padding, two instances of one topic, info
    of every kind, defaults, in-flight changes and info, logging, tagged logging, dropouts,
    syncs, removals and types both skip; DATA stamps out of order."""
    scan, ulog = _both(crafted_ulog(tmp_path / "crafted.ulg"), topics)
    assert_same_as_pyulog(scan, ulog)
    if topics is None:
        d = {(x.name, x.multi_id): x for x in scan.data_list}
        assert "pts[1].v[2]" in d["topic", 1].data and "in.a.v[0]" in d["topic", 0].data
        assert "_padding0[2]" in d["topic", 0].data  # inner padding is a field
        assert not [
            f for f in d["topic", 0].data if f.startswith("_padding1")
        ]  # trailing: not logged


def test_a_read_through_pyulog_gives_the_same_raw_log(written, monkeypatch):
    """read_raw by auvid's reader and by the bounded pyulog fallback: the same signals,
    sources, parameters, timeline and config."""
    from auvid.logs.readers.ulog import scan

    ours = [read_raw(written["busy.ulg"], None, partial=p) for p in (False, True)]

    def leave(*args, **kwargs):
        raise scan.Unhandled("the test leaves it to pyulog", 0, False)

    monkeypatch.setattr(scan, "scan_ulog", leave)
    theirs = [read_raw(written["busy.ulg"], None, partial=p) for p in (False, True)]
    for (a, ca, ua), (b, cb, ub) in zip(ours, theirs, strict=True):
        assert (ca, ua) == (cb, ub)
        assert repr(a.sources) == repr(b.sources)  # repr: NaN samples compare equal
        assert (a.parameters, a.timeline, a.autopilot, a.notes) == (
            b.parameters,
            b.timeline,
            b.autopilot,
            b.notes,
        )
        assert a.signals.keys() == b.signals.keys()
        for k in a.signals:
            assert np.array_equal(a.signals[k].t, b.signals[k].t)
            assert np.array_equal(a.signals[k].values, b.signals[k].values, equal_nan=True)


def _with_message(data: bytes, extra: bytes, after: bytes = b"A") -> bytes:
    """``data`` with ``extra`` inserted before its first message of type ``after``."""
    at = 16
    while data[at + 2] != after[0]:
        at += 3 + int.from_bytes(data[at : at + 2], "little")
    return data[:at] + extra + data[at:]


def test_what_the_ulog_reader_leaves_to_pyulog_is_read_by_pyulog(written, tmp_path):
    """A subscription added twice, and a DATA message too short for its msg_id: pyulog's
    own ways, so pyulog reads them (in a bounded child), as it would in-process."""
    from auvid.logs.readers.ulog.read import parse_pyulog
    from auvid.logs.readers.ulog.scan import Unhandled, scan_ulog

    data = written["ulg"].read_bytes()
    again = _msg("A", (0).to_bytes(1, "little") + (77).to_bytes(2, "little") + b"vehicle_status")
    cases = {
        "twice.ulg": _with_message(data, again, b"D"),
        "short.ulg": data + _msg("D", b"\x01"),
    }
    for name, content in cases.items():
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(Unhandled) as e:
            scan_ulog(p)
        assert not e.value.corrupt
        raw, _, _ = read_raw(p, None, partial=True)
        ref = parse_pyulog(p, None).ulog
        assert not ref.file_corruption
        counts = {
            (d.name if d.multi_id == 0 else f"{d.name}.{d.multi_id}"): len(d.data["timestamp"])
            for d in ref.data_list
        }
        assert {s.name: s.count for s in raw.sources} == counts, name


def test_a_corrupt_ulog_is_refused_as_it_is_and_salvaged_by_pyulog(written, tmp_path):
    """A DATA message of an id no subscription has: pyulog calls the log corrupt, so
    auvid refuses it without parsing it, and --salvage reads it with pyulog."""
    data = written["ulg"].read_bytes()
    bad = tmp_path / "orphan.ulg"
    bad.write_bytes(_with_message(data, _msg("D", (999).to_bytes(2, "little") + bytes(8)), b"D"))
    with pytest.raises(LogError, match="corrupt inside .*no subscription.*pass --salvage") as e:
        read_raw(bad, None)
    assert str(e.value).startswith(str(bad)) and "\n" not in str(e.value)
    raw, _, _ = read_raw(bad, None, salvage=True)
    assert any("--salvage" in n for n in raw.notes)
    whole, _, _ = read_raw(written["ulg"], None)
    assert np.array_equal(raw.signals["theta"].values, whole.signals["theta"].values)


def test_written_dataflash_reads_in_dfreader_as_ardupilot_writes_it(written):
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(written["bin"]))
    params = {}
    atts = []
    modes = []
    while (m := r.recv_match(type=["PARM", "ATT", "MODE"])) is not None:
        if m.get_type() == "PARM":
            params.setdefault(m.Name, m.Value)
        elif m.get_type() == "ATT":
            atts.append(m.Pitch)
        else:
            modes.append(m.ModeNum)
    assert params["ATC_RAT_PIT_P"] == pytest.approx(0.8)
    assert modes == [19, 0]
    fl = written["flights"]["bin"]
    np.testing.assert_allclose(atts, np.degrees(fl.theta), atol=0.006)  # centidegrees
    assert r.formats[r.name_to_id["ATT"]].units[4] == "deg"


@pytest.mark.parametrize("key", ["bin", "bin45", "ulg", "old.ulg"])
def test_written_logs_read_back_with_their_own_config(written, key):
    raw, cfg, used = read_raw(written[key], None)
    fl = written["flights"]["bin" if "bin" in key else "ulg"]
    tol = 1e-4 if key == "bin" else 1e-6  # centidegrees, or float32
    n = fl.t_s.size
    np.testing.assert_allclose(raw.signals["theta"].values[:n], fl.theta, atol=tol)
    np.testing.assert_allclose(raw.signals["q"].values[:n], fl.q, atol=1e-5)
    np.testing.assert_allclose(raw.signals["delta"].values[:n], fl.command, atol=1e-6)
    assert cfg.controller.type == ("ardupilot" if "bin" in key else "px4-uuv")
    assert cfg.signals.unit == "rad"
    assert read_log(written[key]).config_source == f"chosen from {written[key].name}"


def test_flying_spans_follow_arming_modes_and_split_at_a_change_of_the_law(written):
    raw, cfg, _ = read_raw(written["bin"], None)
    names = cfg.controller.parameters().keys()
    flying = flying_spans(raw, names)
    assert [(s.mode, round(s.start_s, 3), round(s.end_s, 3)) for s in flying.spans] == [
        ("STABILIZE", 12.0, 40.0),
        ("STABILIZE", 40.0, 70.0),
    ]
    assert flying.splits == (("ATC_RAT_PIT_P", 40.0),)
    assert cfg.controller.rate_p == 0.8  # the gains in force when the loop first flies
    raw, _, _ = read_raw(written["ulg"], None)
    assert [s.mode for s in flying_spans(raw).spans] == ["AUTO_MISSION"]  # UUV: not MANUAL


def test_a_partial_config_replaces_only_the_keys_it_gives(written, tmp_path):
    user = {"controller": {"fin_per_command_deg": -20.0}, "conditioning": {"start_s": 12.0}}
    raw, cfg, used = read_raw(written["bin"], ConfigTable(user, "mine.toml", tmp_path))
    assert cfg.controller.type == "ardupilot" and cfg.controller.fin_per_command_deg == -20.0
    assert cfg.controller.angle_p == 4.5 and cfg.conditioning.start_s == 12.0
    assert cfg.signals.theta.source == "ATT:Pitch"
    assert used == f"mine.toml over the config chosen from {written['bin'].name}"
    assert raw.config_choices["controller.fin_per_command_deg"] == "mine.toml"
    # another law replaces the whole table; a signal replaces that signal only
    other = {"controller": {"type": "pid", "kp": -1.0, "kd": -0.5}, "signals": {"q": "IMU:GyrY"}}
    raw, cfg, _ = read_raw(written["bin"], ConfigTable(other, "pid.toml", tmp_path))
    assert cfg.controller.type == "pid" and cfg.signals.q.source == "IMU:GyrY"
    assert cfg.signals.theta.source == "ATT:Pitch" and raw.signals["q"].unit == "rad/s"


def test_merge_rules():
    log = {
        "signals": {"unit": "rad", "theta": {"source": "ATT:Pitch", "scale": 0.017}, "q": "RATE:P"},
        "controller": {"preset": "ardupilot", "params": {"ATC_ANG_PIT_P": 6.0}, "params_from": "x"},
        "fit": {"tau_s": 1.0},
    }
    assert merge_config(log, {}) == log
    m = merge_config(log, {"signals": {"theta": "ATT:Roll"}, "fit": {"starts": 3}})
    assert m["signals"] == {"unit": "rad", "theta": "ATT:Roll", "q": "RATE:P"}
    assert m["fit"] == {"tau_s": 1.0, "starts": 3}
    m = merge_config(log, {"signals": {"unit": "deg", "theta": "a"}})
    assert m["signals"] == {"unit": "deg", "theta": "a"}  # another unit: the user's table
    m = merge_config(log, {"controller": {"params": "vehicle.param"}})
    assert m["controller"] == {"preset": "ardupilot", "params": "vehicle.param"}
    m = merge_config(log, {"controller": {"preset": "px4-mc", "params": "p.params"}})
    assert m["controller"] == {"preset": "px4-mc", "params": "p.params"}
    assert log["controller"]["params_from"] == "x"  # the inputs are not changed


def test_an_ardupilot_plane_log_asks_for_a_controller_in_one_line(tmp_path):
    plane = simulate_flight(
        "ardupilot", ardusub_params(), duration_s=20, firmware="ArduPlane V4.5.0 (1)"
    )
    path = write_dataflash(tmp_path / "plane.bin", plane)
    with pytest.raises(LogError) as e:
        read_raw(path, None)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(path))
    assert "ArduPlane's pitch law (PTCH_RATE_*) has no auvid preset yet" in msg
    raw, cfg, _ = read_raw(path, None, partial=True)
    assert cfg is None and raw.autopilot.autopilot == "ArduPlane"


# --- damage ---------------------------------------------------------------------------------


@pytest.mark.parametrize("key", ["bin", "ulg"])
def test_a_log_cut_off_mid_write_is_read_to_its_last_whole_message(written, tmp_path, key):
    data = written[key].read_bytes()
    cut = tmp_path / f"cut{written[key].suffix}"
    cut.write_bytes(data[: len(data) - 1000 - 7])
    raw, _, _ = read_raw(cut, None)
    (note,) = [n for n in raw.notes if "ends mid-message" in n]
    assert "bytes" in note and "lost" in note
    whole, _, _ = read_raw(written[key], None)
    n = raw.signals["theta"].t.size
    assert 0 < whole.signals["theta"].t.size - n < 60
    assert np.array_equal(raw.signals["theta"].values, whole.signals["theta"].values[:n])


def test_a_dataflash_log_corrupt_inside_needs_salvage(written, tmp_path):
    data = bytearray(written["bin"].read_bytes())
    mid = len(data) // 2
    data[mid : mid + 40] = b"\x00" * 40  # records destroyed in the middle
    bad = tmp_path / "bad.bin"
    bad.write_bytes(bytes(data))
    with pytest.raises(LogError, match="corrupt inside .*pass --salvage") as e:
        read_raw(bad, None)
    assert str(e.value).startswith(str(bad)) and "\n" not in str(e.value)
    raw, _, _ = read_raw(bad, None, salvage=True)
    assert any("--salvage" in n for n in raw.notes)


def test_a_ulog_with_recursive_formats_is_refused_in_one_line(tmp_path):
    from auvid.logs.writers_autopilot import _ulog_msg

    head = b"ULog\x01\x12\x35\x01" + (1).to_bytes(8, "little")
    fmt = _ulog_msg(b"F", b"a:b[100] x;") + _ulog_msg(b"F", b"b:a[100] y;")
    p = tmp_path / "loop.ulg"
    p.write_bytes(head + _ulog_msg(b"B", bytes(40)) + fmt + _ulog_msg(b"A", b"\x00\x00\x00a"))
    with pytest.raises(LogError, match="nested deeper than|larger than a ULog message") as e:
        read_raw(p, None)
    assert str(e.value).startswith(str(p))


# --- bags ---------------------------------------------------------------------------------


def _bags(tmp_path):
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    custom = "float64 pitch\nfloat64 rate\nfloat64 fin\nfloat64 cmd\n"
    out = {}
    for name, store in (("ros1.bag", Stores.ROS1_NOETIC), ("db3", Stores.ROS2_HUMBLE)):
        ts = get_typestore(store)
        ts.register(get_types_from_msg(custom, "auv_msgs/msg/Pitch"))
        cls = ts.types["auv_msgs/msg/Pitch"]
        path = tmp_path / name
        if name == "ros1.bag":
            writer = Writer1(path)
        else:
            writer = Writer2(path, version=8, storage_plugin=StoragePlugin.SQLITE3)
        with writer as w:
            c = w.add_connection("/pitch", "auv_msgs/msg/Pitch", typestore=ts)
            for k in range(300):
                m = cls(pitch=math.sin(k / 20), rate=math.cos(k / 20) / 20, fin=0.1, cmd=0.0)
                raw = (
                    ts.serialize_ros1(m, cls.__msgtype__)
                    if name == "ros1.bag"
                    else (ts.serialize_cdr(m, cls.__msgtype__))
                )
                w.write(c, 1_000_000_000 + k * 20_000_000, raw)
        out[name] = path
    return out


BAG_CONFIG = """[signals]
unit = "rad"
theta = "/pitch:pitch"
q = "/pitch:rate"
delta = "/pitch:fin"
theta_r = "/pitch:cmd"
[controller]
kp = -1.0
kd = -0.5
"""


def test_bags_are_decoded_from_their_own_definitions_custom_types_included(tmp_path):
    cfg = tmp_path / "bag.toml"
    cfg.write_text(BAG_CONFIG)
    bags = _bags(tmp_path)
    for name, path in bags.items():
        log = read_log(path, cfg)
        assert log.format == ("rosbag1" if name == "ros1.bag" else "rosbag2")
        np.testing.assert_allclose(log.theta[:50], np.sin(np.arange(50) / 20), atol=1e-12)
    disguised = shutil.copy(bags["ros1.bag"], tmp_path / "flight.mcap")
    assert choose(probe(Path(disguised))).name == "rosbag1"
    with pytest.raises(LogError, match="needs --config"):
        read_log(bags["db3"])


# --- imports --------------------------------------------------------------------------------


def test_help_and_csv_or_mcap_reads_import_no_autopilot_library():
    libs = ("pyulog", "pymavlink", "rosbags")
    s = ROOT / "sample_logs"
    code = (
        "import sys\nfrom auvid.cli import main\nimport auvid\n"
        "args = sys.argv[1:]\n"
        "if args: auvid.read_log(*args)\n"
        "else:\n"
        "    sys.argv = ['auvid', '--help']\n"
        "    try: main()\n"
        "    except SystemExit: pass\n"
        f"print(','.join(m for m in {libs!r} if m in sys.modules), file=sys.stderr)"
    )
    for args in (
        (),
        (str(s / "vt475-nominal.mcap"),),
        (str(s / "vt475-nominal.csv"), str(ROOT / "configs" / "vt475-nominal.toml")),
    ):
        out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        assert out.stderr.strip().splitlines()[-1:] in ([], [""]), (args, out.stderr)


@real
def test_source_rates_are_rates_or_none():
    """The bench .bin's format records all come at its start (152 FMT within a
    millisecond): no rate, where it read 393 939 Hz; the SITL ULog's rtl_time_estimate
    stamps its first messages 0 (not yet set): its rate is its messages' inside the log,
    0.64 Hz measured, where it read 1.3e-8 Hz."""
    raw, _, _ = read_raw(BIN, None, partial=True)
    rates = {s.name: s.rate_hz for s in raw.sources}
    assert rates["FMT"] is None and rates["MULT"] is None and rates["EV"] is None
    assert rates["ATT"] == pytest.approx(10, rel=0.02)
    raw, _, _ = read_raw(ULG, None, partial=True)
    rates = {s.name: s.rate_hz for s in raw.sources}
    assert rates["rtl_time_estimate"] == pytest.approx(0.64, rel=0.05)
