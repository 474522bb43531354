"""Plots, drawing only: every number comes from a report, a log or a fit result.

matplotlib is imported here, with the Agg backend, only when plots are asked for.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["fit_plots"]


def fit_plots(report: dict[str, Any], log: Any, result: Any, directory: Path) -> list[Path]:
    """Logged vs simulated theta and delta for both models (Figures 10/11); Bode and
    pole-zero maps of both models (Figure 12)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from auvid.fit import CostFunction, controller_from_config
    from auvid.models import SecondOrderModel, ThirdOrderModel

    directory.mkdir(parents=True, exist_ok=True)
    ctl = controller_from_config(_Ctl(report["controller"]))
    cost = CostFunction(log, ctl, report["tau_s"])
    out = []
    stem = Path(log.path).stem
    for mf, label in ((result.second, "second-order"), (result.third, "third-order")):
        y = cost.outputs(mf.order, np.array(mf.params))
        if y is None:
            continue
        fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
        ax[0].plot(log.t, np.degrees(log.theta), color="0.6", lw=1, label="logged")
        ax[0].plot(log.t, np.degrees(y[0]), color="k", lw=1, label="simulated")
        ax[0].set_ylabel("theta [deg]")
        ax[0].legend(loc="upper right")
        ax[1].plot(log.t, np.degrees(log.delta), color="0.6", lw=1)
        if y.shape[0] > 2:
            ax[1].plot(log.t, np.degrees(y[2]), color="k", lw=1)
        ax[1].set_ylabel("delta [deg]")
        ax[1].set_xlabel("time [s]")
        fig.suptitle(f"{stem}: {label} model, J = {mf.J:.3f} deg")
        p = directory / f"{stem}.{label}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        out.append(p)
    so, to = report["second_order"], report["third_order"]
    g0 = SecondOrderModel(so["A33"], so["A34"], so["B31"])
    g3 = ThirdOrderModel.from_tf(to["num"], to["den"])
    w = np.geomspace(1e-2, 1e2, 400)
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    for g, name, st in ((g0, "G0", "--"), (g3, "G3", "-")):
        H = np.polyval(g.num, 1j * w) / np.polyval(g.den, 1j * w)
        ax[0].semilogx(w / (2 * np.pi), 20 * np.log10(np.abs(H)), st, label=name)
        ax[1].semilogx(w / (2 * np.pi), np.degrees(np.unwrap(np.angle(H))), st, label=name)
        ax[2].plot(g.poles().real, g.poles().imag, "x", ms=9, label=f"{name} poles")
        if g.zeros().size:
            ax[2].plot(g.zeros().real, g.zeros().imag, "o", mfc="none", ms=9, label=f"{name} zeros")
    ax[0].set_ylabel("|G| [dB]")
    ax[1].set_ylabel("phase [deg]")
    for a in ax[:2]:
        a.set_xlabel("f [Hz]")
        a.legend()
    ax[2].axvline(0, color="0.8")
    ax[2].set_xlabel("Re")
    ax[2].set_ylabel("Im")
    ax[2].legend(fontsize=8)
    fig.suptitle(f"{stem}: Bode and pole-zero maps (Figure 12)")
    fig.tight_layout()
    p = directory / f"{stem}.bode-pz.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    out.append(p)
    return out


class _Ctl:
    def __init__(self, d: dict[str, Any]) -> None:
        self.kp, self.kd, self.ki = d["kp"], d["kd"], d["ki"]
        self.fin_limit_deg = d["fin_limit_deg"]
        self.closed_loop = d["type"] == "pid"
