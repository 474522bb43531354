"""Hostile input, every command: one line on stderr and exit 2, no traceback, nothing left
behind, inputs untouched; and the defects of the hostile-input run, each closed.

Every case runs the command as a user would (CliRunner) in a folder of its own, and
:func:`check_run` asserts the contract of ``auvid: error:``: exit 2 with at most two lines on
stderr and no traceback, no file created, changed or left half-written (no temporary file
anywhere), or the documented success.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

import auvid
from auvid.cli import app

from . import hostile_files as hf
from .conftest import REAL_DATA

runner = CliRunner()


def snapshot(root: Path) -> dict[str, str]:
    """Every file and folder under ``root``: a hash of each file's bytes, "dir" for folders."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def finite_numbers(obj: Any) -> bool:
    if isinstance(obj, dict):
        return all(finite_numbers(v) for v in obj.values())
    if isinstance(obj, list):
        return all(finite_numbers(v) for v in obj)
    if isinstance(obj, float):
        return math.isfinite(obj)
    return True


def check_run(
    root: Path,
    args: list[str],
    codes: tuple[int, ...] = (2,),
    needle: str | None = None,
    rewrites: tuple[str, ...] = (),
) -> Any:
    """Run ``auvid args`` in ``root``; assert the hostile-input contract (no file that was
    there is changed or removed, whatever the outcome, but the outputs in ``rewrites`` that
    a successful run replaces); return the result."""
    if args and args[0] == "inspect" and 0 in codes:
        codes = (*codes, 1)  # inspect: 0 ready to fit, 1 not ready
    before = snapshot(root)
    r = runner.invoke(app, [str(a) for a in args])
    after = snapshot(root)
    assert r.exit_code in codes, f"exit {r.exit_code}, wanted {codes}: {r.output[-800:]}"
    if args and args[0] == "inspect" and "--json" in args and r.exit_code in (0, 1):
        assert json.loads(r.stdout)["ready_to_fit"] == (r.exit_code == 0), args
    assert "Traceback" not in r.output and "internal error" not in r.output, r.output[-2000:]
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert not [p for p in after if p.endswith(".auvid-tmp")], "a temporary file was left"
    changed = [
        p
        for p in before
        if p in after and before[p] != after[p] and before[p] != "dir" and p not in rewrites
    ]
    gone = [p for p in before if p not in after]
    assert not changed and not gone, f"files that were there changed: {changed + gone}"
    if r.exit_code == 2:
        # a batch's progress lines come first when it fails after the work (writing)
        progress = ("  ", "auvid batch ")
        lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith(progress)]
        assert 1 <= len(lines) <= 2, r.stderr
        assert lines[-1].startswith("auvid: error: "), r.stderr
        if needle is not None:
            assert needle in r.stderr, r.stderr
        assert after == before, f"a failed run changed files: {set(after) ^ set(before)}"
    else:
        for p in set(after) - set(before):
            if p.endswith(".json"):
                assert finite_numbers(json.loads((root / p).read_text())), p
    return r


@dataclass
class Env:
    """A folder with copies of the samples, so that nothing of the project is at risk."""

    root: Path
    csv: Path
    cfg: Path
    mcap: Path
    jmcap: Path
    model: Path
    vehicle: Path

    def p(self, name: str) -> Path:
        return self.root / name


@pytest.fixture
def env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Env:
    monkeypatch.chdir(tmp_path)
    csv = hf.write(tmp_path / "log.csv", hf.csv_rows())
    cfg = hf.config(tmp_path / "log.toml")
    mcap = tmp_path / "nominal.mcap"
    shutil.copy(hf.S / "vt475-nominal.mcap", mcap)
    jmcap = tmp_path / "nominal.json.mcap"
    shutil.copy(hf.S / "vt475-nominal.json.mcap", jmcap)
    model = tmp_path / "model.json"
    shutil.copy(hf.MODEL, model)
    vehicle = tmp_path / "vehicle.toml"
    shutil.copy(hf.VEHICLE, vehicle)
    return Env(tmp_path, csv, cfg, mcap, jmcap, model, vehicle)


@pytest.fixture(scope="module")
def nominal_fit(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The fit report of the nominal sample, fitted once for the tests that only need some
    report to design from (its log stays where the report says)."""
    d = tmp_path_factory.mktemp("nominal-fit")
    shutil.copy(hf.S / "vt475-nominal.mcap", d / "nominal.mcap")
    r = runner.invoke(app, ["fit", str(d / "nominal.mcap"), "--out", str(d / "f.json")])
    assert r.exit_code == 0, r.output
    return (d / "f.json").read_bytes()


# --- --out equal to an input, and other places that must not be written -----------------


def test_fit_out_equal_to_its_log_is_refused_and_the_log_survives(env):
    check_run(env.root, ["fit", env.csv, "--config", env.cfg, "--out", env.csv], needle="input")
    check_run(env.root, ["fit", env.mcap, "--out", env.mcap], needle="input")
    check_run(env.root, ["fit", env.csv, "--config", env.cfg, "--out", env.cfg], needle="input")


def test_out_through_a_link_or_a_relative_path_to_an_input_is_refused(env):
    link = env.p("link.csv")
    link.symlink_to(env.csv)
    check_run(env.root, ["fit", env.csv, "--config", env.cfg, "--out", link], needle="input")
    hard = env.p("hard.csv")
    hard.hardlink_to(env.csv)
    check_run(env.root, ["fit", env.csv, "--config", env.cfg, "--out", hard], needle="input")
    check_run(
        env.root, ["fit", env.csv, "--config", env.cfg, "--out", "./sub/../log.csv"], needle="input"
    )


def test_design_report_and_simulate_refuse_to_overwrite_their_input(env):
    check_run(env.root, ["design", env.model, "--out", env.model], needle="input")
    check_run(env.root, ["simulate", env.model, "--out", env.model], needle=".mcap or .csv")
    m = env.p("model.csv")
    shutil.copy(env.model, m)
    check_run(env.root, ["simulate", m, "--out", m], needle="input")
    check_run(env.root, ["analyze", "stability", env.vehicle, "--out", env.vehicle], needle="input")
    check_run(env.root, ["design", env.model, "--out", "d.json"], codes=(0,))
    check_run(env.root, ["report", "d.json", "--html", "d.json"], needle="input")


@pytest.mark.parametrize(
    ("out", "needle"),
    [
        ("log.csv/x.json", "not a folder"),
        (".", "give a file name"),
        ("/dev/null", "not a regular file"),
        ("x" * 300 + ".json", "bytes"),
    ],
)
def test_unwritable_outputs_are_refused_before_the_fit(env, out, needle):
    check_run(env.root, ["fit", env.csv, "--config", env.cfg, "--out", out], needle=needle)


def test_fit_plots_with_an_unwritable_out_leaves_no_png(env):
    env.p("blocker").write_text("a file where a folder should be")
    check_run(
        env.root,
        ["fit", env.csv, "--config", env.cfg, "--plots", "plots", "--out", "blocker/f.json"],
        needle="--out",
    )
    assert not env.p("plots").exists()
    check_run(
        env.root,
        ["fit", env.csv, "--config", env.cfg, "--plots", "blocker", "--out", "f.json"],
        needle="--plots",
    )


def test_a_failure_after_staging_leaves_neither_files_nor_folders(env, monkeypatch):
    from auvid.errors import AuvidError

    def boom(*a, **k):
        raise AuvidError("stop after the report was staged")

    # the plots and the fit report are staged; the command fails before they are renamed
    monkeypatch.setattr("auvid.output.commit", boom)
    check_run(
        env.root,
        ["fit", env.csv, "--config", env.cfg, "--plots", "deep/plots", "--out", "a/b/f.json"],
        needle="stop after",
    )
    assert not env.p("deep").exists() and not env.p("a").exists()


# --- CSV ----------------------------------------------------------------------------------


def test_csv_with_bom_pipes_and_comment_lines_is_read_like_the_plain_one(env):
    import numpy as np

    from auvid.logs import read_log

    plain = read_log(env.csv, env.cfg)
    variants = {
        "bom.csv": "\ufeff" + hf.csv_rows(),
        "pipe.csv": hf.csv_rows(sep="|"),
        "semi.csv": hf.csv_rows(sep=";"),
        "tab.csv": hf.csv_rows(sep="\t"),
        "comments.csv": "# logged by the vehicle\n# units: deg\n\n" + hf.csv_rows(),
        "crlf.csv": hf.csv_rows().replace("\n", "\r\n"),
    }
    for name, text in variants.items():
        log = read_log(hf.write(env.p(name), text), env.cfg)
        assert np.array_equal(log.theta, plain.theta), name


def test_a_hash_inside_a_row_is_a_cell_not_a_comment(env):
    """An Excel "#N/A" is that cell missing (bridged like NaN), not the rest of the row."""
    import numpy as np

    from auvid.logs import read_log

    plain = read_log(env.csv, env.cfg)
    p = hf.write(
        env.p("na.csv"), "# exported\n" + hf.csv_rows(q=lambda k, v: "#N/A" if k == 7 else v)
    )
    log = read_log(p, env.cfg)
    assert log.conditioning.signals["q"].filled_nan == 1
    assert "filled_nan" not in log.conditioning.signals["theta"].to_dict()
    assert np.array_equal(log.theta, plain.theta) and np.array_equal(log.delta, plain.delta)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("\n\n   \n\n", "no rows"),
        ("# only a comment\n", "no rows"),
        ("", "empty"),
        (hf.csv_rows(q=lambda k, v: "True" if k == 7 else v), "not a number"),
        (hf.csv_rows(theta=lambda k, v: k % 2 == 0), "true/false"),
        ("t,theta,q,delta,theta_r\n", "usable sample"),
        (hf.csv_rows(theta=lambda k, v: 1e300), "beyond"),
        (hf.csv_rows(q=lambda k, v: 1e9), "deg/s"),
        (hf.csv_rows(theta=lambda k, v: "1e999" if k > 100 else v), "NaN or infinite"),
        (hf.csv_rows(theta=lambda k, v: 10**400), "infinite"),
        (hf.csv_rows(t=lambda k, v: k * 1e-9), "Hz"),
        (hf.csv_rows(t=lambda k, v: k * 1e6), "max_gap_s"),
        (hf.csv_rows(theta=lambda k, v: "nan"), "NaN"),
        (hf.csv_rows(delta=lambda k, v: ""), "NaN"),
        ("t,theta,theta,q,delta,theta_r\n0,1,1,0,0,1\n", "theta"),
        ("\xff\xfe garbage", "no column"),
        (b"t,theta,q,delta,theta_r\n\xff\xfe,1,2,3,4\n", "not a readable CSV"),
        (b"\xff\xfe\x00\x00binary", "binary"),
    ],
)
def test_bad_csv_is_one_line(env, text, needle):
    p = hf.write(env.p("bad.csv"), text)
    check_run(env.root, ["fit", p, "--config", env.cfg, "--out", "f.json"], needle=needle)
    r = check_run(env.root, ["inspect", p, "--config", env.cfg, "--json"], codes=(0, 2))
    if r.exit_code == 0:
        assert json.loads(r.stdout)["ready_to_fit"] is False


def test_constant_theta_is_not_ready_to_fit_and_fit_refuses_it(env):
    p = hf.write(env.p("flat.csv"), hf.csv_rows(theta=lambda k, v: 1.0))
    r = check_run(env.root, ["inspect", p, "--config", env.cfg, "--json"], codes=(0,))
    d = json.loads(r.stdout)
    assert d["ready_to_fit"] is False and any("theta is constant" in w for w in d["warnings"])
    check_run(
        env.root, ["fit", p, "--config", env.cfg, "--out", "f.json"], needle="theta is constant"
    )


def test_validate_that_leaves_too_little_to_fit_is_refused_by_fit_and_inspect(env):
    check_run(
        env.root,
        ["fit", env.csv, "--config", env.cfg, "--validate", "0.8", "--out", "f.json"],
        needle="hold out less",
    )
    check_run(
        env.root,
        ["fit", env.csv, "--config", env.cfg, "--validate", "1e-320", "--out", "f.json"],
        needle="hold out more",
    )
    cfg = hf.config(env.p("v.toml"), "[fit]\nvalidate = 0.8\n")
    r = check_run(env.root, ["inspect", env.csv, "--config", cfg, "--json"], codes=(0,))
    assert json.loads(r.stdout)["ready_to_fit"] is False


def test_a_large_csv_is_read_by_the_c_parser(env, monkeypatch):
    """Issue 10: the delimiter is sniffed on a sample, then pandas' C engine parses it all."""
    import pandas as pd

    from auvid.config import load_log_config
    from auvid.logs.readers.csv import read_csv

    engines = []
    real = pd.read_csv

    def spy(*a, **k):
        engines.append(k.get("engine"))
        return real(*a, **k)

    monkeypatch.setattr(pd, "read_csv", spy)
    p = hf.write(env.p("semi.csv"), hf.csv_rows(9000, sep=";"))
    raw = read_csv(p, load_log_config(env.cfg))
    assert engines == ["c"] and raw.signals["theta"].values.size == 9000


# --- configs: bounds that reflect the physics ---------------------------------------------


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ("[conditioning]\nrate_hz = 1e12", "rate_hz = 1e+12"),
        ("[conditioning]\nrate_hz = 2e5", "between 1 and 1000 Hz"),
        ("[conditioning]\nrate_hz = 0", "rate_hz"),
        ("[conditioning]\nrate_hz = nan", "finite"),
        ("[conditioning]\nrate_hz = true", "number"),
        ("[conditioning]\nmax_gap_s = -1", "max_gap_s"),
        ("[conditioning]\nmax_gap_s = 1e9", "max_gap_s"),
        ("[conditioning]\nstart_s = -5", "start_s"),
        ("[conditioning]\nstart_s = 5\nend_s = 2", "end_s"),
        ("[fit]\ntau_s = 1e300", "tau_s"),
        ("[fit]\nstarts = 2.9", "whole number"),
        ("[fit]\nstarts = -1", "starts"),
        ("[fit]\nstarts = 1000000", "starts"),
        ("[fit]\nvalidate = 0.95", "validate"),
        ("[fit]\nestimate_trim = 1", "true or false"),
        ("[design]\nf0_hz = -1", "f0_hz"),
        ("[design]\nf0_hz = 1e200", "f0_hz"),
        ("[design]\ndamping = 0", "damping"),
        ("[design]\nsafety = 0.5", "safety"),
        ("[design]\nsafety = inf", "finite"),
        ("[design]\nf0 = 0.5", "f0_hz"),
        ("[signals.theta]\nsource = 'theta'\nscale = 1e308", "scale"),
        ("[signals.theta]\nsource = 'theta'\nscale = 0", "scale"),
        ("[signals.theta]\nsource = 'theta'\noffset = 1e300", "offset"),
        ("[signals.theta]\nsource = 'theta'\ntransform = 'euler'", "transform"),
        ("[signals.theta]\nscale = 2", "source"),
        ('name = "a\\u0000b"', "NUL"),
        ("logs = 5", "logs"),
        ("[extra]\nx = 1", "unknown key"),
        ("x = [" * 2000 + "]" * 2000, "config"),
    ],
)
def test_bad_log_config_values_name_the_value_and_the_range(env, extra, needle):
    cfg = hf.config(env.p("bad.toml"), extra)
    check_run(env.root, ["fit", env.csv, "--config", cfg, "--out", "f.json"], needle=needle)


@pytest.mark.parametrize(
    ("controller", "needle"),
    [
        ("[controller]\nkp = 1e300\nkd = -0.5", "kp"),
        ("[controller]\nkp = -1.0\nkd = nan", "finite"),
        ("[controller]\nkp = -1.0\nfin_limit_deg = 0", "fin_limit_deg"),
        ("[controller]\nkp = -1.0\nfin_limit_deg = 400", "fin_limit_deg"),
        ("[controller]\ntype = 'lqr'", "type"),
        ("[controller]\n", "gains"),
        ("[controller]\nkp = '1'", "number"),
    ],
)
def test_bad_controller_values_are_refused(env, controller, needle):
    cfg = hf.config(env.p("bad.toml"), controller=controller)
    check_run(env.root, ["fit", env.csv, "--config", cfg, "--out", "f.json"], needle=needle)


def test_config_files_that_are_not_configs(env):
    for name, content in (
        ("empty.toml", ""),
        ("bin.toml", b"\x00\xff\xfe"),
        ("big.toml", "# " + "x" * (11 * 2**20)),
    ):
        p = hf.write(env.p(name), content)
        check_run(env.root, ["fit", env.csv, "--config", p, "--out", "f.json"])
    check_run(env.root, ["fit", env.csv, "--config", env.root, "--out", "f.json"])
    check_run(env.root, ["fit", env.csv, "--config", "missing.toml", "--out", "f.json"])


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
    pytest.importorskip("mcap_protobuf")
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


# --- design and model files -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--f0-hz", "1e200"], "--f0-hz"),
        (["--f0-hz", "1e-300"], "--f0-hz"),
        (["--f0-hz", "1e100"], "--f0-hz"),
        (["--f0-hz", "nan"], "--f0-hz"),
        (["--f0-hz", "inf"], "--f0-hz"),
        (["--f0-hz", "0"], "--f0-hz"),
        (["--damping", "1e200"], "--damping"),
        (["--damping", "0"], "--damping"),
        (["--damping", "-nan"], "--damping"),
        (["--safety", "1e308"], "--safety"),
        (["--safety", "0.5"], "--safety"),
        (["--gains=1e308,1e308"], "--gains"),
        (["--gains=nan,1"], "--gains"),
        (["--gains", "a,b"], "--gains"),
        (["--gains", ","], "--gains"),
        (["--f0-hz", "abc"], "--f0-hz"),
    ],
)
def test_design_with_extreme_numbers_is_one_line(env, args, needle):
    check_run(env.root, ["design", env.model, *args, "--out", "d.json"], needle=needle)


@pytest.mark.parametrize(
    ("model", "needle"),
    [
        ({"second_order": {"A33": -0.9, "A34": -0.3, "B31": 5e-324}}, "B31"),
        ({"second_order": {"A33": 1e300, "A34": -0.3, "B31": -1.8}}, "A33"),
        ({"second_order": {"A33": -0.9, "A34": -0.3, "B31": 0}}, "B31"),
        ({"second_order": {"A33": "-0.9", "A34": -0.3, "B31": -1.8}}, "number"),
        ({"second_order": {"A33": True, "A34": -0.3, "B31": -1.8}}, "number"),
        ({"second_order": {"A33": -0.9, "A34": -0.3}}, "B31"),
        (
            {
                "second_order": {"A33": -0.9, "A34": -0.3, "B31": -1.8},
                "third_order": {"num": [-1.35, -2.77], "den": [1e-300, 2.3, 1.74, 0.35]},
            },
            "third_order",
        ),
        (
            {
                "second_order": {"A33": -0.9, "A34": -0.3, "B31": -1.8},
                "third_order": {"num": [1e300, -2.77], "den": [1, 2.3, 1.74, 0.35]},
            },
            "num",
        ),
        (
            {
                "second_order": {"A33": -0.9, "A34": -0.3, "B31": -1.8},
                "third_order": {"num": [-1.35], "den": [1, 2.3, 1.74, 0.35]},
            },
            "num",
        ),
        (
            {
                "second_order": {"A33": -0.9, "A34": -0.3, "B31": -1.8},
                "third_order": {"num": "x", "den": [1, 2.3, 1.74, 0.35]},
            },
            "third_order",
        ),
        ([1, 2], "object"),
        ({}, "second_order"),
    ],
)
def test_bad_model_files_are_one_line(env, model, needle):
    p = hf.write(env.p("m.json"), json.dumps(model))
    check_run(env.root, ["design", p, "--out", "d.json"], needle=needle)
    check_run(env.root, ["simulate", p, "--out", "s.csv"], needle=needle)


def test_model_files_that_are_not_json(env):
    for name, content in (
        ("deep.json", '{"second_order": ' * 50_000 + "1" + "}" * 50_000),
        ("bigint.json", '{"second_order": {"A33": ' + "9" * 5000 + "}}"),
        ("empty.json", ""),
        ("bin.json", b"\xff\xfe\x00"),
    ):
        p = hf.write(env.p(name), content)
        check_run(env.root, ["design", p, "--out", "d.json"])
    check_run(env.root, ["design", env.root, "--out", "d.json"])


def test_design_accepts_a_model_whose_zero_is_at_infinity(env):
    """b1 = 0: G3 has no finite zero; fit only flags it, so design works without a robust
    design (no error model exists) rather than refusing."""
    m = {
        "second_order": {"A33": -0.91, "A34": -0.27, "B31": -1.84},
        "third_order": {"num": [0.0, -2.77], "den": [1.0, 2.30, 1.74, 0.35]},
    }
    p = hf.write(env.p("b1.json"), json.dumps(m))
    r = check_run(env.root, ["design", p, "--json"], codes=(0,))
    d = json.loads(r.stdout)
    assert d["robust"] is None and d["margins"]["nominal"]["third_order"] is not None


# --- analyze ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("V0_ms", "1e200", "V0_ms"),
        ("V0_ms", "1e150", "V0_ms"),
        ("V0_ms", "0", "V0_ms"),
        ("V0_ms", "nan", "finite"),
        ("rho_kgm3", "1e308", "rho_kgm3"),
        ("m_kg", "-1", "m_kg"),
        ("Cma", "1e300", "Cma"),
        ("L_m", "'long'", "number"),
    ],
)
def test_absurd_vehicle_parameters_are_named(env, key, value, needle):
    text = env.vehicle.read_text()
    lines = [f"{key} = {value}" if ln.startswith(f"{key} ") else ln for ln in text.splitlines()]
    p = hf.write(env.p("v.toml"), "\n".join(lines) + "\n")
    for cmd in ("stability", "identifiability"):
        check_run(env.root, ["analyze", cmd, p, "--out", "a.json"], needle=needle)


# --- report -------------------------------------------------------------------------------------


def _fit_report(env) -> dict[str, Any]:
    check_run(env.root, ["fit", env.csv, "--config", env.cfg, "--out", "f.json"], codes=(0,))
    return json.loads(env.p("f.json").read_text())


@pytest.mark.parametrize(
    "mutate",
    [
        lambda d: d.pop("second_order"),
        lambda d: d["second_order"].update(A33=None),
        lambda d: d["second_order"].update(J="big"),
        lambda d: d["third_order"].update(num=[1]),
        lambda d: d["log"].update(rate_hz=None),
        lambda d: d["log"].update(samples=-1),
        lambda d: d.update(flags=[1, 2]),
        lambda d: d.update(verdict=None),
        lambda d: d["error_model"].update(pe="x"),
        lambda d: d.update(schema="auvid.fit/3"),
        lambda d: d.update(schema="auvid.nonsense/1"),
        lambda d: d.update(schema=5),
        lambda d: d["second_order"].update(A33=1e300),
        lambda d: d["log"].update(file_resolved="/dev/zero"),
        lambda d: d.update(config={"signals": "x"}),
        lambda d: d.update(config=1.0),
        lambda d: d.update(config={"design": 5}),
        lambda d: d.update(config={"controller": [1]}),
    ],
)
def test_bad_fit_reports_are_one_line(env, mutate):
    d = _fit_report(env)
    mutate(d)
    p = hf.write(env.p("bad.fit.json"), json.dumps(d))
    check_run(env.root, ["report", p, "--html", "x.html"])
    check_run(env.root, ["design", p, "--out", "d.json"], codes=(0, 2))


def test_reports_that_are_not_reports(env):
    for name, content in (
        ("dir", None),
        ("list.json", "[1, 2]"),
        ("plain.json", '{"a": 1}'),
        ("deep.json", hf.deep_json(50_000)),
        ("bigint.json", '{"schema": "auvid.fit/1", "x": ' + "9" * 5000 + "}"),
        ("nul.json", b"\x00\x00"),
    ):
        p = env.p(name)
        if content is None:
            p.mkdir()
        else:
            hf.write(p, content)
        check_run(env.root, ["report", p, "--html", "x.html"])


def test_a_batch_summary_cannot_point_outside_its_folder(env):
    check_run(env.root, ["batch", hf.CONFIGS / "vt475-tsa.toml", "--out", "b"], codes=(0,))
    s = json.loads(env.p("b/summary.json").read_text())
    for mutate in (
        lambda d: d["configurations"][0].update(fit_report="../../etc/passwd.fit.json"),
        lambda d: d["rows"].pop(),
        lambda d: d["configurations"][0].update(ok=False),
        lambda d: d["rows"][0].update(J2_deg="1"),
    ):
        bad = json.loads(json.dumps(s))
        mutate(bad)
        p = hf.write(env.p("b/bad.json"), json.dumps(bad))
        check_run(env.root, ["report", p, "--html", "x.html"])


def test_every_report_kind_validates_against_its_shipped_schema(env):
    from auvid.schemas import KINDS, load_report

    made = {
        "fit": ["fit", env.csv, "--config", env.cfg, "--out", "fit.json"],
        "design": ["design", env.model, "--out", "design.json"],
        "stability": ["analyze", "stability", env.vehicle, "--out", "stability.json"],
        "identifiability": ["analyze", "identifiability", env.vehicle, "--out", "ident.json"],
    }
    for args in made.values():
        check_run(env.root, args, codes=(0,))
    r = check_run(env.root, ["inspect", env.csv, "--config", env.cfg, "--json"], codes=(0,))
    hf.write(env.p("inspect.json"), r.stdout)
    check_run(env.root, ["batch", hf.CONFIGS / "vt475-tsa.toml", "--out", "b"], codes=(0,))
    files = [
        "fit.json",
        "design.json",
        "stability.json",
        "ident.json",
        "inspect.json",
        "b/summary.json",
    ]
    kinds = {load_report(env.p(f))["schema"].split("/")[0][6:] for f in files}
    assert kinds == set(KINDS)
    for f in files:
        check_run(
            env.root, ["report", f, "--html", "page.html"], codes=(0, 2), rewrites=("page.html",)
        )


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


# --- batch --------------------------------------------------------------------------------------


def _manifest(env, entries: list[tuple[str, str]], extra: str = "") -> Path:
    text = extra + "\n"
    for name, log in entries:
        text += f"[[configuration]]\nname = {json.dumps(name)}\nlogs = [{json.dumps(log)}]\n"
        text += f'config = "{env.cfg.name}"\n'
    return hf.write(env.p("m.toml"), text)


@pytest.mark.parametrize(
    "name",
    [
        "../../escaped",
        "/abs/path",
        "a/b",
        "a\\b",
        "a\u0000b",
        "x" * 300,
        ".hidden",
        "..",
        "CON",
        " padded",
        "tab\tname",
        "",
        "a:b",
        "a*b",
    ],
)
def test_batch_names_must_be_plain_file_names(env, name):
    m = _manifest(env, [("good", "log.csv"), (name, "log.csv")])
    check_run(env.root, ["batch", m, "--out", "out"], needle="name")
    assert not (env.root.parent / "escaped.fit.json").exists()


def test_batch_names_are_unique_in_every_mode(env):
    m = _manifest(env, [("same", "log.csv"), ("Same", "missing.csv")])
    check_run(env.root, ["batch", m, "--out", "out"], needle="unique")
    env.p("a").mkdir()
    env.p("b").mkdir()
    a = hf.config(env.p("a/c.toml"), 'name = "twin"\nlogs = ["../log.csv"]\n')
    b = hf.config(env.p("b/c.toml"), 'name = "twin"\nlogs = ["missing.csv"]\n')
    check_run(env.root, ["batch", a, b, "--out", "out", "--jobs", "2"], needle="unique")
    # default names are the config files' stems: the same stem twice collides as well
    c1 = hf.config(env.p("a/x.toml"), 'logs = ["../log.csv"]\n')
    c2 = hf.config(env.p("b/x.toml"), 'logs = ["../log.csv"]\n')
    check_run(env.root, ["batch", c1, c2, "--out", "out"], needle="unique")
    check_run(env.root, ["batch", c1, c1, "--out", "out"], needle="unique")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--jobs", "-1"], "--jobs"),
        (["--jobs", "0"], "--jobs"),
        (["--jobs", "100000"], "--jobs"),
        (["--scheduler", "tcp://127.0.0.1:8786"], "--executor dask"),
        (["--executor", "dask", "--scheduler", "not an address"], "--scheduler"),
        (["--executor", "dask", "--scheduler", "tcp://host:99999"], "--scheduler"),
        (["--executor", "threads"], "--executor"),
        (["--min-phase-margin-deg", "nan"], "--min-phase-margin-deg"),
        (["--min-phase-margin-deg", "1e300"], "--min-phase-margin-deg"),
        (["--max-delta", "-1"], "--max-delta"),
        (["--f0-hz", "1e200"], "--f0-hz"),
        (["--damping", "0"], "--damping"),
        (["--junit", "."], "--junit"),
        (["--junit", "log.csv"], "input"),
        (["--junit", "out/summary.json"], "--junit"),
        (["--junit", "log.csv/j.xml"], "--junit"),
    ],
)
def test_batch_options_are_checked_before_any_work(env, args, needle):
    m = _manifest(env, [("good", "log.csv")])
    check_run(env.root, ["batch", m, "--out", "out", *args], needle=needle)


def test_batch_out_that_cannot_hold_the_reports_fails_before_the_work(env):
    m = _manifest(env, [("good", "log.csv")])
    check_run(env.root, ["batch", m, "--out", "log.csv"], needle="--out")
    check_run(env.root, ["batch", m, "--out", "log.csv/sub"], needle="--out")
    check_run(env.root, ["batch", m, "--out", "."], codes=(0,))
    m2 = _manifest(env, [("m", "log.csv")])  # m.fit.json beside m.toml: not an input, fine
    again = ("summary.csv", "summary.json", "summary.md")
    check_run(env.root, ["batch", m2, "--out", "."], codes=(0,), rewrites=again)


def test_a_manifest_with_a_bad_config_is_refused_before_any_work(env):
    hf.config(env.p("bad.toml"), "[design]\nf0_hz = -1\n")
    m = hf.write(
        env.p("m.toml"),
        '[[configuration]]\nname = "good"\nlogs = ["log.csv"]\nconfig = "log.toml"\n'
        '[[configuration]]\nname = "bad"\nlogs = ["log.csv"]\nconfig = "bad.toml"\n',
    )
    check_run(env.root, ["batch", m, "--out", "out"], needle="f0_hz = -1")
    hf.write(m, m.read_text().replace("bad.toml", "gone.toml"))
    check_run(env.root, ["batch", m, "--out", "out"], needle="gone.toml")


def test_batch_with_a_missing_log_fails_that_configuration_only(env):
    m = _manifest(env, [("good", "log.csv"), ("broken", "missing.csv")])
    check_run(env.root, ["batch", m, "--out", "out", "--jobs", "2", "--no-plots"], codes=(1,))
    s = json.loads(env.p("out/summary.json").read_text())
    assert [c["ok"] for c in s["configurations"]] == [True, False]
    assert env.p("out/good.fit.json").exists() and not env.p("out/broken.fit.json").exists()


def _kill_one(monkeypatch, victim: str) -> None:
    """Jobs named ``victim`` die as the out-of-memory killer kills: SIGKILL, no goodbye."""
    import os
    import signal

    import auvid.batch.runner as runner_mod

    real = runner_mod.run_job

    def run_job(job, *args, **kwargs):
        if job.name == victim:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(job, *args, **kwargs)

    monkeypatch.setattr(runner_mod, "run_job", run_job)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_killed_worker_fails_its_configuration_and_the_rest_complete(env, monkeypatch, jobs):
    _kill_one(monkeypatch, "victim")
    m = _manifest(env, [("first", "log.csv"), ("victim", "log.csv"), ("last", "log.csv")])
    r = check_run(env.root, ["batch", m, "--out", "out", "--jobs", jobs, "--no-plots"], codes=(1,))
    assert "victim" in r.stderr and "SIGKILL" in r.stderr
    s = json.loads(env.p("out/summary.json").read_text())
    assert [c["ok"] for c in s["configurations"]] == [True, False, True]
    assert env.p("out/first.design.json").exists() and env.p("out/last.design.json").exists()
    assert not env.p("out/victim.fit.json").exists()


def test_a_failed_summary_write_leaves_no_configuration_reports(env, monkeypatch):
    """Outputs appear all or none: the device filling up at summary.csv (after both
    configurations' reports were staged) puts nothing into place."""
    import auvid.batch.outputs as outputs
    from auvid.errors import AuvidError

    real = outputs.write_text

    def write_text(path, text, option=None):
        if Path(path).name == "summary.csv":
            raise AuvidError(f"{path}: cannot write (No space left on device)")
        return real(path, text, option)

    monkeypatch.setattr(outputs, "write_text", write_text)
    m = _manifest(env, [("good", "log.csv"), ("other", "log.csv")])
    check_run(env.root, ["batch", m, "--out", "out", "--no-plots"], needle="No space left")
    assert not env.p("out").exists()


# --- the terminal -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args",
    [
        ["fit", "--bogus"],
        ["fit"],
        ["design", "--f0-hz"],
        ["batch", "--jobs", "1.5", "x"],
        ["nosuch"],
        ["simulate", "m.json"],
        ["analyze", "nosuch"],
        ["fit", "a", "b"],
    ],
)
def test_usage_errors_are_one_line_not_boxes(env, args):
    r = check_run(env.root, args)
    assert "╭" not in r.output and "Usage:" not in r.output


def test_stdout_on_a_full_device_is_one_line_after_the_report_is_written(env):
    import subprocess
    import sys

    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full here")
    with open("/dev/full", "w") as full:
        r = subprocess.run(
            [sys.executable, "-m", "auvid", "design", str(env.model), "--out", "d.json", "--json"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            cwd=env.root,
        )
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "No space left" in r.stderr
    assert json.loads(env.p("d.json").read_text())["schema"] == "auvid.design/1"


def test_sigterm_during_a_write_removes_the_temporary_file(env):
    """CI cancelling a job: the handler removes what is being written and exits 143."""
    import os
    import signal

    from auvid.output import command, install_signal_cleanup, write_atomic

    old = signal.getsignal(signal.SIGTERM)
    install_signal_cleanup()
    seen = []

    def write(f):
        f.write(b"x" * 2**20)
        f.flush()
        seen.extend(p for p in os.listdir(env.root) if p.endswith(".auvid-tmp"))
        os.kill(os.getpid(), signal.SIGTERM)
        f.write(b"never")

    try:
        with pytest.raises(SystemExit) as e, command():
            write_atomic(env.p("big.mcap"), write)
    finally:
        signal.signal(signal.SIGTERM, old)
    assert e.value.code == 143 and seen
    assert not [p for p in os.listdir(env.root) if p.endswith(".auvid-tmp")]
    assert not env.p("big.mcap").exists()


def test_sigterm_to_a_running_simulate_leaves_nothing(env):
    """The same from outside: a real process, terminated while it writes a long log."""
    import subprocess
    import sys
    import time

    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "auvid",
            "simulate",
            str(env.model),
            "--out",
            "long.mcap",
            "--duration-s",
            "4000",
            "--log-rate-hz",
            "50",
        ],
        cwd=env.root,
        stderr=subprocess.PIPE,
        text=True,
    )
    seen = False
    deadline = time.monotonic() + 300  # a bound for a stuck process, not a timing claim
    while time.monotonic() < deadline and p.poll() is None and not seen:
        seen = any(n.endswith(".auvid-tmp") for n in os.listdir(env.root))
        time.sleep(0.02)
    p.terminate()
    _, err = p.communicate(timeout=120)
    assert seen, f"the log was never being written: {err}"
    assert p.returncode == 128 + 15 and "Traceback" not in err, err
    assert not [n for n in os.listdir(env.root) if n.endswith(".auvid-tmp")]
    assert not env.p("long.mcap").exists()


def test_the_bounds_table_in_configs_readme_is_the_one_in_the_code():
    from auvid.bounds import markdown_table

    doc = (hf.CONFIGS / "README.md").read_text()
    start = doc.index("<!-- bounds: generated")
    table = doc[doc.index("\n", start) + 1 : doc.index("<!-- /bounds -->")]
    assert table == markdown_table()


# --- found by a new user's pass ---------------------------------------------------------


def test_outputs_where_nothing_can_be_written_are_refused_before_the_work(env):
    """Permission bits say yes for root on /proc; the probe file says no, before any fit."""
    if not Path("/proc").is_dir():
        pytest.skip("no /proc here")
    m = _manifest(env, [("good", "log.csv")])
    check_run(env.root, ["batch", m, "--out", "/proc/x"], needle="cannot write in /proc")
    check_run(env.root, ["batch", m, "--junit", "/proc/j.xml"], needle="cannot write in /proc")
    check_run(env.root, ["fit", env.mcap, "--out", "/proc/x.json"], needle="/proc")


def test_export_suffix_that_says_another_format_is_refused(env, nominal_fit):
    env.p("f.json").write_bytes(nominal_fit)
    args = ["design", "f.json", "--out", "d.json", "--export", "px4", "--params-out", "x.yaml"]
    check_run(env.root, [*args, "--fin-per-command-deg=-25"], needle="name it *.params")


def test_simulate_json_encoding_into_a_csv_is_refused(env):
    args = ["simulate", env.model, "--out", "s.csv", "--encoding", "json"]
    check_run(env.root, args, needle="--encoding json")


def test_a_salvaged_fit_says_so_in_the_terminal_and_the_report(env):
    cut = hf.write(env.p("cut.mcap"), env.mcap.read_bytes()[:300_000])
    args = ["fit", cut, "--salvage", "--config", hf.CONFIGS / "vt475-ros2.toml", "--out", "c.json"]
    r = check_run(env.root, args, codes=(0,))
    assert "note: damaged MCAP: used the intact part only" in r.stdout
    notes = json.loads(env.p("c.json").read_text())["log"]["conditioning"]["notes"]
    assert any(n.startswith("damaged MCAP") for n in notes)


def test_batch_takes_f0_auto_as_design_does(env):
    m = _manifest(env, [("good", "log.csv")])
    args = ["batch", m, "--out", "o", "--f0-hz", "auto", "--no-plots"]
    r = check_run(env.root, args, codes=(0, 1, 3))
    assert "Invalid value" not in r.stderr
    (c,) = json.loads(env.p("o/summary.json").read_text())["configurations"]
    # the configuration was designed at f0 "auto": with no fin limit, that search says why
    # it cannot run, instead of typer refusing the option
    assert c["ok"] or 'f0_hz = "auto" needs the fin limit' in c["error"]
    check_run(env.root, ["batch", m, "--out", "o2", "--f0-hz", "fast"], needle='or "auto"')


# --- found by an attacker's pass --------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--ros2-names", "kp,kp,kp"], "must differ"),
        (["--ros2-names", "#kp,kd,ki"], "--ros2-names"),
        (["--ros2-node", "a: b"], "--ros2-node"),
        (["--ros2-node", ""], "--ros2-node"),
        (["--ros2-node", "x\n  evil: 1"], "--ros2-node"),
    ],
)
def test_ros2_names_that_would_not_parse_as_yaml_are_refused(env, nominal_fit, args, needle):
    env.p("f.json").write_bytes(nominal_fit)
    base = ["design", "f.json", "--out", "d.json", "--export-gains", "nominal"]
    check_run(env.root, [*base, "--params-out", "p.yaml", *args], needle=needle)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--fin-per-command-deg", "1e-12", "--params-out", "p.params"], "--fin-per-command"),
        (["--fin-per-command-deg", "1e9", "--params-out", "p.params"], "--fin-per-command"),
        (["--step-deg", "1000"], "--step-deg"),
        (["--delay-s", "100"], "--delay-s"),
        (["--delay-s", "0.45", "--rate-hz", "200"], "samples"),
        (["--samples", "1000000000"], "--samples"),
        (["--fin-limit-deg", "91"], "--fin-limit-deg"),
        (["--damping", "1e-300"], "--damping"),
        (["--seed", "99999999999999999999"], "--seed"),
        (["--actuator-bandwidth-hz", "1e-9"], "--actuator-bandwidth-hz"),
        (["--actuator-rate-limit-deg-s", "1e-9"], "--actuator-rate-limit-deg-s"),
        (["--min-gain-margin-db", "1e9"], "--min-gain-margin-db"),
    ],
)
def test_design_loop_values_beyond_their_bounds_are_refused(env, nominal_fit, args, needle):
    env.p("f.json").write_bytes(nominal_fit)
    check_run(env.root, ["design", "f.json", "--out", "d.json", *args], needle=needle)


def test_a_closed_loop_with_no_gains_is_refused(env):
    cfg = hf.config(env.p("zero.toml"), controller="[controller]\nkp = 0.0\nkd = 0.0\n")
    check_run(env.root, ["fit", env.csv, "--config", cfg, "--out", "f.json"], needle="no gains")


def test_controllers_from_scripts_are_checked():
    from auvid.errors import ConfigError

    for kw in ({"kp": math.nan}, {"kp": 1e9}, {"kp": -1.0, "fin_limit_rad": -0.1}):
        with pytest.raises(ConfigError):
            auvid.Controller(**kw)


def test_nan_in_a_report_is_refused_not_rendered(env, nominal_fit):
    env.p("f.json").write_bytes(nominal_fit)
    text = env.p("f.json").read_text()
    hf.write(env.p("n.json"), text.replace('"J": ', '"J": NaN, "x": ', 1))
    check_run(env.root, ["report", "n.json", "--html", "n.html"], needle="holds NaN")


def test_wide_and_repeated_csv_headers(env):
    n = 20_000
    head = "t,theta,q,delta,theta_r," + ",".join(f"c{i}" for i in range(n))
    hf.write(env.p("wide.csv"), head + "\n" + ",".join(["0"] * (n + 5)) + "\n")
    check_run(env.root, ["inspect", "wide.csv"], needle="columns")
    hf.write(env.p("dup.csv"), "t,theta,q,delta,theta_r,theta\n0,1,2,3,4,5\n0.1,1,2,3,4,5\n")
    check_run(env.root, ["inspect", "dup.csv"], needle="appears twice")


def test_junit_in_place_of_the_out_folder_is_refused_before_the_work(env):
    m = _manifest(env, [("good", "log.csv")])
    check_run(env.root, ["batch", m, "--out", "out", "--junit", "out"], needle="--junit")


def test_an_empty_manifest_says_what_a_manifest_is(env):
    hf.write(env.p("empty.toml"), "")
    check_run(env.root, ["batch", "empty.toml"], needle="[[configuration]]")


def test_a_model_whose_fin_does_nothing_is_refused(env):
    d = json.loads(env.model.read_text())
    d["third_order"]["num"] = [0, 0]
    hf.write(env.p("m0.json"), json.dumps(d))
    check_run(env.root, ["design", "m0.json", "--out", "d.json"], needle="no effect")


def test_control_characters_in_a_header_reach_the_terminal_escaped(env):
    text = env.csv.read_text().replace("theta_r", "\x1b[2Jtheta_r", 1)
    hf.write(env.p("esc.csv"), text)
    r = check_run(env.root, ["inspect", "esc.csv", "--config", env.cfg], codes=(1,))
    assert "\x1b[2J" not in r.output and "\\x1b[2J" in r.output


@pytest.mark.parametrize(
    "call",
    [
        lambda: auvid.read_log(None),
        lambda: auvid.read_log(5),
        lambda: auvid.read_log(hf.S / "vt475-nominal.mcap", config={"a": 1}),
        lambda: auvid.fit(None),
        lambda: auvid.fit([5]),
        lambda: auvid.fit(hf.S / "vt475-nominal.mcap", progress=5),
        lambda: auvid.load_manifest(None),
        lambda: auvid.run_batch(None),
        lambda: auvid.run_batch(auvid.load_manifest(hf.CONFIGS / "payloads.toml"), on_done=3),
        lambda: auvid.design(hf.MODEL, given=(1, 2)),
        lambda: auvid.design(hf.MODEL, settings={"f0_hz": 0.5}),
        lambda: auvid.design(hf.MODEL, force="no"),
        lambda: auvid.design(hf.MODEL, 3),
        lambda: auvid.FlightLog.from_arrays(
            t=[0.0, 1.0], theta=[1j, 2j], q=[0.0, 0.0], delta=[0.0, 0.0]
        ),
        lambda: auvid.FlightLog.from_arrays(
            t=[0.0, 1.0], theta=[True, False], q=[0.0, 0.0], delta=[0.0, 0.0]
        ),
    ],
)
def test_the_library_refuses_wrong_types_with_its_own_error(call):
    with pytest.raises(auvid.AuvidError):
        call()


@pytest.mark.parametrize("names", ["on,off,yes", "true,false,null", "kp,kd,no"])
def test_ros2_names_a_yaml_reader_would_take_for_booleans_are_refused(env, nominal_fit, names):
    env.p("f.json").write_bytes(nominal_fit)
    args = ["design", "f.json", "--export-gains", "nominal", "--params-out", "p.yaml"]
    check_run(env.root, [*args, "--ros2-names", names], needle="YAML word")
    check_run(env.root, [*args, "--ros2-node", "true"], needle="YAML word")
