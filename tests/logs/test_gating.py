"""Autopilot logs as a user meets them: zero config, a partial config merged over the log's
own, only the time when the pitch loop flies, and the refusals.

The real logs (../shared/data/real/autopilot: a disarmed bench .bin, a SITL .ulg without
pitch manoeuvres, a surface .tlog in MANUAL) go through ``inspect`` and ``fit`` as a user
runs them: their exit codes and one-line reasons. The sample .bin and .ulg fit with no
config to the truth they were flown from, in command units. Logs the suite writes (a
disarmed lead-in and a MANUAL stretch; a gain changed in flight) show that only the flying
time is fitted, each span under its own law.

Tolerance of the fits: J3 within 1 % of the true model's J on the same flying time. The
fit explains the noise slightly better than the truth (measured: 0.04 to 0.07 % below it on
the DataFlash sample, 0.001 % on the ULog); a fit biased by time the law did not fly (the
disarmed lead-in and a MANUAL stretch) ends several per cent above it and is flagged
controller_mismatch, which the tests check too.
"""

from __future__ import annotations

import json
import math
import shutil
import tomllib
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

import auvid
from auvid.cli import app
from auvid.config.logconfig import ConfigTable
from auvid.config.tomlout import config_toml
from auvid.identify.cost import CostFunction, JointCost
from auvid.identify.gating import MIN_EXCITATION_DEG, gate
from auvid.logs.writers_autopilot import write_dataflash, write_ulog
from auvid.synth import simulate_flight

from ..conftest import ROOT, ardusub_params

runner = CliRunner()
S = ROOT / "sample_logs"
AUTOPILOT = ROOT.parent / "shared" / "data" / "real" / "autopilot"
BENCH = AUTOPILOT / "ardusub-bench-small.bin"
SITL = AUTOPILOT / "px4-mc-sitl-events.ulg"
SURFACE = AUTOPILOT / "ardusub-surface-small.tlog"
real = pytest.mark.skipif(
    not AUTOPILOT.is_dir(), reason=f"no real autopilot logs at {AUTOPILOT} (../shared/data/real)"
)

REL_J = 0.01  # J3 against the truth's J: see the module docstring
FPC_DEG = -20.0  # the samples' fin at command +1 (sample_logs/make_sample_logs.py)
TRUE_P = np.array([-1.35, -2.77, 2.30, 1.74, 0.35])  # the nominal VT475 (37), fin in rad
TRUE_P_COMMAND = TRUE_P * np.array([math.radians(FPC_DEG)] * 2 + [1.0] * 3)  # per command


def _fit(*args: str) -> tuple[int, dict, str]:
    r = runner.invoke(app, ["fit", *args, "--json"])
    return r.exit_code, (json.loads(r.stdout) if r.exit_code == 0 else {}), r.stderr


def _inspect(*args: str) -> tuple[int, dict]:
    r = runner.invoke(app, ["inspect", *args, "--json"])
    return r.exit_code, json.loads(r.stdout)


def _true_j(run: auvid.FitRun, p: np.ndarray) -> float:
    """J of the true model on what was fitted: each span under its own law."""
    costs = [
        CostFunction(lg, law, estimate_trim=True)
        for lg, law in zip(run.logs, run.laws, strict=True)
    ]
    cost = costs[0] if len(costs) == 1 else JointCost(costs)
    return cost(3, p)


# --- the real logs, through the command line ------------------------------------------------


@real
def test_a_bench_log_that_was_never_armed_is_refused_saying_why(tmp_path):
    why = f"{BENCH}: never armed (ARM.ArmState); auvid needs a flight with the pitch loop closed"
    out = tmp_path / "bench.fit.json"
    r = runner.invoke(app, ["fit", str(BENCH), "--out", str(out)])
    assert r.exit_code == 2 and r.stderr == f"auvid: error: {why}\n"
    assert not out.exists()
    r = runner.invoke(app, ["inspect", str(BENCH)])
    assert r.exit_code == 1
    assert f"NOT ready to fit (exit code 1): {why}" in " ".join(r.stdout.split())
    code, d = _inspect(str(BENCH))
    assert code == 1 and d["why_not_ready"] == why and d["log"]["flying"] == []
    assert d["log"]["not_flying"] == "never armed (ARM.ArmState)"
    ident = d["log"]["autopilot"]["identity"]
    assert (ident["autopilot"], ident["firmware"]) == ("ArduSub", "V4.1.0 (89639005)")
    assert d["law"]["preset"] == "ardupilot" and d["law"]["parameters"]["ATC_ANG_PIT_P"] == 6.0
    assert d["law"]["rate_from"] == "PARM SCHED_LOOP_RATE"
    assert d["signals"]["delta"]["logged_unit"] == "normalised"
    assert "fin_per_command_deg" in d["missing"]


@real
def test_closed_loop_time_without_pitch_excitation_is_refused_with_what_was_measured():
    code, _, err = _fit(str(SITL))
    assert code == 2 and err.count("\n") == 1
    assert f"{SITL}: closed-loop time without pitch excitation: theta_r moved at most 0.71" in err
    assert f"a fit needs {MIN_EXCITATION_DEG:g} deg of commanded pitch motion" in err
    code, d = _inspect(str(SITL))
    assert code == 1 and d["gating"]["excitation"]["excited"] is False
    assert d["why_not_ready"] == err.removeprefix("auvid: error: ").strip()
    ident = d["log"]["autopilot"]["identity"]
    assert ident["autopilot"] == "PX4" and ident["firmware"].startswith("v1.")
    assert ident["vehicle_type"].startswith("quadrotor") and d["law"]["preset"] == "px4-mc"
    assert [s["mode"] for s in d["log"]["flying"]] == ["AUTO_TAKEOFF", "AUTO_RTL"]


@real
def test_force_fits_unexcited_time_but_never_as_a_confident_model(tmp_path):
    out = tmp_path / "sitl.fit.json"
    r = runner.invoke(app, ["fit", str(SITL), "--force", "--out", str(out)])
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    flag = next(f for f in d["flag_details"] if f["code"] == "not_excited")
    assert flag["untrustworthy"] and d["flags"][0].startswith("not excited")
    assert d["verdict"].startswith("not excited") and "do not design" in d["verdict"]
    # design refuses a fit flagged untrustworthy unless it is forced too
    r = runner.invoke(app, ["design", str(out), "--out", str(tmp_path / "d.json")])
    assert r.exit_code == 2 and "not excited" in r.stderr


@real
def test_telemetry_says_what_its_rate_allows_and_that_it_never_flew_the_loop():
    code, d = _inspect(str(SURFACE))
    assert code == 1
    assert d["why_not_ready"] == (
        f"{SURFACE}: armed only in modes where the pitch loop is open (MANUAL; "
        "HEARTBEAT.custom_mode); auvid needs a flight with the pitch loop closed"
    )
    rates = d["rates"]
    assert rates["slowest"] == "theta_r" and rates["rate_hz"] == pytest.approx(2.0, rel=0.05)
    assert rates["modes_up_to_hz"] == pytest.approx(0.5, rel=0.05)
    assert "resolves pitch modes up to about 0.5 Hz" in rates["note"]
    r = runner.invoke(app, ["inspect", str(SURFACE)])
    assert "rate: theta_r (NAV_CONTROLLER_OUTPUT:nav_pitch) at 2 Hz" in r.stdout
    code, _, err = _fit(str(SURFACE))
    # the fit refuses as inspect said: for the flight, before the fin it could be given
    assert code == 2 and err.count("\n") == 1 and "armed only in modes where the pitch" in err


# --- the samples, with no config ------------------------------------------------------------


@pytest.mark.parametrize(
    "name, mode", [("vt475-ardusub.bin", "STABILIZE"), ("vt475-px4-uuv.ulg", "AUTO_MISSION")]
)
def test_a_sample_autopilot_log_fits_to_its_truth_with_no_config(tmp_path, name, mode, sample_fit):
    out = tmp_path / "fit.json"
    r = runner.invoke(app, ["fit", str(S / name), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "note: the fit is in command units" in r.stdout
    assert f"fitted: the flying time, 180.0 of 190.0 s ({mode} 10.0-190.0 s" in r.stdout
    d = json.loads(out.read_text())
    assert d["schema"] == "auvid.fit/2"
    assert d["log"]["flying"] == [{"start_s": 10.0, "end_s": 190.0, "mode": mode}]
    assert [lg["window_s"] for lg in d["logs"]] == [[10.0, 190.0]]
    assert d["gating"]["applied"] and d["gating"]["fitted_s"] == pytest.approx(180.0)
    assert "command units" in d["command_units"]
    choices = d["config_choices"]
    assert choices["controller.fin_per_command_deg"].startswith("not in the log")
    assert "controller.preset" in choices and "signals.theta" in choices
    assert not [f for f in d["flag_details"] if f["code"].startswith("controller")]
    run = sample_fit(name).run()  # the library gives the same
    assert run.third.J == pytest.approx(d["third_order"]["J"], rel=1e-12)
    assert run.third.J == pytest.approx(_true_j(run, TRUE_P_COMMAND), rel=REL_J)


def test_a_partial_config_adds_the_fin_scale_to_the_law_the_log_flew(tmp_path):
    cfg = tmp_path / "fin.toml"
    cfg.write_text("[controller]\nfin_per_command_deg = -20\n")
    code, d, err = _fit(str(S / "vt475-ardusub.bin"), "--config", str(cfg), "--out", "x.json")
    assert code == 0, err
    c = d["controller"]
    assert c["type"] == "ardupilot" and c["fin_per_command_deg"] == -20.0
    assert c["parameters"]["ATC_ANG_PIT_P"] == 4.5 and c["rate_hz"] == 100.0  # the log's
    assert d["config_choices"]["controller.fin_per_command_deg"] == str(cfg)
    assert "times fin_per_command_deg = -20" in d["config_choices"]["signals.delta"]
    assert "command_units" not in d
    assert d["log"]["config_source"] == f"{cfg} over the config chosen from vt475-ardusub.bin"
    # the fin in degrees now: the model is the truth's, not per command
    run = auvid.fit(S / "vt475-ardusub.bin", config=cfg)
    assert run.third.J == pytest.approx(_true_j(run, TRUE_P), rel=REL_J)
    assert run.third.model.num[1] < 0  # b0 < 0: nose-down fin, nose-up pitch


def test_write_config_is_read_back_by_fit(tmp_path):
    log = tmp_path / "sub.bin"
    shutil.copy(S / "vt475-ardusub.bin", log)
    written = tmp_path / "sub.toml"
    r = runner.invoke(app, ["inspect", str(log), "--write-config", str(written)])
    assert r.exit_code == 0 and f"wrote {written}" in r.stdout
    text = written.read_text()
    table = tomllib.loads(text)
    assert table["controller"]["preset"] == "ardupilot"
    assert table["controller"]["params"]["ATC_RAT_PIT_P"] == 0.8
    assert "# ArduSub with ATC_ANG_PIT_P and ATC_RAT_PIT_P" in text  # where from
    assert "# fin_per_command_deg: not in the log" in text
    code, with_cfg, err = _fit(str(log), "--config", str(written), "--out", "a.json")
    assert code == 0, err
    code, without, _ = _fit(str(log), "--out", "b.json")
    assert with_cfg["third_order"]["J"] == without["third_order"]["J"]
    assert with_cfg["controller"] == without["controller"]
    # edited: the fin scale added where the comment says, the logged command becomes the fin
    edited = tmp_path / "edited.toml"
    edited.write_text(
        text.replace('preset = "ardupilot"', 'preset = "ardupilot"\nfin_per_command_deg = -20')
    )
    code, fin, err = _fit(str(log), "--config", str(edited), "--out", "c.json")
    assert code == 0, err
    assert "command_units" not in fin
    assert fin["controller"]["fin_per_command_deg"] == -20.0
    assert not [f for f in fin["flag_details"] if f["code"].startswith("controller")]
    # never over an input
    r = runner.invoke(app, ["inspect", str(log), "--write-config", str(log)])
    assert r.exit_code == 2 and "is an input" in r.stderr
    assert log.read_bytes() == (S / "vt475-ardusub.bin").read_bytes()


def test_a_log_without_a_law_preset_writes_its_signals_and_asks_for_a_controller(tmp_path):
    plane = simulate_flight(
        "ardupilot",
        ardusub_params(),
        duration_s=30,
        modes=((0.0, 5),),
        firmware="ArduPlane V4.5.0 (1)",
    )
    path = write_dataflash(tmp_path / "plane.bin", plane)
    written = tmp_path / "plane.toml"
    r = runner.invoke(app, ["inspect", str(path), "--write-config", str(written), "--json"])
    assert r.exit_code == 1
    d = json.loads(r.stdout)
    assert d["law"] is None and "ArduPlane's pitch law" in d["why_not_ready"]
    table = tomllib.loads(written.read_text())
    assert "controller" not in table and table["signals"]["theta"]["source"] == "ATT:Pitch"
    assert "# [controller]: ArduPlane's pitch law" in written.read_text()


# --- only the time when the loop flies ------------------------------------------------------


@pytest.fixture(scope="module")
def lead_in_and_manual(tmp_path_factory):
    """An ArduSub flight: disarmed for 10 s, STABILIZE, MANUAL from 50 to 70 s (the pilot's
    stick on the fin, not the law), STABILIZE again to 130 s."""
    f = simulate_flight(
        "ardupilot",
        ardusub_params(),
        duration_s=120.0,
        rate_hz=25.0,
        seed=7,
        modes=((0.0, 0), (50.0, 19), (70.0, 0)),
        firmware="ArduSub V4.5.1 (sim)",
    )
    manual = (f.t_s >= 50.0) & (f.t_s < 70.0)
    stick = np.where(np.sin(2 * np.pi * f.t_s / 6.0) > 0, 0.2, -0.2)
    f = replace(f, command=np.where(manual, stick, f.command))
    return write_dataflash(tmp_path_factory.mktemp("gating") / "mission.bin", f)


def test_only_the_flying_spans_are_fitted(lead_in_and_manual):
    code, d, err = _fit(str(lead_in_and_manual), "--out", "m.json")
    assert code == 0, err
    spans = [(s["mode"], s["start_s"], s["end_s"]) for s in d["log"]["flying"]]
    assert spans == [("STABILIZE", 10.0, 50.0), ("STABILIZE", 70.0, 130.0)]
    assert [lg["window_s"] for lg in d["logs"]] == [[10.0, 50.0], [70.0, 130.0]]
    assert len(d["third_order"]["initial_states"]) == 2  # each span its own initial state
    assert not [f for f in d["flag_details"] if f["code"].startswith("controller")]
    run = auvid.fit(lead_in_and_manual)
    assert run.third.J == pytest.approx(_true_j(run, TRUE_P_COMMAND), rel=REL_J)


def test_gating_false_fits_the_whole_log_and_the_law_check_sees_the_difference(
    lead_in_and_manual, tmp_path
):
    cfg = tmp_path / "whole.toml"
    cfg.write_text('[fit]\ngating = false\nwindows = "all"\n')
    code, d, err = _fit(str(lead_in_and_manual), "--config", str(cfg), "--out", "w.json")
    assert code == 0, err
    assert d["gating"]["applied"] is False and d["config"]["fit"]["gating"] is False
    assert [lg["window_s"] for lg in d["logs"]] == [[0.0, 130.0]]
    assert "controller_mismatch" in [f["code"] for f in d["flag_details"]]
    # without the arming and modes, the law checked block by block still finds where the
    # loop did not fly: the disarmed lead-in (fin at 0) and the MANUAL stretch (the stick)
    cfg.write_text("[fit]\ngating = false\n")
    code, d, err = _fit(str(lead_in_and_manual), "--config", str(cfg), "--out", "a.json")
    assert code == 0, err
    off = [x for x in d["excluded"] if x["reason"].startswith("loop off or law mismatch")]
    assert off, d["excluded"]
    for x in d["windows"]:  # no fitted window reaches into them (5 s blocks: 10, 50-70 s)
        assert x["start_s"] >= 10.0 - 1e-9 and not (x["start_s"] < 70.0 and x["end_s"] > 50.0)
    assert not [f for f in d["flag_details"] if f["code"].startswith("controller")]


def test_a_window_crops_first_and_the_spans_are_found_inside_it(lead_in_and_manual, tmp_path):
    cfg = tmp_path / "window.toml"
    cfg.write_text("[conditioning]\nstart_s = 30.0\nend_s = 100.0\n")
    log = auvid.read_log(lead_in_and_manual, cfg)
    g = gate(log, log.config.controller, log.config.fit)
    assert [p.log.window_s for p in g.pieces] == [[30.0, 50.0], [70.0, 100.0]]
    cfg.write_text("[conditioning]\nstart_s = 50.5\nend_s = 69.5\n")  # inside MANUAL only
    code, _, err = _fit(str(lead_in_and_manual), "--config", str(cfg))
    assert code == 2 and "no flying span to fit" in err


@pytest.mark.slow
def test_each_span_flies_the_law_in_force_then(tmp_path):
    """ATC_RAT_PIT_P changed from 0.8 to 1.6 at 60 s: the flight after it is flown by the new
    law, and the fit flies each span by the law of its own parameters."""
    sub = "ArduSub V4.5.1 (sim)"
    first = simulate_flight("ardupilot", ardusub_params(), duration_s=50.0, seed=8, firmware=sub)
    retuned = ardusub_params(ATC_RAT_PIT_P=1.6)
    second = simulate_flight("ardupilot", retuned, duration_s=70.0, seed=9, lead_in_s=0.0)
    dt = 1 / 25
    t2 = second.t_s + first.t_s[-1] + dt
    flight = replace(
        first,
        t_s=np.concatenate([first.t_s, t2]),
        theta=np.concatenate([first.theta, second.theta]),
        q=np.concatenate([first.q, second.q]),
        theta_r=np.concatenate([first.theta_r, second.theta_r]),
        command=np.concatenate([first.command, second.command]),
        armed_s=(10.0, float(t2[-1])),
        modes=((0.0, 0),),
        changes=((float(t2[0]), "ATC_RAT_PIT_P", 1.6),),
    )
    path = write_dataflash(tmp_path / "retuned.bin", flight)
    run = auvid.fit(path)
    assert [round(law.rate_p, 6) for law in run.laws] == [0.8, 1.6]
    d = run.to_dict()
    assert d["log"]["split_at"] == [{"parameter": "ATC_RAT_PIT_P", "t_s": pytest.approx(t2[0])}]
    assert d["logs"][1]["law"]["parameters"]["ATC_RAT_PIT_P"] == 1.6
    assert "law" not in d["logs"][0]  # the first span flies the report's controller
    assert run.third.J == pytest.approx(_true_j(run, TRUE_P_COMMAND), rel=REL_J)
    # one law for both spans: the law check says the second does not follow it
    one = auvid.fit(list(run.logs), controller=run.laws[0])
    assert "controller_mismatch" in [f.code for f in one.flags]


def test_a_ulog_with_a_manual_stretch_is_gated_by_its_nav_state(tmp_path):
    """PX4 UUV: MANUAL is not stabilised there (uuv_att_control flies the automatic modes)."""
    f = simulate_flight(
        "px4-uuv",
        {"UUV_PITCH_P": 4.0, "UUV_PITCH_D": 1.5},
        duration_s=90.0,
        rate_hz=50.0,
        seed=3,
        modes=((0.0, 3), (40.0, 0), (55.0, 3)),
    )
    path = write_ulog(tmp_path / "uuv.ulg", f)
    run = auvid.fit(path)
    assert [g["mode"] for g in run.gates[0].spans()] == ["AUTO_MISSION", "AUTO_MISSION"]
    assert run.gates[0].spans()[0]["end_s"] == pytest.approx(40.0, abs=0.05)
    assert run.third.J == pytest.approx(_true_j(run, TRUE_P_COMMAND), rel=REL_J)


# --- the library, and what stays as it was ----------------------------------------------------


def test_csv_and_mcap_logs_are_fitted_whole_as_before():
    log = auvid.read_log(S / "vt475-nominal.mcap")
    assert log.flying is None and "flying" not in log.to_dict()
    d = auvid.fit(log).to_dict()
    assert not {"gating", "config_choices", "command_units"} & set(d)
    assert "gating" not in d["config"]["fit"]


def test_a_partial_config_table_merges_in_the_library_too():
    part = ConfigTable({"controller": {"fin_per_command_deg": -20.0}}, "mine")
    log = auvid.read_log(S / "vt475-px4-uuv.ulg", part)
    assert log.config.controller.type == "px4-uuv"
    assert log.config.controller.fin_per_command_deg == -20.0
    assert log.config_choices["controller.fin_per_command_deg"] == "mine"


def test_a_log_cut_to_a_span_keeps_its_time_from_the_first_sample():
    log = auvid.read_log(S / "vt475-ardusub.bin")
    part = log.between(20.0, 30.0)
    assert part.window_s == [20.0, 30.0] and part.t[0] == 0.0 and part.n == 251
    np.testing.assert_array_equal(part.theta, log.theta[500:751])
    assert log.between(500.0, 600.0) is None


def test_a_config_written_as_toml_reads_back_as_it_was():
    table = {
        "name": "a b",
        "logs": ["x.bin"],
        "signals": {"unit": "rad", "theta": {"source": "ATT:Pitch", "scale": 0.0174533}},
        "controller": {"preset": "ardupilot", "params": {"ATC_ANG_PIT_P": 4.5, "X Y": 1}},
        "fit": {"gating": False, "tau_s": 1e-05},
    }
    text = config_toml(table, {"signals.theta": "ATT:Pitch (deg)", "controller.rate_hz": "PARM"})
    assert tomllib.loads(text) == table
    assert "# rate_hz: PARM" in text and "# ATT:Pitch (deg)" in text


def test_a_fit_report_of_an_autopilot_log_renders_and_rereads_its_log(tmp_path, sample_fit):
    """The report's config (the law with its parameters inline) merged over the log's own
    replaces the log's parameters: the log is re-read for the figures of its first span."""
    ardusub = sample_fit("vt475-ardusub.bin")
    fit = tmp_path / "sub.fit.json"
    shutil.copy(ardusub.report, fit)
    page = tmp_path / "sub.html"
    r = runner.invoke(app, ["report", str(fit), "--html", str(page)])
    assert r.exit_code == 0, r.output
    html = page.read_text()
    assert "fitted: the flying time, 180.0 of 190.0 s" in html and "command units" in html
    d = json.loads(fit.read_text())
    log = auvid.read_log(S / "vt475-ardusub.bin", ConfigTable(d["config"], "the report"))
    assert log.config.controller == ardusub.run().controller


def test_the_readme_shows_the_ardusub_fit_as_auvid_prints_it(tmp_path, monkeypatch):
    readme = (ROOT / "README.md").read_text()
    shown = readme.split("$ auvid fit sample_logs/vt475-ardusub.bin\n", 1)[1].split("```")[0]
    (tmp_path / "sample_logs").mkdir()
    shutil.copy(S / "vt475-ardusub.bin", tmp_path / "sample_logs")
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["fit", "sample_logs/vt475-ardusub.bin"])
    assert r.exit_code == 0

    def steady(text: str) -> list[str]:  # the timings vary from run to run
        return [ln for ln in text.splitlines() if not ln.startswith("time: ")]

    assert steady(r.stdout) == steady(shown)


def test_a_span_that_starts_on_a_step_of_the_command_fits_to_the_truth(tmp_path):
    """Modes change where the pilot acts, often on a step of theta_r: the command at the
    span's first sample is then known poorly from a local fit of the first samples, and the
    law's integrator is set from it. auvid fits the law's initial command with the other
    nuisances, so the span's fit is as good as one that starts a second later. Measured: J3
    0.08 % below the truth's on both; the truth's J 1 % apart (the windows differ). With the
    integrator set from the local fit alone, the truth's J was 30 % higher at the step and
    the fit 1.5 % below it, far from the truth. Tolerances: J3 within 0.5 % of the truth's
    (a fit explains the noise slightly better than the truth), the truth's J within 5 %
    across the two windows."""
    f = simulate_flight(
        "ardupilot",
        ardusub_params(),
        duration_s=120.0,
        rate_hz=25.0,
        seed=7,
        modes=((0.0, 0),),
        firmware="ArduSub V4.5.1 (sim)",
    )
    log = write_dataflash(tmp_path / "steps.bin", f)
    i = int(np.searchsorted(f.t_s, 70.0))
    assert abs(f.theta_r[i] - f.theta_r[i - 1]) > math.radians(4)  # a step at 70 s
    truth = {}
    for start in (70.0, 71.0):
        cfg = ConfigTable({"conditioning": {"start_s": start, "end_s": 130.0}}, "window")
        run = auvid.fit(log, cfg)
        truth[start] = _true_j(run, TRUE_P_COMMAND)
        assert run.third.J == pytest.approx(truth[start], rel=0.005)
    assert truth[70.0] == pytest.approx(truth[71.0], rel=0.05)


def test_a_signal_mapped_in_degrees_over_the_logs_config_is_told_to_scale_alone(tmp_path):
    """The log's own config is in rad, each signal scaled: a theta_r mapped to ATT.Pitch
    (degrees) reads 16.4 rad (measured) and is refused with the fix for that signal alone
    (a [signals] unit would rescale every other); the config it gives fits."""
    mapped = tmp_path / "mine.toml"
    mapped.write_text('[signals]\ntheta_r = "ATT:Pitch"\n')
    log = str(ROOT / "sample_logs" / "vt475-ardusub.bin")
    r = CliRunner().invoke(app, ["fit", log, "--config", str(mapped), "--out", str(tmp_path / "a")])
    assert r.exit_code == 2 and 'unit = "deg"' not in r.output
    fix = r.output.split("scale it alone: ")[1].strip()
    assert fix == '[signals] theta_r = { source = "ATT:Pitch", scale = 0.0174533 }'
    mapped.write_text(fix.replace("] ", "]\n"))
    out = tmp_path / "b.fit.json"
    r = CliRunner().invoke(app, ["fit", log, "--config", str(mapped), "--out", str(out)])
    assert r.exit_code == 0, r.output
