"""Hostile options to simulate: every bad option refused, nothing written.
Each case asserts the contract of :func:`tests.hostile.support.check_run`."""

from __future__ import annotations

import json

import pytest

from . import hostile_files as hf
from .support import check_run

# --- simulate -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args",
    [
        ["--log-rate-hz", "0"],
        ["--log-rate-hz", "-50"],
        ["--log-rate-hz", "1e12"],
        ["--log-rate-hz", "nan"],
        ["--log-rate-hz", "2e5"],
        ["--duration-s", "-5"],
        ["--duration-s", "inf"],
        ["--duration-s", "0"],
        ["--duration-s", "1e9"],
        ["--duration-s", "0.1"],
        ["--period-s", "0"],
        ["--period-s", "nan"],
        ["--period-s", "0.001"],
        ["--kp", "nan"],
        ["--kp", "1e300"],
        ["--kp", "0", "--kd", "0"],
        ["--ki", "inf"],
        ["--seed", "-1"],
        ["--seed", str(2**70)],
        ["--noise-deg", "inf,0,0"],
        ["--noise-deg", "nan,0,0"],
        ["--noise-deg", "1,2"],
        ["--noise-deg", "a,b,c"],
        ["--noise-deg", "-1,0,0"],
        ["--amplitude-deg", "nan"],
        ["--amplitude-deg", "1e308"],
        ["--amplitude-deg", "0"],
        ["--trim-deg", "nan"],
        ["--trim-deg", "1e9"],
        ["--fin-limit-deg", "0"],
        ["--fin-limit-deg", "nan"],
        ["--fin-limit-deg", "-5"],
        ["--order", "5"],
        ["--profile", "sawtooth"],
        ["--encoding", "xml"],
    ],
)
@pytest.mark.parametrize("suffix", [".mcap", ".csv"])
def test_simulate_refuses_every_bad_option_and_writes_nothing(env, args, suffix):
    check_run(env.root, ["simulate", env.model, "--out", f"s{suffix}", *args])


def test_simulate_at_high_rates_writes_ros2_logs(env):
    """ROS 2 stamps are jittered by at most a tenth of the period: 500 Hz works."""
    check_run(
        env.root,
        ["simulate", env.model, "--out", "fast.mcap", "--log-rate-hz", "500", "--duration-s", "12"],
        codes=(0,),
    )
    r = check_run(env.root, ["inspect", "fast.mcap", "--json"], codes=(0,))
    assert json.loads(r.stdout)["log"]["rate_hz"] == 500.0


def test_simulate_refuses_a_model_without_third_order_for_order_3(env):
    p = hf.write(
        env.p("g0.json"), json.dumps({"second_order": {"A33": -0.9, "A34": -0.3, "B31": -1.8}})
    )
    check_run(env.root, ["simulate", p, "--out", "s.csv"], needle="--order")
    check_run(env.root, ["simulate", p, "--out", "s.csv", "--order", "2"], codes=(0,))


# --- found by a new user's pass ---------------------------------------------------------


def test_simulate_json_encoding_into_a_csv_is_refused(env):
    args = ["simulate", env.model, "--out", "s.csv", "--encoding", "json"]
    check_run(env.root, args, needle="--encoding json")


# --- a theta_r to fly (a plan's CSV) ------------------------------------------------------


def _rows(n: int, step: float = 0.02, value: str = "1") -> str:
    return "t,theta_r\n" + "".join(f"{k * step:.6f},{value}\n" for k in range(n))


@pytest.mark.parametrize(
    ("name", "text", "needle"),
    [
        ("nan.csv", _rows(100, value="nan"), "row 2 is not a finite number"),
        ("cols.csv", "time,pitch\n0,1\n0.02,1\n", "no column 't'"),
        ("uneven.csv", "t,theta_r\n0,1\n0.02,1\n0.04,1\n0.07,1\n0.09,1\n", "not sampled"),
        ("backwards.csv", "t,theta_r\n0,1\n0.02,1\n0.01,1\n", "not sampled"),
        ("slow.csv", _rows(100, step=0.04), "--log-rate-hz 25"),
        ("short.csv", _rows(10), "lasts 0.18 s"),
        ("huge.csv", _rows(100, value="200"), "reaches 200 deg"),
        ("zero.csv", _rows(100, value="0"), "0 throughout"),
        ("one.csv", "t,theta_r\n0,1\n", "1 row(s)"),
        ("empty.csv", "", "not a readable CSV"),
        ("binary.csv", b"\x00\x01\xff\xfe", "not a readable CSV"),
        ("plan.mcap", "", "as a CSV"),
    ],
)
def test_simulate_refuses_a_theta_r_it_cannot_fly(env, name, text, needle):
    path = hf.write(env.p(name), text)
    check_run(
        env.root, ["simulate", env.model, "--theta-r", path, "--out", "s.mcap"], needle=needle
    )


def test_simulate_never_writes_its_log_over_the_theta_r_it_flies(env):
    path = hf.write(env.p("mine.csv"), _rows(100))
    args = ["simulate", env.model, "--theta-r", path, "--out", path]
    check_run(env.root, args, needle="is an input of this command")


def test_simulate_asks_whether_theta_r_time_is_in_milliseconds(env):
    path = hf.write(env.p("ms.csv"), _rows(100, step=20.0))
    args = ["simulate", env.model, "--theta-r", path, "--out", "s.mcap"]
    check_run(env.root, args, needle="is t in milliseconds")
