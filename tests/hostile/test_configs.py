"""Hostile configs and values: bounds that reflect the physics, controllers, vehicle
parameters, and wrong types given to the library.
Each case asserts the contract of :func:`tests.hostile.support.check_run`."""

from __future__ import annotations

import math

import pytest

import auvid

from . import hostile_files as hf
from .support import check_run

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


# --- the terminal -------------------------------------------------------------------------------


def test_the_bounds_table_in_configs_readme_is_the_one_in_the_code():
    from auvid.bounds import markdown_table

    doc = (hf.CONFIGS / "README.md").read_text()
    start = doc.index("<!-- bounds: generated")
    table = doc[doc.index("\n", start) + 1 : doc.index("<!-- /bounds -->")]
    assert table == markdown_table()


# --- found by an attacker's pass --------------------------------------------------------


def test_a_closed_loop_with_no_gains_is_refused(env):
    cfg = hf.config(env.p("zero.toml"), controller="[controller]\nkp = 0.0\nkd = 0.0\n")
    check_run(env.root, ["fit", env.csv, "--config", cfg, "--out", "f.json"], needle="no gains")


def test_controllers_from_scripts_are_checked():
    from auvid.errors import ConfigError

    for kw in ({"kp": math.nan}, {"kp": 1e9}, {"kp": -1.0, "fin_limit_rad": -0.1}):
        with pytest.raises(ConfigError):
            auvid.Controller(**kw)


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


@pytest.mark.parametrize("kind", ["device", "pipe"])
def test_a_parameter_file_that_is_a_device_or_a_pipe_is_refused(env, kind, tmp_path_factory):
    """A preset's params a link to /dev/zero read until memory ran out (23.6 GB, killed);
    a pipe waited for ever: both are refused in one line, as every other input is. (The
    file lives outside the folder the contract snapshots: reading it there would not end.)"""
    import os

    params = tmp_path_factory.mktemp("special") / "z.params"
    if kind == "device":
        params.symlink_to("/dev/zero")
    else:
        os.mkfifo(params)
    text = f'[controller]\npreset = "ardupilot"\nparams = "{params}"\n'
    cfg = hf.write(env.p("zp.toml"), text)
    check_run(env.root, ["fit", env.csv, "--config", cfg], needle="a device or a pipe")
