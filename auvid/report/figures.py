"""The numbers behind each figure, computed from reports (and, for time series, the log).

Kept apart from :mod:`auvid.report.plots`, which only draws what this module returns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.models import SecondOrderModel, ThirdOrderModel

__all__ = [
    "Traces",
    "fit_traces",
    "model_frequency_response",
    "loop_frequency_response",
    "models_of",
]

Array = NDArray[np.float64]
FREQ_HZ = np.geomspace(1e-3, 10.0, 600)


@dataclass(frozen=True)
class Traces:
    """Logged and simulated signals of one fitted log, degrees."""

    name: str
    t: Array
    theta: Array
    delta: Array
    sim: dict[str, tuple[Array, Array | None, float]]  # model -> (theta, delta, J)


def models_of(report: dict[str, Any]) -> tuple[SecondOrderModel, ThirdOrderModel | None]:
    so = report["second_order"]
    g0 = SecondOrderModel(so["A33"], so["A34"], so["B31"])
    to = report.get("third_order")
    g3 = ThirdOrderModel.from_tf(to["num"], to["den"]) if to else None
    return g0, g3


def fit_traces(report: dict[str, Any]) -> Traces:
    """Re-read the fitted log with the report's config and fly both fitted models on it."""
    from auvid.config import parse_log_config
    from auvid.fit import CostFunction, controller_from_config
    from auvid.logs import read_log

    cfg = parse_log_config(report["config"], report["log"]["config_source"])
    # The path as given works from the folder the fit ran in; the resolved one from anywhere.
    lg = report["log"]
    path = lg["file"] if Path(lg["file"]).exists() else lg.get("file_resolved", lg["file"])
    log, _ = read_log(path, cfg)
    cost = CostFunction(
        log,
        controller_from_config(cfg.controller),
        report.get("tau_s", 1.0),
        None,
        cfg.fit.estimate_trim,
    )
    sim = {}
    so, to = report["second_order"], report["third_order"]
    for key, order, p in (
        ("second-order", 2, [so["A33"], so["A34"], so["B31"]]),
        ("third-order", 3, [to["num"][0], to["num"][1], to["den"][1], to["den"][2], to["den"][3]]),
    ):
        y = cost.outputs(order, np.array(p))
        if y is None:
            continue
        d = np.degrees(y[2]) if y.shape[0] > 2 else None
        sim[key] = (np.degrees(y[0]), d, so["J"] if order == 2 else to["J"])
    return Traces(
        name=str(report["log"]["file"]),
        t=log.t,
        theta=np.degrees(log.theta),
        delta=np.degrees(log.delta),
        sim=sim,
    )


def _response(num: Array, den: Array, f_hz: Array) -> NDArray[np.complex128]:
    s = 2j * math.pi * f_hz
    return np.polyval(num, s) / np.polyval(den, s)


def model_frequency_response(report: dict[str, Any]) -> dict[str, Any]:
    """Bode data and poles/zeros of G0 and G3 (Figure 12)."""
    g0, g3 = models_of(report)
    out: dict[str, Any] = {"f_hz": FREQ_HZ, "models": {}}
    for name, g in (("G0", g0), ("G3", g3)):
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
    g0, g3 = models_of(design)
    sets = {"nominal": design["nominal"]}
    if design.get("robust") and design["robust"].get("Kp") is not None:
        sets["robust"] = {"Kp": design["robust"]["Kp"], "Kd": design["robust"]["Kd"]}
    if design.get("given"):
        sets["given"] = design["given"]
    curves = {}
    for gname, k in sets.items():
        for mname, g in (("G0", g0), ("G3", g3)):
            if g is None:
                continue
            L = _response(np.polymul([k["Kd"], k["Kp"]], g.num), g.den, FREQ_HZ)
            curves[(gname, mname)] = {
                "mag_db": 20 * np.log10(np.abs(L)),
                "phase_deg": np.degrees(np.unwrap(np.angle(L))),
                "sens_db": 20 * np.log10(np.abs(1 / (1 + L))),
            }
    return {"f_hz": FREQ_HZ, "curves": curves}
