"""Fits under the laws autopilots fly: logs flown by the firmware's own update order
(tests/laws/firmware.py, written apart from auvid's control/) from a known plant, fitted
under auvid's law: J3 within 0.5 % of the true model's J on the same log (measured within
0.07 %: the fit explains the noise slightly better than the truth), at loop rates 1x, 4x
and 5x the log's, with and without a tick of delay; and the law check flags a parameter
file that does not say what flew."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import auvid
from auvid.identify.cost import CostFunction
from tests.control.test_autopilot_laws import FPC_DEG, G3, _ardupilot, _px4_mc, _px4_uuv
from tests.laws.firmware import Lead, fly

H_LOG = 1 / 25
TRUE_P = np.array([-1.35, -2.77, 2.30, 1.74, 0.35])


def _lead(rate):
    ref = Lead(K=-2.0, a=0.95, b=0.7, kd=-0.5)
    return ref, ref.law(rate, 0)


def _flown(make, ticks, delay, seed=1, duration_s=120.0):
    """A log: 3 s at rest, then steps of +-5 or +-10 deg every 12 s; noise 0.2 deg, 0.5
    deg/s, 0.3 deg on theta, q, delta."""
    rng = np.random.default_rng(seed)
    ref, law = make(ticks / H_LOG)
    law = replace(law, delay_samples=delay)
    n_steps = int((duration_s - 3) / 12)
    r = np.concatenate(
        [
            np.zeros(int(3 / H_LOG)),
            np.repeat(rng.choice(np.radians([-10, -5, 5, 10]), n_steps), int(12 / H_LOG)),
        ]
    )
    fpc = math.radians(FPC_DEG) if make is not _lead else 1.0
    rows = fly(
        G3.state_space(),
        ref,
        r,
        ticks_per_sample=ticks,
        delay_ticks=delay,
        fin_per_command=fpc,
        x0=np.zeros(3),
        h_tick=H_LOG / ticks,
    )
    noise = np.radians([0.2, 0.5, 0.3])[:, None] * rng.standard_normal((3, r.size))
    y = rows[:3] + noise
    t = np.arange(r.size) * H_LOG
    log = auvid.FlightLog.from_arrays(t=t, theta=y[0], q=y[1], delta=y[2], theta_r=r, unit="rad")
    return log, law


@pytest.mark.parametrize("make", [_ardupilot, _px4_mc, _px4_uuv, _lead])
@pytest.mark.parametrize("ticks, delay", [(1, 0), (1, 1), (4, 0), (4, 1), (5, 0), (5, 1)])
def test_a_log_flown_by_an_autopilot_fits_to_the_truth_under_its_law(make, ticks, delay):
    log, law = _flown(make, ticks, delay)
    run = auvid.fit(log, controller=law)
    j_true = CostFunction(log, law, estimate_trim=True)(3, TRUE_P)
    assert run.third.J == pytest.approx(j_true, rel=5e-3)
    assert not [f for f in run.flags if f.code.startswith("controller")]


def test_a_parameter_file_that_does_not_say_what_flew_is_flagged():
    """The rate loop's P doubled in the file: the law check names the mismatch."""
    log, law = _flown(_ardupilot, 4, 0)
    wrong = replace(law, rate_p=2 * law.rate_p)
    run = auvid.fit(log, controller=wrong)
    (flag,) = [f for f in run.flags if f.code == "controller_mismatch"]
    assert "does not follow" in flag.message


def test_a_log_of_the_autopilots_command_fits_in_command_units():
    """No fin per command: the logged delta is the normalised command, the model's input
    the command, J weighs the command by [fit] command_weight, and the report says delta is
    a command. J3 within 0.5 % of the truth's J on the same log (the truth in command
    units), and the model the fin-unit fit's with its numerator per unit command (to 1e-4:
    the searches end at slightly different points of one basin)."""
    log, law = _flown(_px4_uuv, 4, 1)
    fpc = math.radians(FPC_DEG)
    cmd_log = auvid.FlightLog.from_arrays(
        t=log.t, theta=log.theta, q=log.q, delta=log.delta / fpc, theta_r=log.theta_r, unit="rad"
    )
    cmd_law = replace(law, fin_per_command_deg=None)
    assert cmd_law.command_units
    run = auvid.fit(cmd_log, controller=cmd_law)
    truth = TRUE_P * np.array([fpc, fpc, 1.0, 1.0, 1.0])
    j_true = CostFunction(cmd_log, cmd_law, estimate_trim=True)(3, truth)
    assert run.third.J == pytest.approx(j_true, rel=5e-3)
    in_fin = auvid.fit(log, controller=law).third.model
    np.testing.assert_allclose(np.array(run.third.model.num) / fpc, in_fin.num, rtol=1e-4)
    np.testing.assert_allclose(run.third.model.den, in_fin.den, rtol=1e-4)
    doc = run.to_dict()
    assert doc["units"]["rms"]["delta"] == "command"
    d = auvid.design(run, f0_hz=0.2, fin_limit_deg=25, robustness_samples=0)
    assert d.loop.fin_limit_rad is None
    assert any(
        w.startswith("the fin limit given (25 deg) is not used") and "cannot be checked" in w
        for w in d.warnings
    )
    # a servo's rate in deg/s cannot act on a command: refused naming it, not applied
    with pytest.raises(auvid.AuvidError, match="actuator_rate_limit_deg_s = 5: the fit is in"):
        auvid.design(run, f0_hz=0.2, actuator_rate_limit_deg_s=5, robustness_samples=0)


def test_a_design_in_command_units_checks_the_command_clamp_and_says_so():
    """An autopilot's log without a fin per command: the flights are judged against the
    command's own clamp of +-1 (flown), reported as checked (never null, never a fin limit in
    degrees), the notes and the table in command units. The ArduSub sample's logged theta_r
    asks the given law for a command of 1.24 at its largest step (measured), so it is
    clamped; a 10 deg step asks 0.65, within the clamp."""
    from rich.console import Console

    from auvid.report.designtext import design_summary
    from tests.conftest import ROOT

    run = auvid.fit(ROOT / "sample_logs" / "vt475-ardusub.bin")
    d = auvid.design(run, f0_hz=0.5).to_dict()
    given = d["responses"]["given"]
    assert given["step"]["saturated"] is False and given["step"]["time_saturated_s"] == 0.0
    assert given["logged"]["saturated"] is True and given["logged"]["time_saturated_s"] > 0.1
    assert math.radians(given["logged"]["peak_fin_deg"]) == pytest.approx(1.24, abs=0.02)
    notes = " ".join(d["warnings"])
    assert "drives the command into its clamp (+-1)" in notes and "deg of fin" not in notes
    assert "--f0-hz" in notes
    console = Console(record=True, width=200)
    console.print(design_summary(d))
    text = console.export_text()
    assert "log: command" in text and "1.24 SAT" in text and "fin deg" not in text


def test_f0_auto_in_command_units_searches_against_the_command_clamp():
    """The ArduSub sample fits in command units: a fin limit in degrees cannot be kept, but
    the command's clamp (+-1) is flown, so f0 auto searches against it instead of asking for
    the --fin-limit-deg it was given. Above the f0 found, every set needs an ATC_RAT_PIT_P
    beyond the autopilot's range (0.5, measured 0.50079 just above 0.1164 Hz): the binding
    names that, never "no gain set to check". The text and HTML say the fin limit cannot
    be checked, and the page gives the peak as a command, not as degrees."""
    from rich.console import Console

    from auvid.report.designtext import design_summary
    from auvid.report.html import design_section
    from tests.conftest import ROOT

    run = auvid.fit(ROOT / "sample_logs" / "vt475-ardusub.bin")
    d = auvid.design(run, f0_hz="auto", fin_limit_deg=25, robustness_samples=0)
    assert d.f0_search is not None and 0.05 < d.settings.f0_hz < 0.5
    binding = " ".join(d.f0_search.binding)
    assert "ATC_RAT_PIT_P" in binding and "no gain set to check" not in binding
    doc = d.to_dict()
    console = Console(record=True, width=300)
    console.print(design_summary(doc))
    assert "fin limit not checkable: delta is the autopilot's command" in console.export_text()
    page = design_section(doc)
    assert "peak command" in page and "peak fin [deg]" not in page
    assert "fin limit not checkable" in page
    peak = doc["responses"]["nominal"]["step"]["peak_fin_deg"]
    assert f">{math.radians(peak):.2f}<" in page


def test_the_design_figures_fly_the_law_the_tables_describe():
    """The step and sampled-loop figures of a design under ArduSub's law fly that law (its
    I term, its filters), as the tables do: the step's overshoot and peak command in the
    figure are the report's (to 0.05 %: one flight, resampled for the page), the robust set
    the law cannot fly is not drawn, the fin is shown as the command, and the sampled loop's
    gain crosses 0 dB at the crossover the report gives (0.2 %: interpolated between the
    figure's frequencies, 1.4 % apart)."""
    from auvid.report.figures import sampled_frequency_response, step_traces
    from tests.conftest import ROOT

    run = auvid.fit(ROOT / "sample_logs" / "vt475-ardusub.bin")
    d = auvid.design(run, f0_hz="auto", robustness_samples=0).to_dict()
    assert "robust" not in d["laws"]
    st = step_traces(d)
    assert st["fin_unit"] == "command" and set(st["traces"]) == set(d["laws"])
    for name, tr in st["traces"].items():
        step = d["responses"][name]["step"]
        overshoot = 100 * (tr["theta_deg"].max() / st["step_deg"] - 1)
        assert overshoot == pytest.approx(step["overshoot_pct"], abs=0.05), name
        peak = np.abs(tr["demand_deg"]).max()
        assert peak == pytest.approx(math.radians(step["peak_fin_deg"]), rel=5e-4), name
    sf = sampled_frequency_response(d)
    c = sf["curves"][("nominal", "G3")]
    fc = c["margins"]["crossover_hz"]
    i = int(np.flatnonzero(np.diff(np.sign(c["mag_db"])))[0])
    m, lf = c["mag_db"][i : i + 2], np.log(sf["f_hz"][i : i + 2])
    crossing = math.exp(lf[0] - m[0] * (lf[1] - lf[0]) / (m[1] - m[0]))
    assert crossing == pytest.approx(fc, rel=2e-3)


def test_an_export_the_recommendation_forbids_says_what_can_be_exported_and_why_not(tmp_path):
    """The ArduSub sample at f0 0.5 Hz: ArduSub's law cannot fly the nominal or robust gains
    (ATC_RAT_PIT_P past its range) and the given set fails its margin. The refusal names the
    one set that can be exported, with its flag, and f0 auto; exporting the robust set says
    why the law cannot fly it, not "the design's warnings say why" with no warning shown."""
    from typer.testing import CliRunner

    from auvid.cli import app
    from tests.conftest import sample_copy

    fit = tmp_path / "sub.fit.json"
    r = CliRunner().invoke(app, ["fit", str(sample_copy("vt475-ardusub.bin")), "--out", str(fit)])
    assert r.exit_code == 0, r.output
    base = ["design", str(fit), "--f0-hz", "0.5", "--samples", "0", "--export", "ardupilot"]
    r = CliRunner().invoke(app, [*base, "--params-out", str(tmp_path / "g.param")])
    assert r.exit_code == 2 and not (tmp_path / "g.param").exists()
    assert "--export-gains given (export_gains in Python); or design with" in r.output
    assert "--f0-hz auto" in r.output
    args = [*base, "--params-out", str(tmp_path / "g.param"), "--export-gains", "robust"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 2 and "ATC_RAT_PIT_P = " in r.output and "warnings say" not in r.output


def test_f0_auto_under_a_clamped_law_is_bound_by_what_fails_just_above_it():
    """The PX4 UUV sample (command units): just above the f0 found, the nominal set's step
    asks more than the command's clamp. The search flies the step against the clamp (it
    skipped it where the fin limit was unknown, and then named only the robust set's (22),
    which a higher f0 eases), so the binding names the nominal set's command."""
    from tests.conftest import ROOT

    run = auvid.fit(ROOT / "sample_logs" / "vt475-px4-uuv.ulg")
    d = auvid.design(run, f0_hz="auto", robustness_samples=0)
    binding = d.f0_search.binding
    assert any(b.startswith("nominal: peak command") and "clamp" in b for b in binding), binding
    above = auvid.design(run, f0_hz=d.f0_search.f0_above_hz, robustness_samples=0)
    nominal = next(c for c in above.recommendation.candidates if c.name == "nominal")
    assert not nominal.passed


def test_the_law_check_speaks_of_the_command_in_command_units(tmp_path):
    """The ArduSub sample fitted whole ([fit] gating = false: its disarmed lead-in too) is
    flagged: the law misses the command where it was not flying. The mismatch is in the
    command's units (0.0633 of 0.115, measured), not 57.3 times that as degrees of fin."""
    from auvid.config.logconfig import ConfigTable
    from tests.conftest import ROOT

    whole = ConfigTable({"fit": {"gating": False, "windows": "all"}}, "whole")
    run = auvid.fit(ROOT / "sample_logs" / "vt475-ardusub.bin", config=whole)
    (flag,) = [f for f in run.flags if f.code == "controller_mismatch"]
    assert "command units of" in flag.message and " deg" not in flag.message.split("(")[0]
