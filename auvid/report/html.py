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
from auvid.report.fmt import num
from auvid.report.schemas import load_report, report_kind
from auvid.report.text import g3_text

__all__ = ["render", "fit_section", "design_section"]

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
"""


def _img(png: bytes, alt: str) -> str:
    return f'<img alt="{escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def _f(x: Any, fmt: str = ".3f", none: str = "&infin;") -> str:
    return num(x, fmt, none)


def _table(head: list[str], rows: list[list[str]]) -> str:
    h = "".join(f"<th>{escape(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def fit_section(r: dict[str, Any]) -> str:
    s, t = r["second_order"], r["third_order"]
    lg = r["log"]
    rows = []
    for key, label in (
        ("theta", "theta_rms [deg]"),
        ("q", "q_rms [deg/s]"),
        ("delta", "delta_rms [deg]"),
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
        f"{escape(str(lg['config_source']))}.</p>",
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
    if s.get("trim_deg") is not None:
        parts.append(
            f"<p>Fin trim offset: {s['trim_deg']} deg (second order), "
            f"{t['trim_deg']} deg (third order).</p>"
        )
    parts.append(f"<p><b>Verdict:</b> {escape(r['verdict'])}</p>")
    for fl in r.get("flags", []):
        parts.append(f'<p class="bad">flag: {escape(fl)}</p>')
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
        _table(["gain set", "Kp [rad/rad]", "Kd [s]", "gamma_p", "gamma_d"], rows),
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
    return "\n".join(parts)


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
    lim = lp.get("fin_limit_deg")
    parts = [
        "<h3>The loop as it will run</h3>",
        f"<p>{lp['rate_hz']:g} Hz, delay {1e3 * lp['delay_s']:.1f} ms, "
        + (f"servo {lp['actuator_bandwidth_hz']:g} Hz, " if lp.get("actuator_bandwidth_hz") else "")
        + (
            f"rate limit {lp['actuator_rate_limit_deg_s']:g} deg/s, "
            if lp.get("actuator_rate_limit_deg_s")
            else ""
        )
        + (f"fin limit {lim:g} deg." if lim is not None else "fin limit unknown.")
        + "</p>",
    ]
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
    parts.append(
        _table(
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
    )
    rrows = []
    for gname, r in d.get("responses", {}).items():
        st, lg = r["step"], r.get("logged")
        rrows.append(
            [
                gname,
                _f(st["overshoot_pct"], ".1f", "-"),
                _f(st["rise_time_s"], ".2f", "-"),
                _f(st["settling_time_s"], ".2f", "-"),
                f"{st['peak_fin_deg']:.1f}"
                + (' <span class="bad">saturates</span>' if st["saturated"] else ""),
                _f(st["time_saturated_s"], ".2f"),
                "-"
                if lg is None
                else f"{lg['peak_fin_deg']:.1f}"
                + (' <span class="bad">saturates</span>' if lg["saturated"] else ""),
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
                    "peak fin [deg]",
                    "saturated [s]",
                    "logged: peak fin [deg]",
                ],
                rrows,
            )
        )
    fs = d.get("f0_search")
    if fs:
        parts.append(
            f"<p>f0 auto: {fs['f0_hz']:.4g} Hz ({escape(fs['gains'])} gains); binding just "
            f"above: {escape('; '.join(fs['binding']))}.</p>"
        )
    rob = d.get("robustness")
    if rob:
        parts.append(
            f"<p>Robustness: {escape(rob['gains'])} gains on {rob['samples']} models drawn from "
            f"the {escape(rob['source'])}: {100 * rob['stable_share']:.1f} % stable, 5th "
            f"percentile PM {_f(rob['phase_margin_p5_deg'], '.1f', 'n/a')} deg.</p>"
        )
    return parts


def _figs_html(figs: dict[str, bytes]) -> str:
    return "\n".join(_img(png, name) for name, png in figs.items())


def _page(title: str, body: str) -> str:
    return (
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>'
        f"{escape(title)}</title><style>{CSS}</style></head><body><h1>{escape(title)}</h1>"
        f"{body}<p class='note'>Made by auvid.</p></body></html>\n"
    )


def render(report: dict[str, Any], base_dir: Path) -> str:
    """The HTML page for ``report``; batch summaries find their per-configuration reports in
    ``base_dir``."""
    kind = report_kind(report)
    if kind == "fit":
        figs = report_figures(report, base_dir)
        body = fit_section(report) + "<h2>Figures</h2>" + _figs_html(figs)
        return _page(f"auvid fit: {Path(report['log']['file']).name}", body)
    if kind == "design":
        figs = report_figures(report, base_dir)
        body = design_section(report) + "<h2>Figures</h2>" + _figs_html(figs)
        return _page("auvid design", body)
    if kind == "stability":
        from auvid.report.plots import root_locus_png

        rows = [
            ["third-order poles", ", ".join(f"{a:.3f}{b:+.3f}j" for a, b in report["poles"])],
            ["stable", str(report["stable"])],
            ["a32", f"{report['a32']:.4f}"],
            ["critical a32", _f(report["a32_critical"], ".4f", "none")],
        ]
        body = _table(["", ""], rows) + _img(root_locus_png(report), "root locus in a32")
        return _page(f"auvid stability: {report.get('vehicle', '')}", body)
    if kind == "batch":
        return _page("auvid batch", _batch_body(report, base_dir))
    raise AuvidError(
        f"report kind {kind!r} has no HTML page; use a fit, design, batch or stability report"
    )


def _flown(c: dict[str, Any], row: dict[str, Any], base_dir: Path) -> tuple[str, float, float, Any]:
    """The flown set of a configuration, its gains and its phase margin on G3 in the loop as
    it will run (from its design report; the continuous one when it has no sampled loop)."""
    flown = c.get("flown") or "nominal"
    des = load_report(base_dir / c["design_report"])
    k = des["robust"] if flown == "robust" else (des.get(flown) or des["nominal"])
    sampled = (des.get("sampled_margins") or {}).get(flown)
    per = sampled or des["margins"].get(flown, {})
    m = per.get("third_order") or per.get("second_order") or {}
    return flown, k["Kp"], k["Kd"], m.get("phase_margin_deg", row.get("pm_deg_nominal_G3"))


def _batch_body(report: dict[str, Any], base_dir: Path) -> str:
    rows = []
    for c, row in zip(report["configurations"], report["rows"], strict=True):
        if not c["ok"]:
            rows.append(
                [
                    escape(c["name"]),
                    '<span class="bad">failed</span>',
                    escape(c["error"]),
                    "",
                    "",
                    "",
                    "",
                ]
            )
            continue
        gates = (
            "<br>".join(
                (
                    '<span class="ok">pass</span> '
                    if g["passed"]
                    else '<span class="bad">FAIL</span> '
                )
                + escape(g["gate"])
                for g in c["gates"]
            )
            or "none"
        )
        flown, kp, kd, pm = _flown(c, row, base_dir)
        rows.append(
            [
                escape(c["name"]),
                '<span class="ok">ok</span>',
                f"{row['J2_deg']:.3f} / {row['J3_deg']:.3f}",
                _f(row["delta"]),
                f"{escape(flown)}: {kp:.3f}, {kd:.3f}",
                _f(pm, ".1f"),
                gates,
            ]
        )
    parts = [
        f"<p>Manifest <code>{escape(report['manifest'])}</code>; exit code "
        f"{report['exit_code']}.</p>",
        _table(
            [
                "configuration",
                "status",
                "J2 / J3 [deg]",
                "Delta",
                "flown: Kp, Kd",
                "PM on G3, sampled [deg]",
                "gates",
            ],
            rows,
        ),
    ]
    for c in report["configurations"]:
        if not c["ok"]:
            continue
        fit = load_report(base_dir / c["fit_report"])
        des = load_report(base_dir / c["design_report"])
        parts.append(
            f"<details open><summary>{escape(c['name'])}</summary>"
            f"<h3>Fit</h3>{fit_section(fit)}{_figs_html(report_figures(fit, base_dir))}"
            f"<h3>Design</h3>{design_section(des)}{_figs_html(report_figures(des, base_dir))}"
            "</details>"
        )
    return "\n".join(parts)
