"""The terminal summary of a design report (rich): the gains, Table 2, the loop as it will
run with its margins and flown responses, the checks and the recommendation. Formatting only:
every number comes from the report."""

from __future__ import annotations

from typing import Any

from rich.console import Group
from rich.table import Table
from rich.text import Text

from auvid.report.console import escape, printable
from auvid.report.fmt import (
    fin_in_commands,
    gain_columns,
    loop_parts,
    num,
    peak_fin_text,
    poles_text,
)

__all__ = ["design_summary", "recommendation_text", "GAIN_SETS"]

GAIN_SETS = {"nominal": "nominal (19)", "robust": "robust (21)", "given": "given"}


def _f(x: Any, fmt: str = ".3f", none: str = "inf") -> str:
    return num(x, fmt, none)


def _given_label(d: dict[str, Any]) -> str:
    src = d.get("given_source")
    return "given" if src in (None, "given") else f"given ({src})"


def _loop_text(d: dict[str, Any]) -> str:
    lp = d.get("loop") or {}
    if lp.get("rate_hz") is None:
        return "loop as it will run: unknown (no sample rate; give --rate-hz)"
    return "loop as it will run: " + ", ".join(loop_parts(lp, sources=True))


def _sampled_table(d: dict[str, Any]) -> Table | None:
    sm = d.get("sampled_margins") or {}
    if not sm:
        return None
    t = Table(
        title="Margins of the sampled loop (ZOH, delay, servo): PM deg / fc Hz / GM dB / delay "
        "margin ms / peak |S|",
        title_justify="left",
    )
    t.add_column("gains")
    first = next(iter(sm.values()))  # (a set the law cannot fly has none)
    models = [m for m in ("second_order", "third_order") if m in first]
    for m in models:
        t.add_column(m.replace("_", "-") + " model", justify="right")
    for name, per in sm.items():
        cells = []
        for m in models:
            mm = per[m]
            flag = "" if mm["closed_loop_stable"] else "  UNSTABLE"
            dm = mm["delay_margin_s"]
            dm_ms = _f(None if dm is None else 1e3 * dm, ".0f")
            cells.append(
                f"{_f(mm['phase_margin_deg'], '.1f', '-')} / {_f(mm['crossover_hz'], '.3f', '-')}"
                f" / {_f(mm['gain_margin_db'], '.1f')} / {dm_ms} / {mm['peak_sensitivity']:.2f}"
                f"{flag}"
            )
        t.add_row(GAIN_SETS.get(name, name), *cells)
    return t


def _response_table(d: dict[str, Any]) -> Table | None:
    rs = d.get("responses") or {}
    if not rs:
        return None
    first = next(iter(rs.values()))
    step = first["step"]["step_deg"]
    t = Table(
        title=f"Flown on the {first['model'].replace('_', '-')} model: a {step:g} deg pitch step"
        " (and the logged theta_r)",
        title_justify="left",
    )
    command = fin_in_commands(d)  # its peak as a command, against its clamp of +-1
    fin = "command" if command else "fin deg"
    for c in ("gains", "overshoot %", "rise s", "settle s", fin, "sat. s", f"log: {fin}", "sat. s"):
        t.add_column(escape(c), justify="left" if c == "gains" else "right")

    def peak(m: dict[str, Any]) -> str:
        return peak_fin_text(m, command, " SAT")

    def sat_s(m: dict[str, Any]) -> str:
        return _f(m["time_saturated_s"], ".2f") if m["time_saturated_s"] is not None else "?"

    for name, r in rs.items():
        st, lg = r["step"], r.get("logged")
        row = [
            GAIN_SETS.get(name, name),
            _f(st["overshoot_pct"], ".1f", "-"),
            _f(st["rise_time_s"], ".2f", "-"),
            _f(st["settling_time_s"], ".2f", "-"),
            peak(st),
            sat_s(st),
        ]
        if lg is not None:
            row += [peak(lg), sat_s(lg)]
        else:
            row += ["-", "-"]
        t.add_row(*row)
    return t


def recommendation_text(d: dict[str, Any]) -> Text | None:
    """The recommendation line, green to fly, red not to."""
    rec = d.get("recommended")
    if not rec:
        return None
    fly = rec["decision"] == "fly"
    return Text(
        ("RECOMMENDED: " if fly else "DO NOT FLY: ") + rec["line"].split(": ", 1)[-1]
        if not fly
        else "RECOMMENDED: " + rec["line"],
        style="bold green" if fly else "bold red",
    )


def _head(d: dict[str, Any]) -> Text:
    s = d["settings"]
    return Text.assemble(
        ("auvid design", "bold"),
        f": f0 = {s['f0_hz']:.4g} Hz, D = {s['damping']:.4f}, safety = {s['safety']:g}; model: "
        f"{d.get('model', {}).get('source', '')}",
    )


def _gains_table(d: dict[str, Any]) -> Table:
    gains = Table(title="PD gains, delta = -(Kp (theta - theta_r) + Kd q)", title_justify="left")
    for c in gain_columns(d):
        gains.add_column(escape(c), justify="right" if c != "gain set" else "left")
    gains.add_row("nominal (19)", _f(d["nominal"]["Kp"]), _f(d["nominal"]["Kd"]), "", "")
    rb = d.get("robust")
    if rb and rb["Kp"] is not None:
        gains.add_row(
            "robust (21)", _f(rb["Kp"]), _f(rb["Kd"]), _f(rb["gamma_p"]), _f(rb["gamma_d"])
        )
    if d.get("given"):
        g = d["given"]
        ki = f", Ki = {g['Ki']:.3f} 1/s" if "Ki" in g else ""
        gains.add_row(escape(_given_label(d) + ki), _f(g["Kp"]), _f(g["Kd"]), "", "")
    return gains


def _margins_table(d: dict[str, Any]) -> Table:
    table = Table(
        title="Margins of the open loop Gc G (Table 2): PM deg / fa Hz / GM dB / peak |S|",
        title_justify="left",
    )
    table.add_column("gains")
    models = [m for m in ("second_order", "third_order") if m in d["margins"]["nominal"]]
    for m in models:
        table.add_column(m.replace("_", "-") + " model", justify="right")
    for name, per in d["margins"].items():
        cells = []
        for m in models:
            mm = per[m]
            flag = "" if mm["closed_loop_stable"] else "  UNSTABLE"
            cells.append(
                f"{_f(mm['phase_margin_deg'], '.2f')} / {_f(mm['actuator_bandwidth_hz'])} / "
                f"{_f(mm['gain_margin_db'], '.1f')} / {_f(mm['peak_sensitivity'])}{flag}"
            )
        table.add_row(GAIN_SETS.get(name, name), *cells)
    return table


def _model_lines(d: dict[str, Any]) -> list[Text]:
    """The error model (7), L2 (40), the robust design's feasibility and the third-order
    verification of each set."""
    parts = []
    em = d.get("error_model")
    if em:
        parts.append(
            Text(
                f"error model (7): dA33 = {em['dA33']:.3f}, dA34 = {em['dA34']:.3f}, "
                f"dB31 = {em['dB31']:.3f}, pe = {em['pe']:.3f}, ze = {em['ze']:.3f}"
            )
        )
    l2 = d.get("l2")
    if l2:
        parts.append(
            Text(
                f"L2 (40): ||G0|| = {_f(l2['G0'])}, ||G3|| = {_f(l2['G3'])}, "
                f"Delta(G0, G3) = {_f(l2['delta'], '.4f')}"
            )
        )
    rb = d.get("robust")
    if rb:
        ok = "feasible" if rb["feasible"] else "NOT feasible"
        parts.append(
            Text(
                f"robust design: {ok} (Proposition 6.1)", style="green" if rb["feasible"] else "red"
            )
        )
        for msg in rb["messages"]:
            parts.append(Text(f"  - {msg}", style="yellow"))
    for name, v in d.get("verification", {}).items():
        r = v["routh"]
        routh = (
            f"Routh k2={r['k2']:.3f} k1={r['k1']:.3f} k0={r['k0']:.3f} -> "
            if r is not None
            else "PID (no Routh (26)) -> "
        )
        parts.append(
            Text(
                f"third-order check, {name} gains: {routh}"
                f"{'stable' if v['stable'] else 'UNSTABLE'}; "
                f"poles {poles_text(v['closed_loop_poles'])}"
            )
        )
    return parts


def _search_lines(d: dict[str, Any]) -> list[Text]:
    """How f0 was found ("auto"), and the robustness over the fit's uncertainty."""
    parts = []
    fs = d.get("f0_search")
    if fs:
        parts.append(
            Text(
                f"f0 auto: {fs['f0_hz']:.4g} Hz ({fs['gains']} gains); binding just above it: "
                + ("; ".join(fs["binding"]) or "not recorded in this report")
            )
        )
    rob = d.get("robustness")
    if rob:
        p5 = rob["phase_margin_p5_deg"]
        # no 5th percentile: too many unstable loops, or (stable) too many without a gain
        # crossover, whose margin is unbounded
        why = "over 5 % unstable" if rob["stable_share"] < 0.95 else "no gain crossover"
        parts.append(
            Text(
                f"robustness ({rob['gains']} gains, {rob['samples']} models drawn from the "
                f"{rob['source']}, seed {rob['seed']}): {100 * rob['stable_share']:.1f} % stable,"
                f" 5th percentile PM {_f(p5, '.1f', f'n/a ({why})')} deg"
            )
        )
    return parts


def design_summary(d: dict[str, Any]) -> Group:
    """PID, margins (the paper's Table 2 layout), the error model and the checks; the
    sampled loop's margins, the flown responses and the recommendation."""
    parts: list[Any] = [_head(d), _gains_table(d), _margins_table(d), Text(_loop_text(d))]
    for extra in (_sampled_table(d), _response_table(d)):
        if extra is not None:
            parts.append(extra)
    parts += _model_lines(d) + _search_lines(d)
    for w in d.get("warnings", []):
        parts.append(Text(printable(f"warning: {w}"), style="bold yellow"))
    rec = recommendation_text(d)
    if rec is not None:
        parts.append(rec)
    return Group(*parts)
