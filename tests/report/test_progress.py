"""Progress of fits and designs: reported to a callback that changes nothing, drawn on a
terminal's stderr only, after about a second."""

from __future__ import annotations

import io

import numpy as np
import pytest
from typer.testing import CliRunner

import auvid
from auvid.cli import app
from auvid.progress import ProgressEvent
from auvid.report.progressline import ProgressLine

from ..conftest import ROOT

LOG = ROOT / "sample_logs" / "vt475-nominal.mcap"


@pytest.fixture(scope="module")
def watched():
    events: list[ProgressEvent] = []
    run = auvid.fit(LOG, progress=events.append)
    return run, events


def test_fit_reports_each_search_and_its_best_cost(watched):
    run, events = watched
    phases = [e.phase for e in events]
    assert phases[0] == "second-order fit" and phases[-1] == "third-order fit"
    assert set(phases) == {"second-order fit", "third-order fit"}
    for phase, fitted in (("second-order fit", run.second), ("third-order fit", run.third)):
        ev = [e for e in events if e.phase == phase]
        assert all(a.evaluations <= b.evaluations for a, b in zip(ev, ev[1:], strict=False))
        assert all(a.best >= b.best for a, b in zip(ev, ev[1:], strict=False))
        assert all(a != b for a, b in zip(ev, ev[1:], strict=False))  # no event twice
        assert ev[-1].best == pytest.approx(fitted.J, rel=1e-9)  # the search's own optimum
        assert 0 < ev[-1].evaluations <= fitted.nfev


def test_watching_changes_no_number(watched):
    run, _ = watched
    plain = auvid.fit(LOG)
    assert plain.second.params == run.second.params and plain.third.params == run.third.params
    assert plain.second.J == run.second.J and plain.third.J == run.third.J


def test_design_reports_f0_auto_and_robustness(watched):
    run, _ = watched
    events: list[ProgressEvent] = []
    d = auvid.design(
        run, f0_hz="auto", fin_limit_deg=25, robustness_samples=20, progress=events.append
    )
    auto = [e for e in events if e.phase == "f0 auto"]
    assert len(auto) == d.f0_search.evaluations and "Hz" in auto[-1].detail
    rob = [e for e in events if e.phase == "robustness"]
    assert [e.done for e in rob] == list(range(20)) and rob[0].total == 20


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_progress_line_waits_a_second_then_redraws_in_place_and_erases():
    out, clock = _Tty(), _Clock()
    ev = ProgressEvent("third-order fit", 412, best=0.99151)
    with ProgressLine(stream=out, clock=clock) as line:
        clock.t = 0.5
        line(ev)
        assert out.getvalue() == ""  # under a second: nothing
        clock.t = 1.2
        line(ev)
        clock.t = 1.25
        line(ev)  # within a tenth of a second of the last: not redrawn
        assert (
            out.getvalue() == "\r\x1b[2Kthird-order fit, 412 evaluations, best J 0.9915 deg (1 s)"
        )
    assert out.getvalue().endswith("\r\x1b[2K")  # erased at the end


@pytest.mark.parametrize("stream,quiet", [(io.StringIO(), False), (_Tty(), True)])
def test_progress_line_is_silent_off_a_terminal_or_quiet(stream, quiet):
    clock = _Clock()
    with ProgressLine(quiet=quiet, stream=stream, clock=clock) as line:
        clock.t = 5.0
        line(ProgressEvent("robustness", 3, done=3, total=200))
    assert stream.getvalue() == ""


def test_counted_phase_reads_done_of_total():
    assert ProgressEvent("bootstrap, third order", 7, done=7, total=100).text() == (
        "bootstrap, third order, 7 of 100"
    )


def test_fit_on_the_command_line_off_a_terminal_prints_no_progress(tmp_path):
    r = CliRunner().invoke(app, ["fit", str(LOG), "--out", str(tmp_path / "f.json")])
    assert r.exit_code == 0
    assert "\r" not in r.output and "\x1b" not in r.output and "evaluations" not in r.output
    assert np.isfinite(float(r.output.split("J [deg]")[1].split()[1]))
