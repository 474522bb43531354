"""Plots, drawing only: every number comes from :mod:`auvid.report.figures` or a report.

matplotlib is imported here, with the Agg backend, only when a plot is asked for. Each
function returns PNG bytes.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from auvid.report.figures import Traces, WindowTraces

__all__ = [
    "fit_png",
    "fit_figure",
    "models_png",
    "loop_png",
    "root_locus_png",
    "step_png",
    "sampled_loop_png",
    "STYLE",
]

# One look for every figure of fit, design and batch: logged data grey, a commanded signal
# dotted black, the second-order model dashed and the third-order model solid (in fit
# figures each in its own colour; in design figures coloured by gain set), limits
# dash-dotted black, the hold-out shaded.
COLOURS = {"nominal": "tab:blue", "robust": "tab:red", "given": "tab:green"}
MODEL_COLOURS = {"G0": "tab:orange", "G3": "tab:blue"}
LINESTYLES = {"G0": "--", "G3": "-"}
STYLE: dict[str, Any] = {
    "logged": {"color": "0.72", "lw": 0.8},
    "commanded": {"color": "k", "lw": 0.9, "ls": ":"},
    "limit": {"color": "k", "lw": 0.9, "ls": "-."},
    "holdout": {"color": "0.85", "alpha": 0.5, "lw": 0},
    "width_in": 10.0,
    "dpi": 90,
    "font": 9,
}
SIGNAL_COLOURS = {"theta": "tab:blue", "q": "tab:green", "delta": "tab:red"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "font.size": STYLE["font"],
            "axes.titlesize": STYLE["font"] + 1,
            "legend.fontsize": STYLE["font"] - 1,
            "axes.grid": True,
            "grid.alpha": 0.3,
        }
    )
    return plt


def _tidy(fig: Any) -> None:
    """Fixed margins in inches, for the labels, ticks and title: a fraction of the cost of
    tight_layout, which measured every text to place them (half the drawing time)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(
        left=0.85 / w,
        right=1 - 0.25 / w,
        bottom=0.55 / h,
        top=1 - 0.5 / h,
        hspace=0.32,
        wspace=0.28,
    )


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=STYLE["dpi"])
    _plt().close(fig)
    return buf.getvalue()


def _holdout(ax: Any, tr: Traces) -> None:
    if tr.holdout_s is None:
        return
    for i, a in enumerate(ax):
        label = f"hold-out from {tr.holdout_s:.1f} s (not fitted)" if i == 0 else None
        a.axvspan(tr.holdout_s, float(tr.t[-1]), label=label, **STYLE["holdout"])
        a.axvline(tr.holdout_s, color="k", lw=0.8, ls="--")


def _label(name: str, J: float) -> str:
    order = "second" if name == "G0" else "third"
    return f"{name} ({order} order), J = {J:.3f} deg"


def fit_png(tr: Traces) -> bytes:
    """:func:`fit_figure` as PNG."""
    return _png(fit_figure(tr))


def fit_figure(tr: Traces) -> Any:
    """A fit on one matplotlib figure: theta with theta_r, q, delta with the fin limits,
    and the residuals of the third-order model; logged grey, both models overlaid (G0
    dashed, G3 solid), the hold-out shaded. Open loop: the logged fin is the input, drawn
    alone."""
    plt = _plt()
    rows = 4
    fig, ax = plt.subplots(
        rows, 1, figsize=(STYLE["width_in"], 9.5), sharex=True, height_ratios=[1.2, 1, 1, 0.9]
    )
    ax[0].plot(tr.t, tr.theta, label="logged theta", **STYLE["logged"])
    if tr.theta_r is not None:
        ax[0].plot(tr.t, tr.theta_r, label="commanded theta_r", **STYLE["commanded"])
    ax[1].plot(tr.t, tr.q, label="logged q", **STYLE["logged"])
    fin_label = "logged fin delta" if tr.closed_loop else "logged fin delta (the input)"
    ax[2].plot(tr.t, tr.delta, label=fin_label, **STYLE["logged"])
    _holdout(ax, tr)
    for name, sm in tr.sim.items():
        style = {
            "color": MODEL_COLOURS.get(name, "k"),
            "ls": LINESTYLES.get(name, "-"),
            "lw": 1.2,
            "zorder": 3,
        }
        ax[0].plot(tr.t, sm.theta, label=_label(name, sm.J), **style)
        ax[1].plot(tr.t, sm.q, **style)
        if sm.delta is not None:
            ax[2].plot(tr.t, sm.delta, **style)
    if tr.fin_limit_deg is not None:
        for v in (tr.fin_limit_deg, -tr.fin_limit_deg):
            ax[2].axhline(v, **STYLE["limit"])
        ax[2].plot([], [], label=f"fin limit +-{tr.fin_limit_deg:g} deg", **STYLE["limit"])
    g3 = tr.sim.get("G3") or tr.sim.get("G0")
    if g3 is not None:
        which = "G3" if "G3" in tr.sim else "G0"
        res = [("theta", tr.theta - g3.theta, "deg"), ("q", tr.q - g3.q, "deg/s")]
        if g3.delta is not None:
            res.append(("delta", tr.delta - g3.delta, tr.delta_unit))
        for sig, r, unit in reversed(res):  # theta, the smallest, drawn last: on top
            rms = g3.rms[sig]
            ax[3].plot(
                tr.t, r, color=SIGNAL_COLOURS[sig], lw=0.6, label=f"{sig}, RMS {rms:.3f} {unit}"
            )
        ax[3].axhline(0, color="k", lw=0.6)
        ax[3].set_title(f"residuals of {which}, logged - simulated", loc="left")
    ax[0].set_ylabel("theta [deg]")
    ax[1].set_ylabel("q [deg/s]")
    ax[2].set_ylabel(f"delta [{tr.delta_unit}]")
    ax[3].set_ylabel(f"residual [deg, deg/s{', command' if tr.delta_unit == 'command' else ''}]")
    ax[-1].set_xlabel("time [s]")
    for a in ax:
        lo, hi = a.get_ylim()
        a.set_ylim(lo, hi + 0.3 * (hi - lo))  # room for the legend above the traces
        a.legend(loc="upper left", ncol=3)
    loop = "closed loop" if tr.closed_loop else "open loop (flown by the logged fin)"
    fig.suptitle(f"{Path(tr.name).name}: logged and simulated, {loop}")
    _tidy(fig)
    return fig


def models_png(fr: dict[str, Any]) -> bytes:
    """Bode and pole-zero maps of G0 and G3 (Figure 12)."""
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(STYLE["width_in"] * 1.3, 4))
    for name, m in fr["models"].items():
        c, ls = MODEL_COLOURS.get(name, "k"), LINESTYLES.get(name, "-")
        ax[0].semilogx(fr["f_hz"], m["mag_db"], ls=ls, color=c, label=name)
        ax[1].semilogx(fr["f_hz"], m["phase_deg"], ls=ls, color=c, label=name)
        ax[2].plot(m["poles"].real, m["poles"].imag, "x", color=c, ms=9, label=f"{name} poles")
        if m["zeros"].size:
            ax[2].plot(
                m["zeros"].real,
                m["zeros"].imag,
                "o",
                mfc="none",
                color=c,
                ms=9,
                label=f"{name} zeros",
            )
    ax[0].set_ylabel("|G| [dB]")
    ax[1].set_ylabel("phase [deg]")
    for a in ax[:2]:
        a.set_xlabel("f [Hz]")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    ax[2].axvline(0, color="0.8")
    ax[2].set_xlabel("Re [1/s]")
    ax[2].set_ylabel("Im [1/s]")
    ax[2].legend(fontsize=8)
    fig.suptitle("fin to pitch: Bode and pole-zero maps")
    _tidy(fig)
    return _png(fig)


def loop_png(lf: dict[str, Any], what: str) -> bytes:
    """``what`` = "open" (|Gc G| and phase, Figure 15) or "sensitivity" (|S|, Figure 16)."""
    plt = _plt()
    colours = COLOURS
    if what == "open":
        fig, ax = plt.subplots(2, 1, figsize=(STYLE["width_in"], 5.5), sharex=True)
    else:
        fig, one = plt.subplots(1, 1, figsize=(STYLE["width_in"], 3.6))
        ax = [one]
    for (gname, mname), c in lf["curves"].items():
        style = LINESTYLES.get(mname, "-")
        label = f"{gname} gains, {mname}"
        if what == "open":
            ax[0].semilogx(lf["f_hz"], c["mag_db"], style, color=colours[gname], label=label)
            ax[1].semilogx(lf["f_hz"], c["phase_deg"], style, color=colours[gname])
        else:
            ax[0].semilogx(lf["f_hz"], c["sens_db"], style, color=colours[gname], label=label)
    if what == "open":
        ax[0].axhline(0, color="0.5", lw=0.8)
        ax[0].set_ylabel("|Gc G| [dB]")
        ax[1].axhline(-180, color="0.5", lw=0.8)
        ax[1].set_ylabel("phase [deg]")
        title = "open loop Gc G"
    else:
        ax[0].axhline(0, color="0.5", lw=0.8)
        ax[0].set_ylabel("|S| [dB]")
        title = "sensitivity S = 1 / (1 + Gc G)"
    ax[-1].set_xlabel("f [Hz]")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=8)
    fig.suptitle(title)
    _tidy(fig)
    return _png(fig)


def root_locus_png(stability: dict[str, Any]) -> bytes:
    """Poles of the third-order plant as a32 varies (Figure 6)."""
    plt = _plt()
    rl = stability["root_locus"]
    a32 = np.asarray(rl["a32"])
    poles = np.array([[complex(*z) for z in row] for row in rl["poles"]])
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    sc = None
    for k in range(poles.shape[1]):
        sc = ax.scatter(poles[:, k].real, poles[:, k].imag, c=a32, s=9, cmap="viridis")
    now = np.array([complex(*z) for z in stability["poles"]])
    ax.plot(now.real, now.imag, "rx", ms=10, label=f"a32 = {stability['a32']:.3f}")
    ax.axvline(0, color="0.6")
    ax.set_xlabel("Re [1/s]")
    ax.set_ylabel("Im [1/s]")
    ax.legend(fontsize=8)
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="a32 [1/s^2]")
    ax.set_title("root locus in a32")
    _tidy(fig)
    return _png(fig)


def step_png(st: dict[str, Any]) -> bytes:
    """The pitch step of every gain set: theta above; the fin demand (dashed) and the fin
    the plant sees (solid) below, with the fin limits."""
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(STYLE["width_in"], 5.5), sharex=True)
    ax[0].axhline(st["step_deg"], label="commanded", **STYLE["commanded"])
    for name, tr in st["traces"].items():
        c = COLOURS.get(name, "k")
        ax[0].plot(tr["t"], tr["theta_deg"], color=c, lw=1.1, label=f"{name} gains")
        ax[1].plot(tr["t"], tr["demand_deg"], color=c, lw=0.9, ls="--")
        ax[1].plot(tr["t"], tr["fin_deg"], color=c, lw=1.1)
    lim = st.get("fin_limit_deg")
    if lim is not None:
        for v in (lim, -lim):
            ax[1].axhline(v, **STYLE["limit"])
        ax[1].annotate(
            f"fin limit +-{lim:g} deg",
            (0.99, 0.95),
            xycoords="axes fraction",
            ha="right",
            va="top",
            fontsize=8,
        )
    if st.get("fin_unit") == "command":  # the autopilot's command: its clamp
        for v in (1.0, -1.0):
            ax[1].axhline(v, **STYLE["limit"])
        ax[1].plot([], [], label="the command's clamp +-1", **STYLE["limit"])
        ax[1].legend(fontsize=8, loc="lower right")
    ax[0].set_ylabel("theta [deg]")
    unit = st.get("fin_unit", "deg")
    ax[1].set_ylabel(
        "command (demand dashed)" if unit == "command" else "fin [deg] (demand dashed)"
    )
    ax[1].set_xlabel("time [s]")
    ax[0].legend(fontsize=8, loc="lower right")
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.suptitle(f"{st['step_deg']:g} deg pitch step on {st['model']}, the loop as it will run")
    _tidy(fig)
    return _png(fig)


def sampled_loop_png(sf: dict[str, Any], what: str) -> bytes:
    """``what`` = "bode" (|L| and phase of the sampled loop up to Nyquist, the gain and
    phase crossovers marked with their margins) or "sensitivity" (|S|, its peak marked)."""
    plt = _plt()
    if what == "bode":
        fig, ax = plt.subplots(2, 1, figsize=(STYLE["width_in"], 5.8), sharex=True)
    else:
        fig, one = plt.subplots(1, 1, figsize=(STYLE["width_in"], 3.6))
        ax = [one]
    f = sf["f_hz"]
    for (gname, mname), c in sf["curves"].items():
        col = COLOURS.get(gname, "k")
        style = LINESTYLES.get(mname, "-")
        label = f"{gname} gains, {mname}"
        m = c["margins"]
        if what == "bode":
            ax[0].semilogx(f, c["mag_db"], style, color=col, label=label)
            ax[1].semilogx(f, c["phase_deg"], style, color=col)
            if mname == "G3" or "G3" not in {k[1] for k in sf["curves"]}:
                fc, pm = m.get("crossover_hz"), m.get("phase_margin_deg")
                if fc is not None and pm is not None:
                    ph = float(np.interp(np.log(fc), np.log(f), c["phase_deg"]))
                    ax[1].plot([fc, fc], [ph, ph - pm], color=col, lw=2)
                    ax[1].annotate(
                        f"PM {pm:.1f}",
                        (fc, ph - pm / 2),
                        fontsize=7,
                        color=col,
                        xytext=(3, 0),
                        textcoords="offset points",
                    )
                fp, gm = m.get("phase_crossover_hz"), m.get("gain_margin_db")
                if fp is not None and gm is not None:
                    ax[0].plot([fp, fp], [-gm, 0], color=col, lw=2)
                    ax[0].annotate(
                        f"GM {gm:.1f} dB",
                        (fp, -gm / 2),
                        fontsize=7,
                        color=col,
                        xytext=(3, 0),
                        textcoords="offset points",
                    )
        else:
            ax[0].semilogx(f, c["sens_db"], style, color=col, label=label)
            if mname == "G3" and m.get("peak_sensitivity") is not None:
                ax[0].axhline(20 * np.log10(m["peak_sensitivity"]), color=col, lw=0.6, ls=":")
    for a in ax:
        a.axvline(sf["nyquist_hz"], color="0.4", lw=0.8, ls=":")
        a.grid(True, which="both", alpha=0.3)
    ax[0].axhline(0, color="0.5", lw=0.8)
    if what == "bode":
        ax[0].set_ylabel("|L| [dB]")
        ax[1].axhline(-180, color="0.5", lw=0.8)
        ax[1].set_ylabel("phase [deg]")
        title = "sampled loop L(z): ZOH, delay and servo included (Nyquist dotted)"
    else:
        ax[0].set_ylabel("|S| [dB]")
        title = "sensitivity of the sampled loop S = 1 / (1 + L)"
    ax[-1].set_xlabel("f [Hz]")
    ax[0].legend(fontsize=8)
    fig.suptitle(title)
    _tidy(fig)
    return _png(fig)


SHADES = {"fitted": "#2ca02c", "left out": "0.55"}


def windows_png(tr: WindowTraces) -> bytes:
    """A fit's windows on its log as read: theta with theta_r, and the fin; the windows
    fitted shaded green, the spans left out grey, each labelled with its kind of reason."""
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(STYLE["width_in"], 6.0), sharex=True)
    ax[0].plot(tr.t, tr.theta, label="logged theta", **STYLE["logged"])
    if tr.theta_r is not None:
        ax[0].plot(tr.t, tr.theta_r, label="commanded theta_r", **STYLE["commanded"])
    ax[1].plot(tr.t, tr.delta, label="logged fin delta", **STYLE["logged"])
    for kind, spans in (("fitted", tr.windows), ("left out", tr.excluded)):
        for i, s in enumerate(spans):
            for k, a in enumerate(ax):
                label = f"{kind} ({len(spans)})" if i == 0 and k == 0 else None
                a.axvspan(
                    s["start_s"], s["end_s"], color=SHADES[kind], alpha=0.18, lw=0, label=label
                )
            if kind == "left out":
                why = s["reason"].split(":")[0]
                ax[0].text(
                    0.5 * (s["start_s"] + s["end_s"]),
                    1.0,
                    why,
                    rotation=90,
                    transform=ax[0].get_xaxis_transform(),
                    ha="center",
                    va="top",
                    fontsize=7,
                    color="0.3",
                )
    ax[0].set_ylabel("theta [deg]")
    ax[1].set_ylabel(f"delta [{tr.delta_unit}]")
    ax[-1].set_xlabel("time [s from the log's first sample]")
    for a in ax:
        a.legend(loc="upper left", ncol=4, fontsize=8)
    fig.suptitle(f"{Path(tr.name).name}: the windows fitted and the spans left out")
    _tidy(fig)
    return bytes(_png(fig))
