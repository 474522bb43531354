"""What the fit figure shows: theta with theta_r, q, delta with the fin limits, residuals,
both models on one figure, the hold-out marked; open-loop logs drawn as such."""

from __future__ import annotations

import math

import numpy as np
import pytest

import auvid
from auvid.pipeline.fitrun import run_traces
from auvid.report.plots import fit_figure

from ..conftest import ROOT

S = ROOT / "sample_logs"


def _labels(ax) -> list[str]:
    return [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]


@pytest.fixture(scope="module")
def validated():
    from auvid.config import load_log_config

    cfg = load_log_config(ROOT / "configs" / "vt475-tsa.toml")
    from dataclasses import replace

    from auvid.control import Controller

    c = cfg.controller
    cfg = replace(
        cfg,
        controller=Controller(kp=c.kp, kd=c.kd, ki=c.ki, fin_limit_rad=math.radians(20.0)),
    )
    return auvid.fit(S / "vt475-tsa.csv", cfg, validate=0.3)


def test_fit_figure_has_every_signal_both_models_and_the_residuals(validated):
    tr = run_traces(validated)
    fig = fit_figure(tr)
    ax = fig.axes
    assert [a.get_ylabel() for a in ax] == [
        "theta [deg]",
        "q [deg/s]",
        "delta [deg]",
        "residual [deg, deg/s]",
    ]
    top = _labels(ax[0])
    assert "commanded theta_r" in top and "logged theta" in top
    assert any(x.startswith("G0 (second order), J = ") for x in top)
    assert any(x.startswith("G3 (third order), J = ") for x in top)
    # both models on q and delta too: logged + G0 + G3
    assert len([ln for ln in ax[1].get_lines()]) >= 3
    assert len([ln for ln in ax[2].get_lines() if ln.get_linestyle() in ("-", "--")]) >= 3
    # the fin limits as lines at +-20 deg
    flat = [ln.get_ydata() for ln in ax[2].get_lines() if len(ln.get_ydata()) == 2]
    assert {round(float(y[0]), 6) for y in flat} >= {20.0, -20.0}
    assert any("fin limit" in x for x in _labels(ax[2]))
    res = _labels(ax[3])
    assert [x.split(",")[0] for x in res] == ["delta", "q", "theta"]
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_fit_figure_marks_where_the_hold_out_starts(validated):
    tr = run_traces(validated)
    n_fit = int(round(validated.log.n * 0.7))
    assert tr.holdout_s == pytest.approx(float(validated.log.t[n_fit]))
    fig = fit_figure(tr)
    for a in fig.axes:
        xs = [ln.get_xdata() for ln in a.get_lines() if ln.get_linestyle() == "--"]
        assert any(len(x) == 2 and x[0] == x[1] == pytest.approx(tr.holdout_s) for x in xs)
    handles, labels = fig.axes[0].get_legend_handles_labels()
    assert any(lb.startswith("hold-out from") for lb in labels)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_fit_traces_fly_the_models_as_the_fit_did(validated):
    """The residual RMS over the fitted part is the fit's own: the figure shows the fit."""
    tr = run_traces(validated)
    n_fit = int(round(validated.log.n * 0.7))
    g3 = tr.sim["G3"]
    rms = math.sqrt(np.mean((tr.theta[:n_fit] - g3.theta[:n_fit]) ** 2))
    assert rms == pytest.approx(validated.third.rms[0], rel=1e-6)
    assert tr.fin_limit_deg == pytest.approx(20.0)


def test_open_loop_figure_draws_the_fin_as_the_input(tmp_path):
    cfg = tmp_path / "open.toml"
    cfg.write_text('[controller]\ntype = "none"\n')
    run = auvid.fit(S / "vt475-tsa.csv", cfg)
    tr = run_traces(run)
    assert tr.theta_r is None  # open loop: theta_r is not read unless mapped
    fig = fit_figure(tr)
    ax = fig.axes
    assert "commanded theta_r" not in _labels(ax[0])
    assert "logged fin delta (the input)" in _labels(ax[2])
    assert len(ax[2].get_lines()) == 1  # the logged fin alone: no model flies it
    assert [x.split(",")[0] for x in _labels(ax[3])] == ["q", "theta"]
    assert "open loop" in fig._suptitle.get_text()
    import matplotlib.pyplot as plt

    plt.close(fig)
