"""A batch summary document (summary.json, built by :mod:`auvid.batch.summary`) in words:
its one result line (``3 configurations: 2 pass, 1 fails min_phase_margin_deg``, from
:func:`result_line`), the cells a page shows, and the Markdown page (summary.md) for a CI
job summary or a pull-request comment. Everything here reads the configurations as
summary.json holds them, so a page made later from summary.json says what the run said.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from auvid.report.fmt import num

__all__ = [
    "batch_markdown",
    "result_line",
    "short_verdict",
    "flown_text",
    "flown_pm_text",
]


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


def batch_markdown(doc: dict[str, Any]) -> str:
    """summary.md from summary.json (``doc``): the result line first, a compact table
    (configuration, result, verdict, flown gains, PM on G3), then every configuration's
    numbers in a collapsed section."""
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
