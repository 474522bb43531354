"""Export to the autopilot: PX4's UUV attitude law, implemented here as PX4 computes it,
flies the exported parameters as auvid's law flies the gains; ROS 2, TOML and JSON files
read back to the same gains."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
from typer.testing import CliRunner

import auvid
from auvid.cli import app
from auvid.control.pid import PID
from auvid.errors import DesignError
from auvid.gains.export import px4_parameters

from ..conftest import sample_copy

runner = CliRunner()
MODEL = str(sample_copy("vt475-nominal.model.json"))  # design writes beside it


def _euler_dcm(roll, pitch, yaw):
    """PX4's matrix::Dcm(Eulerf(roll, pitch, yaw)): body (FRD) to NED, R = Rz Ry Rx."""
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def px4_pitch_u(theta, theta_sp, q, q_sp, P, D):
    """uuv_att_control.cpp, control_attitude_geo: e_R = (R_sp^T R - R^T R_sp) / 2, the pitch
    error its (0, 2) entry; torques(1) = -e_R_pitch P - (omega_y - pitch rate sp) D, then
    constrain_actuator_commands clips it to [-1, 1]."""
    R = _euler_dcm(0.0, theta, 0.0)
    R_sp = _euler_dcm(0.0, theta_sp, 0.0)
    e_R = (R_sp.T @ R - R.T @ R_sp) * 0.5
    u = -e_R[0, 2] * P - (q - q_sp) * D
    return float(np.clip(u, -1.0, 1.0))


@pytest.mark.parametrize("gains", [PID.gain_set(-5.217, -1.920), PID.gain_set(-6.372, -4.290)])
@pytest.mark.parametrize("fin_deg", [25.0, 30.0])
def test_px4_parameters_fly_auvids_law_for_small_pure_pitch_motions(gains, fin_deg, g0_paper):
    """Random small motions (|theta - theta_sp| < 2 deg, |q| < 20 deg/s, theta_sp within
    20 deg): the fin PX4 asks, s pitch_u with s the signed fin per command (nose-up fin at
    nose-up command: fin_deg sign(B31)), is auvid's
    delta = -(Kp (theta - theta_r) + Kd q) clipped to the same +-fin_deg. PX4's pitch error
    is sin(theta - theta_sp), so the two differ by at most |Kp| |e|^3 / 6 (1e-3 deg at
    2 deg of error): that bound is the tolerance, sample by sample."""
    signed = fin_deg * math.copysign(1.0, g0_paper.B31)  # nose-up command: nose-up fin
    p = px4_parameters(gains, g0_paper.B31, signed)
    P, D = p["UUV_PITCH_P"], p["UUV_PITCH_D"]
    assert P > 0 and D > 0  # conventional vehicle (B31 < 0): PX4's signs, as its defaults
    s = math.radians(signed)
    rng = np.random.default_rng(7)
    lim = math.radians(fin_deg)
    clipped = 0
    for _ in range(400):
        th_sp = math.radians(rng.uniform(-20, 20))
        e = math.radians(rng.uniform(-2, 2))
        q = math.radians(rng.uniform(-20, 20))
        px4 = s * px4_pitch_u(th_sp + e, th_sp, q, 0.0, P, D)
        ours = float(np.clip(-(gains.kp * e + gains.kd * q), -lim, lim))
        assert abs(px4 - ours) <= abs(gains.kp) * abs(e) ** 3 / 6 + 1e-12
        clipped += abs(ours) == lim
    assert 0 < clipped < 400  # both the linear range and the saturation are exercised


def test_px4_refuses_an_integral_and_a_missing_scale():
    with pytest.raises(DesignError, match="no integral term"):
        px4_parameters(PID.gain_set(-1.0, -0.5, -0.1), -1.84, 25.0)
    with pytest.raises(DesignError, match="fin_per_command_deg = 0"):
        px4_parameters(PID.gain_set(-1.0, -0.5), -1.84, 0.0)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Each format written by `auvid design --export`, the robust gains of the paper's
    models checked at 50 Hz with a 25 deg fin."""
    d = tmp_path_factory.mktemp("export")
    files = {}
    for fmt, name in (
        ("px4", "g.params"),
        ("ros2", "g.yaml"),
        ("toml", "g.toml"),
        ("json", "g.json"),
    ):
        out = d / name
        args = [
            "design",
            MODEL,
            "--rate-hz",
            "50",
            "--export",
            fmt,
            "--params-out",
            str(out),
            "--export-gains",
            "robust",
            *(["--fin-per-command-deg=-25"] if fmt == "px4" else []),  # PX4's alone
            "--samples",
            "0",
        ]
        r = runner.invoke(app, args)
        assert r.exit_code == 0, r.output
        files[fmt] = out
    ref = auvid.design(MODEL, control_rate_hz=50, robustness_samples=0)
    return files, ref


def test_the_px4_params_file_is_a_ground_station_parameter_file(exported):
    files, ref = exported
    lines = files["px4"].read_text().splitlines()
    assert lines[0] == "# Onboard parameters for Vehicle 1"
    assert "# Vehicle-Id Component-Id Name Value Type" in lines
    rows = [ln.split("\t") for ln in lines if not ln.startswith("#")]
    assert [r[:3] for r in rows] == [["1", "1", "UUV_PITCH_P"], ["1", "1", "UUV_PITCH_D"]]
    assert all(r[4] == "9" for r in rows)  # MAV_PARAM_TYPE_REAL32
    want = px4_parameters(ref.robust.gains, ref.second_order.B31, -25.0)
    got = {r[2]: float(r[3]) for r in rows}
    for k, v in want.items():
        assert np.float32(got[k]) == np.float32(v)  # PX4 holds float32: exact there
    text = files["px4"].read_text()
    assert "e_R_pitch = sin(theta - theta_sp)" in text and "nose up positive" in text


def test_ros2_toml_and_json_read_back_to_the_gains(exported):
    yaml = pytest.importorskip(
        "yaml", reason="PyYAML reads the ROS 2 parameter file back; it is not a dependency"
    )
    files, ref = exported
    k = ref.robust.gains
    ros = yaml.safe_load(files["ros2"].read_text())
    assert ros == {"pitch_controller": {"ros__parameters": {"kp": k.kp, "kd": k.kd, "ki": 0.0}}}
    # the TOML is a [controller] table a log config takes as it is
    from auvid.config.logconfig import parse_controller

    ctl = parse_controller("export", tomllib.loads(files["toml"].read_text())["controller"])
    assert (ctl.kp, ctl.kd, ctl.ki) == (k.kp, k.kd, 0.0)
    doc = json.loads(files["json"].read_text())
    assert (doc["gains"], doc["Kp"], doc["Kd"]) == ("robust", k.kp, k.kd)
    assert doc["units"] == {"Kp": "rad/rad", "Kd": "s", "Ki": "1/s"}


def test_ros2_node_and_names_are_configurable(tmp_path):
    yaml = pytest.importorskip(
        "yaml", reason="PyYAML reads the ROS 2 parameter file back; it is not a dependency"
    )
    out = tmp_path / "p.yaml"
    r = runner.invoke(
        app,
        [
            "design",
            MODEL,
            "--rate-hz",
            "50",
            "--export",
            "ros2",
            "--params-out",
            str(out),
            "--export-gains",
            "nominal",
            "--ros2-node",
            "auv/pitch",
            "--ros2-names",
            "p_gain,d_gain,i_gain",
        ],
    )
    assert r.exit_code == 0, r.output
    params = yaml.safe_load(out.read_text())["auv/pitch"]["ros__parameters"]
    assert set(params) == {"p_gain", "d_gain", "i_gain"}


def test_export_writes_what_is_recommended_and_refuses_what_is_not(tmp_path):
    out = tmp_path / "g.toml"
    # no sample rate: auvid recommends not flying, so nothing is exported unless named
    r = runner.invoke(app, ["design", MODEL, "--params-out", str(out)])
    assert r.exit_code == 2 and "recommends not flying" in r.stderr and not out.exists()
    r = runner.invoke(app, ["design", MODEL, "--rate-hz", "50", "--params-out", str(out)])
    assert r.exit_code == 0, r.output
    rec = auvid.design(MODEL, control_rate_hz=50, robustness_samples=0).recommendation
    assert tomllib.loads(out.read_text())["controller"]["kp"] == rec.gains.kp
    r = runner.invoke(
        app,
        [
            "design",
            MODEL,
            "--rate-hz",
            "50",
            "--export",
            "px4",
            "--params-out",
            str(tmp_path / "x.params"),
        ],
    )
    assert r.exit_code == 2 and "--fin-per-command-deg" in r.stderr
    r = runner.invoke(
        app,
        [
            "design",
            MODEL,
            "--rate-hz",
            "50",
            "--gains=-1,-0.5,-0.1",
            "--export-gains",
            "given",
            "--fin-per-command-deg=-25",
            "--params-out",
            str(tmp_path / "x.params"),
        ],
    )
    assert r.exit_code == 2 and "no integral term" in r.stderr
    r = runner.invoke(
        app,
        [
            "design",
            MODEL,
            "--rate-hz",
            "50",
            "--export-gains",
            "given",
            "--params-out",
            str(tmp_path / "y.toml"),
        ],
    )
    assert r.exit_code == 2 and "--export-gains 'given'" in r.stderr


def test_an_exported_set_says_whether_it_is_the_recommended_one(exported):
    """Exporting the robust set by name, when auvid recommends another, says so in the file."""
    files, ref = exported
    doc = json.loads(files["json"].read_text())
    rec = ref.recommendation
    assert doc["recommendation"] == rec.decision and doc["recommended_gains"] == rec.fly
    assert doc["these_gains_recommended"] == (rec.fly == "robust")
    if rec.fly != "robust":
        assert any("not the ones auvid recommends" in n for n in doc["notes"])


def test_design_writes_its_report_by_default_and_nulls_unchecked_saturation(tmp_path):
    """Design writes <model stem>.design.json beside the model it read; with no fin limit,
    the time saturated is null (not checked), never a checked 0."""
    import os
    import shutil

    (tmp_path / "models").mkdir()
    model = shutil.copy(MODEL, tmp_path / "models")
    here = os.getcwd()
    os.chdir(tmp_path)
    try:
        r = runner.invoke(app, ["design", str(model), "--rate-hz", "50", "--samples", "0"])
    finally:
        os.chdir(here)
    assert r.exit_code == 0, r.output
    written = tmp_path / "models" / "vt475-nominal.model.design.json"
    assert f"wrote {written}" in r.stdout  # and says so
    assert not (tmp_path / "reports").exists()  # not ./reports (the default until now)
    d = json.loads(written.read_text())
    step = d["responses"]["nominal"]["step"]
    assert step["fin_limit_deg"] is None
    assert step["time_saturated_s"] is None and step["saturated"] is None
