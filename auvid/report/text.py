"""Terminal summaries (rich). Formatting only: every number comes from a report dict.

On a terminal they look as rich draws them; written to a file, a pipe or a CI log they are
plain text: no colour or control codes, and no line broken at 80 columns (a line is as long
as what it says).
"""

from __future__ import annotations

import sys
from typing import IO, Any

from rich.console import Console, Group
from rich.markup import escape as _markup_escape
from rich.table import Table
from rich.text import Text

from auvid.report.fmt import controller_text, num, poles_text

__all__ = [
    "g3_text",
    "fit_summary",
    "inspect_summary",
    "design_summary",
    "identifiability_summary",
    "stability_summary",
    "print_renderable",
    "console",
    "is_terminal",
]

GAIN_SETS = {"nominal": "nominal (19)", "robust": "robust (21)", "given": "given"}


def _f(x: Any, fmt: str = ".3f", none: str = "inf") -> str:
    return num(x, fmt, none)


def _given_label(d: dict[str, Any]) -> str:
    src = d.get("given_source")
    return "given" if src in (None, "given") else f"given ({src})"


def _loop_text(d: dict[str, Any]) -> str:
    lp = d.get("loop") or {}
    src = lp.get("sources", {})
    if lp.get("rate_hz") is None:
        return "loop as it will run: unknown (no sample rate; give --rate-hz)"

    def said(key: str) -> str:
        where = src.get(key, "")
        return "as given" if where == "settings" else where

    parts = [
        f"{lp['rate_hz']:g} Hz ({said('rate_hz')})",
        f"delay {1e3 * lp['delay_s']:.1f} ms ({said('delay_s')})",
    ]
    if lp.get("actuator_bandwidth_hz") is not None:
        parts.append(f"servo {lp['actuator_bandwidth_hz']:g} Hz")
    if lp.get("actuator_rate_limit_deg_s") is not None:
        parts.append(f"rate limit {lp['actuator_rate_limit_deg_s']:g} deg/s")
    lim = lp.get("fin_limit_deg")
    parts.append(
        f"fin limit {lim:g} deg ({said('fin_limit_deg')})"
        if lim is not None
        else "fin limit unknown"
    )
    return "loop as it will run: " + ", ".join(parts)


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
    models = [m for m in ("second_order", "third_order") if m in sm.get("nominal", {})]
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
    for c in (
        "gains",
        "overshoot %",
        "rise s",
        "settle s",
        "fin deg",
        "sat. s",
        "log: fin deg",
        "sat. s",
    ):
        t.add_column(escape(c), justify="left" if c == "gains" else "right")
    for name, r in rs.items():
        st, lg = r["step"], r.get("logged")
        sat = _f(st["time_saturated_s"], ".2f") if st["fin_limit_deg"] is not None else "?"
        row = [
            GAIN_SETS.get(name, name),
            _f(st["overshoot_pct"], ".1f", "-"),
            _f(st["rise_time_s"], ".2f", "-"),
            _f(st["settling_time_s"], ".2f", "-"),
            f"{st['peak_fin_deg']:.1f}" + (" SAT" if st["saturated"] else ""),
            sat,
        ]
        if lg is not None:
            lsat = _f(lg["time_saturated_s"], ".2f") if lg["fin_limit_deg"] is not None else "?"
            row += [f"{lg['peak_fin_deg']:.1f}" + (" SAT" if lg["saturated"] else ""), lsat]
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


def design_summary(d: dict[str, Any]) -> Group:
    """Gains, margins (the paper's Table 2 layout), the error model and the checks; the
    sampled loop's margins, the flown responses and the recommendation."""
    s = d["settings"]
    head = Text.assemble(
        ("auvid design", "bold"),
        f": f0 = {s['f0_hz']:.4g} Hz, D = {s['damping']:.4f}, safety = {s['safety']:g}; model: "
        f"{d.get('model', {}).get('source', '')}",
    )
    gains = Table(title="PD gains, delta = -(Kp (theta - theta_r) + Kd q)", title_justify="left")
    for c in ("gain set", "Kp [rad/rad]", "Kd [s]", "gamma_p", "gamma_d"):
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

    parts: list[Any] = [head, gains, table]
    parts.append(Text(_loop_text(d)))
    for extra in (_sampled_table(d), _response_table(d)):
        if extra is not None:
            parts.append(extra)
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
    fs = d.get("f0_search")
    if fs:
        parts.append(
            Text(
                f"f0 auto: {fs['f0_hz']:.4g} Hz ({fs['gains']} gains); binding just above it: "
                + "; ".join(fs["binding"])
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
    for w in d.get("warnings", []):
        parts.append(Text(printable(f"warning: {w}"), style="bold yellow"))
    rec = recommendation_text(d)
    if rec is not None:
        parts.append(rec)
    return Group(*parts)


def identifiability_summary(results: list[dict[str, Any]]) -> Group:
    t = Table(
        title=escape("Local identifiability of p = [a22 a23 a32 a33 a34 b21 b31] (15)"),
        title_justify="left",
    )
    for c in ("outputs", "rank", "identifiable", "singular values (relative)"):
        t.add_column(c)
    parts: list[Any] = [t]
    for r in results:
        t.add_row(
            ", ".join(r["outputs"]),
            f"{r['rank']} of {r['n_parameters']}",
            "yes" if r["identifiable"] else "no",
            " ".join(f"{s:.3g}" for s in r["singular_values"]),
        )
        for d in r["unidentifiable_directions"]:
            terms = " ".join(
                f"{c:+.3f} {n}" for c, n in zip(d, r["parameters"], strict=True) if abs(c) > 1e-6
            )
            parts.append(Text(f"  unidentifiable from {', '.join(r['outputs'])}: {terms}"))
    return Group(*parts)


def stability_summary(s: dict[str, Any]) -> Group:
    parts: list[Any] = [
        Text(
            f"third-order poles: {poles_text(s['poles'])} -> "
            f"{'stable' if s['stable'] else 'UNSTABLE'}"
        ),
        Text(
            f"truncated second-order poles: {poles_text(s['truncated_poles'])} -> "
            f"{'stable' if s['truncated_stable'] else 'UNSTABLE'}"
        ),
        Text(f"a32 = {s['a32']:.4f} 1/s^2; critical a32 = {_f(s['a32_critical'], '.4f', 'none')}"),
    ]
    if s.get("speed_ms") is not None:
        cross = [
            f"{'stable' if c['stable_above'] else 'UNSTABLE'} above {c['speed_ms']:.3f} m/s"
            for c in s["speed_crossings"]
        ]
        from auvid.analysis.stability import speed_range

        lo, hi = speed_range(s.get("speed_ms"))
        crit_txt = (
            "; ".join(cross) if cross else f"no change of stability from {lo:g} to {hi:g} m/s"
        )
        parts.append(Text(f"speed V0 = {s['speed_ms']:.3f} m/s; {crit_txt}"))
    for w in s["warnings"]:
        parts.append(Text(printable(f"warning: {w}"), style="bold yellow"))
    return Group(*parts)


def is_terminal(stream: IO[str] | None = None) -> bool:
    """Whether ``stream`` (default stdout) is a terminal a person reads."""
    stream = sys.stdout if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # closed, or not a real stream
        return False


# Off a terminal a line is as long as what it says: a width no table reaches.
PLAIN_WIDTH = 10_000


def console(stderr: bool = False) -> Console:
    """A rich Console on stdout (or stderr): rich's own on a terminal; plain text off one."""
    stream = sys.stderr if stderr else sys.stdout
    if is_terminal(stream):
        return Console(stderr=stderr, highlight=False)
    return Console(
        stderr=stderr,
        width=PLAIN_WIDTH,
        color_system=None,
        no_color=True,
        highlight=False,
        soft_wrap=True,
        emoji=False,
        force_terminal=False,
    )


def printable(text: Any) -> str:
    """``text`` with control characters shown as escapes: names from a log (a CSV header, a
    topic) reach the terminal as text, never as terminal commands."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


def escape(text: Any) -> str:
    """Printable, and safe from rich's markup."""
    return _markup_escape(printable(text))


def print_renderable(obj: Any, stderr: bool = False) -> None:
    console(stderr).print(obj)


def g3_text(num: list[float], den: list[float], html: bool = False) -> str:
    """(b1 s + b0) / (s^3 + a2 s^2 + a1 s + a0) with the signs written properly."""
    p2, p3 = ("<sup>2</sup>", "<sup>3</sup>") if html else ("^2", "^3")
    return (
        (
            f"({num[0]:.4f} s {num[1]:+.4f}) / (s{p3} {den[1]:+.4f} s{p2} {den[2]:+.4f} s "
            f"{den[3]:+.4f})"
        )
        .replace("+", "+ ")
        .replace("-", "- ")
        .replace("(- ", "(-")
    )


def fit_summary(r: dict[str, Any]) -> Group:
    """The paper's Table 1 layout for both models, the error model and the verdict."""
    lg = r["log"]
    head = Text.assemble(
        ("auvid fit", "bold"),
        f": {lg['file']} ({lg['format']}, "
        f"{lg['samples']} samples at {lg['rate_hz']:g} Hz, "
        f"{lg['duration_s']:.1f} s); config: {lg['config_source']}\n"
        + printable(controller_text(r.get("controller"))),
    )
    s, t = r["second_order"], r["third_order"]
    tab = Table(title="RMS errors (33) and cost J (32)", title_justify="left")
    tab.add_column("")
    tab.add_column("second order", justify="right")
    tab.add_column("third order", justify="right")
    for key, label in (
        ("theta", "theta_rms [deg]"),
        ("q", "q_rms [deg/s]"),
        ("delta", "delta_rms [deg]"),
    ):
        if key in s["rms"]:
            tab.add_row(escape(label), f"{s['rms'][key]:.4f}", f"{t['rms'][key]:.4f}")
    tab.add_row(escape("J [deg]"), f"{s['J']:.4f}", f"{t['J']:.4f}")
    se = (s.get("uncertainty") or {}).get("stderr") or {}
    models = Text(
        f"G0: A33 = {s['A33']:.4f} (+-{se.get('A33', float('nan')):.2g}), "
        f"A34 = {s['A34']:.4f} (+-{se.get('A34', float('nan')):.2g}), "
        f"B31 = {s['B31']:.4f} (+-{se.get('B31', float('nan')):.2g})\n"
        f"G3: {g3_text(t['num'], t['den'])}"
    )
    parts: list[Any] = [head, tab, models]
    if s.get("trim_deg") is not None:

        def deg(v: Any) -> str:
            return ", ".join(f"{x:.3f}" for x in (v if isinstance(v, list) else [v]))

        parts.append(
            Text(
                f"fin trim offset: {deg(s['trim_deg'])} deg (second order), "
                f"{deg(t['trim_deg'])} deg (third order)"
            )
        )
    em = r.get("error_model")
    if em:
        parts.append(
            Text(
                f"error model (7): dA33 = {em['dA33']:.3f}, dA34 = {em['dA34']:.3f}, "
                f"dB31 = {em['dB31']:.3f}, pe = {em['pe']:.3f}, ze = {em['ze']:.3f}"
            )
        )
    l2 = r["l2"]
    parts.append(
        Text(
            f"L2 (40): ||G0|| = {_f(l2['G0'])}, ||G3|| = {_f(l2['G3'])}, "
            f"Delta = {_f(l2['delta'], '.4f')}"
        )
    )
    if r.get("explained"):
        share = ", ".join(f"{k} {100 * v:.0f} %" for k, v in r["explained"].items())
        parts.append(Text(f"motion explained by the third-order model: {share}"))
    parts.append(Text(f"verdict: {r['verdict']}", style="bold"))
    for fl in r["flags"]:
        parts.append(Text(printable(f"flag: {fl}"), style="yellow"))
    for w in (lg.get("conditioning") or {}).get("warnings", []):
        parts.append(Text(printable(f"warning: {w}"), style="yellow"))
    for n in (lg.get("conditioning") or {}).get("notes", []):
        parts.append(Text(printable(f"note: {n}")))
    v = r.get("validation")
    if v:
        parts.append(
            Text(
                f"hold-out ({100 * v['fraction']:.0f} % of the log): J2 = "
                f"{_f((v['second_order'] or {}).get('J'))}, J3 = "
                f"{_f((v['third_order'] or {}).get('J'))} deg"
            )
        )
    tm = r["timing"]
    parts.append(
        Text(
            f"time: import {tm.get('import_s', 0.0):.2f} s, read {tm['read_s']:.2f} s, fit "
            f"{tm['fit_s']:.2f} s, total {tm['total_s']:.2f} s",
            style="dim",
        )
    )
    return Group(*parts)


def inspect_summary(r: dict[str, Any]) -> Group:
    lg = r["log"]
    if r.get("excitation") is None:
        return _partial_inspect_summary(r)
    head = Text.assemble(
        ("auvid inspect", "bold"),
        f": {lg['file']} ({lg['format']}), {lg['duration_s']:.1f} s; config: {lg['config_source']}",
    )
    parts: list[Any] = [head, _sources_table(r)]
    fields = _fields_table(r)
    if fields is not None:
        parts.append(fields)
    sig = Table(title=f"signals on the grid: {lg.get('grid', '')}", title_justify="left")
    for c in ("signal", "unit", "min", "max", "mean", "samples read", "rate found [Hz]", "notes"):
        sig.add_column(escape(c), justify="left" if c in ("signal", "unit", "notes") else "right")
    cond = lg["conditioning"]["signals"]
    for name, v in r["signals"].items():
        c = cond.get(name, {})
        notes = []
        if c.get("filled_nan"):
            notes.append(f"{c['filled_nan']} NaN bridged")
        if c.get("gaps_filled"):
            notes.append(f"{c['gaps_filled']} gaps filled")
        sig.add_row(
            name,
            v["unit"],
            f"{v['min']:.2f}",
            f"{v['max']:.2f}",
            f"{v['mean']:.2f}",
            str(v.get("samples", "")),
            _f(c.get("rate_hz"), ".2f", "-"),
            ", ".join(notes),
        )
    ex = r["excitation"]
    band = ex.get("band_hz")
    parts += [
        sig,
        Text(
            f"excitation in {ex.get('signal', 'theta_r')}: {ex['steps']} steps, range "
            f"{ex['range_deg']:.1f} deg"
            + (f", 90 % of its power in {band[0]:.3f}-{band[1]:.3f} Hz" if band else "")
        ),
    ]
    for n in lg["conditioning"].get("notes", []):
        parts.append(Text(printable(f"note: {n}")))
    for w in r["warnings"]:
        parts.append(Text(printable(f"warning: {w}"), style="yellow"))
    parts.append(_readiness(r))
    return Group(*parts)


def _readiness(r: dict[str, Any]) -> Text:
    if not r["ready_to_fit"]:
        return Text("NOT ready to fit (exit code 1)", style="bold red")
    if r["warnings"]:
        return Text("ready to fit, with the warnings above", style="bold yellow")
    return Text("ready to fit", style="bold green")


def _sample(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, int):
        return str(v)
    return f"{v:.6g}"


def _fields_table(r: dict[str, Any]) -> Table | None:
    """Every numeric field of every topic (for MCAP; for CSV the columns), as a [signals]
    source is written, with its type and the first message's value."""
    rows = [(s, f) for s in r["sources"] for f in s.get("fields") or []]
    if not rows:
        return None
    mcap = any(":" in f["source"] for _, f in rows)
    t = Table(
        title=escape(
            "numeric fields, each as a [signals] source is written, with the first "
            + ("message's value" if mcap else "row's value")
        ),
        title_justify="left",
        caption=escape(
            'a quaternion\'s sample is the pitch that transform = "pitch_from_quaternion" '
            "makes of it"
        )
        if any(f["type"].startswith("quaternion") for _, f in rows)
        else None,
        caption_justify="left",
    )
    # a source is copied from here into a config: never broken across lines
    t.add_column("source", no_wrap=True)
    t.add_column("type")
    t.add_column("sample", justify="right", no_wrap=True)
    for _, f in rows:
        t.add_row(escape(f["source"]), escape(f["type"]), _sample(f["sample"]))
    cut = [s["name"] for s in r["sources"] if s.get("fields_cut")]
    if cut:
        t.caption = escape(f"{t.caption or ''} (listing cut short for {', '.join(cut)})".strip())
    return t


def _sources_table(r: dict[str, Any]) -> Table:
    src = Table(title="topics / columns", title_justify="left")
    for c in ("name", "type", "count", "rate [Hz]"):
        src.add_column(escape(c), justify="right" if c in ("count", "rate [Hz]") else "left")
    for s in r["sources"]:
        src.add_row(
            escape(s["name"]), escape(s["type"]), str(s["count"]), _f(s["rate_hz"], ".2f", "-")
        )
    return src


def _partial_inspect_summary(r: dict[str, Any]) -> Group:
    lg = r["log"]
    parts: list[Any] = [
        Text.assemble(
            ("auvid inspect", "bold"),
            f": {lg['file']} ({lg['format']}); config: {lg['config_source']}",
        ),
        _sources_table(r),
    ]
    fields = _fields_table(r)
    if fields is not None:
        parts.append(fields)
    if r["signals"]:
        sig = Table(title="signals found (not all four: no common grid)", title_justify="left")
        for c in ("signal", "unit", "source", "samples", "rate [Hz]", "min", "max", "mean"):
            sig.add_column(escape(c))
        for name, v in r["signals"].items():
            sig.add_row(
                name,
                v["unit"],
                escape(v["source"]),
                str(v["samples"]),
                _f(v["rate_hz"], ".2f", "-"),
                _f(v["min"], ".3f", "-"),
                _f(v["max"], ".3f", "-"),
                _f(v["mean"], ".3f", "-"),
            )
        parts.append(sig)
    for n in lg.get("notes", []):
        parts.append(Text(printable(f"note: {n}")))
    for k, why in r["missing"].items():
        parts.append(Text(printable(f"missing {k}: {why}"), style="yellow"))
    for w in r["warnings"]:
        if not any(w == f"{k}: {why}" for k, why in r["missing"].items()):
            parts.append(Text(printable(f"warning: {w}"), style="yellow"))
    parts.append(_readiness(r))
    return Group(*parts)
