"""The numbers behind each figure: flown traces of a fit, frequency responses of models and
loops. Kept apart from :mod:`auvid.report.plots`, which only draws what this module returns.

A fit's traces come from the log and models in memory (:func:`fit_traces`; a run's are
:func:`auvid.pipeline.fitrun.run_traces`) or, for a report read back from its file (``auvid
report``), from its log re-read at the path resolved when the report was written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.control import Law
from auvid.logs.flightlog import FlightLog
from auvid.modelfile import parse_models
from auvid.models import ModelPair

__all__ = [
    "SimTrace",
    "Traces",
    "fit_traces",
    "report_traces",
    "report_window_traces",
    "WindowTraces",
    "window_traces",
    "model_frequency_response",
    "loop_frequency_response",
    "report_loop",
    "step_traces",
    "sampled_frequency_response",
]

Array = NDArray[np.float64]
DEG = 180.0 / math.pi
FREQ_HZ = np.geomspace(1e-3, 10.0, 600)


@dataclass(frozen=True)
class SimTrace:
    """One fitted model flown as the fit flew it: theta (deg), q (deg/s), delta (deg; None
    for an open-loop log, where the logged fin is the input), its J (deg), and the RMS of
    its residuals over the whole log (deg, deg/s; the hold-out included)."""

    theta: Array
    q: Array
    delta: Array | None
    J: float
    rms: dict[str, float]


@dataclass(frozen=True)
class Traces:
    """A fitted log beside both models: logged theta, q, delta (deg, deg/s) and theta_r
    (None open loop), each model's simulation (``sim``: "G0", "G3"), the fin limit (deg,
    None: none configured), where the hold-out begins (s, None without ``--validate``) and
    tau (s) of J."""

    name: str
    t: Array
    theta: Array
    q: Array
    delta: Array
    theta_r: Array | None
    sim: dict[str, SimTrace]
    closed_loop: bool = True
    fin_limit_deg: float | None = None
    holdout_s: float | None = None
    tau_s: float = 1.0
    delta_unit: str = "deg"  # "command": the autopilot's normalised command, as logged


@dataclass(frozen=True)
class WindowTraces:
    """A log as read (t in s from its first sample; theta, theta_r, delta in deg, delta in
    the command's unit when it is the autopilot's command), the windows fitted and the
    spans left out (``{start_s, end_s, reason}``)."""

    name: str
    t: Array
    theta: Array
    theta_r: Array | None
    delta: Array
    delta_unit: str
    windows: list[dict[str, Any]]
    excluded: list[dict[str, Any]]


def window_traces(
    log: FlightLog, windows: list[dict[str, Any]], excluded: list[dict[str, Any]], command: bool
) -> WindowTraces:
    """The traces of ``log`` (as read) with the windows of its fit (of this log only)."""
    w0 = log.window_s[0] if log.window_s else 0.0
    mine = [w for w in windows if w.get("file", log.path) == log.path]
    left = [x for x in excluded if x.get("file", log.path) == log.path]
    return WindowTraces(
        name=log.path,
        t=log.t + w0,
        theta=log.theta * DEG,
        theta_r=None if log.theta_r is None else log.theta_r * DEG,
        delta=log.delta if command else log.delta * DEG,
        delta_unit="command" if command else "deg",
        windows=mine,
        excluded=left,
    )


def fit_traces(
    log: FlightLog,
    controller: Law,
    models: ModelPair,
    costs: tuple[float, float],
    tau_s: float = 1.0,
    estimate_trim: bool = False,
    validate: float = 0.0,
) -> Traces:
    """Fly both fitted models on ``log`` as the fit did; ``costs`` are their J (deg). With a
    hold-out (``validate``), the initial state and trim are those fitted on the part before
    it, as the fit's validation takes them."""
    from auvid.identify import CostFunction

    n_fit = log.n if validate <= 0 else int(round(log.n * (1.0 - validate)))
    full = CostFunction(log, controller, tau_s, None, estimate_trim)
    fitted = full if n_fit == log.n else CostFunction(log, controller, tau_s, n_fit, estimate_trim)
    g0, g3 = models.second_order, models.third_order
    command = controller.closed_loop and controller.command_units
    dscale = 1.0 if command else DEG  # a command in its own units, a fin in degrees
    sim = {}
    cands: list[tuple[str, int, list[float], float]] = [
        ("G0", 2, [g0.A33, g0.A34, g0.B31], costs[0])
    ]
    if g3 is not None:
        cands.append(("G3", 3, [g3.b1, g3.b0, g3.a2, g3.a1, g3.a0], costs[1]))
    for key, order, p, J in cands:
        x = np.array(p)
        coef = fitted.coefficients(order, x) if fitted is not full else None
        y = full.outputs(order, x, coef)
        if y is None:
            continue
        d = dscale * y[2] if y.shape[0] > 2 else None
        rms = {
            name: float(np.sqrt(np.mean((scale * (y[i] - logged)) ** 2)))
            for i, (name, logged, scale) in enumerate(
                (("theta", log.theta, DEG), ("q", log.q, DEG), ("delta", log.delta, dscale))
            )
            if i < y.shape[0]
        }
        sim[key] = SimTrace(np.degrees(y[0]), np.degrees(y[1]), d, J, rms)
    return Traces(
        name=str(log.path),
        t=log.t,
        theta=np.degrees(log.theta),
        q=np.degrees(log.q),
        delta=dscale * log.delta,
        theta_r=None if log.theta_r is None else np.degrees(log.theta_r),
        sim=sim,
        closed_loop=controller.closed_loop,
        fin_limit_deg=controller.fin_limit_deg,
        holdout_s=float(log.t[n_fit]) if n_fit < log.n else None,
        delta_unit="command" if command else "deg",
        tau_s=tau_s,
    )


def _reread(report: dict[str, Any]) -> tuple[FlightLog, Any]:
    """A fit report's (first) log re-read with its config, and the config."""
    from auvid.config import parse_log_config
    from auvid.logs import read_log

    cfg = parse_log_config(report["config"], report["log"]["config_source"])
    return read_log(report["log"]["file_resolved"], cfg), cfg


def report_window_traces(report: dict[str, Any]) -> Any:
    """The windows figure's traces of a fit report whose log was cut into windows (its
    first log), None otherwise."""
    from auvid.report.fmt import windowed

    if not windowed(report):
        return None
    log, cfg = _reread(report)
    wins, ex = report.get("windows") or [], report.get("excluded") or []
    if any("file" in w for w in wins):  # several logs: the first one's, by its name
        wins = [w for w in wins if w.get("file") == report["log"]["file"]]
        ex = [x for x in ex if x.get("file") == report["log"]["file"]]
        wins, ex = [_unnamed(w) for w in wins], [_unnamed(x) for x in ex]
    return window_traces(log, wins, ex, "command_units" in report)


def _unnamed(span: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in span.items() if k != "file"}


def report_traces(report: dict[str, Any]) -> Traces:
    """The traces of a fit report: its log re-read with the report's config (of an
    autopilot's log or a log cut into windows, its first piece, as the fit drew them)."""
    from auvid.identify.gating import gate
    from auvid.identify.windows import apply_windows

    log, cfg = _reread(report)
    law = cfg.controller
    # the first piece fitted: an autopilot's log's first flying span, a mission's window
    pieces = apply_windows(gate(log, law, cfg.fit), cfg.fit).pieces
    if pieces:
        log, law = pieces[0].log, pieces[0].law
    so, to = report["second_order"], report["third_order"]
    v = report.get("validation") or {}
    return fit_traces(
        log,
        law,
        parse_models(report, report["log"]["file"]),
        (so["J"], to["J"]),
        report.get("tau_s", 1.0),
        cfg.fit.estimate_trim,
        float(v.get("fraction", 0.0)) if len(report.get("logs", [])) <= 1 else 0.0,
    )


def _response(num: Array, den: Array, f_hz: Array) -> NDArray[np.complex128]:
    s = 2j * math.pi * f_hz
    return np.polyval(num, s) / np.polyval(den, s)


def model_frequency_response(models: ModelPair) -> dict[str, Any]:
    """Bode data and poles/zeros of G0 and G3 (Figure 12)."""
    out: dict[str, Any] = {"f_hz": FREQ_HZ, "models": {}}
    for name, g in (("G0", models.second_order), ("G3", models.third_order)):
        if g is None:
            continue
        H = _response(g.num, g.den, FREQ_HZ)
        out["models"][name] = {
            "mag_db": 20 * np.log10(np.abs(H)),
            "phase_deg": np.degrees(np.unwrap(np.angle(H))),
            "poles": g.poles(),
            "zeros": g.zeros(),
        }
    return out


def loop_frequency_response(design: dict[str, Any]) -> dict[str, Any]:
    """Open loop Gc G (Figure 15) and sensitivity 1 / (1 + Gc G) (Figure 16) for every gain
    set of a design report on both models."""
    pair = parse_models(design, "design report")
    sets = {"nominal": design["nominal"]}
    if design.get("robust") and design["robust"].get("Kp") is not None:
        sets["robust"] = {"Kp": design["robust"]["Kp"], "Kd": design["robust"]["Kd"]}
    if design.get("given"):
        sets["given"] = design["given"]
    curves = {}
    for gname, k in sets.items():
        for mname, g in (("G0", pair.second_order), ("G3", pair.third_order)):
            if g is None:
                continue
            L = _response(np.polymul([k["Kd"], k["Kp"]], g.num), g.den, FREQ_HZ)
            curves[(gname, mname)] = {
                "mag_db": 20 * np.log10(np.abs(L)),
                "phase_deg": np.degrees(np.unwrap(np.angle(L))),
                "sens_db": 20 * np.log10(np.abs(1 / (1 + L))),
            }
    return {"f_hz": FREQ_HZ, "curves": curves}


def _gain_sets(design: dict[str, Any]) -> dict[str, Any]:
    """The gain sets of a design report as continuous :class:`auvid.control.pid.PID`."""
    from auvid.control.pid import PID

    sets = {"nominal": PID.gain_set(design["nominal"]["Kp"], design["nominal"]["Kd"])}
    rb = design.get("robust")
    if rb and rb.get("Kp") is not None:
        sets["robust"] = PID.gain_set(rb["Kp"], rb["Kd"])
    g = design.get("given")
    if g:
        sets["given"] = PID.gain_set(g["Kp"], g["Kd"], g.get("Ki", 0.0))
    return sets


def _flown_sets(design: dict[str, Any]) -> dict[str, Any]:
    """The gain sets as the design flew them: under an autopilot's law, that law with each
    set's gains (the report's ``laws``; a set the law cannot fly is left out, as the
    report's tables leave it out); else the PD/PID sets (:func:`_gain_sets`)."""
    from auvid.config.logconfig import parse_controller

    sets = _gain_sets(design)
    laws = {
        name: {k: v for k, v in law.items() if v is not None}
        for name, law in (design.get("laws") or {}).items()
        if isinstance(law, dict) and law.get("type") not in (None, "pid", "none")
    }
    if not laws:
        return sets
    return {
        name: parse_controller(f"design report laws.{name}", laws[name])
        for name in sets
        if name in laws
    }


def report_loop(design: dict[str, Any]) -> Any:
    """The :class:`auvid.gains.sampled.ControlLoop` of a design report (None: no rate)."""
    from auvid.gains.sampled import ControlLoop

    lp = design.get("loop") or {}
    if lp.get("rate_hz") is None:
        return None
    rl, lim = lp.get("actuator_rate_limit_deg_s"), lp.get("fin_limit_deg")
    return ControlLoop(
        rate_hz=lp["rate_hz"],
        delay_s=lp["delay_s"],
        actuator_bandwidth_hz=lp.get("actuator_bandwidth_hz"),
        actuator_rate_limit_rad_s=None if rl is None else math.radians(rl),
        fin_limit_rad=None if lim is None else math.radians(lim),
    )


def step_traces(design: dict[str, Any]) -> dict[str, Any]:
    """Each gain set flown through the report's pitch step on the judged model (G3 when
    known), in the loop as it will run and under the law the design flew it by
    (:func:`_flown_sets`): theta, the fin demand and the fin, in degrees (``fin_unit``
    "command": the autopilot's command, against its clamp of +-1)."""
    from auvid.gains.response import fly_step
    from auvid.report.fmt import fin_in_commands

    pair = parse_models(design, "design report")
    plant = (pair.third_order or pair.second_order).state_space()
    loop = report_loop(design)
    step = math.radians(design["settings"]["step_deg"])
    command = fin_in_commands(design)
    fin = 1.0 if command else DEG
    out = {}
    for name, k in _flown_sets(design).items():
        aw = bool(design.get("given_anti_windup")) and name == "given"
        fl = fly_step(plant, k, loop, step, anti_windup=aw)
        out[name] = {
            "t": fl.t,
            "theta_deg": np.degrees(fl.theta),
            "demand_deg": fin * fl.demand,
            "fin_deg": fin * fl.fin,
        }
    return {
        "step_deg": design["settings"]["step_deg"],
        "fin_limit_deg": loop.fin_limit_deg,
        "fin_unit": "command" if command else "deg",
        "model": "G3" if pair.third_order is not None else "G0",
        "traces": out,
    }


def sampled_frequency_response(design: dict[str, Any]) -> dict[str, Any]:
    """The sampled loop L(e^(j w h)) and its sensitivity up to Nyquist for every gain set on
    both models, with the margins of the report to mark on them."""
    from auvid.gains.sampled import discrete_plant, loop_gain

    pair = parse_models(design, "design report")
    loop = report_loop(design)
    f_hz = np.geomspace(1e-3, loop.rate_hz / 2 * (1 - 1e-6), 800)
    w = 2 * math.pi * f_hz
    curves = {}
    for gname, k in _flown_sets(design).items():
        for mname, key, g in (
            ("G0", "second_order", pair.second_order),
            ("G3", "third_order", pair.third_order),
        ):
            if g is None:
                continue
            L = loop_gain(discrete_plant(g.state_space(), loop), k, w)
            m = design.get("sampled_margins", {}).get(gname, {}).get(key, {})
            curves[(gname, mname)] = {
                "mag_db": 20 * np.log10(np.abs(L)),
                "phase_deg": np.degrees(np.unwrap(np.angle(L))),
                "sens_db": 20 * np.log10(np.abs(1 / (1 + L))),
                "margins": m,
            }
    return {"f_hz": f_hz, "nyquist_hz": loop.rate_hz / 2, "curves": curves}
