"""Terminal summaries (rich) of every report: fit, inspect, the analyses, and the design's
(:mod:`auvid.report.designtext`). Formatting only: every number comes from a report dict.

On a terminal they look as rich draws them; written to a file, a pipe or a CI log they are
plain text: no colour or control codes, and no line broken at 80 columns (a line is as long
as what it says).
"""

from __future__ import annotations

from typing import Any

from rich.console import Group
from rich.table import Table
from rich.text import Text

from auvid.report.console import console, escape, is_terminal, print_renderable, printable
from auvid.report.designtext import design_summary
from auvid.report.fmt import (
    controller_text,
    fitted_lines,
    num,
    poles_text,
    spans_text,
    trim_text,
    window_lines,
)

# The design's summary and the terminal's helpers are named here too: every summary a
# command prints comes from this module.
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

# The law check's flags (auvid.identify.lawcheck), printed before the fit's numbers
LAW_CODES = ("signal_sign", "controller_mismatch", "controller_delay")


def _f(x: Any, fmt: str = ".3f", none: str = "inf") -> str:
    return num(x, fmt, none)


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


def _g3_stderr(t: dict[str, Any]) -> str:
    """G3's standard errors on a line of their own (what a plan predicts), or nothing."""
    se = (t.get("uncertainty") or {}).get("stderr") or {}
    if not se:
        return ""
    return "\n    standard errors: " + ", ".join(f"{k} {v:.2g}" for k, v in se.items())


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
    units = (r.get("units") or {}).get("rms") or {}
    for key in ("theta", "q", "delta"):  # delta in the autopilot's command where it is one
        if key in s["rms"]:
            label = f"{key}_rms [{units.get(key, 'deg/s' if key == 'q' else 'deg')}]"
            tab.add_row(escape(label), f"{s['rms'][key]:.4f}", f"{t['rms'][key]:.4f}")
    tab.add_row(escape("J [deg]"), f"{s['J']:.4f}", f"{t['J']:.4f}")
    se = (s.get("uncertainty") or {}).get("stderr") or {}
    models = Text(
        f"G0: A33 = {s['A33']:.4f} (+-{se.get('A33', float('nan')):.2g}), "
        f"A34 = {s['A34']:.4f} (+-{se.get('A34', float('nan')):.2g}), "
        f"B31 = {s['B31']:.4f} (+-{se.get('B31', float('nan')):.2g})\n"
        f"G3: {g3_text(t['num'], t['den'])}" + _g3_stderr(t)
    )
    # the law check's flags first: a law that did not fly the log (a sign the config got
    # wrong) makes every number below wrong, however confident it looks
    details = r.get("flag_details") or [{"code": "", "message": m} for m in r["flags"]]
    law_first = [d["message"] for d in details if d.get("code") in LAW_CODES]
    later = [m for m in r["flags"] if m not in law_first]
    flagged = [Text(printable(f"flag: {m}"), style="bold yellow") for m in law_first]
    parts: list[Any] = [head, *_flying_lines(r), *flagged, tab, models]
    trim = trim_text(r)
    if trim is not None:
        parts.append(Text(trim))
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
    for fl in later:
        parts.append(Text(printable(f"flag: {fl}"), style="yellow"))
    for w in (lg.get("conditioning") or {}).get("warnings", []):
        parts.append(Text(printable(f"warning: {w}"), style="yellow"))
    for n in (lg.get("conditioning") or {}).get("notes", []):
        parts.append(Text(printable(f"note: {n}")))
    v = r.get("validation")
    if v:
        parts.append(
            Text(
                f"hold-out ({100 * v['fraction']:.0f} % of the time fitted, from its end): J2 = "
                f"{_f((v['second_order'] or {}).get('J'))}, J3 = "
                f"{_f((v['third_order'] or {}).get('J'))} deg"
            )
        )
    tm = r["timing"]
    parts.append(
        Text(
            f"time: import {tm.get('import_s', 0.0):.2f} s, read {tm['read_s']:.2f} s, fit "
            f"{tm['fit_s']:.2f} s"
            + (f", plots {tm['plots_s']:.2f} s" if tm.get("plots_s") is not None else "")
            + f", total {tm['total_s']:.2f} s",
            style="dim",
        )
    )
    return Group(*parts)


def _flying_lines(r: dict[str, Any]) -> list[Text]:
    """What of an autopilot's log was fitted, and in which units, in a line each."""
    out: list[Text] = []
    for line, warn in fitted_lines(r):
        out.append(Text(printable(line), style="yellow" if warn else ""))
    return out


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
    logged = any("logged_unit" in v for v in r["signals"].values())
    cols = ["signal", "unit", "min", "max", "mean", "samples read", "rate found [Hz]"]
    cols += ["source", "logged unit"] if logged else []
    for c in (*cols, "notes"):
        left = c in ("signal", "unit", "notes", "source", "logged unit")
        sig.add_column(escape(c), justify="left" if left else "right")
    cond = lg["conditioning"]["signals"]
    for name, v in r["signals"].items():
        c = cond.get(name, {})
        notes = []
        if c.get("filled_nan"):
            notes.append(f"{c['filled_nan']} NaN bridged")
        if c.get("gaps_filled"):
            notes.append(f"{c['gaps_filled']} gaps filled")
        cells = [
            name,
            v["unit"],
            f"{v['min']:.2f}",
            f"{v['max']:.2f}",
            f"{v['mean']:.2f}",
            str(v.get("samples", "")),
            _f(c.get("rate_hz"), ".2f", "-"),
        ]
        if logged:
            cells += [escape(str(v.get("source", ""))), escape(str(v.get("logged_unit", "")))]
        sig.add_row(*cells, ", ".join(notes))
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
    parts += _autopilot_lines(r)
    for n in lg["conditioning"].get("notes", []):
        parts.append(Text(printable(f"note: {n}")))
    for w in r["warnings"]:
        parts.append(Text(printable(f"warning: {w}"), style="yellow"))
    parts.append(_readiness(r))
    return Group(*parts)


def _autopilot_lines(r: dict[str, Any]) -> list[Text]:
    """Who wrote an autopilot's log, the law chosen from it and where from, its flying
    spans, what is missing and what its slowest signal's rate allows: a line each."""
    out: list[Text] = []
    lg = r["log"]
    ident = (lg.get("autopilot") or {}).get("identity")
    if ident:
        words = [ident["autopilot"], ident.get("firmware"), ident.get("vehicle_type")]
        src = ", ".join(f"{k} from {v}" for k, v in (ident.get("sources") or {}).items())
        out.append(Text(printable(f"autopilot: {', '.join(w for w in words if w)} ({src})")))
    law = r.get("law")
    choices = r.get("config_choices") or {}
    if law:
        params = ", ".join(f"{k} = {v:g}" for k, v in (law.get("parameters") or {}).items())
        # "PARM: ATC_ANG_PIT_P, ... (in force at 10.0 s)": the records and when, not the names
        where = str(law.get("parameters_from") or "")
        records, _, rest = where.partition(": ")
        when = rest[rest.rfind("(") + 1 : -1] if rest.endswith(")") else ""
        origin = ", ".join(x for x in (records, when) if x)
        out.append(
            Text(
                printable(
                    f"law: preset {law['preset']} ({law.get('chosen_because')}): {params} "
                    f"({origin}); loop rate: {law.get('rate_from')}"
                )
            )
        )
    elif "law" in r:
        out.append(Text("law: none chosen (see below)", style="yellow"))
    for key in ("theta", "q", "delta", "theta_r"):
        if f"signals.{key}" in choices and key not in r.get("signals", {}):
            out.append(Text(printable(f"signal {key}: {choices[f'signals.{key}']}")))
    if "flying" in lg:
        spans = lg["flying"]
        if spans:
            total = sum(sp["end_s"] - sp["start_s"] for sp in spans)
            out.append(
                Text(
                    printable(
                        f"flying (armed, pitch loop closed): {spans_text(spans)} "
                        f"({total:.1f} s; s from the log's first sample)"
                    )
                )
            )
        else:
            out.append(Text(printable(f"flying: none: {lg.get('not_flying')}"), style="yellow"))
    g = r.get("gating")
    if g:
        for why in g.get("left_out") or []:
            out.append(Text(printable(f"left out: {why}"), style="yellow"))
        exc = g.get("excitation")
        if exc:
            out.append(
                Text(
                    f"pitch excitation of the flying time: {exc['signal']} moves "
                    f"{exc['range_deg']:.2g} deg peak to peak within a span (a fit needs "
                    f"{exc['needed_deg']:g} deg)",
                    style="" if exc["excited"] else "yellow",
                )
            )
    for line, warn in window_lines(r):
        out.append(
            Text(
                printable(line.replace("fitted:", "a fit takes:", 1)),
                style="yellow" if warn else "",
            )
        )
    for k, why in (r.get("missing") or {}).items():
        if k not in r.get("signals", {}) and r.get("excitation") is not None:
            out.append(Text(printable(f"missing {k}: {why}"), style="yellow"))
    rates = r.get("rates") or {}
    if rates.get("note"):
        out.append(Text(printable(f"rate: {rates['note']}")))
    return out


def _readiness(r: dict[str, Any]) -> Text:
    if not r["ready_to_fit"]:
        why = r.get("why_not_ready")
        tail = f": {printable(why)}" if why else ""
        return Text(f"NOT ready to fit (exit code 1){tail}", style="bold red")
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
            escape(s["name"]), escape(s["type"]), str(s["count"]), _f(s["rate_hz"], ".3g", "-")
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
        title = (
            "signals found (not all four: no common grid)"
            if len(r["signals"]) < 4
            else "signals found (no common grid: the warnings below say why)"
        )
        sig = Table(title=title, title_justify="left")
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
    parts += _autopilot_lines(r)
    for n in lg.get("notes", []):
        parts.append(Text(printable(f"note: {n}")))
    for k, why in r["missing"].items():
        parts.append(Text(printable(f"missing {k}: {why}"), style="yellow"))
    for w in r["warnings"]:
        if not any(w == f"{k}: {why}" for k, why in r["missing"].items()):
            parts.append(Text(printable(f"warning: {w}"), style="yellow"))
    parts.append(_readiness(r))
    return Group(*parts)
