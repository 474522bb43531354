"""Self-contained HTML pages for fit, design, batch and stability reports.

One file, plots embedded as PNG data URIs, styles inline: it opens in a browser with no
network. Numbers come from the reports; figures from :mod:`auvid.report.figures` and
:mod:`auvid.report.plots`.
"""

from __future__ import annotations

import base64
from html import escape
from pathlib import Path
from typing import Any

from auvid.errors import AuvidError
from auvid.report.figureset import report_figures
from auvid.report.fmt import (
    controller_text,
    fin_in_commands,
    fitted_lines,
    gain_columns,
    loop_parts,
    num,
    peak_fin_text,
    trim_text,
)
from auvid.report.text import g3_text
from auvid.schemas import load_report, report_kind

__all__ = ["render", "fit_section", "design_section", "figures_html", "html_page"]

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;
max-width:1100px;color:#222;line-height:1.4}
h1{font-size:1.6em;border-bottom:2px solid #345;padding-bottom:.2em}
h2{font-size:1.25em;margin-top:1.6em;color:#345}h3{font-size:1.05em}
table{border-collapse:collapse;margin:.6em 0 1em}
th,td{border:1px solid #bbb;padding:.25em .6em;text-align:right;font-variant-numeric:tabular-nums}
th{background:#eef2f6}td:first-child,th:first-child{text-align:left}
.ok{color:#196c2e;font-weight:600}.bad{color:#b3261e;font-weight:600}
.note{color:#555;font-size:.92em}img{max-width:100%;display:block;margin:.5em 0}
details{margin:1em 0;border:1px solid #ccd;padding:.3em .8em;border-radius:4px}
summary{cursor:pointer;font-weight:600}
table.text td,table.text th{text-align:left}
table.text td.num{text-align:right}
.banner{font-size:1.15em;padding:.6em 1em;border-radius:4px;margin:1em 0}
.banner.pass{background:#e3f4e6;color:#196c2e;border:1px solid #196c2e}
.banner.fail{background:#fbe7e5;color:#b3261e;border:1px solid #b3261e}
"""


def _img(png: bytes, alt: str) -> str:
    return f'<img alt="{escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def _f(x: Any, fmt: str = ".3f", none: str = "&infin;") -> str:
    return num(x, fmt, none)


def _table(head: list[str], rows: list[list[str]], cls: str | None = None) -> str:
    h = "".join(f"<th>{escape(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    attr = f' class="{cls}"' if cls else ""
    return f"<table{attr}><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def fit_section(r: dict[str, Any]) -> str:
    s, t = r["second_order"], r["third_order"]
    lg = r["log"]
    rows = []
    unit = ((r.get("units") or {}).get("rms") or {}).get("delta", "deg")  # or "command"
    for key, label in (
        ("theta", "theta_rms [deg]"),
        ("q", "q_rms [deg/s]"),
        ("delta", f"delta_rms [{unit}]"),
    ):
        if key in s["rms"]:
            rows.append([label, f"{s['rms'][key]:.4f}", f"{t['rms'][key]:.4f}"])
    rows.append(["J [deg]", f"{s['J']:.4f}", f"{t['J']:.4f}"])
    se = (s.get("uncertainty") or {}).get("stderr") or {}
    em = r.get("error_model") or {}
    l2 = r["l2"]
    parts = [
        f"<p>Log <code>{escape(str(lg['file']))}</code> ({escape(lg['format'])}), "
        f"{lg['samples']} samples at {lg['rate_hz']:g} Hz, {lg['duration_s']:.1f} s; config: "
        f"{escape(str(lg['config_source']))}. "
        f"{escape(controller_text(r.get('controller')))}.</p>",
        "<h3>RMS errors (33) and cost J (32)</h3>",
        _table(["", "second order", "third order"], rows),
        "<h3>Models</h3>",
        _table(
            ["", "value", "std. error"],
            [[k, f"{s[k]:.4f}", _f(se.get(k), ".2g", "")] for k in ("A33", "A34", "B31")],
        ),
        f"<p>G3(s) = {g3_text(t['num'], t['den'], html=True)}</p>",
    ]
    if em:
        parts.append(
            _table(
                ["dA33", "dA34", "dB31", "pe", "ze"],
                [[f"{em[k]:.4f}" for k in ("dA33", "dA34", "dB31", "pe", "ze")]],
            )
        )
    parts.append(
        f"<p>L2 (40): ||G0|| = {_f(l2['G0'])}, ||G3|| = {_f(l2['G3'])}, "
        f"Delta(G0, G3) = {_f(l2['delta'], '.4f')}</p>"
    )
    if r.get("explained"):
        share = ", ".join(f"{k} {100 * v:.0f} %" for k, v in r["explained"].items())
        parts.append(f"<p>Motion explained by the third-order model: {share}.</p>")
    trim = trim_text(r)
    if trim is not None:
        parts.append(f"<p>{escape(trim[0].upper() + trim[1:])}.</p>")
    v = r.get("validation")
    if v:
        j2 = _f((v.get("second_order") or {}).get("J"), ".4f", "not finite")
        j3 = _f((v.get("third_order") or {}).get("J"), ".4f", "not finite")
        parts.append(
            f"<p>Hold-out ({100 * v['fraction']:.0f} % of the time fitted, from its end, "
            f"{v['holdout_samples']} "
            f"samples, not fitted): J2 = {j2}, J3 = {j3} deg.</p>"
        )
    for line, warn in fitted_lines(r):
        cls = ' class="bad"' if warn else ""
        parts.append(f"<p{cls}>{escape(line)}</p>")
    parts.append(f"<p><b>Verdict:</b> {escape(r['verdict'])}</p>")
    for fl in r.get("flags", []):
        parts.append(f'<p class="bad">flag: {escape(fl)}</p>')
    for w in (lg.get("conditioning") or {}).get("warnings", []):
        parts.append(f'<p class="bad">warning: {escape(w)}</p>')
    return "\n".join(parts)


def design_section(d: dict[str, Any]) -> str:
    rows = [["nominal (19)", _f(d["nominal"]["Kp"]), _f(d["nominal"]["Kd"]), "", ""]]
    rb = d.get("robust")
    if rb and rb.get("Kp") is not None:
        rows.append(
            ["robust (21)", _f(rb["Kp"]), _f(rb["Kd"]), _f(rb["gamma_p"]), _f(rb["gamma_d"])]
        )
    if d.get("given"):
        rows.append(["given", _f(d["given"]["Kp"]), _f(d["given"]["Kd"]), "", ""])
    mrows = []
    for gname, per in d["margins"].items():
        for mname, m in per.items():
            ok = (
                '<span class="ok">stable</span>'
                if m["closed_loop_stable"]
                else '<span class="bad">UNSTABLE</span>'
            )
            mrows.append(
                [
                    gname,
                    mname.replace("_", "-"),
                    _f(m["phase_margin_deg"], ".2f"),
                    _f(m["actuator_bandwidth_hz"]),
                    _f(m["gain_margin_db"], ".1f"),
                    _f(m["peak_sensitivity"]),
                    ok,
                ]
            )
    s = d["settings"]
    parts = [_recommendation_html(d)]
    parts += [
        f"<p>f0 = {s['f0_hz']:g} Hz, D = {s['damping']:.4f}, safety = {s['safety']:g}.</p>",
        _table(gain_columns(d), rows),
        "<h3>Continuous loop (Table 2)</h3>",
        _table(
            ["gains", "model", "PM [deg]", "fa [Hz]", "GM [dB]", "peak |S|", "closed loop"], mrows
        ),
    ]
    parts += _sampled_html(d)
    if rb:
        cls = "ok" if rb["feasible"] else "bad"
        parts.append(
            f'<p class="{cls}">robust design '
            f"{'feasible' if rb['feasible'] else 'NOT feasible'} (Proposition 6.1)</p>"
        )
        parts += [f'<p class="note">{escape(m)}</p>' for m in rb["messages"]]
    parts += [f'<p class="bad">warning: {escape(w)}</p>' for w in d.get("warnings", [])]
    parts += _exported_html(d)
    return "\n".join(parts)


def _exported_html(d: dict[str, Any]) -> list[str]:
    """The parameters the design exported for the autopilot, as the file says them."""
    e = d.get("exported")
    if not e:
        return []
    return [
        "<h3>Exported parameters</h3>",
        f"<p>The {escape(e['gains'])} gains as {escape(e['format'])}, written to "
        f"<code>{escape(e['file'])}</code>:</p>",
        f"<pre>{escape(e['text'])}</pre>",
    ]


def _recommendation_html(d: dict[str, Any]) -> str:
    rec = d.get("recommended")
    if not rec:
        return ""
    fly = rec["decision"] == "fly"
    head = "Recommended" if fly else "Do not fly"
    return f'<p class="{"ok" if fly else "bad"}">{head}: {escape(rec["line"])}</p>'


def _sampled_html(d: dict[str, Any]) -> list[str]:
    """The loop as it will run: its margins, the flown responses, f0 search, robustness."""
    lp = d.get("loop") or {}
    if lp.get("rate_hz") is None:
        return [
            '<p class="note">No sample rate known: the loop as it will run is not analysed '
            "(give --rate-hz).</p>"
        ]
    parts = [
        "<h3>The loop as it will run</h3>",
        "<p>" + escape(", ".join(loop_parts(lp, sources=False))) + ".</p>",
    ]
    parts.append(_sampled_margins_html(d))
    parts += _responses_html(d)
    fs = d.get("f0_search")
    if fs:
        parts.append(
            f"<p>f0 auto: {fs['f0_hz']:.4g} Hz ({escape(fs['gains'])} gains); binding just "
            f"above: {escape('; '.join(fs['binding']) or 'not recorded in this report')}.</p>"
        )
    rob = d.get("robustness")
    if rob:
        parts.append(
            f"<p>Robustness: {escape(rob['gains'])} gains on {rob['samples']} models drawn from "
            f"the {escape(rob['source'])}: {100 * rob['stable_share']:.1f} % stable, 5th "
            f"percentile PM {_f(rob['phase_margin_p5_deg'], '.1f', 'n/a')} deg.</p>"
        )
    return parts


def _sampled_margins_html(d: dict[str, Any]) -> str:
    """Each set's margins in the sampled loop, on both models."""
    rows = []
    for gname, per in d.get("sampled_margins", {}).items():
        for mname, m in per.items():
            ok = (
                '<span class="ok">stable</span>'
                if m["closed_loop_stable"]
                else '<span class="bad">UNSTABLE</span>'
            )
            dm = m["delay_margin_s"]
            rows.append(
                [
                    gname,
                    mname.replace("_", "-"),
                    _f(m["phase_margin_deg"], ".2f", "-"),
                    _f(m["crossover_hz"], ".3f", "-"),
                    _f(m["gain_margin_db"], ".1f"),
                    _f(None if dm is None else 1e3 * dm, ".0f"),
                    f"{m['peak_sensitivity']:.3f}",
                    ok,
                ]
            )
    return _table(
        [
            "gains",
            "model",
            "PM [deg]",
            "fc [Hz]",
            "GM [dB]",
            "delay margin [ms]",
            "peak |S|",
            "closed loop",
        ],
        rows,
    )


def _responses_html(d: dict[str, Any]) -> list[str]:
    """Each set flown: the pitch step, and the logged theta_r."""
    parts: list[str] = []
    rrows = []
    command = fin_in_commands(d)  # its peak as a command, against its clamp of +-1

    def peak(m: dict[str, Any]) -> str:
        return peak_fin_text(m, command, ' <span class="bad">saturates</span>')

    for gname, r in d.get("responses", {}).items():
        st, lg = r["step"], r.get("logged")
        rrows.append(
            [
                gname,
                _f(st["overshoot_pct"], ".1f", "-"),
                _f(st["rise_time_s"], ".2f", "-"),
                _f(st["settling_time_s"], ".2f", "-"),
                peak(st),
                _f(st["time_saturated_s"], ".2f", "not checked"),
                "-" if lg is None else peak(lg),
                "-" if lg is None else _f(lg["time_saturated_s"], ".2f", "not checked"),
            ]
        )
    if rrows:
        step = next(iter(d["responses"].values()))["step"]["step_deg"]
        parts.append(f"<p>A {step:g} deg pitch step, and the logged theta_r:</p>")
        parts.append(
            _table(
                [
                    "gains",
                    "overshoot [%]",
                    "rise [s]",
                    "settling [s]",
                    "peak command" if command else "peak fin [deg]",
                    "saturated [s]",
                    "logged: peak command" if command else "logged: peak fin [deg]",
                    "logged: saturated [s]",
                ],
                rrows,
            )
        )
    return parts


def figures_html(figs: dict[str, bytes]) -> str:
    return "\n".join(_img(png, name) for name, png in figs.items())


def html_page(title: str, body: str) -> str:
    return (
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>'
        f"{escape(title)}</title><style>{CSS}</style></head><body><h1>{escape(title)}</h1>"
        f"{body}<p class='note'>Made by auvid.</p></body></html>\n"
    )


def render(report: dict[str, Any], base_dir: Path) -> str:
    """The HTML page for ``report``; batch summaries find their per-configuration reports in
    ``base_dir``."""
    kind = report_kind(report)
    if kind in ("fit", "design"):
        section = fit_section if kind == "fit" else design_section
        body = section(report) + "<h2>Figures</h2>" + figures_html(report_figures(report, base_dir))
        name = f": {Path(report['log']['file']).name}" if kind == "fit" else ""
        return html_page(f"auvid {kind}{name}", body)
    if kind in ("stability", "identifiability"):
        section = stability_section if kind == "stability" else identifiability_section
        return html_page(f"auvid {kind}: {report.get('vehicle', '')}", section(report))
    if kind == "inspect":
        name = Path(report["log"]["file"]).name
        return html_page(f"auvid inspect: {name}", inspect_section(report))
    if kind in ("batch", "plan"):
        from auvid.report.planview import plan_section

        body = _batch_body(report, base_dir) if kind == "batch" else plan_section(report)
        return html_page(f"auvid {kind}", body)
    raise AuvidError(f"report kind {kind!r} has no HTML page")  # every kind has one


def _stable(ok: bool) -> str:
    return '<span class="ok">stable</span>' if ok else '<span class="bad">UNSTABLE</span>'


def stability_section(r: dict[str, Any]) -> str:
    """What ``auvid analyze stability`` prints, as a table, and the root locus (Figure 6)."""
    from auvid.analysis.stability import speed_range
    from auvid.report.fmt import poles_text
    from auvid.report.plots import root_locus_png

    lo, hi = speed_range(r.get("speed_ms"))
    rows = [
        ["third-order poles [1/s]", escape(poles_text(r["poles"])), _stable(r["stable"])],
        [
            "truncated second-order poles [1/s]",
            escape(poles_text(r["truncated_poles"])),
            _stable(r["truncated_stable"]),
        ],
        ["a32 [1/s^2]", f"{r['a32']:.4f}", ""],
        [
            "critical a32 [1/s^2]",
            _f(r["a32_critical"], ".4f", "none"),
            "the a32 at which the third-order plant changes stability (17)",
        ],
    ]
    if r.get("speed_ms") is not None:
        crossings = "; ".join(
            f"{'stable' if c['stable_above'] else 'UNSTABLE'} above {c['speed_ms']:.3f} m/s"
            for c in r["speed_crossings"]
        )
        rows.append(["speed V0 [m/s]", f"{r['speed_ms']:.3f}", ""])
        rows.append(
            [
                "critical speed [m/s]",
                _f(r.get("speed_critical_ms"), ".3f", "none"),
                escape(crossings or f"no change of stability from {lo:g} to {hi:g} m/s"),
            ]
        )
    parts = [_table(["quantity", "value", "note"], rows, cls="text")]
    parts += [f'<p class="bad">warning: {escape(w)}</p>' for w in r.get("warnings", [])]
    parts.append(_img(root_locus_png(r), "root locus in a32"))
    return "\n".join(parts)


def identifiability_section(r: dict[str, Any]) -> str:
    """Rank of the Markov-parameter Jacobian (15) per output set, and the directions of
    the parameters the outputs cannot tell apart."""
    rows, dirs = [], []
    for x in r["results"]:
        outs = ", ".join(x["outputs"])
        rows.append(
            [
                escape(outs),
                f"{x['rank']} of {x['n_parameters']}",
                '<span class="ok">yes</span>'
                if x["identifiable"]
                else '<span class="bad">no</span>',
                " ".join(_f(v, ".3g", "-") for v in x["singular_values"]),
            ]
        )
        for d in x["unidentifiable_directions"]:
            terms = " ".join(
                f"{c:+.3f} {escape(n)}"
                for c, n in zip(d, x["parameters"], strict=True)
                if c is not None and abs(c) > 1e-6
            )
            dirs.append(f"<li>from {escape(outs)}: {terms}</li>")
    names = ", ".join(r["results"][0]["parameters"]) if r["results"] else ""
    parts = [
        f"<p>Local identifiability of p = [{escape(names)}] at the vehicle's physical "
        "parameters (15).</p>",
        _table(["outputs", "rank", "identifiable", "singular values (relative)"], rows),
    ]
    if dirs:
        parts.append(
            "<h3>Unidentifiable directions</h3><p class='note'>Moving the parameters along "
            "these leaves the outputs unchanged to first order.</p><ul>" + "".join(dirs) + "</ul>"
        )
    return "\n".join(parts)


def inspect_section(r: dict[str, Any]) -> str:
    """What ``auvid inspect`` says of a log, with every numeric field of every topic."""
    lg = r["log"]
    ready = r["ready_to_fit"]
    parts = [
        _banner(ready, "ready to fit" if ready else "NOT ready to fit"),
        f"<p>Log <code>{escape(str(lg['file']))}</code> ({escape(lg['format'])}); config: "
        f"{escape(str(lg['config_source']))}.</p>",
    ]
    src = [
        [escape(s["name"]), escape(s["type"]), str(s["count"]), _f(s["rate_hz"], ".3g", "-")]
        for s in r["sources"]
    ]
    parts.append(_table(["topic / column", "type", "count", "rate [Hz]"], src))
    fields = [
        [escape(f["source"]), escape(f["type"]), escape(str(f["sample"]))]
        for s in r["sources"]
        for f in s.get("fields") or []
    ]
    if fields:
        parts += ["<h3>Numeric fields ([signals] sources as written)</h3>"]
        parts.append(_table(["source", "type", "first value"], fields))
    sig = [
        [
            escape(name),
            escape(v.get("unit", "")),
            _f(v.get("min"), ".3f", "-"),
            _f(v.get("max"), ".3f", "-"),
            _f(v.get("mean"), ".3f", "-"),
            str(v.get("samples", "")),
        ]
        for name, v in r["signals"].items()
    ]
    if sig:
        if lg.get("grid"):
            parts.append(f"<p>Grid: {escape(lg['grid'])}.</p>")
        parts.append(_table(["signal", "unit", "min", "max", "mean", "samples read"], sig))
    ex = r.get("excitation")
    if ex:
        band = ex.get("band_hz")
        parts.append(
            f"<p>Excitation in {escape(ex.get('signal', 'theta_r'))}: {ex['steps']} steps, range "
            f"{ex['range_deg']:.1f} deg"
            + (f", 90 % of its power in {band[0]:.3f}-{band[1]:.3f} Hz" if band else "")
            + ".</p>"
        )
    parts += [f'<p class="bad">warning: {escape(w)}</p>' for w in r["warnings"]]
    return "\n".join(parts)


def _flown(c: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    """The configuration with its flown gains and their margin: as summary.json gives them,
    or (a summary written before it did) from its design report, for its own ``flown``."""
    if c.get("flown_gains") is not None:
        return c
    des = load_report(base_dir / c["design_report"])
    flown = c.get("flown") or "nominal"
    k = des.get(flown) or des["nominal"]
    per = (des.get("sampled_margins") or {}).get(flown) or des["margins"].get(flown, {})
    m = per.get("third_order") or per.get("second_order") or {}
    return {
        **c,
        "flown": flown,
        "flown_gains": {key: k[key] for key in ("Kp", "Kd", "Ki") if key in k},
        "flown_margin": {
            "phase_margin_deg": m.get("phase_margin_deg"),
            "stable": m.get("closed_loop_stable", True),
        },
    }


def _banner(ok: bool, text: str) -> str:
    word = "PASS" if ok else "FAIL"
    return f'<p class="banner {"pass" if ok else "fail"}"><b>{word}</b>: {escape(text)}</p>'


def _batch_body(report: dict[str, Any], base_dir: Path) -> str:
    from auvid.report.batchsummary import (
        flown_pm_text,
        flown_text,
        result_line,
        short_verdict,
    )

    configs = [_flown(c, base_dir) if c["ok"] else c for c in report["configurations"]]
    line = report.get("result") or result_line(configs)
    rows = []
    for c, row in zip(configs, report["rows"], strict=True):
        name = escape(c["name"])
        if not c["ok"]:
            rows.append(
                [name, '<span class="bad">failed to run</span>', escape(c["error"]), "", "", "", ""]
            )
            continue
        failed = [g["gate"] for g in c["gates"] if not g["passed"]]
        result = (
            f'<span class="bad">FAIL</span> {escape(", ".join(failed))}'
            if failed
            else '<span class="ok">pass</span>'
        )
        gates = (
            "<br>".join(
                (
                    '<span class="ok">pass</span> '
                    if g["passed"]
                    else '<span class="bad">FAIL</span> '
                )
                + escape(g.get("message", g["gate"]).split(": ", 1)[-1])
                for g in c["gates"]
            )
            or "none"
        )
        verdict = c.get("verdict") or ""
        rows.append(
            [
                name,
                result,
                f'<span title="{escape(verdict)}">{escape(short_verdict(verdict))}</span>',
                escape(flown_text(c)),
                escape(flown_pm_text(c)),
                f"{_f(row['delta'])}; {row['J2_deg']:.3f} / {row['J3_deg']:.3f}",
                gates,
            ]
        )
    ok = report["exit_code"] == 0
    parts = [
        _banner(ok, line),
        f"<p>Manifest <code>{escape(report['manifest'])}</code>"
        + (f"; gates: {escape(report['gates_text'])}" if report.get("gates_text") else "")
        + f"; exit code {report['exit_code']}.</p>",
        _table(
            [
                "configuration",
                "result",
                "verdict",
                "flown gains (rad/rad, s)",
                "PM on G3, sampled [deg]",
                "Delta; J2 / J3 [deg]",
                "gates",
            ],
            rows,
            cls="text",
        ),
    ]
    for c in configs:
        if not c["ok"]:
            continue
        fit = load_report(base_dir / c["fit_report"])
        des = load_report(base_dir / c["design_report"])
        parts.append(
            f"<details><summary>{escape(c['name'])}: {escape(c.get('result', ''))}</summary>"
            f"<h3>Fit</h3>{fit_section(fit)}{figures_html(report_figures(fit, base_dir))}"
            f"<h3>Design</h3>{design_section(des)}{figures_html(report_figures(des, base_dir))}"
            "</details>"
        )
    return "\n".join(parts)
