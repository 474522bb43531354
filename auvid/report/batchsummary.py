"""Batch summaries: one row per configuration (summary.csv, summary.json), a Markdown table
for a CI job summary or a pull-request comment, and JUnit XML for CI test reports."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from auvid.output import clean
from auvid.report.fmt import num
from auvid.report.schemas import envelope

if TYPE_CHECKING:
    from auvid.batch.runner import JobResult
    from auvid.config.manifest import Gates, Manifest

__all__ = ["summary_rows", "summary_document", "summary_csv", "summary_markdown", "junit_xml"]


def _row(r: JobResult) -> dict[str, Any]:
    row: dict[str, Any] = {"name": r.name, "status": "ok" if r.ok else "failed"}
    row["error"] = r.error or ""
    if r.ok:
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
        row["verdict"] = res.verdict
        row["flags"] = "; ".join(f.message for f in res.flags)
    row["gates"] = "; ".join(
        f"{g.gate} {'pass' if g.passed else 'FAIL'} ({g.value} vs {g.limit})" for g in r.gates
    )
    row["seconds"] = r.seconds
    return row


def summary_rows(results: Sequence[JobResult]) -> list[dict[str, Any]]:
    """One flat row per configuration for summary.csv / summary.md (inf/NaN as None)."""
    rows: list[dict[str, Any]] = clean([_row(r) for r in results])
    return rows


def summary_document(results: Sequence[JobResult], manifest: Manifest) -> dict[str, Any]:
    """summary.json: the manifest, gates, exit code, each configuration and its row."""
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
        "exit_code": exit_code(results),
        "configurations": configurations,
        "rows": summary_rows(results),
    }
    return clean(envelope("batch", body))


def summary_csv(results: Sequence[JobResult]) -> str:
    rows = summary_rows(results)
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    wr.writeheader()
    for row in rows:
        wr.writerow(
            {
                k: (
                    ""
                    if v is None
                    else (f"{v:.6g}" if isinstance(v, float) and math.isfinite(v) else v)
                )
                for k, v in row.items()
            }
        )
    return buf.getvalue()


def _gate_text(g: Gates) -> str:
    parts = []
    if g.min_phase_margin_deg is not None:
        parts.append(f"PM >= {g.min_phase_margin_deg:g} deg ({g.flown} gains, third-order model)")
    if g.max_delta is not None:
        parts.append(f"Delta <= {g.max_delta:g}")
    if g.require_robust_feasible:
        parts.append("robust design feasible")
    return ", ".join(parts) or "none"


def summary_markdown(results: Sequence[JobResult], manifest: Manifest) -> str:
    lines = [
        "# auvid batch",
        "",
        f"Manifest: `{manifest.source}`. Gates: {_gate_text(manifest.gates)}.",
        "",
        "| configuration | status | J2 / J3 [deg] | Delta | A33, A34, B31 "
        "| dA33, dA34, dB31, pe, ze | nominal Kp, Kd | robust gamma_p, gamma_d / Kp, Kd "
        "| PM [deg] / fa [Hz] nominal G0, G3 | PM [deg] / fa [Hz] robust G0, G3 | gates |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r, row in zip(results, summary_rows(results), strict=True):
        if not r.ok:
            lines.append(f"| {r.name} | **failed** | {r.error} | | | | | | | | |")
            continue

        def pf(tag: str, row: dict[str, Any] = row) -> str:
            return f"{num(row[f'pm_deg_{tag}'], '.1f')} / {num(row[f'fa_hz_{tag}'], '.2f')}"

        em = ", ".join(num(row[k], ".3f") for k in ("dA33", "dA34", "dB31", "pe", "ze"))
        gates = (
            "<br>".join(f"{'pass' if g.passed else '**FAIL**'} {g.gate}" for g in r.gates) or "none"
        )
        rob = (
            f"{num(row['gamma_p'], '.3f')}, {num(row['gamma_d'], '.3f')} / "
            f"{num(row['Kp_robust'], '.3f')}, {num(row['Kd_robust'], '.3f')}"
            + ("" if row["robust_feasible"] else " (not feasible)")
        )
        lines.append(
            f"| {r.name} | ok | {row['J2_deg']:.3f} / {row['J3_deg']:.3f} | "
            f"{num(row['delta'], '.3f')} | {row['A33']:.3f}, {row['A34']:.3f}, {row['B31']:.3f} "
            f"| {em} | {row['Kp_nominal']:.3f}, {row['Kd_nominal']:.3f} | {rob} | "
            f"{pf('nominal_G0')}, {pf('nominal_G3')} | {pf('robust_G0')}, {pf('robust_G3')} | "
            f"{gates} |"
        )
    lines.append("")
    for r in results:
        if r.ok and r.run is not None:
            lines.append(f"- **{r.name}**: {r.run.verdict}")
            lines += [f"  - flag: {flag.message}" for flag in r.run.flags]
    return "\n".join(lines) + "\n"


def junit_xml(results: Sequence[JobResult]) -> str:
    from xml.sax.saxutils import quoteattr

    cases = []
    failures = 0
    for r in results:
        t = f"{r.seconds:.3f}"
        if not r.ok:
            failures += 1
            cases.append(
                f'  <testcase classname="auvid.batch.{r.name}" name="run" time="{t}">'
                f"<failure message={quoteattr(r.error or '')}/></testcase>"
            )
            continue
        cases.append(f'  <testcase classname="auvid.batch.{r.name}" name="run" time="{t}"/>')
        for g in r.gates:
            body = ""
            if not g.passed:
                failures += 1
                msg = f"{g.gate}: {g.value} against {g.limit} ({g.detail})"
                body = f"<failure message={quoteattr(msg)}/>"
            cases.append(
                f'  <testcase classname="auvid.batch.{r.name}" name="{g.gate}">{body}</testcase>'
            )
    head = (
        f'<?xml version="1.0" encoding="utf-8"?>\n<testsuite name="auvid batch" '
        f'tests="{len(cases)}" failures="{failures}">'
    )
    return "\n".join([head, *cases, "</testsuite>"]) + "\n"
