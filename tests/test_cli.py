"""The command line as a user runs it (typer CliRunner)."""

from __future__ import annotations

import json

import pytest
import typer
from typer.testing import CliRunner

from auvid.cli import app

from .conftest import ROOT

runner = CliRunner()
MODEL = str(ROOT / "sample_logs" / "vt475-nominal.model.json")
VEHICLE = str(ROOT / "configs" / "vt475-vehicle.toml")


def _commands(group: typer.Typer, prefix=()):
    import typer.main

    cmd = typer.main.get_command(group)
    out = []

    def walk(c, path):
        if hasattr(c, "commands"):
            for name, sub in c.commands.items():
                walk(sub, (*path, name))
        else:
            out.append(path)

    walk(cmd, prefix)
    return out


def test_every_command_has_help_with_an_example():
    cmds = _commands(app)
    assert ("design",) in cmds and ("analyze", "stability") in cmds
    for path in cmds:
        r = runner.invoke(app, [*path, "--help"])
        assert r.exit_code == 0, path
        assert "Example: auvid" in r.output, path


@pytest.mark.parametrize("form", [["--gains=-6.40,-4.28"], ["--gains", "-6.40,-4.28"]])
def test_design_json_with_negative_given_gains(form):
    r = runner.invoke(app, ["design", MODEL, "--f0", "0.5", *form, "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["schema"] == "auvid.design/1"
    assert d["given"] == {"Kp": -6.40, "Kd": -4.28}
    assert d["margins"]["given"]["third_order"]["phase_margin_deg"] == pytest.approx(
        79.17, abs=0.005
    )
    assert d["margins"]["nominal"]["third_order"]["gain_margin_db"] is None
    assert d["robust"]["feasible"] is True


def test_design_writes_the_report_atomically(tmp_path):
    out = tmp_path / "sub" / "d.json"
    r = runner.invoke(app, ["design", MODEL, "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert json.loads(out.read_text())["nominal"]["Kp"] == pytest.approx(-5.217, abs=1e-3)
    assert [p.name for p in out.parent.iterdir()] == ["d.json"]
    assert "Margins" in r.stdout


def test_design_without_third_order_has_no_robust_design(tmp_path):
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"second_order": {"A33": -0.91, "A34": -0.27, "B31": -1.84}}))
    d = json.loads(runner.invoke(app, ["design", str(p), "--json"]).stdout)
    assert d["robust"] is None and d["error_model"] is None
    assert set(d["margins"]["nominal"]) == {"second_order"}


def test_design_without_model_uses_newest_fit_report(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["design"])
    assert r.exit_code == 2 and "auvid fit" in r.output
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "x.fit.json").write_text(open(MODEL).read())
    r = runner.invoke(app, ["design", "--json"])
    assert r.exit_code == 0
    assert "x.fit.json" in r.stderr


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["design", "nope.json"], "nope.json"),
        (["design", MODEL, "--gains", "1,2,3"], "--gains"),
        (["design", MODEL, "--f0", "-1"], "--f0"),
        (["design", MODEL, "--safety", "0.5"], "--safety"),
        (["analyze", "stability", "nope.toml"], "nope.toml"),
    ],
)
def test_user_mistakes_give_one_line_and_exit_2(args, needle):
    r = runner.invoke(app, args)
    assert r.exit_code == 2
    assert "Traceback" not in r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("auvid: error:")


def test_bad_model_json_names_the_missing_key(tmp_path):
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"second_order": {"A33": -0.9, "B31": -1.8}}))
    r = runner.invoke(app, ["design", str(p)])
    assert r.exit_code == 2 and "A34" in r.stderr
    p.write_text("{not json")
    r = runner.invoke(app, ["design", str(p)])
    assert r.exit_code == 2 and "not valid JSON" in r.stderr


def test_misspelt_vehicle_key_names_the_nearest(tmp_path):
    text = open(VEHICLE).read().replace("Cmq =", "Cmqq =")
    p = tmp_path / "v.toml"
    p.write_text(text)
    r = runner.invoke(app, ["analyze", "identifiability", str(p)])
    assert r.exit_code == 2 and "'Cmqq'" in r.stderr and "'Cmq'" in r.stderr


def test_analyze_commands_report_rank_and_stability():
    r = runner.invoke(app, ["analyze", "identifiability", VEHICLE, "--json"])
    d = json.loads(r.stdout)
    assert [x["rank"] for x in d["results"]] == [5, 7]
    r = runner.invoke(app, ["analyze", "stability", VEHICLE, "--json"])
    d = json.loads(r.stdout)
    assert d["stable"] is True and d["a32_critical"] > d["a32"]


def test_public_names_are_exported():
    import auvid

    for name in auvid.__all__:
        assert getattr(auvid, name) is not None
