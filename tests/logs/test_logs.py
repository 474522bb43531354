"""Log readers and conditioning, on the sample logs, on damaged input and on real bags."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from auvid.config import load_log_config, parse_log_config
from auvid.errors import ConfigError, LogError
from auvid.logs import read_log

from ..conftest import REAL_DATA, ROOT

S = ROOT / "sample_logs"
NOMINAL_CFG = ROOT / "configs" / "vt475-nominal.toml"


def test_ros2_json_and_csv_samples_give_the_same_signals():
    ros = read_log(S / "vt475-nominal.mcap")
    js = read_log(S / "vt475-nominal.json.mcap")
    csv = read_log(S / "vt475-nominal.csv", NOMINAL_CFG)
    # CSV and JSON hold 6 decimals of degrees: 1e-6 deg = 1.7e-8 rad.
    for name in ("theta", "q", "delta", "theta_r"):
        assert_allclose(getattr(js, name), getattr(csv, name), atol=2e-8)
    # The ROS 2 IMU stamps are jittered by up to 2 ms (a tenth of the period): each belongs to
    # its grid point, so the ROS 2 log holds the very samples of the CSV, every one of them.
    assert ros.n == csv.n == 9001
    for name in ("theta", "q", "delta", "theta_r"):
        assert_allclose(getattr(ros, name), getattr(csv, name), atol=2e-8)
    assert ros.rate_hz == 50.0 and ros.config_source.startswith("embedded")


def test_explicit_config_wins_over_embedded_and_says_so(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        'name = "mine"\n[signals]\nunit = "deg"\ntheta = "/pitch_axis:theta_deg"\n'
        'q = "/pitch_axis:q_dps"\ndelta = "/pitch_axis:fin_deg[0]"\n'
        'theta_r = "/pitch_axis:theta_ref_deg"\n[controller]\nkp = -1.0\nkd = -0.5\n'
    )
    log = read_log(S / "vt475-nominal.json.mcap", cfg)
    assert log.config.name == "mine" and "overrides" in log.config_source


def test_real_ros2_bag_pitch_from_pose():
    """README reference values: -11.662 .. 14.690 deg, first message -11.587 deg."""
    bag = REAL_DATA / "cub_stabilize_2025_11_13.mcap"
    if not bag.exists():
        pytest.skip("../shared/data/real is not present in this clone")
    pose = "/cub1/pose:pose.orientation"
    cfg = parse_log_config(
        {
            "signals": {
                "unit": "rad",
                "theta": {"source": pose, "transform": "pitch_from_quaternion"},
                "q": "/cub1/pose:pose.position.x",
                "delta": "/cub1/pose:pose.position.y",
                "theta_r": "/cub1/pose:pose.position.z",
            },
            "controller": {"type": "none"},
        },
        "cub.toml",
    )
    from auvid.logs import read_raw

    raw, _, _ = read_raw(bag, cfg)
    th = np.degrees(raw.signals["theta"].values)
    assert th.size == 19703
    assert_allclose([th.min(), th.max(), th[0]], [-11.662, 14.690, -11.587], atol=1e-3)
    assert_allclose(th.mean(), 0.635, atol=1e-3)


@pytest.mark.parametrize("bag", ["rosbag2_talker.mcap", "rosbag2_cdr_test_0.mcap"])
def test_bags_without_pitch_list_their_topics(bag):
    p = REAL_DATA / bag
    if not p.exists():
        pytest.skip("../shared/data/real is not present in this clone")
    with pytest.raises(LogError, match="; its topics: ") as e:
        read_log(p, NOMINAL_CFG.parent / "vt475-ros2.toml")
    assert "/" in str(e.value)


def _csv(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _rows(n=600, f=lambda k: (k * 0.02, 1.0, 0.0, 0.5, 2.0 if (k // 100) % 2 else -2.0)):
    return "t,theta,q,delta,theta_r\n" + "".join(
        ",".join(str(x) for x in f(k)) + "\n" for k in range(n)
    )


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (_rows().replace("theta_r", "theta_ref"), "did you mean 'theta_ref'"),
        (_rows(f=lambda k: (k * 0.02, "abc" if k == 7 else 1.0, 0, 0, 1)), "row 9"),
        (_rows(f=lambda k: (k * 0.02, "nan" if 100 < k < 200 else 1.0, 0, 0, 1)), "NaN"),
        (_rows(f=lambda k: ((k if k != 50 else 48) * 0.02, 1, 0, 0, 1)), "backwards"),
        (_rows(f=lambda k: ((k if k != 50 else 49) * 0.02, 1, 0, 0, 1)), "duplicated"),
        (_rows(n=5), "too short"),
    ],
)
def test_bad_csv_input_is_named(tmp_path, content, needle):
    with pytest.raises(LogError, match=needle):
        read_log(_csv(tmp_path, content), NOMINAL_CFG)


def test_short_nan_gap_is_bridged_and_reported(tmp_path):
    p = _csv(tmp_path, _rows(f=lambda k: (k * 0.02, "nan" if k in (40, 41) else 1.0, 0, 0, 1)))
    log = read_log(p, NOMINAL_CFG)
    assert log.conditioning.signals["theta"].filled_nan == 2
    assert np.all(np.isfinite(log.theta))


def test_degrees_logged_as_radians_are_caught(tmp_path):
    p = _csv(tmp_path, _rows(f=lambda k: (k * 0.02, 12.0, 0, 0, 1)))
    cfg = load_log_config(NOMINAL_CFG)
    from dataclasses import replace

    cfg = replace(cfg, signals=replace(cfg.signals, unit="rad"))
    with pytest.raises(LogError, match='unit = "deg"'):
        read_log(p, cfg)


def test_missing_file_and_non_log_files(tmp_path):
    with pytest.raises(LogError, match="no such log file"):
        read_log(tmp_path / "nope.mcap", NOMINAL_CFG)
    b = tmp_path / "x.dat"
    b.write_bytes(b"\x00\x01\x02" * 100)
    with pytest.raises(LogError, match=r"binary content .*auvid reads MCAP \(\.mcap\), PX4 ULog"):
        read_log(b, NOMINAL_CFG)


def test_truncated_mcap_says_how_far_and_salvage_reads_the_rest(tmp_path):
    data = (S / "vt475-nominal.json.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogError, match="--salvage") as e:
        read_log(cut)
    assert "truncated or corrupt" in str(e.value) and "bytes" in str(e.value)
    # The auvid metadata record sits at the end, so the salvaged read needs --config.
    cfg = ROOT / "configs" / "vt475-json.toml"
    log = read_log(cut, cfg, salvage=True)
    assert 50 < log.duration_s < 170
    assert any("intact part" in n for n in log.conditioning.notes)


def test_field_path_that_does_not_resolve_lists_fields(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(open(ROOT / "configs" / "vt475-json.toml").read().replace("q_dps", "q_deg_s"))
    with pytest.raises(LogError, match="it has: .*q_dps"):
        read_log(S / "vt475-nominal.json.mcap", cfg)


def test_misspelt_config_key_names_the_nearest(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(open(NOMINAL_CFG).read().replace("[controller]", "[controler]"))
    with pytest.raises(ConfigError, match="'controler'.*'controller'"):
        load_log_config(cfg)


def test_every_config_key_is_documented():
    from dataclasses import fields

    from auvid.config import (
        ConditioningConfig,
        DesignSettings,
        FitSettings,
        SignalsConfig,
    )
    from auvid.control import Controller

    doc = (ROOT / "configs" / "README.md").read_text()
    for key in Controller().to_dict():
        assert f"`{key}`" in doc, key
    # a field spelt otherwise in the file: time_scale is the scale of a time table
    spelt = {"time_scale": "`time = { source"}
    for cls in (SignalsConfig, ConditioningConfig, FitSettings, DesignSettings):
        for f in fields(cls):
            assert spelt.get(f.name, f"`{f.name}`") in doc, f.name


def test_semicolon_csv_with_extra_columns_and_a_window(tmp_path):
    rows = ["time;theta;q;delta;theta_r;battery"] + [
        f"{k * 0.02:.2f};{np.sin(k / 50):.5f};0.1;0.2;{1.0 if (k // 200) % 2 else -1.0};12.1"
        for k in range(3000)
    ]
    p = tmp_path / "semi.csv"
    p.write_text("\n".join(rows) + "\n")
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        '[signals]\ntime = "time"\n[controller]\nkp = -1.0\n'
        "[conditioning]\nstart_s = 10.0\nend_s = 40.0\nrate_hz = 25.0\n"
    )
    log = read_log(p, cfg)
    assert log.rate_hz == 25.0 and log.n == 751
    assert log.conditioning.window_s == pytest.approx((10.0, 40.0))
    # theta is interpolated onto the 25 Hz grid from the 50 Hz column
    assert_allclose(log.theta, np.radians(np.sin((10.0 + log.t) / 1.0)), atol=1e-6)


def test_corrupt_mcap_is_reported_not_a_traceback(tmp_path):
    data = bytearray((S / "vt475-nominal.json.mcap").read_bytes())
    at = int(0.3 * len(data))
    data[at : at + 64] = b"\xff" * 64  # garbage inside a compressed chunk: its CRC catches it
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(LogError, match="truncated or corrupt|not a readable MCAP") as e:
        read_log(bad, ROOT / "configs" / "vt475-json.toml")
    assert str(bad) in str(e.value)


@pytest.mark.slow
def test_sample_logs_are_deterministic_and_match_the_committed_ones(tmp_path):
    """`make sample-logs` twice gives the same bytes; and the committed logs hold what the
    script makes now, to the CSV's printed precision (1e-6 deg; code changes may move the
    last bits of the simulation, which the compressed MCAP bytes would show)."""
    import importlib.util

    import pandas as pd

    spec = importlib.util.spec_from_file_location("make_sample_logs", S / "make_sample_logs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    runs = []
    for k in range(2):
        logs, cfgs = tmp_path / f"logs{k}", tmp_path / f"cfg{k}"
        logs.mkdir()
        cfgs.mkdir()
        mod.main(logs, cfgs)
        runs.append({p.name: p.read_bytes() for p in [*logs.iterdir(), *cfgs.iterdir()]})
    assert len(runs[0]) == 17 and runs[0] == runs[1]
    for name in ("vt475-nominal.csv", "vt475-sonar.csv", "vt475-tsa.csv"):
        made = pd.read_csv(tmp_path / "logs0" / name)
        committed = pd.read_csv(S / name)
        assert_allclose(made.to_numpy(), committed.to_numpy(), rtol=0, atol=2e-6)


def test_time_gaps_and_window_trimming_are_reported(tmp_path):
    keep = [k for k in range(1500) if not 400 <= k < 410]  # 0.2 s of missing samples
    rows = ["t,theta,q,delta,theta_r"] + [
        f"{k * 0.02:.2f},{np.sin(k / 50):.5f},0.1,0.2,{1.0 if (k // 200) % 2 else -1.0}"
        for k in keep
    ]
    p = tmp_path / "gap.csv"
    p.write_text("\n".join(rows) + "\n")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[controller]\nkp = -1.0\n[conditioning]\nstart_s = 2.0\n")
    log = read_log(p, cfg)
    th = log.conditioning.signals["theta"]
    assert th.gaps_filled == 1 and th.gap_time_s == pytest.approx(0.22, abs=1e-6)
    assert th.dropped_outside_window == 100  # the first 2 s
    assert any("filled 1 gap" in n for n in log.conditioning.notes)


def test_protobuf_mcap_is_read_through_mcap_protobuf_support(tmp_path):
    pytest.importorskip(
        "mcap_protobuf", reason="protobuf MCAPs need the protobuf extra (auvid[protobuf])"
    )
    from google.protobuf.wrappers_pb2 import DoubleValue
    from mcap_protobuf.writer import Writer

    path = tmp_path / "pb.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        for k in range(1000):
            t = 1_000_000_000 + k * 20_000_000
            for topic, v in (
                ("theta", np.sin(k / 50)),
                ("q", np.cos(k / 50) / 50 * 50),
                ("delta", 0.1),
                ("theta_r", 1.0 if (k // 100) % 2 else -1.0),
            ):
                w.write_message(
                    f"/pb/{topic}", DoubleValue(value=float(v)), log_time=t, publish_time=t
                )
        w.finish()
    cfg = tmp_path / "pb.toml"
    cfg.write_text(
        '[signals]\nunit = "deg"\n'
        + "".join(f'{s} = "/pb/{s}:value"\n' for s in ("theta", "q", "delta", "theta_r"))
        + "[controller]\nkp = -1.0\n"
    )
    log = read_log(path, cfg)
    assert log.n == 1000 and log.rate_hz == 50.0
    assert_allclose(np.degrees(log.theta), np.sin(np.arange(1000) / 50), atol=1e-12)
    cfg.write_text(cfg.read_text().replace("/pb/q:value", "/pb/q:val"))
    with pytest.raises(LogError, match="it has: value"):
        read_log(path, cfg)


@pytest.mark.parametrize("time_mode", ["t", "header.stamp"])
def test_ros2_fast_path_gives_exactly_what_full_decoding_gives(time_mode, tmp_path, monkeypatch):
    import auvid.logs.readers.mcap.signals as mcap_signals

    cfg = tmp_path / "c.toml"
    text = (ROOT / "configs" / "vt475-ros2.toml").read_text()
    if time_mode == "header.stamp":
        # header.stamp exists only on the IMU: map all four signals to it
        text = text.replace(
            'delta = "/fin/elevator:data"', 'delta = "/imu/data:linear_acceleration.z"'
        )
        text = text.replace(
            'theta_r = "/guidance/pitch_ref:data"', 'theta_r = "/imu/data:orientation.w"'
        )
        text = text.replace("[signals]\n", '[signals]\ntime = "header.stamp"\n')
    cfg.write_text(text)
    from auvid.logs import read_raw

    fast, _, _ = read_raw(S / "vt475-nominal.mcap", load_log_config(cfg))
    monkeypatch.setattr(mcap_signals, "_fast_signal", lambda *a, **k: None)
    full, _, _ = read_raw(S / "vt475-nominal.mcap", load_log_config(cfg))
    for name in ("theta", "q", "delta", "theta_r"):
        assert_allclose(fast.signals[name].values, full.signals[name].values, rtol=0, atol=1e-15)
        assert np.array_equal(fast.signals[name].t, full.signals[name].t)


def test_fast_path_declines_messages_whose_layout_varies():
    import struct

    from auvid.logs.readers.mcap.cdrfast import fast_numeric_field

    datas = [b"\x00\x01\x00\x00" + b"x" * (k % 3) + struct.pack("<d", float(k)) for k in range(64)]
    assert fast_numeric_field(datas, lambda i: float(i)) is None  # lengths differ
    # CDR: 4-byte header, an int32 and its padding, then the double at payload offset 8
    same = [
        b"\x00\x01\x00\x00" + struct.pack("<i", 7) + b"\x00" * 4 + struct.pack("<d", float(k))
        for k in range(64)
    ]
    assert_allclose(fast_numeric_field(same, lambda i: float(i)), np.arange(64.0))
    # a decoder that disagrees with the bytes is never overruled
    assert fast_numeric_field(same, lambda i: 1.5 * i) is None


def test_nanosecond_time_column_with_a_scale_gives_the_seconds_log(tmp_path):
    """A ROS export stamps rows in integer nanoseconds since the epoch: with
    time = { source = "t", scale = 1e-9 } it is the log stamped in seconds."""
    import pandas as pd

    from auvid import read_log

    src = ROOT / "sample_logs" / "vt475-tsa.csv"
    df = pd.read_csv(src)
    df["t"] = (1_731_500_000 * 10**9 + np.round(df["t"] * 1e9)).astype("int64")
    ns = tmp_path / "ns.csv"
    df.to_csv(ns, index=False)
    cfg_text = (ROOT / "configs" / "vt475-tsa.toml").read_text()
    cfg = tmp_path / "ns.toml"
    cfg.write_text(cfg_text.replace('time = "t"', 'time = { source = "t", scale = 1e-9 }'))
    a = read_log(src, ROOT / "configs" / "vt475-tsa.toml")
    b = read_log(ns, cfg)
    assert b.n == a.n and b.rate_hz == 50.0
    np.testing.assert_allclose(b.t, a.t, atol=1e-6)
    np.testing.assert_array_equal(b.theta, a.theta)
    assert b.config.signals.time_scale == 1e-9
    assert b.config.to_dict()["signals"]["time"] == {"source": "t", "scale": 1e-9}


def test_epoch_nanosecond_stamps_fit_as_the_seconds_log(tmp_path):
    """Epoch nanoseconds scaled to seconds are good to ~2e-7 s only, so a stamp at the end
    of the initial-state fit's 0.3 s may round below it: the fit must not take one sample
    more for that (it did: J2 moved by 2.7e-4). Both J to 1e-9 of the seconds log's."""
    import pandas as pd

    from auvid import fit, read_log

    src = ROOT / "sample_logs" / "vt475-nominal.csv"
    df = pd.read_csv(src)
    df["t"] = (1_765_000_000 * 10**9 + np.round(df["t"] * 1e9)).astype("int64")
    ns = tmp_path / "ns.csv"
    df.to_csv(ns, index=False)
    cfg = tmp_path / "ns.toml"
    text = (ROOT / "configs" / "vt475-nominal.toml").read_text()
    cfg.write_text(text.replace('time = "t"', 'time = { source = "t", scale = 1e-9 }'))
    b = read_log(ns, cfg)
    assert b.t[15] - b.t[0] < 0.3  # the stamp that rounds below the span's end
    a = fit(read_log(src, ROOT / "configs" / "vt475-nominal.toml"))
    c = fit(b)
    assert c.second.J == pytest.approx(a.second.J, rel=1e-9)
    assert c.third.J == pytest.approx(a.third.J, rel=1e-9)


def test_nanosecond_time_column_without_a_scale_says_which_scale(tmp_path):
    import pandas as pd

    from auvid import read_log
    from auvid.errors import LogError

    df = pd.read_csv(ROOT / "sample_logs" / "vt475-tsa.csv")
    df["t"] = (1_731_500_000 * 10**9 + np.round(df["t"] * 1e9)).astype("int64")
    ns = tmp_path / "ns.csv"
    df.to_csv(ns, index=False)
    with pytest.raises(LogError) as e:
        read_log(ns, ROOT / "configs" / "vt475-tsa.toml")
    assert 'time = { source = "t", scale = 1e-9 }' in str(e.value)
    assert "1731500000000000000" not in str(e.value)


def test_a_message_field_in_microseconds_is_the_time(tmp_path):
    """JSON messages stamped by their own field (us) while the log times are late by a
    varying delay: the field's times make the grid."""
    from mcap.writer import Writer

    from auvid import read_log

    p = tmp_path / "us.mcap"
    rng = np.random.default_rng(0)
    with p.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        sid = w.register_schema(name="p", encoding="jsonschema", data=b"{}")
        ch = w.register_channel(topic="/p", message_encoding="json", schema_id=sid)
        for k in range(1000):
            r = 5.0 if (k // 150) % 2 else -5.0
            body = {
                "t_us": 7_000_000 + 20_000 * k,
                "theta": r * 0.9 + 0.01 * k % 3,
                "q": 0.1,
                "delta": 0.2 * r,
                "theta_r": r,
            }
            t = 1_000_000_000 + k * 20_000_000 + int(rng.integers(0, 9_000_000))
            w.add_message(
                channel_id=ch,
                log_time=t,
                publish_time=t,
                data=json.dumps(body).encode(),
                sequence=k,
            )
        w.finish()
    cfg = tmp_path / "c.toml"
    sig = "".join(f'{s} = "/p:{s}"\n' for s in ("theta", "q", "delta", "theta_r"))
    cfg.write_text(
        f'[signals]\ntime = {{ source = "t_us", scale = 1e-6 }}\n{sig}'
        "[controller]\nkp = -1.0\nkd = -0.5\n"
    )
    log = read_log(p, cfg)
    assert log.n == 1000 and log.rate_hz == 50.0
    assert log.conditioning.signals["theta"].jitter_s < 1e-9  # the field's times, not the log's


def test_time_scale_is_checked():
    from auvid.config import parse_log_config
    from auvid.errors import ConfigError

    with pytest.raises(ConfigError, match="header.stamp"):
        parse_log_config(
            {
                "signals": {"time": {"source": "header.stamp", "scale": 1e-9}},
                "controller": {"kp": -1.0},
            },
            "c.toml",
        )
    with pytest.raises(ConfigError, match="time scale"):
        parse_log_config(
            {"signals": {"time": {"source": "t", "scale": 0}}, "controller": {"kp": -1.0}},
            "c.toml",
        )
    with pytest.raises(ConfigError, match="'sourse'"):
        parse_log_config(
            {"signals": {"time": {"sourse": "t"}}, "controller": {"kp": -1.0}}, "c.toml"
        )


def _library_records(path):
    """Schemas, channels and messages of an MCAP file as the mcap library's own reader gives
    them (chunks broken up by it)."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as f:
        return [
            r
            for r in StreamReader(f, validate_crcs=True).records
            if isinstance(r, Channel | Message | Schema)
        ]


@pytest.mark.parametrize(
    "path",
    [ROOT / "sample_logs" / n for n in ("vt475-nominal.mcap", "vt475-tsa.json.mcap")]
    + [REAL_DATA / n for n in ("rosbag2_talker.mcap", "cub_stabilize_2025_11_13.mcap")],
    ids=lambda p: p.name,
)
def test_chunk_records_are_the_ones_the_mcap_library_reads(path):
    """auvid unpacks chunk contents itself (one struct call a message) and skips message
    indexes: the schemas, channels and messages it reads are the library's, field for field
    and in order."""
    from mcap.records import Channel, Message, Schema

    from auvid.logs.readers.mcap.scan import _records

    if not path.exists():
        pytest.skip(f"{path} is not here (the real bags sit beside the project)")
    with open(path, "rb") as f:
        ours = [
            r for r in _records(f, path.stat().st_size) if isinstance(r, Channel | Message | Schema)
        ]
    assert ours == _library_records(path)
    assert any(isinstance(r, Message) for r in ours)


def test_damage_inside_a_chunk_is_named(tmp_path):
    """A record inside a chunk that runs past the chunk's end, one cut short, a message
    shorter than its header, and a chunk whose contents fail its CRC: each is named."""
    import struct
    import zlib
    from types import SimpleNamespace

    from auvid.logs.readers.mcap.scan import _chunk_records

    msg = struct.pack("<BQ", 0x05, 22 + 3) + struct.pack("<HIQQ", 1, 0, 5, 5) + b"abc"
    good = list(_chunk_records(SimpleNamespace(uncompressed_crc=zlib.crc32(msg)), msg))
    assert good[0].data == b"abc" and good[0].log_time == 5
    # a schema record whose name says 50 bytes and holds 3
    schema = struct.pack("<BQ", 0x03, 2 + 4 + 3) + struct.pack("<HI", 1, 50) + b"abc"
    cases = {
        "runs past": msg[:-1],
        "cut short": msg + b"\x05\x00",
        "shorter than its header": struct.pack("<BQ", 0x05, 4) + b"\x00" * 4,
        "schema record inside a chunk is cut short": schema,
    }
    for needle, data in cases.items():
        with pytest.raises(ValueError, match=needle):
            list(_chunk_records(SimpleNamespace(uncompressed_crc=0), data))
    with pytest.raises(ValueError, match="crc"):
        list(_chunk_records(SimpleNamespace(uncompressed_crc=zlib.crc32(msg) ^ 1), msg))


def test_a_channel_defined_twice_differently_is_damage(tmp_path):
    """MCAP requires a repeated channel record to be identical: one that changes its topic
    mid-file is named, with both definitions (unchunked records, written by hand)."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import Channel, DataEnd, Footer, Header, Message, Schema

    rb = RecordBuilder()
    Header(profile="", library="test").write(rb)
    Schema(id=1, name="pitch", encoding="jsonschema", data=b"{}").write(rb)
    for k, topic in enumerate(["/pitch_axis", "/other"]):
        Channel(id=1, schema_id=1, topic=topic, message_encoding="json", metadata={}).write(rb)
        for i in range(20):
            t = (k * 20 + i) * 10**8
            Message(channel_id=1, sequence=i, log_time=t, publish_time=t, data=b"{}").write(rb)
    DataEnd(data_section_crc=0).write(rb)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(rb)
    magic = b"\x89MCAP0\r\n"
    path = tmp_path / "redefined.mcap"
    path.write_bytes(magic + rb.end() + magic)
    with pytest.raises(LogError, match="channel 1 is defined twice differently"):
        read_log(path)
