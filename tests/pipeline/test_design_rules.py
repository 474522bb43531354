"""The rules auvid.design applies, the command line's own: each refusal is an AuvidError that
names the keyword (the CLI's names the flag, tests/gains/test_design_export.py and
tests/hostile/), and each is made before any work: before the source is read when
the source does not matter, before anything is computed when it does."""

from __future__ import annotations

import os
import shutil

import pytest
from typer.testing import CliRunner

import auvid
import auvid.pipeline.designrun as designrun
from auvid.cli import app
from auvid.control.pid import PID
from auvid.errors import AuvidError
from auvid.models import ModelPair, SecondOrderModel

from ..conftest import sample_copy

MODEL = sample_copy("vt475-nominal.model.json")  # design writes beside it
runner = CliRunner()


class WorkBegan(Exception):
    pass


@pytest.fixture
def no_source_read(monkeypatch):
    """A refusal must come before the design's source is read."""

    def context(*args, **kwargs):
        raise WorkBegan("the source was read before the arguments were checked")

    monkeypatch.setattr(designrun, "context", context)


@pytest.fixture
def no_work(monkeypatch):
    """A refusal must come before anything is computed (the log re-read, the loop)."""

    def begin(*args, **kwargs):
        raise WorkBegan("the design began before its arguments were checked")

    monkeypatch.setattr(designrun, "with_logged_flight", begin)
    monkeypatch.setattr(designrun, "loop_for", begin)


@pytest.fixture(scope="module")
def fitted(sample_fit):
    """The nominal sample fitted from a copy of its log (once per run), and its fit report
    beside it."""
    nominal = sample_fit("vt475-nominal.mcap")
    return nominal.run(), nominal.log, nominal.report


def _refused(match: str, **kwargs):
    source = kwargs.pop("source", MODEL)
    with pytest.raises(AuvidError, match=match) as e:
        auvid.design(source, **kwargs)
    return str(e.value)


@pytest.mark.parametrize(
    ("kwargs", "keyword", "needle"),
    [
        ({"export": "yaml", "params_out": "g.yaml"}, "export", "use one of ros2, px4"),
        ({"params_out": "g.txt"}, "params_out", "does not say which"),
        ({"export": "px4", "params_out": "g.yaml"}, "params_out", r"name it \*\.params"),
        ({"export": "toml"}, "export", "give params_out"),
        ({"params_out": "g.yaml", "ros2_names": "kp,kd"}, "ros2_names", "three names"),
        ({"ros2_names": "kp,kd"}, "ros2_names", "three names"),
        ({"params_out": "g.yaml", "ros2_names": "kp,kp,kp"}, "ros2_names", "must differ"),
        ({"params_out": "g.yaml", "ros2_names": ["on", "off", "yes"]}, "ros2_names", "YAML"),
        ({"params_out": "g.yaml", "ros2_node": "true"}, "ros2_node", "YAML word"),
        (
            {"params_out": "g.params", "fin_per_command_deg": 1e9},
            "fin_per_command_deg",
            "between",
        ),
        ({"params_out": "g.toml", "export_gains": "best"}, "export_gains", "nominal, robust"),
        ({"given": PID.gain_set(-1e9, -0.5)}, "given Kp", "at most"),
        ({"given": PID.gain_set(float("nan"), -0.5)}, "given", "finite"),
        ({"fin_limit": 25.0}, "fin_limit", "did you mean 'fin_limit_deg'"),
        ({"export_gain": "nominal"}, "export_gain", "did you mean 'export_gains'"),
        ({"damping": -1.0}, "damping", "must be"),
        ({"control_rate_hz": 200.0, "delay_s": 0.45}, "delay_s", "samples"),
        ({"progress": "yes"}, "progress", "function"),
        ({"fin_per_command_deg": -25.0}, "fin_per_command_deg", "used nowhere else"),
        (
            {"params_out": "g.toml", "fin_per_command_deg": -25.0},
            "fin_per_command_deg",
            "used nowhere else",
        ),
    ],
)
def test_arguments_are_refused_naming_the_keyword_before_the_source_is_read(
    tmp_path, monkeypatch, no_source_read, kwargs, keyword, needle
):
    monkeypatch.chdir(tmp_path)
    message = _refused(needle, **kwargs)
    assert keyword in message
    assert not any(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize(
    ("kwargs", "keyword", "needle"),
    [
        ({"params_out": "g.params"}, "fin_per_command_deg", r"pitch_u = \+1"),
        (
            {"params_out": "g.params", "fin_per_command_deg": 25.0},
            "fin_per_command_deg",
            "give -25",
        ),
        ({"params_out": "g.param"}, "export", "an ArduPilot file holds the ardupilot law"),
        (
            {
                "params_out": "g.params",
                "fin_per_command_deg": -25.0,
                "export_gains": "given",
                "given": PID.gain_set(-1.0, -0.5, -0.1),
            },
            "Ki",
            "no integral term",
        ),
    ],
)
def test_an_export_the_law_cannot_take_is_refused_before_any_work(
    tmp_path, monkeypatch, no_work, kwargs, keyword, needle
):
    """What the export needs of the law that flew (and its model's B31: the sign of the fin
    per command) is known once the source is read, before any work."""
    monkeypatch.chdir(tmp_path)
    message = _refused(needle, **kwargs)
    assert keyword in message
    assert not any(tmp_path.iterdir())


def test_an_export_onto_the_model_file_is_refused_before_any_work(tmp_path, no_work):
    model = tmp_path / "model.json"
    shutil.copy(MODEL, model)
    before = model.read_bytes()
    for target in (model, tmp_path / "." / "model.json"):
        message = _refused("reads", source=model, params_out=target, export="json")
        assert "params_out" in message
    os.link(model, tmp_path / "model.link.json")  # the same file by another name
    _refused("reads", source=model, params_out=tmp_path / "model.link.json")
    assert model.read_bytes() == before


def test_an_export_onto_the_fits_log_is_refused_before_any_work(fitted, no_work):
    run, log, report = fitted
    before = log.read_bytes()
    for source in (run, report):
        message = _refused("reads", source=source, params_out=log, export="json")
        assert "params_out" in message
    _refused("reads", source=report, params_out=report, export="json")
    assert log.read_bytes() == before


def test_a_set_the_source_cannot_give_is_refused_before_any_work(tmp_path, no_work):
    out = tmp_path / "g.toml"
    message = _refused("no given gains", params_out=out, export_gains="given")
    assert "export_gains" in message
    g0 = SecondOrderModel(A33=-0.91, A34=-0.27, B31=-1.84)
    pair = ModelPair(g0, None, "second order only")
    message = _refused("no robust gains", source=pair, params_out=out, export_gains="robust")
    assert "export_gains" in message
    assert not out.exists()


def test_px4_refuses_the_flown_pid_before_any_work(fitted, tmp_path, no_work, monkeypatch):
    """The controller that flew the fit's log is the given set; with an integral term, PX4
    cannot fly it (its law has none)."""
    import dataclasses

    from auvid.pipeline import designsource

    run, _, _ = fitted
    real = designsource.context

    def with_pid(source, third):
        ctx = real(source, third)
        return dataclasses.replace(ctx, controller=dataclasses.replace(ctx.controller, ki=-0.1))

    monkeypatch.setattr(designrun, "context", with_pid)
    out = tmp_path / "g.params"
    _refused(
        "no integral term",
        source=run,
        params_out=out,
        export_gains="given",
        fin_per_command_deg=-25.0,
    )


def test_the_export_is_the_command_lines_file(tmp_path):
    """design(params_out=...) writes what `auvid design --params-out` writes."""
    api, cli = tmp_path / "api.toml", tmp_path / "cli.toml"
    d = auvid.design(
        MODEL, control_rate_hz=50, robustness_samples=0, params_out=api, export_gains="nominal"
    )
    args = ["design", str(MODEL), "--rate-hz", "50", "--samples", "0", "--out"]
    args += [str(tmp_path / "d.json"), "--params-out", str(cli), "--export-gains", "nominal"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert api.read_text() == cli.read_text() == d.export("toml", gains="nominal")


def test_an_export_of_a_set_not_recommended_leaves_no_file(tmp_path):
    """No sample rate: auvid recommends not flying, so the recommended set is not exported
    (known only once designed) and nothing is written."""
    out = tmp_path / "g.toml"
    with pytest.raises(AuvidError, match="recommends not flying"):
        auvid.design(MODEL, params_out=out)
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "flag", "needle"),
    [
        (["--export", "yaml", "--params-out", "g.yaml"], "--export", "use one of"),
        (["--params-out", "g.txt"], "--params-out", "does not say which"),
        (["--export", "px4", "--params-out", "g.yaml"], "--params-out", "name it *.params"),
        (["--export", "toml"], "--export", "--params-out"),
        (["--params-out", "g.yaml", "--ros2-names", "kp,kd"], "--ros2-names", "three names"),
        (["--params-out", "g.yaml", "--ros2-names", "kp,kp,kp"], "--ros2-names", "must differ"),
        (["--params-out", "g.params"], "--fin-per-command-deg", "pitch_u = +1"),
        (
            ["--params-out", "g.params", "--fin-per-command-deg", "25"],
            "--fin-per-command-deg",
            "give -25",
        ),
        (["--params-out", "model.json"], "--params-out", "input"),
        (["--params-out", "g.toml", "--export-gains", "best"], "--export-gains", "best"),
        (["--gains=1e9,0"], "--gains", "at most"),
    ],
)
def test_the_command_line_refuses_the_same_naming_the_flag(
    tmp_path, monkeypatch, args, flag, needle
):
    monkeypatch.chdir(tmp_path)
    shutil.copy(MODEL, tmp_path / "model.json")
    base = ["design", "model.json", "--rate-hz", "50", "--samples", "0", "--out", "d.json"]
    r = runner.invoke(app, [*base, *args])
    assert r.exit_code == 2, r.output
    assert flag in r.stderr and needle in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.json"]


@pytest.mark.parametrize(
    ("rate", "fmt", "out"),
    [
        (1000.0, "ardupilot", "g.param"),
        (150.5, "ardupilot", "g.param"),
        (20.0, "ardupilot", "g.param"),
    ],
)
def test_an_autopilot_export_at_a_rate_its_parameter_cannot_take_is_refused_before_the_design(
    sample_fit, tmp_path, monkeypatch, rate, fmt, out
):
    """The ArduSub sample's law flew at SCHED_LOOP_RATE 100; a design at another rate
    exports that rate as SCHED_LOOP_RATE, whose metadata range is 50 to 400 (whole Hz):
    outside it, refused once the loop is known and before anything is designed."""

    def begin(*args, **kwargs):
        raise WorkBegan("the design began before its export's loop rate was checked")

    monkeypatch.setattr(designrun, "_designed", begin)
    run = sample_fit("vt475-ardusub.bin").run()
    message = _refused(
        "SCHED_LOOP_RATE, which takes whole numbers from 50 to 400 Hz",
        source=run,
        f0_hz=0.1,
        control_rate_hz=rate,
        export=fmt,
        params_out=tmp_path / out,
    )
    assert f"control_rate_hz = {rate:g}" in message and "own 100 Hz" in message
    assert not any(tmp_path.iterdir())


def test_an_autopilot_export_at_another_rate_says_so_in_its_file(sample_fit, tmp_path):
    """At 200 Hz (within the range): SCHED_LOOP_RATE is the rate designed at, and the
    file's comment says the law flew at 100."""
    run = sample_fit("vt475-ardusub.bin").run()
    out = tmp_path / "g.param"
    auvid.design(run, f0_hz=0.1, control_rate_hz=200, robustness_samples=0, params_out=out)
    text = out.read_text()
    assert "SCHED_LOOP_RATE,200\n" in text
    assert "SCHED_LOOP_RATE = 200 as designed (it flew at 100)" in text
    auvid.design(run, f0_hz=0.1, robustness_samples=0, params_out=out)
    text = out.read_text()
    assert "SCHED_LOOP_RATE,100\n" in text and "as designed" not in text
