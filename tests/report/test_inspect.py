"""auvid inspect as a user runs it: units, exit codes, the field listing, gaps, consistency."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from auvid.cli import app

from ..conftest import ROOT

runner = CliRunner()
S = ROOT / "sample_logs"
REAL = ROOT.parent / "shared" / "data" / "real"


def _inspect(*args: str) -> tuple[int, dict]:
    r = runner.invoke(app, ["inspect", *args, "--json"])
    return r.exit_code, json.loads(r.stdout)


def test_exit_codes_say_ready_not_ready_or_unreadable(tmp_path):
    assert runner.invoke(app, ["inspect", str(S / "vt475-nominal.mcap")]).exit_code == 0
    # a log whose signals are not all there: not ready, exit 1, whether --json or not
    no_theta_r = tmp_path / "open.csv"
    no_theta_r.write_text("t,theta,q,delta\n" + "".join(f"{k / 50},0,0,0\n" for k in range(800)))
    cfg = str(ROOT / "configs" / "vt475-nominal.toml")
    r = runner.invoke(app, ["inspect", str(no_theta_r), "--config", cfg])
    assert r.exit_code == 1 and "NOT ready to fit" in r.output
    code, d = _inspect(str(no_theta_r), "--config", cfg)
    assert code == 1 and d["ready_to_fit"] is False
    r = runner.invoke(app, ["inspect", str(tmp_path / "nothing.mcap")])
    assert r.exit_code == 2 and r.stderr.count("\n") == 1


def test_every_signal_has_its_unit():
    code, d = _inspect(str(S / "vt475-nominal.mcap"))
    assert code == 0
    assert {k: v["unit"] for k, v in d["signals"].items()} == {
        "theta": "deg",
        "q": "deg/s",
        "delta": "deg",
        "theta_r": "deg",
    }
    r = runner.invoke(app, ["inspect", str(S / "vt475-nominal.mcap")])
    row = next(ln for ln in r.output.splitlines() if ln.startswith("│ q "))
    assert "deg/s" in row
    assert "min [deg]" not in r.output


def test_ros2_fields_are_listed_with_type_and_a_sample():
    """Every source of the embedded config is in the listing: the config can be written
    from inspect's output alone."""
    code, d = _inspect(str(S / "vt475-nominal.mcap"))
    listed = {f["source"]: f for s in d["sources"] for f in s["fields"]}
    for name in ("theta", "q", "delta", "theta_r"):
        assert d["config"]["signals"][name]["source"] in listed, name
    av = listed["/imu/data:angular_velocity.y"]
    assert av["type"] == "float64" and isinstance(av["sample"], float)
    assert listed["/imu/data:header.stamp.sec"]["type"] == "int32"
    assert listed["/imu/data:orientation"]["type"].startswith("quaternion")
    cov = listed["/imu/data:orientation_covariance[0..8]"]
    assert cov["elements"] == 9 and cov["type"] == "float64[9]"
    r = runner.invoke(app, ["inspect", str(S / "vt475-nominal.mcap")])
    assert "/imu/data:angular_velocity.y" in r.output and "[signals] source" in r.output


def test_json_message_fields_and_csv_columns_are_listed(tmp_path):
    _, d = _inspect(str(S / "vt475-nominal.json.mcap"))
    listed = {f["source"] for s in d["sources"] for f in s["fields"]}
    assert {"/pitch_axis:theta_deg", "/pitch_axis:fin_deg[0]"} <= listed
    # a CSV without a config still lists its columns, to write the config from
    code, d = _inspect(str(S / "vt475-tsa.csv"))
    assert code == 1
    cols = {f["source"]: f for s in d["sources"] for f in s["fields"]}
    assert set(cols) == {"t", "theta", "q", "delta", "theta_r"}
    assert cols["theta"]["type"] == "float64" and isinstance(cols["theta"]["sample"], float)


@pytest.mark.skipif(not REAL.exists(), reason="../shared/data/real is not present in this clone")
def test_real_bag_listing_gives_the_pitch_of_its_quaternion():
    """The reference value (README of the real data): the first pose gives -11.587 deg."""
    _, d = _inspect(str(REAL / "cub_stabilize_2025_11_13.mcap"))
    listed = {f["source"]: f for s in d["sources"] for f in s["fields"]}
    pitch = listed["/cub1/pose:pose.orientation"]["sample"]
    assert math.degrees(pitch) == pytest.approx(-11.587, abs=1e-3)
    assert [f"/cub1/joy_serial_status:data[{i}]" in listed for i in range(5)] == [True] * 5


def test_counts_and_windows_agree():
    _, d = _inspect(str(S / "vt475-sonar.mcap"))
    lg = d["log"]
    assert lg["window_s"] == lg["conditioning"]["window_s"]
    assert lg["samples"] == round((lg["window_s"][1] - lg["window_s"][0]) * lg["rate_hz"]) + 1
    assert str(lg["samples"]) in lg["grid"]


def test_grid_shorter_than_the_messages_says_why(tmp_path):
    """theta starts a sample before the other signals: the grid holds one sample fewer than
    theta's messages, and says so."""
    n = 1000
    t = np.arange(n) / 50.0
    rows = ["t,theta,q,delta,theta_r"]
    for k in range(n):
        late = "" if k == 0 else f"{np.sin(t[k]):.4f}"
        rows.append(
            f"{t[k]:.2f},{np.sin(t[k]):.4f},{late or 'nan'},{late or 'nan'},{late or 'nan'}"
        )
    p = tmp_path / "late.csv"
    p.write_text("\n".join(rows) + "\n")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[controller]\nkp = -1.0\nkd = -0.5\n[conditioning]\nstart_s = 0.02\n")
    _, d = _inspect(str(p), "--config", str(cfg))
    assert d["signals"]["theta"]["samples"] == n and d["log"]["samples"] == n - 1
    assert "fewer than read" in d["log"]["grid"]


def test_many_filled_gaps_are_a_warning(tmp_path):
    from auvid.control import Controller
    from auvid.models import ThirdOrderModel
    from auvid.synth import synthesize

    g3 = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35])
    log = synthesize(g3, Controller(kp=-1.0, kd=-0.5), seed=5)
    keep = np.ones(log.n, bool)
    for k in np.random.default_rng(1).choice(log.n - 20, 120, replace=False):
        keep[k : k + 10] = False
    keep[0] = keep[-1] = True
    lines = ["t,theta,q,delta,theta_r"] + [
        f"{log.t[k]:.2f},{math.degrees(log.theta[k]):.5f},{math.degrees(log.q[k]):.5f},"
        f"{math.degrees(log.delta[k]):.5f},{math.degrees(log.theta_r[k]):.5f}"
        for k in np.nonzero(keep)[0]
    ]
    p = tmp_path / "gappy.csv"
    p.write_text("\n".join(lines) + "\n")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[controller]\nkp = -1.0\nkd = -0.5\n")
    code, d = _inspect(str(p), "--config", str(cfg))
    warn = [w for w in d["warnings"] if "bridged" in w]
    assert code == 0 and len(warn) == 1  # one warning for the four columns alike
    assert "more than 5 %" in warn[0] and warn[0].startswith("theta, q, delta, theta_r:")
    r = runner.invoke(app, ["inspect", str(p), "--config", str(cfg)])
    assert "ready to fit, with the warnings above" in r.output
    # the fit says it too
    r = runner.invoke(app, ["fit", str(p), "--config", str(cfg), "--out", str(tmp_path / "f.json")])
    assert r.exit_code == 0 and "warning: theta, q, delta, theta_r:" in r.output
