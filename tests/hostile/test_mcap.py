"""Hostile MCAP content: schemas, JSON values, stamps, embedded configs, damaged files.
Each case asserts the contract of :func:`tests.hostile.support.check_run`."""

from __future__ import annotations

import json
import shutil

import pytest

from ..conftest import REAL_DATA
from . import hostile_files as hf
from .support import check_run

# --- MCAP content --------------------------------------------------------------------------


def test_cdr_schema_the_ros_parser_rejects_is_one_line(env):
    p = hf.mcap_cdr(
        env.p("bad.mcap"), "float64 data\n!!! not a field\n", hf.float64_cdr([1.0] * 40)
    )
    check_run(env.root, ["fit", p, "--config", hf.cdr_config(env.p("c.toml")), "--out", "f.json"])


@pytest.mark.parametrize("n", [20, 32, 64])
def test_fast_path_schema_data_mismatch_is_one_line(env, n):
    from auvid.logs.writers import IMU_MSGDEF

    p = hf.mcap_cdr(env.p("m.mcap"), IMU_MSGDEF, hf.float64_cdr([1.0] * n), "sensor_msgs/msg/Imu")
    cfg = hf.write(
        env.p("c.toml"),
        '[signals]\nunit = "rad"\n'
        + "".join(f'{s} = "/x:orientation.y"\n' for s in ("theta", "q", "delta", "theta_r"))
        + hf.CONTROLLER,
    )
    check_run(env.root, ["fit", p, "--config", cfg, "--out", "f.json"], needle="cannot be decoded")


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        (10**400, "too large"),
        (True, "boolean"),
        ("abc", "not a number"),
        ([1, 2], "not a number"),
        (None, "not a number"),
    ],
)
def test_json_values_that_are_not_numbers(env, value, needle):
    p = hf.mcap_json(env.p("j.mcap"), lambda k: {**hf.step_body(k), "theta": value})
    cfg = hf.json_topic_config(env.p("c.toml"))
    check_run(env.root, ["fit", p, "--config", cfg, "--out", "f.json"], needle=needle)


def test_json_quaternion_beyond_float_range_or_infinite(env):
    big = {"x": 0, "y": 10**400, "z": 0, "w": 1}
    p = hf.mcap_json(env.p("q.mcap"), lambda k: {**hf.step_body(k), "o": big})
    cfg = hf.json_topic_config(env.p("c.toml"))
    text = cfg.read_text().replace(
        'theta = "/p:theta"', 'theta = { source = "/p:o", transform = "pitch_from_quaternion" }'
    )
    cfg.write_text(text)
    check_run(env.root, ["fit", p, "--config", cfg, "--out", "f.json"], needle="quaternion")
    inf = (
        b'{"theta": 1, "q": 0.1, "delta": 0.2, "theta_r": 5, '
        b'"o": {"x": 0, "y": Infinity, "z": 0, "w": 1}}'
    )
    p2 = hf.mcap_json(env.p("qi.mcap"), lambda k: inf)
    r = check_run(env.root, ["fit", p2, "--config", cfg, "--out", "f.json"], needle="NaN")
    r = check_run(env.root, ["inspect", p2, "--config", cfg, "--json"], codes=(0,))
    assert json.loads(r.stdout)["ready_to_fit"] is False


@pytest.mark.parametrize("sec", ['"abc"', "NaN", "Infinity", "1e300", "1.5", "true", "null"])
def test_header_stamps_that_are_not_times(env, sec):
    stamp = '{"header": {"stamp": {"sec": ' + sec + ', "nanosec": 0}}, '
    body = (stamp + '"theta": 1, "q": 0.1, "delta": 0.2, "theta_r": 5}').encode()
    p = hf.mcap_json(env.p("s.mcap"), lambda k: body)
    cfg = hf.json_topic_config(env.p("c.toml"), extra='time = "header.stamp"\n')
    check_run(env.root, ["fit", p, "--config", cfg, "--out", "f.json"])


def test_corrupt_protobuf_schema_is_one_line(env):
    pytest.importorskip(
        "mcap_protobuf", reason="protobuf MCAPs need the protobuf extra (auvid[protobuf])"
    )
    p = hf.mcap_protobuf_corrupt(env.p("pb.mcap"))
    cfg = hf.write(
        env.p("c.toml"),
        "[signals]\n"
        + "".join(f'{s} = "/x:value"\n' for s in ("theta", "q", "delta", "theta_r"))
        + hf.CONTROLLER,
    )
    check_run(env.root, ["fit", p, "--config", cfg, "--out", "f.json"], needle="protobuf")


def test_deeply_nested_embedded_config_is_one_line(env):
    p = hf.mcap_json(env.p("d.mcap"), hf.step_body, metadata={"config": hf.deep_json()})
    check_run(env.root, ["fit", p, "--out", "f.json"], needle="nested")
    check_run(env.root, ["inspect", p], needle="nested")
    # with a config of its own, the damaged record does not matter
    cfg = hf.json_topic_config(env.p("c.toml"))
    check_run(env.root, ["inspect", p, "--config", cfg, "--json"], codes=(0,))


def test_a_decompression_bomb_is_refused_without_allocating_it(env):
    import tracemalloc

    from auvid.errors import LogError
    from auvid.logs.readers.mcap.scan import scan_mcap

    p = hf.mcap_bomb(env.p("bomb.mcap"))
    assert p.stat().st_size < 64 * 1024
    tracemalloc.start()
    try:
        scan = scan_mcap(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert scan.error is not None and "decompression bomb" in scan.error
    assert peak < 32 * 2**20, peak
    check_run(env.root, ["inspect", p], needle="bomb")
    with pytest.raises(LogError):
        from auvid.logs import read_log

        read_log(p, hf.cdr_config(env.p("c.toml")))


def test_embedded_config_checksum_catches_a_changed_digit(env):
    """The hostile-input run's case: one digit of the sample's embedded kp, -1.0 -> -7.0."""
    flipped = hf.flip_embedded_kp(env.mcap, env.p("flip.mcap"))
    check_run(env.root, ["fit", flipped, "--out", "f.json"], needle="checksum")
    check_run(env.root, ["inspect", flipped], needle="checksum")
    # the flipped record does not matter when a config of its own is given
    cfg = hf.CONFIGS / "vt475-ros2.toml"
    check_run(env.root, ["inspect", flipped, "--config", cfg, "--json"], codes=(0,))
    # a record without a checksum (another tool wrote it) is read as it is
    cfg_json = json.dumps(
        {
            "signals": {
                "unit": "deg",
                **{s: f"/p:{s}" for s in ("theta", "q", "delta", "theta_r")},
            },
            "controller": {"kp": -1.0, "kd": -0.5},
        }
    )
    other = hf.mcap_json(env.p("other.mcap"), hf.step_body, metadata={"config": cfg_json})
    r = check_run(env.root, ["inspect", other, "--json"], codes=(0,))
    assert json.loads(r.stdout)["config"]["controller"]["kp"] == -1.0


def test_damaged_mcaps_are_one_line(env):
    data = env.mcap.read_bytes()
    cases = {
        "half.mcap": data[: len(data) // 2],
        "magic.mcap": data[:8],
        "flip.mcap": data[:5000] + bytes(b ^ 0xFF for b in data[5000:5100]) + data[5100:],
        "splice.mcap": data[: len(data) // 3] + data[len(data) // 2 :],
        "nomagic.mcap": b"\x00" * 100,
    }
    for name, content in cases.items():
        p = hf.write(env.p(name), content)
        check_run(env.root, ["fit", p, "--out", "f.json"])
        check_run(env.root, ["inspect", p, "--json"], codes=(0, 2))


def test_real_bags_without_pitch_are_one_line(env):
    for bag in ("rosbag2_talker.mcap", "rosbag2_cdr_test_0.mcap"):
        p = REAL_DATA / bag
        if not p.exists():
            pytest.skip("../shared/data/real is not present in this clone")
        local = env.p(bag)
        shutil.copy(p, local)
        check_run(
            env.root,
            ["fit", local, "--config", hf.CONFIGS / "vt475-ros2.toml", "--out", "f.json"],
            needle="its topics",
        )
        check_run(env.root, ["inspect", local, "--json"], codes=(0,))


@pytest.mark.parametrize("path", ["/dev/zero", "/", "missing.mcap", "nul\x00.csv"])
def test_logs_that_are_not_files(env, path):
    check_run(env.root, ["fit", path, "--config", env.cfg, "--out", "f.json"])
    check_run(env.root, ["inspect", path, "--config", env.cfg])


# --- found by a new user's pass ---------------------------------------------------------


def test_a_salvaged_fit_says_so_in_the_terminal_and_the_report(env):
    cut = hf.write(env.p("cut.mcap"), env.mcap.read_bytes()[:300_000])
    args = ["fit", cut, "--salvage", "--config", hf.CONFIGS / "vt475-ros2.toml", "--out", "c.json"]
    r = check_run(env.root, args, codes=(0,))
    assert "note: damaged MCAP: used the intact part only" in r.stdout
    notes = json.loads(env.p("c.json").read_text())["log"]["conditioning"]["notes"]
    assert any(n.startswith("damaged MCAP") for n in notes)
