"""Batch summaries: one row per configuration (summary.csv, summary.json), a Markdown page
for a CI job summary or a pull-request comment, and JUnit XML for CI test reports.

The Markdown and the HTML page open with one result line
(``3 configurations: 2 pass, 1 fails min_phase_margin_deg``), from :func:`result_line`,
which reads the configurations as summary.json holds them; so does everything else here
that a page shows, so a page made later from summary.json says what the run said.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from auvid.output import clean
from auvid.report.fmt import num
from auvid.schemas import envelope

if TYPE_CHECKING:
    from auvid.batch.runner import JobResult
    from auvid.config.manifest import Gates, Manifest

__all__ = [
    "summary_rows",
    "summary_document",
    "summary_csv",
    "summary_markdown",
    "junit_xml",
    "result_line",
    "short_verdict",
    "flown_text",
    "flown_pm_text",
    "UNITS",
]

UNITS = {
    "J2_deg, J3_deg": "deg",
    "A33, dA33, pe, ze": "1/s",
    "A34, B31, dA34, dB31": "1/s^2",
    "Kp": "rad/rad",
    "Kd": "s",
    "Ki": "1/s",
    "pm_deg": "deg",
    "fa_hz": "Hz",
    "seconds": "s",
    "delta": "the paper's (40), dimensionless",
}


def _gate_columns(r: JobResult) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for g in r.gates:
        out[f"gate_{g.gate}"] = g.value
        out[f"gate_{g.gate}_limit"] = g.limit
        out[f"gate_{g.gate}_passed"] = g.passed
    return out


def _row(r: JobResult) -> dict[str, Any]:
    row: dict[str, Any] = {"name": r.name, "status": "ok" if r.ok else "failed"}
    row["result"] = r.result
    row["error"] = r.error or ""
    if r.ok:
        from auvid.batch.gates import flown_margin

        assert r.run is not None and r.design is not None
        res, d = r.run.result, r.design
        g0 = r.run.models.second_order
        em = res.error_model
        rb = d.robust
        rbg = rb.gains if rb is not None else None
        row.update(
            {
                "J2_deg": res.second.J,
                "J3_deg": res.third.J,
                "delta": res.l2.delta,
                "A33": g0.A33,
                "A34": g0.A34,
                "B31": g0.B31,
                **{
                    k: (getattr(em, k) if em is not None else None)
                    for k in ("dA33", "dA34", "dB31", "pe", "ze")
                },
                "Kp_nominal": d.nominal.Kp,
                "Kd_nominal": d.nominal.Kd,
                "gamma_p": rb.gamma_p if rb else None,
                "gamma_d": rb.gamma_d if rb else None,
                "Kp_robust": rbg.Kp if rbg else None,
                "Kd_robust": rbg.Kd if rbg else None,
                "robust_feasible": rb.feasible if rb else None,
            }
        )
        for g, pm_row in (("nominal", d.margins.nominal), ("robust", d.margins.robust)):
            for m, tag in (("second_order", "G0"), ("third_order", "G3")):
                mm = getattr(pm_row, m) if pm_row is not None else None
                row[f"pm_deg_{g}_{tag}"] = mm.phase_margin_deg if mm else None
                row[f"fa_hz_{g}_{tag}"] = mm.actuator_bandwidth_hz if mm else None
        row["flown"] = r.flown
        if r.flown is not None:
            k = d.gain_sets()[r.flown]
            row["Kp_flown"], row["Kd_flown"] = k.Kp, k.Kd
            row["pm_deg_flown"] = flown_margin(d, r.flown)[0]
        row["verdict"] = res.verdict
        row["flags"] = " ".join(f.code for f in res.flags)
    row.update(_gate_columns(r))
    row["gates_passed"] = r.gates_passed
    row["seconds"] = r.seconds
    return row


def summary_rows(results: Sequence[JobResult]) -> list[dict[str, Any]]:
    """One flat row per configuration for summary.csv / summary.json (inf/NaN as None)."""
    rows: list[dict[str, Any]] = clean([_row(r) for r in results])
    return rows


def summary_document(results: Sequence[JobResult], manifest: Manifest) -> dict[str, Any]:
    """summary.json: the manifest, gates, exit code, the result line, each configuration and
    its row."""
    from auvid.batch.gates import exit_code

    configurations = []
    for r in results:
        entry = r.to_dict()
        if r.ok:
            entry["fit_report"] = f"{r.name}.fit.json"
            entry["design_report"] = f"{r.name}.design.json"
        configurations.append(entry)
    body = {
        "manifest": manifest.source,
        "gates": manifest.gates.to_dict(),
        "gates_text": _gate_text(manifest.gates),
        "exit_code": exit_code(results),
        "result": result_line(configurations),
        "configurations": configurations,
        "rows": summary_rows(results),
        "units": UNITS,
    }
    return clean(envelope("batch", body))


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and math.isfinite(v):
        return f"{v:.6g}"
    return v


def summary_csv(results: Sequence[JobResult]) -> str:
    """summary.csv: the rows, numbers as numbers (6 significant digits), true/false, an
    empty cell for none; one column per gate value, limit and outcome."""
    rows = summary_rows(results)
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    wr.writeheader()
    for row in rows:
        wr.writerow({k: _cell(v) for k, v in row.items()})
    return buf.getvalue()


def _gate_text(g: Gates) -> str:
    parts = []
    if g.min_phase_margin_deg is not None:
        parts.append(
            f"PM >= {g.min_phase_margin_deg:g} deg (the flown gains, {g.flown} preferred, "
            "on the third-order model in the loop as it will run)"
        )
    if g.max_delta is not None:
        parts.append(f"Delta <= {g.max_delta:g}")
    if g.require_robust_feasible:
        parts.append("robust design feasible")
    if g.require_recommended:
        parts.append("auvid recommends a set to fly")
    return ", ".join(parts) or "none"


def _count(n: int, what: str) -> str:
    """1 configuration, 2 configurations."""
    return f"{n} {what}{'' if n == 1 else 's'}"


def result_line(configurations: Sequence[dict[str, Any]]) -> str:
    """``3 configurations: 2 pass, 1 fails min_phase_margin_deg``; ``all pass``; a
    configuration that failed to run is counted apart."""
    n = len(configurations)
    head = _count(n, "configuration")
    passed = [c for c in configurations if c.get("ok") and c.get("gates_passed")]
    broken = [c for c in configurations if not c.get("ok")]
    if n and len(passed) == n:
        return f"{head}: {'passes' if n == 1 else 'all pass'}"
    by_gates: dict[str, int] = {}
    for c in configurations:
        if c.get("ok") and not c.get("gates_passed"):
            gates = " and ".join(g["gate"] for g in c.get("gates", []) if not g["passed"])
            by_gates[gates] = by_gates.get(gates, 0) + 1
    parts = []
    if passed:
        parts.append(f"{len(passed)} {'passes' if len(passed) == 1 else 'pass'}")
    for gates, k in by_gates.items():
        parts.append(f"{k} {'fails' if k == 1 else 'fail'} {gates}")
    if broken:
        parts.append(f"{len(broken)} failed to run")
    return f"{head}: {', '.join(parts)}" if parts else head


def short_verdict(verdict: str) -> str:
    """The verdict's first clause: "second-order model suffices", "... does not suffice",
    "the models differ but the flight cannot tell them apart"."""
    for sep in (":", " ("):
        verdict = verdict.split(sep, 1)[0]
    return verdict.strip()


def flown_text(c: dict[str, Any]) -> str:
    """``robust: Kp = -7.039, Kd = -4.453`` from a summary.json configuration."""
    k = c.get("flown_gains") or {}
    if not k:
        return str(c.get("flown") or "")
    ki = f", Ki = {k['Ki']:.3f}" if "Ki" in k else ""
    return f"{c.get('flown')}: Kp = {k['Kp']:.3f}, Kd = {k['Kd']:.3f}{ki}"


def flown_pm_text(c: dict[str, Any]) -> str:
    m = c.get("flown_margin") or {}
    pm = m.get("phase_margin_deg")
    text = num(pm, ".1f", "none")
    return text if m.get("stable", True) else f"{text} (unstable)"


def _result_cell(c: dict[str, Any]) -> str:
    if not c.get("ok"):
        return "**failed to run**"
    failed = [g["gate"] for g in c.get("gates", []) if not g["passed"]]
    return f"**FAIL** {', '.join(failed)}" if failed else "pass"


def _md(text: str) -> str:
    """Text safe in a Markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|")


def summary_markdown(results: Sequence[JobResult], manifest: Manifest) -> str:
    """summary.md: the result line first, a compact table (configuration, result, verdict,
    flown gains, PM on G3), then every configuration's numbers in a collapsed section."""
    doc = summary_document(results, manifest)
    lines = [
        f"## auvid batch: {doc['result']}",
        "",
        "| configuration | result | verdict | flown gains | PM on G3 [deg] |",
        "| --- | --- | --- | --- | --- |",
    ]
    for c in doc["configurations"]:
        if not c["ok"]:
            lines.append(f"| {_md(c['name'])} | **failed to run** | {_md(c['error'])} | | |")
            continue
        lines.append(
            f"| {_md(c['name'])} | {_result_cell(c)} | {_md(short_verdict(c.get('verdict', '')))}"
            f" | {_md(flown_text(c))} | {flown_pm_text(c)} |"
        )
    lines += [
        "",
        f"Manifest `{doc['manifest']}`. Gates: {doc['gates_text']}. Exit code "
        f"{doc['exit_code']}. PM on G3: the phase margin of the flown gains on the third-order "
        "model, in the loop as it will run (sampled, with its delay).",
        "",
        "<details><summary>Details: gates, fits, gains and margins</summary>",
        "",
    ]
    for c, row in zip(doc["configurations"], doc["rows"], strict=True):
        lines.append(f"### {c['name']}")
        lines.append("")
        if not c["ok"]:
            lines += [f"Failed to run: {c['error']}", ""]
            continue
        lines.append(f"- verdict: {c.get('verdict', '')}")
        for g in c["gates"]:
            mark = "pass" if g["passed"] else "**FAIL**"
            lines.append(f"- {mark} {g['gate']}: {g['message'].split(': ', 1)[-1]}")
        em = ", ".join(num(row.get(k), ".3f") for k in ("dA33", "dA34", "dB31", "pe", "ze"))
        lines += [
            f"- fit: J2 = {row['J2_deg']:.3f} deg, J3 = {row['J3_deg']:.3f} deg, Delta(G0, G3) "
            f"= {num(row['delta'], '.3f')}; G0: A33 = {row['A33']:.3f}, A34 = "
            f"{row['A34']:.3f}, B31 = {row['B31']:.3f}; error model (dA33, dA34, dB31, pe, ze):"
            f" {em}",
            f"- nominal gains: Kp = {row['Kp_nominal']:.3f}, Kd = {row['Kd_nominal']:.3f}; PM "
            f"{num(row['pm_deg_nominal_G0'], '.1f')} deg on G0, "
            f"{num(row['pm_deg_nominal_G3'], '.1f')} deg on G3 (continuous, Table 2)",
        ]
        if row.get("Kp_robust") is not None:
            feas = "" if row["robust_feasible"] else " (not feasible)"
            lines.append(
                f"- robust gains{feas}: gamma_p = {num(row['gamma_p'], '.3f')}, gamma_d = "
                f"{num(row['gamma_d'], '.3f')}, Kp = {row['Kp_robust']:.3f}, Kd = "
                f"{row['Kd_robust']:.3f}; PM {num(row['pm_deg_robust_G0'], '.1f')} deg on G0, "
                f"{num(row['pm_deg_robust_G3'], '.1f')} deg on G3"
            )
        flags = [f for f in (row.get("flags") or "").split() if f]
        if flags:
            lines.append(f"- flags: {', '.join(f'`{f}`' for f in flags)}")
        lines.append("")
    lines += ["</details>", ""]
    return "\n".join(lines)


def junit_xml(results: Sequence[JobResult]) -> str:
    """One test case per configuration ("run", its fit and design time) and per gate (its
    evaluation time); failures carry the outcome as a sentence."""
    from xml.sax.saxutils import escape, quoteattr

    cases = []
    failures = 0
    total = 0.0
    for r in results:
        total += r.seconds + sum(g.seconds for g in r.gates)
        cls = quoteattr(f"auvid.batch.{r.name}")
        t = f"{r.seconds:.3f}"
        if not r.ok:
            failures += 1
            cases.append(
                f'  <testcase classname={cls} name="run" time="{t}">'
                f'<failure message={quoteattr(r.error or "")} type="run"/></testcase>'
            )
            continue
        out = ""
        if r.flown is not None and r.design is not None:
            k = r.design.gain_sets()[r.flown]
            said = f"{r.result}; flies the {r.flown} gains Kp = {k.Kp:.3f}, Kd = {k.Kd:.3f}"
            out = f"<system-out>{escape(said)}</system-out>"
        cases.append(f'  <testcase classname={cls} name="run" time="{t}">{out}</testcase>')
        for g in r.gates:
            body = ""
            if not g.passed:
                failures += 1
                body = f"<failure message={quoteattr(g.message)} type={quoteattr(g.gate)}/>"
            cases.append(
                f"  <testcase classname={cls} name={quoteattr(g.gate)} "
                f'time="{g.seconds:.6f}">{body}</testcase>'
            )
    head = (
        f'<?xml version="1.0" encoding="utf-8"?>\n<testsuite name="auvid batch" '
        f'tests="{len(cases)}" failures="{failures}" errors="0" skipped="0" time="{total:.3f}">'
    )
    return "\n".join([head, *cases, "</testsuite>"]) + "\n"
