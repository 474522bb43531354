"""How a :class:`~auvid.pipeline.FitRun` and a :class:`~auvid.pipeline.Design` show in
Jupyter: the paper's Table 1 and Table 2, as Markdown and as HTML, from their reports."""

from __future__ import annotations

from typing import Any

from auvid.report.fmt import gain_columns, num

__all__ = ["fit_markdown", "fit_html", "design_markdown", "design_html"]

RMS_ROWS = (("theta", "theta_rms [deg]"), ("q", "q_rms [deg/s]"), ("delta", "delta_rms [deg]"))


def _md_table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def fit_markdown(r: dict[str, Any]) -> str:
    """Table 1 (RMS errors and J of both models), the models, L2 and the verdict."""
    from auvid.report.text import g3_text

    s, t = r["second_order"], r["third_order"]
    rows = [
        [label, f"{s['rms'][k]:.4f}", f"{t['rms'][k]:.4f}"]
        for k, label in RMS_ROWS
        if k in s["rms"]
    ]
    rows.append(["J [deg]", f"{s['J']:.4f}", f"{t['J']:.4f}"])
    l2 = r["l2"]
    parts = [
        f"**auvid fit** of `{r['log']['file']}`",
        "",
        _md_table(["", "second order", "third order"], rows),
        "",
        f"G0: A33 = {s['A33']:.4f}, A34 = {s['A34']:.4f}, B31 = {s['B31']:.4f}; "
        f"G3(s) = {g3_text(t['num'], t['den'])}",
        "",
        f"L2 (40): ||G0|| = {num(l2['G0'], '.3f', 'inf')}, ||G3|| = "
        f"{num(l2['G3'], '.3f', 'inf')}, Delta = {num(l2['delta'], '.4f', 'inf')}",
        "",
        f"**Verdict:** {r['verdict']}",
    ]
    parts += [f"- flag: {f}" for f in r["flags"]]
    return "\n".join(parts) + "\n"


def fit_html(r: dict[str, Any]) -> str:
    from auvid.report.html import fit_section

    return f"<div><h3>auvid fit</h3>{fit_section(r)}</div>"


def design_markdown(d: dict[str, Any]) -> str:
    """The gains and Table 2 (PM / fa of every gain set on both models)."""
    rows = [["nominal (19)", f"{d['nominal']['Kp']:.3f}", f"{d['nominal']['Kd']:.3f}", "", ""]]
    rb = d.get("robust")
    if rb and rb.get("Kp") is not None:
        rows.append(
            [
                "robust (21)",
                f"{rb['Kp']:.3f}",
                f"{rb['Kd']:.3f}",
                num(rb["gamma_p"]),
                num(rb["gamma_d"]),
            ]
        )
    if d.get("given"):
        rows.append(["given", f"{d['given']['Kp']:.3f}", f"{d['given']['Kd']:.3f}", "", ""])
    models = [m for m in ("second_order", "third_order") if m in d["margins"]["nominal"]]
    mrows = []
    for name, per in d["margins"].items():
        cells = [
            f"{num(per[m]['phase_margin_deg'], '.2f', 'inf')} deg / "
            f"{num(per[m]['actuator_bandwidth_hz'], '.3f', '-')} Hz"
            + ("" if per[m]["closed_loop_stable"] else " UNSTABLE")
            for m in models
        ]
        mrows.append([name, *cells])
    s = d["settings"]
    out = (
        f"**auvid design** f0 = {s['f0_hz']:g} Hz, D = {s['damping']:.4f}\n\n"
        + _md_table(gain_columns(d), rows)
        + "\n\nTable 2: PM / fa of the open loop Gc G\n\n"
        + _md_table(["gains", *(m.replace("_", "-") + " model" for m in models)], mrows)
        + "\n"
    )
    sm = d.get("sampled_margins") or {}
    if sm:
        lp = d["loop"]
        srows = [
            [
                name,
                *(
                    f"{num(per[m]['phase_margin_deg'], '.1f', '-')} deg / "
                    f"{num(per[m]['gain_margin_db'], '.1f', 'inf')} dB"
                    + ("" if per[m]["closed_loop_stable"] else " UNSTABLE")
                    for m in models
                    if m in per
                ),
            ]
            for name, per in sm.items()
        ]
        out += (
            f"\nSampled loop ({lp['rate_hz']:g} Hz, delay {1e3 * lp['delay_s']:.1f} ms): PM / GM"
            "\n\n"
            + _md_table(["gains", *(m.replace("_", "-") + " model" for m in models)], srows)
            + "\n"
        )
    rec = d.get("recommended")
    if rec:
        out += f"\n**Recommendation:** {rec['line']}\n"
    return out


def design_html(d: dict[str, Any]) -> str:
    from auvid.report.html import design_section

    return f"<div><h3>auvid design</h3>{design_section(d)}</div>"
