"""A plan rehearsed from the command line before it is flown: `auvid simulate FIT --law FIT
--theta-r plan.csv` flies the plan on the fitted model under the fit's law, from rest, and
the refit of that log gives the standard errors the plan predicted. Tolerance 5 %: measured
1.3 to 1.6 % below the prediction on this seed (one 120 s log's noise; the run is seeded, so
the margin is for other platforms' rounding of the fits, not for chance)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import auvid
from auvid.cli import app

runner = CliRunner()


def test_a_plan_flown_on_the_fit_gives_the_standard_errors_it_predicted(sample_fit, tmp_path):
    fit = sample_fit("vt475-nominal.mcap").report
    plan = tmp_path / "plan.csv"
    r = runner.invoke(
        app,
        ["plan", str(fit), "--fin-limit-deg", "20", "--pitch-limit-deg", "15"]
        + ["--duration-s", "120", "--out", str(plan), "--quiet"],
    )
    assert r.exit_code == 0, r.output
    log = tmp_path / "rehearsal.mcap"
    r = runner.invoke(
        app,
        ["simulate", str(fit), "--law", str(fit), "--theta-r", str(plan), "--out", str(log)],
    )
    assert r.exit_code == 0, r.output
    assert "6001 samples at 50 Hz, theta_r from" in r.output
    predicted = json.loads(plan.with_suffix(".json").read_text())["stderr"]["planned"]
    refit = auvid.fit(log).third.stderr_dict()
    for k, v in predicted.items():
        assert refit[k] == pytest.approx(v, rel=0.05), k


def test_a_fit_report_as_the_law_flies_the_law_the_fit_flew(sample_fit, tmp_path):
    """--law FIT.json: the fit's config's [controller] (the nominal sample's PD), as a
    config file giving it would."""
    fit = sample_fit("vt475-nominal.mcap")
    controller = json.loads(fit.report.read_text())["config"]["controller"]
    cfg = tmp_path / "law.toml"
    cfg.write_text(
        "[controller]\n"
        + "".join(f"{k} = {json.dumps(v)}\n" for k, v in controller.items() if v is not None)
    )
    a = auvid.simulate_log(fit.report, tmp_path / "a.csv", law=fit.report, duration_s=30)
    b = auvid.simulate_log(fit.report, tmp_path / "b.csv", law=cfg, duration_s=30)
    assert a.controller == b.controller
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


def test_a_plan_at_a_multiple_of_the_log_rate_is_flown_at_the_logs_samples(tmp_path):
    """A plan for a law at 100 Hz logged at 50 Hz (plan.json's log_rate_hz) is written at
    100 Hz: simulated at 50 Hz, theta_r is the plan's every second value; at 30 Hz, no whole
    fraction of 100, it is refused naming the rates."""
    from tests.conftest import ROOT

    k = np.arange(1001)
    plan = tmp_path / "plan.csv"
    plan.write_text("t,theta_r\n" + "".join(f"{i / 100:.6f},{5 * np.sin(i / 40):.9g}\n" for i in k))
    model = ROOT / "sample_logs" / "vt475-nominal.model.json"
    s = auvid.simulate_log(model, tmp_path / "a.mcap", theta_r=plan, log_rate_hz=50)
    assert s.log.t.size == 501
    np.testing.assert_allclose(np.degrees(s.log.theta_r), 5 * np.sin(k[::2] / 40), atol=1e-9)
    with pytest.raises(auvid.AuvidError, match="at 100 Hz; write the log at that rate or a whole"):
        auvid.simulate_log(model, tmp_path / "b.mcap", theta_r=plan, log_rate_hz=30)
