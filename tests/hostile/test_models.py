"""Hostile design inputs: extreme numbers, model files, loop values, export names.
Each case asserts the contract of :func:`tests.hostile.support.check_run`."""

from __future__ import annotations

import json

import pytest

from . import hostile_files as hf
from .support import check_run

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


def test_a_model_whose_fin_does_nothing_is_refused(env):
    d = json.loads(env.model.read_text())
    d["third_order"]["num"] = [0, 0]
    hf.write(env.p("m0.json"), json.dumps(d))
    check_run(env.root, ["design", "m0.json", "--out", "d.json"], needle="no effect")


@pytest.mark.parametrize("names", ["on,off,yes", "true,false,null", "kp,kd,no"])
def test_ros2_names_a_yaml_reader_would_take_for_booleans_are_refused(env, nominal_fit, names):
    env.p("f.json").write_bytes(nominal_fit)
    args = ["design", "f.json", "--export-gains", "nominal", "--params-out", "p.yaml"]
    check_run(env.root, [*args, "--ros2-names", names], needle="YAML word")
    check_run(env.root, [*args, "--ros2-node", "true"], needle="YAML word")
